use std::f32::consts::{FRAC_PI_2 as FRAC_PI_2_F32, PI as PI_F32};
use std::f64::consts::{FRAC_PI_2, PI};

use proptest::prelude::*;

use super::*;

/// A scan of `ranges` from `angle_min` in steps of `increment`, valid in 0.05..=30 m.
fn scan(angle_min: f32, increment: f32, ranges: &[f32]) -> ScanView<'_> {
    ScanView {
        angle_min_rad: angle_min,
        angle_increment_rad: increment,
        range_min_m: 0.05,
        range_max_m: 30.0,
        ranges_m: ranges,
    }
}

fn field(s: &ScanView) -> Repulsion {
    repulsion(&FieldParams::default(), s)
}

/// The force the default params give one return at `r` covering `weight` radians.
fn magnitude(r: f64, weight: f64) -> f64 {
    (1.0 / r - 1.0 / 2.0) / (r * r) * weight
}

#[test]
fn an_empty_scan_is_clear_with_no_force() {
    assert_eq!(field(&scan(0.0, 0.01, &[])), Repulsion::CLEAR);
}

#[test]
fn invalid_returns_are_ignored_and_an_all_invalid_scan_is_clear() {
    let bad = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        -0.5,
        0.01, // below range_min
        31.0, // above range_max
    ];
    assert_eq!(field(&scan(-0.5, 0.1, &bad)), Repulsion::CLEAR);
    // The same with one valid return among them: exactly the field of that return alone.
    let mut mixed = bad;
    mixed[3] = 1.0;
    let mut alone = [f32::NAN; 7];
    alone[3] = 1.0;
    let got = field(&scan(-0.5, 0.1, &mixed));
    assert_eq!(got, field(&scan(-0.5, 0.1, &alone)));
    assert_eq!(got.nearest_m, 1.0);
    assert!(got.force.norm() > 0.0);
}

#[test]
fn one_return_ahead_pushes_straight_back_and_slows_in_the_soft_zone() {
    let r = field(&scan(0.0, 0.01, &[1.1]));
    assert_eq!(r.zone, Zone::Soft);
    assert_eq!(r.nearest_m, 1.1);
    assert_eq!(r.nearest_ahead_m, 1.1);
    let expected = magnitude(f64::from(1.1_f32), f64::from(0.01_f32));
    assert!((r.force.x + expected).abs() < 1e-12, "{:?}", r.force);
    assert_eq!(r.force.y, 0.0);
    // Halfway between 0.7 and 1.5: 0.2 + 0.8 * 0.5.
    assert!((r.speed_scale - 0.6).abs() < 1e-6, "{}", r.speed_scale);
    assert!((r.escape_heading_rad.abs() - PI).abs() < 1e-12);
}

#[test]
fn a_return_on_the_left_pushes_right_and_one_on_the_right_pushes_left() {
    let left = field(&scan(FRAC_PI_2_F32, 0.01, &[1.0]));
    assert!(
        left.force.y < 0.0 && left.force.x.abs() < 1e-6,
        "{:?}",
        left.force
    );
    assert!((left.escape_heading_rad + FRAC_PI_2).abs() < 1e-6);
    assert_eq!(
        left.nearest_ahead_m,
        f32::INFINITY,
        "90 degrees is not ahead"
    );
    let right = field(&scan(-FRAC_PI_2_F32, 0.01, &[1.0]));
    assert!(right.force.y > 0.0, "{:?}", right.force);
    assert!((right.escape_heading_rad - FRAC_PI_2).abs() < 1e-6);
    // A clockwise scan: the second return lies at -90 degrees, on the right.
    let clockwise = field(&scan(0.0, -FRAC_PI_2_F32, &[f32::NAN, 1.0]));
    assert!(clockwise.force.y > 0.0, "{:?}", clockwise.force);
}

#[test]
fn a_symmetric_scan_has_no_lateral_force() {
    let ranges: Vec<f32> = (0..=40)
        .map(|i| 1.0 + 0.02 * (i as f32 - 20.0).abs())
        .collect();
    let r = field(&scan(-1.0, 0.05, &ranges));
    // Zero up to the rounding of the f32 angles.
    assert!(r.force.y.abs() < 1e-6 * r.force.norm(), "{:?}", r.force);
    assert!(r.force.x < 0.0);
    // An asymmetric one has: an obstacle nearer on the left pushes to the right.
    let mut skewed = ranges.clone();
    skewed[35] = 0.9;
    assert!(field(&scan(-1.0, 0.05, &skewed)).force.y < -1e-3);
}

#[test]
fn the_hard_zone_stops_and_the_soft_zone_scales_linearly_between_the_radii() {
    let hard = field(&scan(0.0, 0.01, &[0.7]));
    assert_eq!(hard.zone, Zone::Hard, "the hard radius itself is inside");
    assert_eq!(hard.speed_scale, 0.0);
    let just_out = field(&scan(0.0, 0.01, &[0.7001]));
    assert_eq!(just_out.zone, Zone::Soft);
    assert!((just_out.speed_scale - 0.2).abs() < 1e-3);
    let edge = field(&scan(0.0, 0.01, &[1.5]));
    assert_eq!(edge.zone, Zone::Soft);
    assert!((edge.speed_scale - 1.0).abs() < 1e-6);
    let out = field(&scan(0.0, 0.01, &[1.5001]));
    assert_eq!(out.zone, Zone::Clear);
    assert_eq!(out.speed_scale, 1.0);
    let mut last = 0.0;
    for i in 1..=16 {
        let s = field(&scan(0.0, 0.01, &[0.7 + 0.05 * i as f32])).speed_scale;
        assert!(s > last, "{s} after {last}");
        last = s;
    }
    // The nearest return decides, whatever else the scan holds.
    let both = field(&scan(0.0, 0.5, &[5.0, 0.3, 1.2]));
    assert_eq!((both.zone, both.nearest_m), (Zone::Hard, 0.3));
}

#[test]
fn returns_beyond_the_influence_radius_push_nothing() {
    let r = field(&scan(0.0, 0.01, &[2.0, 2.5, 10.0]));
    assert_eq!(r.force, Vector2::zeros());
    assert_eq!(r.nearest_m, 2.0);
    assert_eq!(r.zone, Zone::Clear);
    assert_eq!(r.escape_heading_rad, 0.0);
    // Nearer, the force grows monotonically.
    let mut last = 0.0;
    for d in [1.9_f32, 1.5, 1.0, 0.7, 0.3, 0.1] {
        let f = field(&scan(0.0, 0.01, &[d])).force.norm();
        assert!(f > last, "{d}: {f} <= {last}");
        last = f;
    }
}

#[test]
fn cancelling_forces_escape_towards_the_farthest_return() {
    // Returns ahead and behind at 1 m cancel; the farthest lies on the left.
    let r = field(&scan(0.0, FRAC_PI_2_F32, &[1.0, 3.0, 1.0, f32::NAN]));
    assert!(r.force.norm() < 1e-6, "{:?}", r.force);
    assert!(
        (r.escape_heading_rad - FRAC_PI_2).abs() < 1e-6,
        "{}",
        r.escape_heading_rad
    );
    assert_eq!(r.nearest_ahead_m, 1.0);
}

#[test]
fn the_force_does_not_grow_with_the_scan_resolution() {
    let coarse = field(&scan(-0.5, 0.1, &[1.0; 11])).force.norm();
    let fine = field(&scan(-0.5, 0.05, &[1.0; 21])).force.norm();
    assert!((coarse / fine - 1.0).abs() < 0.1, "{coarse} vs {fine}");
}

#[test]
fn range_limits_that_are_not_numbers_do_not_hide_returns() {
    let ranges = [0.5_f32];
    let mut s = scan(0.0, 0.01, &ranges);
    s.range_min_m = f32::NAN;
    s.range_max_m = f32::NAN;
    assert_eq!(field(&s).zone, Zone::Hard);
    s.range_min_m = f32::NEG_INFINITY;
    s.range_max_m = f32::INFINITY;
    assert_eq!(field(&s).zone, Zone::Hard);
    s.range_max_m = 0.4;
    assert_eq!(field(&s).zone, Zone::Clear);
    // With no upper limit, an infinite return is still no return.
    let ranges = [f32::INFINITY, 0.9];
    let mut s = scan(0.0, 0.01, &ranges);
    s.range_max_m = f32::INFINITY;
    let r = field(&s);
    assert_eq!((r.zone, r.nearest_m), (Zone::Soft, 0.9));
    assert!(r.force.x.is_finite() && r.force.y.is_finite());
}

#[test]
fn angles_that_are_not_numbers_keep_the_zone_but_give_no_force() {
    let ranges = [0.5_f32, 1.0];
    let mut s = scan(f32::NAN, 0.01, &ranges);
    let r = field(&s);
    assert_eq!(
        (r.zone, r.nearest_m, r.nearest_ahead_m),
        (Zone::Hard, 0.5, 0.5)
    );
    assert_eq!(r.force, Vector2::zeros());
    s.angle_min_rad = 0.0;
    s.angle_increment_rad = f32::INFINITY;
    assert_eq!(field(&s).force, Vector2::zeros());
    assert_eq!(field(&s).zone, Zone::Hard);
}

#[test]
fn the_nearest_return_ahead_ignores_those_behind() {
    let r = field(&scan(PI_F32, -PI_F32, &[0.5, 1.2]));
    assert_eq!(r.nearest_m, 0.5);
    assert_eq!(r.nearest_ahead_m, 1.2);
    // The return behind pushes forward.
    assert!(r.force.x > 0.0);
}

#[test]
fn wrap_angle_keeps_angles_in_minus_pi_to_pi() {
    assert_eq!(wrap_angle(1.0), 1.0);
    assert_eq!(wrap_angle(PI), PI);
    assert!((wrap_angle(3.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-12);
    assert!((wrap_angle(-5.0 * PI / 2.0) + FRAC_PI_2).abs() < 1e-12);
    assert!((wrap_angle(10.0 * PI + 0.5) - 0.5).abs() < 1e-9);
}

#[test]
fn default_field_params_are_the_documented_ones_and_valid() {
    let p = FieldParams::default();
    assert_eq!(
        (
            p.safety_radius_m,
            p.soft_radius_m,
            p.influence_radius_m,
            p.repulsion_gain,
            p.min_speed_scale
        ),
        (0.7, 1.5, 2.0, 1.0, 0.2)
    );
    assert_eq!(p.validate(), Ok(()));
}

#[test]
fn each_bad_field_param_is_reported_by_name() {
    let d = FieldParams::default;
    let cases: Vec<(FieldParams, &str)> = vec![
        (
            FieldParams {
                safety_radius_m: 0.0,
                ..d()
            },
            "safety_radius_m",
        ),
        (
            FieldParams {
                safety_radius_m: f64::NAN,
                ..d()
            },
            "safety_radius_m",
        ),
        (
            FieldParams {
                safety_radius_m: -1.0,
                ..d()
            },
            "safety_radius_m",
        ),
        (
            FieldParams {
                soft_radius_m: f64::INFINITY,
                ..d()
            },
            "soft_radius_m",
        ),
        (
            FieldParams {
                soft_radius_m: 0.7,
                ..d()
            },
            "soft_radius_m",
        ),
        (
            FieldParams {
                soft_radius_m: 0.5,
                ..d()
            },
            "soft_radius_m",
        ),
        (
            FieldParams {
                influence_radius_m: 1.4,
                ..d()
            },
            "influence_radius_m",
        ),
        (
            FieldParams {
                influence_radius_m: 101.0,
                ..d()
            },
            "influence_radius_m",
        ),
        (
            FieldParams {
                repulsion_gain: 0.0,
                ..d()
            },
            "repulsion_gain",
        ),
        (
            FieldParams {
                repulsion_gain: f64::NAN,
                ..d()
            },
            "repulsion_gain",
        ),
        (
            FieldParams {
                min_speed_scale: 1.01,
                ..d()
            },
            "min_speed_scale",
        ),
        (
            FieldParams {
                min_speed_scale: -0.01,
                ..d()
            },
            "min_speed_scale",
        ),
    ];
    for (p, name) in cases {
        let e = p.validate().expect_err(name);
        assert_eq!(e.parameter(), name, "{e}");
    }
    let e = FieldParams {
        soft_radius_m: 0.5,
        ..d()
    }
    .validate()
    .expect_err("soft < hard");
    assert!(matches!(
        e,
        ParamError::Order { relation: Relation::Above, ref other, .. } if other == "safety_radius_m"
    ));
    // Influence equal to the soft radius is allowed; min_speed_scale at its ends too.
    assert_eq!(
        FieldParams {
            influence_radius_m: 1.5,
            ..d()
        }
        .validate(),
        Ok(())
    );
    assert_eq!(
        FieldParams {
            min_speed_scale: 0.0,
            ..d()
        }
        .validate(),
        Ok(())
    );
    assert_eq!(
        FieldParams {
            min_speed_scale: 1.0,
            ..d()
        }
        .validate(),
        Ok(())
    );
}

#[test]
fn field_params_parse_from_toml_with_defaults_and_reject_unknown_keys() {
    let p: FieldParams = toml::from_str("safety_radius_m = 0.5\n").expect("valid toml");
    assert_eq!(
        p,
        FieldParams {
            safety_radius_m: 0.5,
            ..Default::default()
        }
    );
    assert_eq!(
        toml::from_str::<FieldParams>(""),
        Ok(FieldParams::default())
    );
    assert!(toml::from_str::<FieldParams>("safety_radius = 0.5").is_err());
    let text = toml::to_string(&p).expect("serialises");
    assert_eq!(toml::from_str::<FieldParams>(&text), Ok(p));
}

fn any_range() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => 0.0_f32..40.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => -1.0_f32..0.0,
        1 => 0.0_f32..0.001,
    ]
}

proptest! {
    #[test]
    fn any_scan_gives_a_finite_consistent_field(
        ranges in proptest::collection::vec(any_range(), 0..200),
        angle_min in -4.0_f32..4.0,
        increment in -0.1_f32..0.1,
    ) {
        let s = ScanView { range_min_m: 0.0, range_max_m: 30.0, ..scan(angle_min, increment, &ranges) };
        let r = field(&s);
        prop_assert!(r.force.x.is_finite() && r.force.y.is_finite());
        prop_assert!((0.0..=1.0).contains(&r.speed_scale));
        prop_assert!((-PI..=PI).contains(&r.escape_heading_rad));
        prop_assert!(r.nearest_m > 0.0);
        prop_assert!(r.nearest_ahead_m >= r.nearest_m);
        let p = FieldParams::default();
        let expected = if f64::from(r.nearest_m) <= p.safety_radius_m {
            Zone::Hard
        } else if f64::from(r.nearest_m) <= p.soft_radius_m {
            Zone::Soft
        } else {
            Zone::Clear
        };
        prop_assert_eq!(r.zone, expected);
    }
}
