//! Properties of [`Extractor::push`] over random outputs, parameters and timing.

use predator_extractor::{argmax, Extractor, ExtractorParams, InputError, HALF_FOV_DEG};
use predator_messages::{
    CnnOutput, PreyPosition, CNN_OUTPUTS, CNN_OUTPUT_NONE, POSITION_HAS_DISTANCE, SIDE_NONE,
    SIZE_NONE,
};
use proptest::prelude::*;

/// A probability, with the ends and exact zeros well represented.
fn probability() -> impl Strategy<Value = f32> {
    prop_oneof![
        1 => Just(0.0f32),
        1 => Just(1.0f32),
        6 => 0.0f32..=1.0,
    ]
}

/// Ten probabilities: independent ones, or a normalised (softmax-like) set.
fn probabilities() -> impl Strategy<Value = [f32; CNN_OUTPUTS]> {
    prop_oneof![
        prop::array::uniform10(probability()),
        prop::array::uniform10(0.0f32..=1.0).prop_map(|mut o| {
            let sum: f32 = o.iter().sum();
            if sum > 0.0 {
                o.iter_mut().for_each(|p| *p = (*p / sum).min(1.0));
            }
            o
        }),
    ]
}

/// A value in `min..=max`, or one of the two ends.
fn range(min: f64, max: f64) -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(min), 1 => Just(max), 4 => min..=max]
}

/// Any valid parameter set, the ends of every range included.
fn params() -> impl Strategy<Value = ExtractorParams> {
    (
        (range(1e-6, 1e6), range(1e-6, 1e6), range(1e-3, 1.0)),
        prop::array::uniform5(any::<bool>()),
        (range(0.0, 2000.0), range(0.0, 2000.0), range(0.001, 2000.0)),
        (any::<bool>(), range(1e-6, 180.0), range(1e-6, 1e6)),
        (any::<bool>(), range(0.0, 200.0), range(0.0, 2000.0)),
    )
        .prop_map(
            |((r, kappa, leaky_step), c, (at, dt, gap), (quantize, astep, dstep), (on, ka, ct))| {
                ExtractorParams {
                    r,
                    kappa,
                    distance_given_prey: c[4],
                    leaky_step,
                    constrain_center_none: c[0],
                    constrain_left_right: c[1],
                    constrain_resume_side: c[2],
                    constrain_small_xl: c[3],
                    angle_tau_ms: at,
                    distance_tau_ms: dt,
                    filter_reset_gap_ms: gap,
                    quantize,
                    angle_step_deg: astep,
                    distance_step_m: dstep,
                    publish_on_change_only: on,
                    keepalive_ms: ka,
                    constraint_timeout_ms: ct,
                }
            },
        )
}

/// Outputs with sensor-time steps that may go backwards or jump past the reset gap.
fn stream() -> impl Strategy<Value = Vec<([f32; CNN_OUTPUTS], i64)>> {
    prop::collection::vec(
        (
            probabilities(),
            prop_oneof![
                4 => 0i64..50_000,
                1 => -100_000i64..0,
                1 => 1_000_000i64..3_000_000,
            ],
        ),
        1..60,
    )
}

fn output(probabilities: [f32; CNN_OUTPUTS], t_us: i64, seq: u64) -> CnnOutput {
    let mut o = CnnOutput {
        probabilities,
        ..Default::default()
    };
    o.stamp.seq = seq;
    o.stamp.origin_t_us = t_us;
    o
}

/// Every property one position must have, for the output `o` it came from.
fn check_position(p: &PreyPosition, o: &[f32; CNN_OUTPUTS]) -> Result<(), TestCaseError> {
    prop_assert!((0.0..=180.0).contains(&p.angle_raw_deg), "{p:?}");
    prop_assert!((0.0..=180.0).contains(&p.angle_deg), "{p:?}");
    prop_assert!(
        (-HALF_FOV_DEG as f32..=HALF_FOV_DEG as f32).contains(&p.bearing_deg),
        "{p:?}"
    );
    let raw = argmax(o);
    if raw == CNN_OUTPUT_NONE {
        prop_assert_eq!(p.flags, 0);
        prop_assert_eq!((p.distance_raw_m, p.distance_m), (0.0, 0.0));
        prop_assert_eq!((p.side_raw, p.size_raw), (SIDE_NONE, SIZE_NONE));
    } else {
        prop_assert_eq!(p.flags, POSITION_HAS_DISTANCE);
        for d in [p.distance_raw_m, p.distance_m] {
            prop_assert!(d.is_finite() && d >= 0.0, "{p:?}");
        }
        prop_assert_eq!(
            (usize::from(p.side_raw), usize::from(p.size_raw)),
            (raw / 3, raw % 3)
        );
    }
    prop_assert!(p.side <= SIDE_NONE, "{p:?}");
    prop_assert_eq!(p.side == SIDE_NONE, p.size == SIZE_NONE, "{:?}", p);
    prop_assert!(p.size == SIZE_NONE || p.size <= 2, "{p:?}");
    prop_assert_eq!(p.reserved, 0);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_position_is_in_range_for_any_valid_input(
        params in params(),
        stream in stream(),
        host_step_ns in 0u64..30_000_000,
    ) {
        let mut e = Extractor::new(&params).expect("valid params");
        let (mut t_us, mut host_ns) = (0i64, 0u64);
        for (seq, (o, dt)) in stream.iter().enumerate() {
            t_us += dt;
            host_ns += host_step_ns;
            let published = e.push(&output(*o, t_us, seq as u64), host_ns).expect("valid");
            match published {
                Some(p) => {
                    check_position(&p, o)?;
                    prop_assert_eq!(p.cnn_seq, seq as u64);
                }
                None => prop_assert!(params.publish_on_change_only),
            }
            if seq == 0 {
                prop_assert!(published.is_some(), "the first output is always published");
            }
        }
    }

    #[test]
    fn a_malformed_output_is_an_error_and_leaves_the_state_alone(
        params in params(),
        before in probabilities(),
        after in probabilities(),
        index in 0..CNN_OUTPUTS,
        bad in prop_oneof![
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
            -1e30f32..-1e-30,
            1.000_001f32..1e30,
        ],
    ) {
        let mut clean = Extractor::new(&params).expect("valid params");
        let mut dirty = clean.clone();
        for e in [&mut clean, &mut dirty] {
            e.push(&output(before, 0, 0), 0).expect("valid");
        }
        let mut o = after;
        o[index] = bad;
        let err = dirty.push(&output(o, 1000, 1), 1_000_000).expect_err("malformed");
        prop_assert_eq!(err.index(), index);
        prop_assert_eq!(err.value().to_bits(), bad.to_bits());
        prop_assert!(matches!(err, InputError::Probability { .. }), "{err}");
        let expected = clean.push(&output(after, 2000, 2), 2_000_000).expect("valid");
        let got = dirty.push(&output(after, 2000, 2), 2_000_000).expect("valid");
        prop_assert_eq!(format!("{got:?}"), format!("{expected:?}"));
    }
}
