use predator_messages::{
    SIDE_CENTER, SIDE_LEFT, SIDE_NONE, SIDE_RIGHT, SIZE_MEDIUM, SIZE_NONE, SIZE_SMALL, SIZE_XL,
};

use super::*;

// Classes: 0 L:S 1 L:M 2 L:XL 3 C:S 4 C:M 5 C:XL 6 R:S 7 R:M 8 R:XL 9 N.

const MS: i64 = 1000; // sensor time, µs
const HOST_MS: u64 = 1_000_000; // host time, ns

/// Outputs with the given `(index, value)` pairs, the rest 0.
fn probs(pairs: &[(usize, f32)]) -> [f32; CNN_OUTPUTS] {
    let mut o = [0.0; CNN_OUTPUTS];
    for &(i, v) in pairs {
        o[i] = v;
    }
    o
}

fn output(probabilities: [f32; CNN_OUTPUTS], t_us: i64, seq: u64) -> CnnOutput {
    let mut o = CnnOutput {
        probabilities,
        ..Default::default()
    };
    o.stamp = Stamp {
        seq,
        origin_t_us: t_us,
        origin_host_ns: 123,
        published_host_ns: 456,
    };
    o
}

fn certain(class: usize) -> [f32; CNN_OUTPUTS] {
    probs(&[(class, 1.0)])
}

/// No leaky filter, no constraints, no low-pass: each output on its own.
fn plain() -> ExtractorParams {
    ExtractorParams::unfiltered()
}

fn extractor(params: ExtractorParams) -> Extractor {
    Extractor::new(&params).expect("valid params")
}

/// Pushes and expects a published position.
fn pos(e: &mut Extractor, o: [f32; CNN_OUTPUTS], t_us: i64) -> PreyPosition {
    e.push(&output(o, t_us, 0), 0)
        .expect("valid output")
        .expect("published")
}

fn close(a: f32, b: f64, tol: f64) -> bool {
    (f64::from(a) - b).abs() < tol
}

#[test]
fn new_rejects_invalid_params() {
    let e = Extractor::new(&ExtractorParams {
        leaky_step: 0.0,
        ..Default::default()
    });
    assert_eq!(
        e.err().map(|e| e.parameter().to_string()).as_deref(),
        Some("leaky_step")
    );
}

#[test]
fn every_field_is_filled_from_one_output() {
    // o = L:S 0.1, C:M 0.3, R:S 0.4, N 0.2 (see analog's test): dX = 0.1, dY = 1/30,
    // alpha = atan(1/3) = 18.4349 deg, bearing = (90 - 18.4349)/90 * 40.5 = 32.2043,
    // |p| = (1/6 + 0.1/2)/0.1 = 2.1667 m; argmax R:S.
    let mut e = extractor(plain());
    let o = probs(&[(0, 0.1), (4, 0.3), (6, 0.4), (9, 0.2)]);
    let p = e
        .push(&output(o, 5 * MS, 11), 0)
        .expect("valid")
        .expect("published");
    assert_eq!(p.stamp, Stamp::default());
    assert_eq!(p.cnn_seq, 11);
    assert!(close(p.angle_raw_deg, 18.434_949, 1e-4), "{p:?}");
    assert_eq!(p.angle_deg, p.angle_raw_deg);
    assert!(close(p.bearing_deg, 32.204_324, 1e-4), "{p:?}");
    assert!(close(p.distance_raw_m, 2.166_667, 1e-5), "{p:?}");
    assert_eq!(p.distance_m, p.distance_raw_m);
    assert_eq!(p.flags, POSITION_HAS_DISTANCE);
    assert_eq!((p.side_raw, p.size_raw), (SIDE_RIGHT, SIZE_SMALL));
    assert_eq!((p.side, p.size), (SIDE_RIGHT, SIZE_SMALL));
    assert_eq!(p.reserved, 0);
}

#[test]
fn with_n_largest_there_is_no_distance_and_the_angle_is_held() {
    let mut e = extractor(ExtractorParams {
        angle_tau_ms: 100.0,
        ..plain()
    });
    // N 0.6, C:S 0.4 before anything else: raw N, dY = 0.4/3 - 0.6/3 < 0, dX = 0 -> raw 90;
    // no filtered angle yet -> 90.
    let p = pos(&mut e, probs(&[(3, 0.4), (9, 0.6)]), 0);
    assert_eq!(p.flags, 0);
    assert_eq!((p.distance_raw_m, p.distance_m), (0.0, 0.0));
    assert_eq!((p.side_raw, p.size_raw), (SIDE_NONE, SIZE_NONE));
    assert_eq!((p.side, p.size), (SIDE_NONE, SIZE_NONE));
    assert_eq!(
        (p.angle_raw_deg, p.angle_deg, p.bearing_deg),
        (90.0, 90.0, 0.0)
    );
    // L:M at 10 ms initialises the angle filter at 180.
    assert_eq!(pos(&mut e, certain(1), 10 * MS).angle_deg, 180.0);
    // N at 60 ms: the angle holds at 180 (raw would be 90).
    let p = pos(&mut e, certain(9), 60 * MS);
    assert_eq!(
        (p.angle_raw_deg, p.angle_deg, p.bearing_deg),
        (90.0, 180.0, -40.5)
    );
    assert_eq!(p.flags, 0);
    // R:M (raw 0) at 110 ms: dt counts from the last update at 10 ms, 100 ms = tau:
    // 180 + (1 - e^-1)(0 - 180) = 180 e^-1 = 66.218 (from 60 ms it would be 180 e^-0.5 = 109.2).
    let p = pos(&mut e, certain(7), 110 * MS);
    assert!(close(p.angle_deg, 180.0 * (-1f64).exp(), 1e-4), "{p:?}");
    assert_eq!(p.angle_raw_deg, 0.0);
    // bearing = (90 - 66.218)/90 * 40.5 = 10.702.
    assert!(close(
        p.bearing_deg,
        (90.0 - 180.0 * (-1f64).exp()) * 0.45,
        1e-4
    ));
}

#[test]
fn the_distance_filter_takes_one_hand_computed_step() {
    let mut e = extractor(ExtractorParams {
        distance_tau_ms: 100.0,
        ..plain()
    });
    // L:S at 0: 10/3 m. L:XL at 100 ms = tau: 10/9 + (10/3 - 10/9) e^-1 = 1.9286 m.
    assert!(close(
        pos(&mut e, certain(0), 0).distance_m,
        10.0 / 3.0,
        1e-5
    ));
    let p = pos(&mut e, certain(2), 100 * MS);
    assert!(close(p.distance_raw_m, 10.0 / 9.0, 1e-5));
    assert!(close(p.distance_m, 1.928_62, 1e-4), "{p:?}");
    // The angle filter is off (tau 0): left both times, 180 both times.
    assert_eq!(p.angle_deg, 180.0);
}

#[test]
fn time_going_backwards_or_a_long_gap_re_initialises_the_filters() {
    let mut e = extractor(ExtractorParams {
        angle_tau_ms: 100.0,
        distance_tau_ms: 100.0,
        ..plain()
    });
    pos(&mut e, certain(0), 1000 * MS); // L:S, 180 deg, 3.33 m
                                        // R:XL 1 µs earlier: initialised at 0 deg, 1.11 m.
    let p = pos(&mut e, certain(8), 1000 * MS - 1);
    assert_eq!(p.angle_deg, 0.0);
    assert!(close(p.distance_m, 10.0 / 9.0, 1e-6));
    // L:S exactly the gap (1000 ms) later: filtered, 180 (1 - e^-10) = 179.9917.
    let p = pos(&mut e, certain(0), 2000 * MS - 1);
    assert!(
        close(p.angle_deg, 180.0 * (1.0 - (-10f64).exp()), 1e-3),
        "{p:?}"
    );
    assert!(p.angle_deg < 180.0);
    // R:S 1 µs more than the gap later: initialised at 0.
    assert_eq!(pos(&mut e, certain(6), 3000 * MS).angle_deg, 0.0);
}

#[test]
fn quantisation_puts_angle_and_distance_on_their_grids() {
    let mut e = extractor(ExtractorParams {
        quantize: true,
        angle_tau_ms: 100.0,
        ..plain()
    });
    // C:S at 0: 90 deg, 3.333 m -> 90, 3.
    let p = pos(&mut e, certain(3), 0);
    assert_eq!((p.angle_deg, p.distance_m), (90.0, 3.0));
    // R:S at 100 ms: filtered 90 e^-1 = 33.109; (33.109 - 90)/20 = -2.84 -> -3 -> 30 deg;
    // bearing (90 - 30)/90 * 40.5 = 27; distance 3.333 -> 3. The raw fields are not quantised.
    let p = pos(&mut e, certain(6), 100 * MS);
    assert_eq!(
        (p.angle_deg, p.bearing_deg, p.distance_m),
        (30.0, 27.0, 3.0)
    );
    assert_eq!(p.angle_raw_deg, 0.0);
    assert!(close(p.distance_raw_m, 10.0 / 3.0, 1e-6));
    // A half-metre grid: 3.333 / 0.5 = 6.67 -> 7 -> 3.5.
    let mut e = extractor(ExtractorParams {
        quantize: true,
        distance_step_m: 0.5,
        ..plain()
    });
    assert_eq!(pos(&mut e, certain(3), 0).distance_m, 3.5);
    // Off, the same output keeps its 3.333.
    let mut e = extractor(plain());
    assert!(close(
        pos(&mut e, certain(3), 0).distance_m,
        10.0 / 3.0,
        1e-6
    ));
}

#[test]
fn the_angle_grid_goes_through_90_and_is_clamped() {
    assert_eq!(quantize_angle(95.0, 20.0), 90.0); // 0.25 -> 0
    assert_eq!(quantize_angle(101.0, 20.0), 110.0); // 0.55 -> 1
    assert_eq!(quantize_angle(180.0, 20.0), 180.0); // 4.5 -> 5 -> 190, clamped
    assert_eq!(quantize_angle(0.0, 20.0), 0.0); // -4.5 -> -5 -> -10, clamped
    assert_eq!(quantize_angle(47.0, 45.0), 45.0); // -0.96 -> -1
    assert_eq!(quantize_distance(2.5, 1.0), 3.0);
    assert_eq!(quantize_distance(0.49, 1.0), 0.0);
    assert_eq!(quantize_distance(1.26, 0.25), 1.25);
}

fn on_change() -> ExtractorParams {
    ExtractorParams {
        quantize: true,
        publish_on_change_only: true,
        ..plain()
    }
}

/// Pushes at host time `host_ms` and tells whether it was published.
fn published(e: &mut Extractor, o: [f32; CNN_OUTPUTS], host_ms: u64) -> bool {
    e.push(&output(o, 0, 0), host_ms * HOST_MS)
        .expect("valid output")
        .is_some()
}

#[test]
fn on_change_publishes_changes_and_a_keepalive() {
    let mut e = extractor(on_change());
    // C:S: 90 deg, 3.33 -> 3 m. First: published.
    assert!(published(&mut e, certain(3), 0));
    // C:S 0.9 C:M 0.1: 90 deg, (0.3 + 0.0333/2)/0.1 = 3.17 -> 3 m: nothing changed.
    let same = probs(&[(3, 0.9), (4, 0.1)]);
    assert!(!published(&mut e, same, 10));
    assert!(
        e.push(&output(same, 0, 0), 50 * HOST_MS - 1)
            .expect("valid")
            .is_none(),
        "1 ns before the keep-alive"
    );
    // 50 ms after the last publication: keep-alive.
    assert!(published(&mut e, same, 50));
    assert!(!published(&mut e, same, 60));
    // C:S 0.8 R:S 0.2: atan2(0.8, 0.2) = 75.96 -> 70 deg, still C:S, 3 m: the angle changed.
    assert!(published(&mut e, probs(&[(3, 0.8), (6, 0.2)]), 61));
    // C:S 0.75 R:S 0.25: 71.57 -> 70: unchanged.
    assert!(!published(&mut e, probs(&[(3, 0.75), (6, 0.25)]), 62));
    // R:S: the side changed (and the angle).
    assert!(published(&mut e, certain(6), 63));
    assert!(!published(&mut e, certain(6), 64));
    // R:S 0.6 R:M 0.4: argmax R:S, distance (0.2 + 0.0667)/0.1 = 2.67 -> 3: unchanged.
    assert!(!published(&mut e, probs(&[(6, 0.6), (7, 0.4)]), 65));
    // R:M: only the size changed (1.67 -> 2 m too).
    assert!(published(&mut e, certain(7), 66));
    // The keep-alive counts from the last publication (66), not from the first.
    assert!(!published(&mut e, certain(7), 115));
    assert!(published(&mut e, certain(7), 116));
}

#[test]
fn on_change_sees_the_distance_becoming_invalid() {
    // kappa 1: C:S is 0.33 m -> 0 m. With C<->N refused, an N output keeps C:S and the held
    // angle 90, and its distance is 0 as well: only the flag changes, and that is published.
    let mut e = extractor(ExtractorParams {
        kappa: 1.0,
        constrain_center_none: true,
        ..on_change()
    });
    assert!(published(&mut e, certain(3), 0));
    let p = e
        .push(&output(certain(9), 0, 0), HOST_MS)
        .expect("valid")
        .expect("the flag changed");
    assert_eq!(
        (p.side, p.size, p.distance_m, p.flags),
        (SIDE_CENTER, SIZE_SMALL, 0.0, 0)
    );
    assert!(!published(&mut e, certain(9), 2));
}

#[test]
fn keepalive_zero_and_on_change_off_publish_every_output() {
    let mut e = extractor(ExtractorParams {
        keepalive_ms: 0.0,
        ..on_change()
    });
    for host_ms in 0..5 {
        assert!(published(&mut e, certain(3), host_ms));
    }
    let mut e = extractor(ExtractorParams {
        publish_on_change_only: false,
        ..on_change()
    });
    for host_ms in 0..5 {
        assert!(published(&mut e, certain(3), host_ms));
    }
}

#[test]
fn host_time_going_backwards_publishes() {
    let mut e = extractor(on_change());
    assert!(published(&mut e, certain(3), 100));
    assert!(!published(&mut e, certain(3), 101));
    assert!(published(&mut e, certain(3), 90));
    assert!(!published(&mut e, certain(3), 91));
}

#[test]
fn the_defaults_filter_and_constrain_the_final_decision() {
    let mut e = extractor(ExtractorParams::default());
    // Leaky step 0.5: C:S twice saturates C; one R:S ties C/R -> C stays; the second -> R.
    pos(&mut e, certain(3), 0);
    pos(&mut e, certain(3), 10 * MS);
    let p = pos(&mut e, certain(6), 20 * MS);
    assert_eq!((p.side_raw, p.side), (SIDE_RIGHT, SIDE_CENTER));
    let p = pos(&mut e, certain(6), 30 * MS);
    assert_eq!((p.side_raw, p.side), (SIDE_RIGHT, SIDE_RIGHT));
    // Two L:S: the leaky filter says L at the second, L <-> R refuses it: R:S stays.
    pos(&mut e, certain(0), 40 * MS);
    let p = pos(&mut e, certain(0), 50 * MS);
    assert_eq!(
        (p.side_raw, p.size_raw, p.side, p.size),
        (SIDE_LEFT, SIZE_SMALL, SIDE_RIGHT, SIZE_SMALL)
    );
    // Two R:XL: R, size S -> XL refused: R:S.
    pos(&mut e, certain(8), 60 * MS);
    let p = pos(&mut e, certain(8), 70 * MS);
    assert_eq!(
        (p.side, p.size_raw, p.size),
        (SIDE_RIGHT, SIZE_XL, SIZE_SMALL)
    );
    // R:M twice: R:M.
    pos(&mut e, certain(7), 80 * MS);
    let p = pos(&mut e, certain(7), 90 * MS);
    assert_eq!((p.side, p.size), (SIDE_RIGHT, SIZE_MEDIUM));
}

#[test]
fn reset_returns_to_the_start_state() {
    let params = ExtractorParams {
        angle_tau_ms: 100.0,
        ..on_change()
    };
    let mut e = extractor(ExtractorParams {
        constrain_center_none: true,
        ..params
    });
    pos(&mut e, certain(3), 0);
    // C -> N refused.
    assert_eq!(pos(&mut e, certain(9), 10 * MS).side, SIDE_CENTER);
    e.reset();
    // Nothing published since the reset: the same N is published again at once, and accepted.
    let p = e
        .push(&output(certain(9), 20 * MS, 0), 1)
        .expect("valid")
        .expect("first after reset");
    assert_eq!(p.side, SIDE_NONE);
    // The publish gate forgot too: an unchanged output right after a reset is published.
    assert!(published(&mut e, certain(9), 0));
    assert!(!published(&mut e, certain(9), 0));
    e.reset();
    assert!(published(&mut e, certain(9), 0));
    // The angle filter forgot the 90 of the C:S: L:S starts at 180, not (30 ms after it)
    // 90 + (1 - e^-0.3) 90 = 113.3 -> 110.
    assert_eq!(pos(&mut e, certain(0), 30 * MS).angle_deg, 180.0);
}

#[test]
fn after_a_reset_it_behaves_as_a_new_extractor() {
    // A slow leaky filter and both low-pass filters: three L:S (180 deg, 3.33 m) would pull
    // every state towards the left and far if the reset forgot any of them.
    let params = ExtractorParams {
        leaky_step: 0.25,
        ..Default::default()
    };
    let mut used = extractor(params.clone());
    for k in 0..3 {
        pos(&mut used, certain(0), k * 10 * MS);
    }
    used.reset();
    let mut fresh = extractor(params);
    for (k, class) in [8, 8, 5, 9, 7].into_iter().enumerate() {
        let t = (3 + k as i64) * 10 * MS;
        let (a, b) = (
            pos(&mut used, certain(class), t),
            pos(&mut fresh, certain(class), t),
        );
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "output {k}");
    }
}

/// One output with a bad value at `index` on top of a certain R:XL (which would move every
/// state if it were taken).
fn bad(index: usize, value: f32) -> [f32; CNN_OUTPUTS] {
    let mut o = certain(8);
    o[index] = value;
    o
}

#[test]
fn a_malformed_output_is_rejected_and_changes_nothing() {
    let params = ExtractorParams {
        publish_on_change_only: true,
        quantize: true,
        ..Default::default()
    };
    let good = [
        certain(0),
        certain(1),
        certain(3),
        probs(&[(3, 0.5), (9, 0.5)]),
    ];
    for (index, value) in [
        (9, f32::NAN),
        (0, -0.1),
        (8, 1.5),
        (4, f32::INFINITY),
        (5, f32::NEG_INFINITY),
        (2, 1.000_001),
    ] {
        let mut clean = extractor(params.clone());
        let mut dirty = extractor(params.clone());
        for (k, o) in good.iter().enumerate() {
            let t = k as i64 * 30 * MS;
            let host = k as u64 * 20 * HOST_MS;
            let expected = clean.push(&output(*o, t, k as u64), host).expect("valid");
            let err = dirty
                .push(&output(bad(index, value), t, 99), host)
                .expect_err("malformed");
            let InputError::Probability {
                index: i,
                name,
                value: v,
            } = err;
            assert_eq!((i, name), (index, CNN_OUTPUT_NAMES[index]));
            assert!(v.to_bits() == value.to_bits(), "{v} vs {value}");
            assert!(err.to_string().contains(CNN_OUTPUT_NAMES[index]), "{err}");
            let got = dirty.push(&output(*o, t, k as u64), host).expect("valid");
            assert_eq!(
                format!("{got:?}"),
                format!("{expected:?}"),
                "bad {index} = {value}"
            );
        }
    }
}

#[test]
fn the_first_bad_value_is_the_one_reported() {
    let mut e = extractor(plain());
    let mut o = certain(3);
    o[2] = -1.0;
    o[7] = 2.0;
    let err = e.push(&output(o, 0, 0), 0).expect_err("malformed");
    assert_eq!(
        err,
        InputError::Probability {
            index: 2,
            name: "L:XL",
            value: -1.0
        }
    );
    // The bounds themselves are probabilities.
    assert!(e
        .push(&output(probs(&[(0, 1.0), (9, 0.0)]), 0, 0), 0)
        .is_ok());
    assert!(e.push(&output(probs(&[(0, -0.0)]), 0, 0), 0).is_ok());
}

#[test]
fn sensor_time_going_backwards_is_a_new_recording_that_the_old_decisions_cannot_constrain() {
    use predator_messages::{SIDE_CENTER, SIDE_NONE};
    let mut e = extractor(ExtractorParams {
        leaky_step: 1.0,
        ..Default::default()
    });
    assert_eq!(pos(&mut e, certain(4), 10 * MS).side, SIDE_CENTER);
    // Centre straight to "no prey" is refused while time runs forward...
    assert_eq!(pos(&mut e, certain(9), 20 * MS).side, SIDE_CENTER);
    // ... and accepted as the first decision of a new recording.
    assert_eq!(pos(&mut e, certain(9), 5 * MS).side, SIDE_NONE);
}

#[test]
fn the_distance_given_a_prey_is_published_when_asked_and_the_papers_otherwise() {
    // C:XL 0.6, N 0.4: the paper's |p| is 0.6/9/0.1 = 0.667 m; given a prey, a certain XL's 1.111.
    let o = probs(&[(5, 0.6), (9, 0.4)]);
    let p = pos(&mut extractor(plain()), o, 10 * MS);
    assert!(close(p.distance_raw_m, 0.6 / 0.9, 1e-5), "{p:?}");
    assert!(close(p.distance_m, 0.6 / 0.9, 1e-5), "{p:?}");
    let given = ExtractorParams {
        distance_given_prey: true,
        ..plain()
    };
    let p = pos(&mut extractor(given), o, 10 * MS);
    assert!(close(p.distance_raw_m, 10.0 / 9.0, 1e-5), "{p:?}");
    assert!(close(p.distance_m, 10.0 / 9.0, 1e-5), "{p:?}");
    assert_eq!(p.flags, POSITION_HAS_DISTANCE);
}
