//! Properties of every command, for any inputs.

use std::f64::consts::PI;
use std::time::Duration;

use predator_messages::{
    FSM_APPROACH, FSM_AVOID, FSM_GOAL_ACHIEVED, FSM_SAFE_STOP, FSM_WANDER, SIZE_MEDIUM, SIZE_NONE,
    SIZE_SMALL, SIZE_XL,
};
use proptest::prelude::*;

use crate::field::{FieldParams, ScanView};
use crate::fsm::{Controller, FsmParams, Inputs, Prey, SafetyParams, StopReason};

#[derive(Debug, Clone)]
struct Step {
    dt_ms: u64,
    prey: Option<(Prey, u64)>,
    scan: Option<(Vec<f32>, f32, f32, u64)>,
    yaw: Option<f64>,
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -100.0_f32..100.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
    ]
}

fn any_prey() -> impl Strategy<Value = Prey> {
    (
        0_u8..6,
        prop::sample::select(vec![SIZE_SMALL, SIZE_MEDIUM, SIZE_XL, SIZE_NONE, 9]),
        any_f32(),
        prop::option::of(any_f32()),
    )
        .prop_map(|(side, size, bearing_deg, distance_m)| Prey {
            side,
            size,
            bearing_deg,
            distance_m,
        })
}

fn any_range() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => 0.0_f32..4.0,
        1 => 4.0_f32..40.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
    ]
}

fn any_step() -> impl Strategy<Value = Step> {
    (
        0_u64..60,
        prop::option::weighted(0.9, (any_prey(), 0_u64..260)),
        prop::option::weighted(
            0.9,
            (
                prop::collection::vec(any_range(), 0..40),
                -4.0_f32..4.0,
                -0.3_f32..0.3,
                0_u64..360,
            ),
        ),
        prop::option::of(prop_oneof![4 => -10.0_f64..10.0, 1 => Just(f64::NAN)]),
    )
        .prop_map(|(dt_ms, prey, scan, yaw)| Step {
            dt_ms,
            prey,
            scan,
            yaw,
        })
}

fn any_fsm() -> impl Strategy<Value = FsmParams> {
    (
        0.1_f64..=2.0,
        1.6_f64..=PI,
        any::<bool>(),
        0.0_f64..2.0,
        0.0_f64..1.0,
    )
        .prop_map(
            |(max_linear_mps, max_angular_radps, analog, approach_field_weight, escape)| {
                FsmParams {
                    max_linear_mps,
                    max_angular_radps,
                    analog,
                    approach_field_weight,
                    wander_linear_mps: 0.5_f64.min(max_linear_mps),
                    avoid_escape_linear_mps: escape * max_linear_mps,
                    ..Default::default()
                }
            },
        )
}

proptest! {
    #[test]
    fn every_command_is_finite_within_the_limits_and_a_safe_stop_is_still(
        fsm in any_fsm(),
        steps in prop::collection::vec(any_step(), 1..80),
    ) {
        let safety = SafetyParams::default();
        let mut c = Controller::new(&fsm, &FieldParams::default(), &safety).expect("valid");
        let mut now = Duration::from_secs(5);
        for s in &steps {
            now += Duration::from_millis(s.dt_ms);
            let inputs = Inputs {
                now,
                prey: s.prey.map(|(p, age)| (p, Duration::from_millis(age))),
                scan: s.scan.as_ref().map(|(ranges, angle_min_rad, angle_increment_rad, age)| {
                    (
                        ScanView {
                            angle_min_rad: *angle_min_rad,
                            angle_increment_rad: *angle_increment_rad,
                            range_min_m: 0.05,
                            range_max_m: 30.0,
                            ranges_m: ranges,
                        },
                        Duration::from_millis(*age),
                    )
                }),
                odom_yaw_rad: s.yaw,
            };
            let cmd = c.step(&inputs);
            prop_assert!(cmd.linear_mps.is_finite() && cmd.angular_radps.is_finite(), "{cmd:?}");
            prop_assert!((0.0..=fsm.max_linear_mps).contains(&cmd.linear_mps), "{cmd:?}");
            prop_assert!(cmd.angular_radps.abs() <= fsm.max_angular_radps, "{cmd:?}");
            prop_assert!(!cmd.nearest_obstacle_m.is_nan());
            prop_assert_eq!(c.state(), cmd.state);
            let perception_dead = s.prey.is_none_or(|(_, age)| age > 200);
            let scan_dead = s.scan.as_ref().is_none_or(|(_, _, _, age)| *age > 300);
            let expected = if perception_dead {
                StopReason::PerceptionDead
            } else if scan_dead {
                StopReason::ScanDead
            } else {
                StopReason::None
            };
            prop_assert_eq!(cmd.stop_reason, expected);
            prop_assert_eq!(cmd.state == FSM_SAFE_STOP, expected != StopReason::None);
            if cmd.state == FSM_SAFE_STOP {
                prop_assert_eq!((cmd.linear_mps, cmd.angular_radps), (0.0, 0.0));
            }
            if cmd.state == FSM_AVOID {
                prop_assert!(cmd.linear_mps <= fsm.avoid_escape_linear_mps, "{cmd:?}");
                prop_assert!(f64::from(cmd.nearest_obstacle_m) <= 0.8 + 1e-6, "{cmd:?}");
            }
            if cmd.state == FSM_GOAL_ACHIEVED {
                prop_assert_eq!((cmd.linear_mps, cmd.angular_radps), (0.0, 0.0));
            }
            prop_assert!(matches!(
                cmd.state,
                FSM_AVOID | FSM_WANDER | FSM_APPROACH | FSM_GOAL_ACHIEVED | FSM_SAFE_STOP
            ));
        }
    }
}
