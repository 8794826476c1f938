//! Validation and parsing of the FSM and safety parameters.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use crate::field::FieldParams;
use crate::fsm::{Controller, FsmParams, SafetyParams};
use predator_runtime::{ParamError, Relation};

#[test]
fn default_fsm_and_safety_params_are_the_documented_ones_and_valid() {
    let p = FsmParams::default();
    assert_eq!(p.max_linear_mps, 1.5);
    assert_eq!(p.max_angular_radps, FRAC_PI_2);
    assert_eq!(p.approach_angular_radps, FRAC_PI_3);
    assert!(p.analog);
    assert_eq!(p.goal_distance_m, 1.2);
    assert_eq!(p.approach_distance_gain_per_s, 1.0);
    assert_eq!(p.approach_field_weight, 0.0);
    assert_eq!(p.goal_timeout_s, 3.0);
    assert_eq!(p.search_angular_radps, FRAC_PI_2);
    assert_eq!(p.search_turn_rad, 2.0 * PI);
    assert_eq!(p.search_time_s, 4.0);
    assert_eq!(p.wander_linear_mps, 0.5);
    assert_eq!(p.field_weight, 1.0);
    assert_eq!(p.heading_gain_per_s, 1.5);
    assert_eq!(p.avoid_angular_radps, 1.0);
    assert_eq!(p.avoid_release_margin_m, 0.1);
    assert_eq!(p.avoid_aligned_rad, 0.1);
    assert_eq!(p.avoid_escape_linear_mps, 0.1);
    assert_eq!(p.validate(), Ok(()));
    let s = SafetyParams::default();
    assert_eq!(
        (s.perception_deadline_ms, s.scan_deadline_ms),
        (200.0, 300.0)
    );
    assert_eq!(s.validate(), Ok(()));
}

#[test]
fn each_bad_fsm_param_is_reported_by_name() {
    let d = FsmParams::default;
    let cases: Vec<(FsmParams, &str)> = vec![
        (
            FsmParams {
                max_linear_mps: 2.01,
                ..d()
            },
            "max_linear_mps",
        ),
        (
            FsmParams {
                max_linear_mps: 0.0,
                ..d()
            },
            "max_linear_mps",
        ),
        (
            FsmParams {
                max_linear_mps: f64::NAN,
                ..d()
            },
            "max_linear_mps",
        ),
        (
            FsmParams {
                max_angular_radps: 3.2,
                ..d()
            },
            "max_angular_radps",
        ),
        (
            FsmParams {
                approach_angular_radps: 0.0,
                ..d()
            },
            "approach_angular_radps",
        ),
        (
            FsmParams {
                approach_angular_radps: 1.6,
                ..d()
            },
            "approach_angular_radps",
        ),
        (
            FsmParams {
                search_angular_radps: f64::INFINITY,
                ..d()
            },
            "search_angular_radps",
        ),
        (
            FsmParams {
                avoid_angular_radps: -1.0,
                ..d()
            },
            "avoid_angular_radps",
        ),
        (
            FsmParams {
                wander_linear_mps: 1.6,
                ..d()
            },
            "wander_linear_mps",
        ),
        (
            FsmParams {
                wander_linear_mps: -0.1,
                ..d()
            },
            "wander_linear_mps",
        ),
        (
            FsmParams {
                avoid_escape_linear_mps: 1.6,
                ..d()
            },
            "avoid_escape_linear_mps",
        ),
        (
            FsmParams {
                goal_distance_m: 0.0,
                ..d()
            },
            "goal_distance_m",
        ),
        (
            FsmParams {
                approach_distance_gain_per_s: 0.0,
                ..d()
            },
            "approach_distance_gain_per_s",
        ),
        (
            FsmParams {
                approach_field_weight: -1.0,
                ..d()
            },
            "approach_field_weight",
        ),
        (
            FsmParams {
                goal_timeout_s: f64::NAN,
                ..d()
            },
            "goal_timeout_s",
        ),
        (
            FsmParams {
                goal_timeout_s: 3601.0,
                ..d()
            },
            "goal_timeout_s",
        ),
        (
            FsmParams {
                search_turn_rad: -0.1,
                ..d()
            },
            "search_turn_rad",
        ),
        (
            FsmParams {
                search_time_s: -1.0,
                ..d()
            },
            "search_time_s",
        ),
        (
            FsmParams {
                field_weight: f64::INFINITY,
                ..d()
            },
            "field_weight",
        ),
        (
            FsmParams {
                heading_gain_per_s: 101.0,
                ..d()
            },
            "heading_gain_per_s",
        ),
        (
            FsmParams {
                avoid_release_margin_m: -0.1,
                ..d()
            },
            "avoid_release_margin_m",
        ),
        (
            FsmParams {
                avoid_aligned_rad: 4.0,
                ..d()
            },
            "avoid_aligned_rad",
        ),
    ];
    for (p, name) in cases {
        let e = p.validate().expect_err(name);
        assert_eq!(e.parameter(), name, "{e}");
    }
    let e = FsmParams {
        wander_linear_mps: 1.6,
        ..d()
    }
    .validate()
    .expect_err("too fast");
    assert_eq!(
        e,
        ParamError::Order {
            parameter: "wander_linear_mps".into(),
            value: 1.6,
            relation: Relation::AtMost,
            other: "max_linear_mps".into(),
            other_value: 1.5
        }
    );
    // The robot's own limit is allowed.
    assert_eq!(
        FsmParams {
            max_linear_mps: 2.0,
            ..d()
        }
        .validate(),
        Ok(())
    );
}

#[test]
fn each_bad_safety_param_is_reported_by_name_and_the_controller_refuses_bad_params() {
    for (s, name) in [
        (
            SafetyParams {
                perception_deadline_ms: 0.0,
                ..Default::default()
            },
            "perception_deadline_ms",
        ),
        (
            SafetyParams {
                scan_deadline_ms: f64::NAN,
                ..Default::default()
            },
            "scan_deadline_ms",
        ),
    ] {
        assert_eq!(s.validate().expect_err(name).parameter(), name);
        let e = Controller::new(&FsmParams::default(), &FieldParams::default(), &s)
            .expect_err("bad safety");
        assert_eq!(e.parameter(), name);
    }
    let bad_fsm = FsmParams {
        max_linear_mps: 3.0,
        ..Default::default()
    };
    let e = Controller::new(&bad_fsm, &FieldParams::default(), &SafetyParams::default())
        .expect_err("bad fsm");
    assert_eq!(e.parameter(), "max_linear_mps");
    let bad_field = FieldParams {
        soft_radius_m: 0.6,
        ..Default::default()
    };
    let e = Controller::new(&FsmParams::default(), &bad_field, &SafetyParams::default())
        .expect_err("bad field");
    assert_eq!(e.parameter(), "soft_radius_m");
}

#[test]
fn fsm_and_safety_params_parse_from_toml_with_defaults_and_reject_unknown_keys() {
    let p: FsmParams = toml::from_str("analog = false\nmax_linear_mps = 1.0\n").expect("toml");
    assert_eq!(
        p,
        FsmParams {
            analog: false,
            max_linear_mps: 1.0,
            ..Default::default()
        }
    );
    assert_eq!(toml::from_str::<FsmParams>(""), Ok(FsmParams::default()));
    assert!(toml::from_str::<FsmParams>("max_linear = 1.0").is_err());
    let text = toml::to_string(&p).expect("serialises");
    assert_eq!(toml::from_str::<FsmParams>(&text), Ok(p));
    let s: SafetyParams = toml::from_str("scan_deadline_ms = 500.0").expect("toml");
    assert_eq!(
        s,
        SafetyParams {
            scan_deadline_ms: 500.0,
            ..Default::default()
        }
    );
    assert!(toml::from_str::<SafetyParams>("scan_deadline = 500.0").is_err());
}
