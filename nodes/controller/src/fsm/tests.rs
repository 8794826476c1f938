use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, FRAC_PI_6};
use std::time::Duration;

use predator_messages::{SIDE_NONE, SIZE_MEDIUM, SIZE_NONE, SIZE_SMALL};

use super::*;

const TICK: Duration = Duration::from_millis(10);
const FRESH: Duration = Duration::from_millis(10);
const EPS: f64 = 1e-9;

/// 360 returns at 10 m (beyond the field's influence), one per degree from -180°.
fn clear() -> Vec<f32> {
    vec![10.0; 360]
}

/// `clear()` with returns at `r` at each of `angles_deg` (integer degrees in -180..180).
fn obstacles(angles_deg: &[i32], r: f32) -> Vec<f32> {
    let mut ranges = clear();
    for a in angles_deg {
        ranges[(a + 180) as usize] = r;
    }
    ranges
}

/// An obstacle 5° wide centred on `angle_deg`.
fn obstacle(angle_deg: i32, r: f32) -> Vec<f32> {
    obstacles(
        &[
            angle_deg - 2,
            angle_deg - 1,
            angle_deg,
            angle_deg + 1,
            angle_deg + 2,
        ],
        r,
    )
}

fn view(ranges: &[f32]) -> ScanView<'_> {
    ScanView {
        angle_min_rad: -std::f32::consts::PI,
        angle_increment_rad: 1.0_f32.to_radians(),
        range_min_m: 0.05,
        range_max_m: 30.0,
        ranges_m: ranges,
    }
}

/// A prey seen at `side` with `size`, bearing in the middle of that side, no distance.
fn seen(side: u8, size: u8) -> Prey {
    let bearing_deg = match side {
        SIDE_LEFT => -27.0,
        SIDE_RIGHT => 27.0,
        _ => 0.0,
    };
    Prey {
        side,
        size,
        bearing_deg,
        distance_m: None,
    }
}

fn at(side: u8, bearing_deg: f32, distance_m: Option<f32>) -> Prey {
    Prey {
        side,
        size: SIZE_MEDIUM,
        bearing_deg,
        distance_m,
    }
}

fn gone() -> Prey {
    Prey {
        side: SIDE_NONE,
        size: SIZE_NONE,
        bearing_deg: 0.0,
        distance_m: None,
    }
}

fn digital() -> FsmParams {
    FsmParams {
        analog: false,
        ..Default::default()
    }
}

/// A controller fed at 10 ms steps with fresh inputs.
struct Rig {
    c: Controller,
    now: Duration,
    yaw: Option<f64>,
}

impl Rig {
    fn new(fsm: FsmParams) -> Self {
        let c = Controller::new(&fsm, &FieldParams::default(), &SafetyParams::default())
            .expect("valid params");
        Self {
            c,
            now: Duration::from_secs(100),
            yaw: None,
        }
    }

    fn inputs<'a>(&self, prey: Option<Prey>, scan: Option<&'a [f32]>) -> Inputs<'a> {
        Inputs {
            now: self.now,
            prey: prey.map(|p| (p, FRESH)),
            scan: scan.map(|s| (view(s), FRESH)),
            odom_yaw_rad: self.yaw,
        }
    }

    fn step(&mut self, prey: Prey, scan: &[f32]) -> Command {
        self.now += TICK;
        let inputs = self.inputs(Some(prey), Some(scan));
        self.c.step(&inputs)
    }

    fn step_with(&mut self, inputs: impl FnOnce(&Self) -> Inputs<'static>) -> Command {
        self.now += TICK;
        let inputs = inputs(self);
        self.c.step(&inputs)
    }
}

fn assert_velocity(c: &Command, linear: f64, angular: f64) {
    assert_velocity_near(c, linear, angular, EPS);
}

/// As `assert_velocity`, for values computed from f32 ranges.
fn assert_velocity_near(c: &Command, linear: f64, angular: f64, tolerance: f64) {
    assert!(
        (c.linear_mps - linear).abs() < tolerance && (c.angular_radps - angular).abs() < tolerance,
        "expected ({linear}, {angular}), got {c:?}"
    );
}

fn assert_stopped(c: &Command, reason: StopReason) {
    assert_eq!(
        (c.state, c.stop_reason, c.linear_mps, c.angular_radps),
        (FSM_SAFE_STOP, reason, 0.0, 0.0),
        "{c:?}"
    );
}

// --- safety ---

#[test]
fn the_controller_starts_in_safe_stop_and_wanders_straight_when_the_prey_was_never_seen() {
    let mut rig = Rig::new(FsmParams::default());
    assert_eq!(rig.c.state(), FSM_SAFE_STOP);
    let c = rig.step(gone(), &clear());
    assert_eq!((c.state, c.stop_reason), (FSM_WANDER, StopReason::None));
    assert_velocity(&c, 0.5, 0.0);
    assert_eq!(c.nearest_obstacle_m, 10.0);
    assert_eq!(rig.c.state(), FSM_WANDER);
}

#[test]
fn perception_is_dead_without_a_position_or_with_one_older_than_the_deadline() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = clear();
    let c = rig.step_with(|r| Inputs {
        prey: None,
        ..r.inputs(None, None)
    });
    assert_stopped(&c, StopReason::PerceptionDead);
    let mut inputs = rig.inputs(Some(seen(SIDE_CENTER, SIZE_SMALL)), Some(&scan));
    inputs.prey = Some((seen(SIDE_CENTER, SIZE_SMALL), Duration::from_millis(201)));
    let c = rig.c.step(&inputs);
    assert_stopped(&c, StopReason::PerceptionDead);
    assert_eq!(
        c.nearest_obstacle_m, 10.0,
        "the fresh scan is still reported"
    );
    assert_eq!(rig.c.state(), FSM_SAFE_STOP);
    inputs.prey = Some((seen(SIDE_CENTER, SIZE_SMALL), Duration::from_millis(200)));
    assert_eq!(rig.c.step(&inputs).state, FSM_APPROACH);
}

#[test]
fn the_scan_is_dead_without_a_scan_or_with_one_older_than_the_deadline() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = clear();
    let mut inputs = rig.inputs(Some(gone()), None);
    let c = rig.c.step(&inputs);
    assert_stopped(&c, StopReason::ScanDead);
    assert_eq!(c.nearest_obstacle_m, f32::INFINITY);
    inputs.scan = Some((view(&scan), Duration::from_millis(301)));
    assert_stopped(&rig.c.step(&inputs), StopReason::ScanDead);
    inputs.scan = Some((view(&scan), Duration::from_millis(300)));
    assert_eq!(rig.c.step(&inputs).state, FSM_WANDER);
    // Both dead: perception is named.
    inputs.prey = None;
    inputs.scan = None;
    assert_stopped(&rig.c.step(&inputs), StopReason::PerceptionDead);
}

#[test]
fn a_prey_that_is_not_visible_is_a_search_not_a_stop() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = clear();
    rig.step(seen(SIDE_LEFT, SIZE_SMALL), &scan);
    let c = rig.step(gone(), &scan);
    assert_eq!((c.state, c.stop_reason), (FSM_WANDER, StopReason::None));
    assert!(c.angular_radps != 0.0, "{c:?}");
}

#[test]
fn after_a_safe_stop_the_robot_resumes_in_wander_searching_where_the_prey_was() {
    for (side, spin) in [(SIDE_LEFT, FRAC_PI_2), (SIDE_RIGHT, -FRAC_PI_2)] {
        let mut rig = Rig::new(FsmParams::default());
        let scan = clear();
        assert_eq!(rig.step(seen(side, SIZE_SMALL), &scan).state, FSM_APPROACH);
        let c = rig.step_with(|r| r.inputs(None, None));
        assert_stopped(&c, StopReason::PerceptionDead);
        let c = rig.step(gone(), &scan);
        assert_eq!(c.state, FSM_WANDER);
        assert_velocity(&c, 0.0, spin);
        // And a prey visible again is approached at once.
        assert_eq!(rig.step(seen(side, SIZE_SMALL), &scan).state, FSM_APPROACH);
    }
}

// --- avoid ---

#[test]
fn avoid_has_priority_and_turns_away_from_the_obstacle() {
    let mut rig = Rig::new(FsmParams::default());
    // Front-left obstacle: the escape heading lies back-right, so turn right.
    let c = rig.step(seen(SIDE_CENTER, SIZE_SMALL), &obstacle(30, 0.5));
    assert_eq!((c.state, c.nearest_obstacle_m), (FSM_AVOID, 0.5));
    assert_velocity(&c, 0.0, -1.0);
    let mut rig = Rig::new(FsmParams::default());
    let c = rig.step(gone(), &obstacle(-30, 0.5));
    assert_eq!(c.state, FSM_AVOID);
    assert_velocity(&c, 0.0, 1.0);
}

#[test]
fn avoid_interrupts_the_goal_too() {
    let mut rig = Rig::new(digital());
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_XL), &clear()).state,
        FSM_GOAL_ACHIEVED
    );
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_XL), &obstacle(30, 0.6))
            .state,
        FSM_AVOID
    );
    // The goal timer ran on underneath.
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_XL), &clear()).state,
        FSM_GOAL_ACHIEVED
    );
}

#[test]
fn avoid_ends_only_beyond_the_release_margin() {
    let mut rig = Rig::new(FsmParams::default());
    let prey = seen(SIDE_CENTER, SIZE_SMALL);
    // 0.75 m is in the soft zone: no avoid on the way in.
    assert_eq!(rig.step(prey, &obstacle(30, 0.75)).state, FSM_APPROACH);
    assert_eq!(rig.step(prey, &obstacle(30, 0.7)).state, FSM_AVOID);
    assert_eq!(rig.step(prey, &obstacle(30, 0.75)).state, FSM_AVOID);
    assert_eq!(rig.step(prey, &obstacle(30, 0.79)).state, FSM_AVOID);
    assert_eq!(rig.step(prey, &obstacle(30, 0.81)).state, FSM_APPROACH);
}

#[test]
fn avoid_stands_when_facing_the_escape_heading_and_creeps_out_only_if_allowed() {
    let behind = obstacle(180 - 3, 0.5);
    let pure_rotation = FsmParams {
        avoid_escape_linear_mps: 0.0,
        ..Default::default()
    };
    let mut rig = Rig::new(pure_rotation);
    let c = rig.step(gone(), &behind);
    assert_eq!(c.state, FSM_AVOID);
    assert_velocity(&c, 0.0, 0.0);
    // The default creeps away from it.
    let mut rig = Rig::new(FsmParams::default());
    let c = rig.step(gone(), &behind);
    assert_eq!(c.state, FSM_AVOID);
    assert_velocity(&c, 0.1, 0.0);
    let creep = FsmParams {
        avoid_escape_linear_mps: 0.2,
        ..Default::default()
    };
    let mut rig = Rig::new(creep.clone());
    let c = rig.step(gone(), &behind);
    assert_eq!(c.state, FSM_AVOID);
    assert_velocity(&c, 0.2, 0.0);
    // Pushed forward by a near obstacle behind, but with another ahead in the hard zone.
    let mut both = obstacle(177, 0.3);
    both[180] = 0.65;
    let mut rig = Rig::new(creep);
    let c = rig.step(gone(), &both);
    assert_eq!(c.state, FSM_AVOID);
    assert_velocity(&c, 0.0, 0.0);
}

#[test]
fn avoid_keeps_its_turn_direction_while_the_escape_heading_flips_behind_the_robot() {
    let mut rig = Rig::new(FsmParams::default());
    // Dead ahead, a little more on the right: escape just left of straight back, turn left.
    let right_heavy = obstacles(&[-2, -1, 0, 1], 0.5);
    let left_heavy = obstacles(&[-1, 0, 1, 2], 0.5);
    let c = rig.step(gone(), &right_heavy);
    assert_velocity(&c, 0.0, 1.0);
    // The escape heading flips to just right of straight back: keep turning left.
    let c = rig.step(gone(), &left_heavy);
    assert_velocity(&c, 0.0, 1.0);
    // A fresh episode starting from left_heavy turns right.
    let mut rig = Rig::new(FsmParams::default());
    assert_velocity(&rig.step(gone(), &left_heavy), 0.0, -1.0);
    // An escape heading clearly on the other side (within ±90°) does flip the turn: an
    // obstacle back-right pushes front-left.
    let c = rig.step(gone(), &obstacle(-120, 0.5));
    assert_velocity(&c, 0.0, 1.0);
}

// --- wander and search ---

#[test]
fn wander_steers_away_from_obstacles_and_slows_in_the_soft_zone() {
    let mut rig = Rig::new(FsmParams::default());
    let c = rig.step(gone(), &obstacle(30, 1.8));
    assert_eq!(c.state, FSM_WANDER);
    assert!(
        c.angular_radps < -1e-3 && (c.linear_mps - 0.5).abs() < EPS,
        "{c:?}"
    );
    let c = rig.step(gone(), &obstacle(-30, 1.8));
    assert!(c.angular_radps > 1e-3, "{c:?}");
    // 1.1 m: halfway through the soft zone, speed scale 0.6.
    let c = rig.step(gone(), &obstacle(-30, 1.1));
    assert!((c.linear_mps - 0.3).abs() < 1e-6, "{c:?}");
    let no_field = FsmParams {
        field_weight: 0.0,
        ..Default::default()
    };
    let mut rig = Rig::new(no_field);
    assert_velocity(&rig.step(gone(), &obstacle(30, 1.8)), 0.5, 0.0);
}

#[test]
fn the_search_spins_towards_the_side_the_prey_was_last_seen() {
    let cases = [
        (seen(SIDE_LEFT, SIZE_SMALL), FRAC_PI_2),
        (seen(SIDE_RIGHT, SIZE_SMALL), -FRAC_PI_2),
        (at(SIDE_CENTER, 10.0, None), -FRAC_PI_2),
        (at(SIDE_CENTER, -10.0, None), FRAC_PI_2),
    ];
    for (prey, angular) in cases {
        let mut rig = Rig::new(FsmParams::default());
        assert_eq!(rig.step(prey, &clear()).state, FSM_APPROACH);
        let c = rig.step(gone(), &clear());
        assert_eq!(c.state, FSM_WANDER);
        assert_velocity(&c, 0.0, angular);
    }
}

#[test]
fn without_odometry_the_search_ends_after_its_time() {
    let mut rig = Rig::new(FsmParams::default());
    rig.step(seen(SIDE_LEFT, SIZE_SMALL), &clear());
    let scan = clear();
    let mut spinning = 0;
    loop {
        let c = rig.step(gone(), &scan);
        if c.angular_radps == 0.0 {
            assert_velocity(&c, 0.5, 0.0);
            break;
        }
        spinning += 1;
        assert!(spinning < 1000, "never stopped");
    }
    // 400 steps of 10 ms: 4 s.
    assert_eq!(spinning, 400);
}

/// Spins after losing a prey seen on the left, integrating the command into the odometry yaw
/// times `odometry_gain`; how many 10 ms steps the spin lasted.
fn spin_steps_with_odometry(odometry_gain: f64) -> usize {
    let mut rig = Rig::new(FsmParams::default());
    rig.yaw = Some(3.0);
    rig.step(seen(SIDE_LEFT, SIZE_SMALL), &clear());
    let scan = clear();
    let mut spinning = 0;
    loop {
        let c = rig.step(gone(), &scan);
        if c.angular_radps == 0.0 {
            assert_velocity(&c, 0.5, 0.0);
            return spinning;
        }
        spinning += 1;
        assert!(spinning < 2000, "never stopped");
        let yaw = rig.yaw.expect("set") + c.angular_radps * TICK.as_secs_f64() * odometry_gain;
        rig.yaw = Some(wrap_angle(yaw));
    }
}

#[test]
fn with_odometry_the_search_ends_after_a_full_turn_of_yaw() {
    // Odometry reports twice the commanded rate: a full turn after 2 s, long before 4 s.
    let steps = spin_steps_with_odometry(2.0);
    assert!((200..=202).contains(&steps), "{steps}");
    // Odometry reports the commanded rate: one turn in about 4 s.
    let steps = spin_steps_with_odometry(1.0);
    assert!((400..=402).contains(&steps), "{steps}");
}

#[test]
fn with_odometry_that_does_not_advance_the_search_ends_at_twice_its_time() {
    assert_eq!(spin_steps_with_odometry(0.0), 800);
    // Turning the wrong way does not count either.
    assert_eq!(spin_steps_with_odometry(-1.0), 800);
}

#[test]
fn avoid_pauses_the_search_spin() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = clear();
    rig.step(seen(SIDE_LEFT, SIZE_SMALL), &scan);
    // 100 spin steps: 0.99 s counted (the first step only starts the clock).
    for _ in 0..100 {
        assert_velocity(&rig.step(gone(), &scan), 0.0, FRAC_PI_2);
    }
    // 2 s of Avoid count nothing.
    for _ in 0..200 {
        assert_eq!(rig.step(gone(), &obstacle(0, 0.5)).state, FSM_AVOID);
    }
    // The first step after Avoid restarts the clock; 3.01 s are left: 301 more steps.
    let mut spinning = 0;
    while rig.step(gone(), &scan).angular_radps == FRAC_PI_2 {
        spinning += 1;
        assert!(spinning < 1000, "never stopped");
    }
    assert_eq!(spinning, 301);
}

// --- approach ---

#[test]
fn the_digital_approach_turns_at_pi_over_3_towards_the_side_at_full_speed() {
    for (side, angular) in [
        (SIDE_LEFT, FRAC_PI_3),
        (SIDE_CENTER, 0.0),
        (SIDE_RIGHT, -FRAC_PI_3),
    ] {
        let mut rig = Rig::new(digital());
        let c = rig.step(seen(side, SIZE_MEDIUM), &clear());
        assert_eq!(c.state, FSM_APPROACH);
        assert_velocity(&c, 1.5, angular);
    }
}

#[test]
fn the_analog_approach_turns_with_the_bearing_and_drives_with_the_distance() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = clear();
    let c = rig.step(at(SIDE_RIGHT, 20.25, None), &scan);
    assert_eq!(c.state, FSM_APPROACH);
    assert_velocity(&c, 1.5, -FRAC_PI_6);
    assert_velocity(&rig.step(at(SIDE_LEFT, -81.0, None), &scan), 1.5, FRAC_PI_3);
    assert_velocity(
        // 1/s * (2.0 m - the 1.2 m goal distance).
        &rig.step(at(SIDE_LEFT, -40.5, Some(2.0)), &scan),
        0.8,
        FRAC_PI_3,
    );
    assert_velocity(&rig.step(at(SIDE_CENTER, 0.0, Some(5.0)), &scan), 1.5, 0.0);
    assert_velocity(&rig.step(at(SIDE_LEFT, 0.0, Some(0.8)), &scan), 0.0, 0.0);
    // A distance that is not a number is ignored; a bearing that is not one falls back to the
    // side.
    assert_velocity(
        &rig.step(at(SIDE_LEFT, f32::NAN, Some(f32::NAN)), &scan),
        1.5,
        FRAC_PI_3,
    );
}

#[test]
fn the_soft_zone_scales_the_approach_and_blends_the_field_only_when_asked() {
    // An obstacle front-right at 1.1 m: speed scale 0.6.
    let scan = obstacle(-20, 1.1);
    let mut rig = Rig::new(digital());
    let c = rig.step(seen(SIDE_LEFT, SIZE_SMALL), &scan);
    assert_velocity_near(&c, 0.9, 0.6 * FRAC_PI_3, 1e-6);
    let blend = FsmParams {
        approach_field_weight: 1.0,
        ..digital()
    };
    let mut rig = Rig::new(blend.clone());
    let c = rig.step(seen(SIDE_LEFT, SIZE_SMALL), &scan);
    assert!(c.angular_radps > 0.6 * FRAC_PI_3 + 1e-3, "{c:?}");
    assert!((c.linear_mps - 0.9).abs() < 1e-6, "{c:?}");
    // In the clear zone the approach is PRED18's, even with the field blended in.
    let mut rig = Rig::new(blend);
    assert_velocity(
        &rig.step(seen(SIDE_LEFT, SIZE_SMALL), &obstacle(-20, 1.8)),
        1.5,
        FRAC_PI_3,
    );
}

// --- goal ---

#[test]
fn the_goal_is_a_centred_and_close_prey() {
    let scan = clear();
    let mut rig = Rig::new(digital());
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_MEDIUM), &scan).state,
        FSM_APPROACH
    );
    assert_eq!(
        rig.step(seen(SIDE_LEFT, SIZE_XL), &scan).state,
        FSM_APPROACH
    );
    let c = rig.step(seen(SIDE_CENTER, SIZE_XL), &scan);
    assert_eq!(c.state, FSM_GOAL_ACHIEVED);
    assert_velocity(&c, 0.0, 0.0);

    // Analog mode: the distance decides when there is one, else the size.
    let xl_at = |d| Prey {
        size: SIZE_XL,
        ..at(SIDE_CENTER, 0.0, d)
    };
    let mut rig = Rig::new(FsmParams::default());
    assert_eq!(rig.step(xl_at(Some(1.3)), &scan).state, FSM_APPROACH);
    // The nearest the extractor says without N's help: all weight on C-XL, (1/3)/3/kappa with
    // the default kappa 0.1.
    assert_eq!(
        rig.step(at(SIDE_CENTER, 0.0, Some(1.0 / 0.9)), &scan).state,
        FSM_GOAL_ACHIEVED
    );
    let mut rig = Rig::new(FsmParams::default());
    assert_eq!(rig.step(xl_at(None), &scan).state, FSM_GOAL_ACHIEVED);
}

#[test]
fn the_goal_holds_for_its_timeout_ignoring_the_prey_then_the_robot_wanders_on() {
    let mut rig = Rig::new(digital());
    let scan = clear();
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_XL), &scan).state,
        FSM_GOAL_ACHIEVED
    );
    // 2.99 s of a prey that moves and disappears.
    for i in 0..299 {
        let prey = if i % 2 == 0 {
            seen(SIDE_LEFT, SIZE_SMALL)
        } else {
            gone()
        };
        let c = rig.step(prey, &scan);
        assert_eq!(c.state, FSM_GOAL_ACHIEVED, "step {i}");
        assert_velocity(&c, 0.0, 0.0);
    }
    // At 3 s: wander, straight ahead (the prey was caught, not lost: no search spin).
    let c = rig.step(gone(), &scan);
    assert_eq!(c.state, FSM_WANDER);
    assert_velocity(&c, 0.5, 0.0);
}

#[test]
fn a_visible_prey_after_the_goal_timeout_is_approached_again() {
    let fsm = FsmParams {
        goal_timeout_s: 0.0,
        ..digital()
    };
    let mut rig = Rig::new(fsm);
    let scan = clear();
    assert_eq!(
        rig.step(seen(SIDE_CENTER, SIZE_XL), &scan).state,
        FSM_GOAL_ACHIEVED
    );
    assert_eq!(
        rig.step(seen(SIDE_LEFT, SIZE_SMALL), &scan).state,
        FSM_APPROACH
    );
}

#[test]
fn a_safe_stop_ends_the_goal() {
    let mut rig = Rig::new(digital());
    let scan = clear();
    rig.step(seen(SIDE_CENTER, SIZE_XL), &scan);
    assert_stopped(
        &rig.step_with(|r| r.inputs(None, None)),
        StopReason::PerceptionDead,
    );
    assert_eq!(rig.step(gone(), &scan).state, FSM_WANDER);
}

// --- robustness ---

#[test]
fn identical_inputs_give_identical_commands_and_a_frozen_clock_stops_timers() {
    let mut rig = Rig::new(FsmParams::default());
    let scan = obstacle(40, 1.2);
    let inputs = rig.inputs(Some(at(SIDE_RIGHT, 12.0, Some(2.5))), Some(&scan));
    let first = rig.c.step(&inputs);
    for _ in 0..10 {
        assert_eq!(rig.c.step(&inputs), first);
    }
    // Lost: the search spin does not progress while `now` stands still.
    let inputs = rig.inputs(Some(gone()), Some(&scan));
    for _ in 0..1000 {
        assert_velocity(&rig.c.step(&inputs), 0.0, -FRAC_PI_2);
    }
}

#[test]
fn an_unknown_side_value_counts_as_not_visible() {
    let mut rig = Rig::new(FsmParams::default());
    let odd = Prey {
        side: 7,
        ..seen(SIDE_LEFT, SIZE_SMALL)
    };
    let c = rig.step(odd, &clear());
    assert_eq!(c.state, FSM_WANDER);
    assert_velocity(&c, 0.5, 0.0);
}

mod params;
mod props;

#[test]
fn a_masked_prey_is_approached_where_unmasked_it_stops_the_robot_and_the_standoff_still_holds() {
    // The prey straight ahead at 0.5 m: inside the 0.7 m hard zone.
    let prey = at(SIDE_CENTER, 0.0, Some(2.0));
    let scan = obstacle(0, 0.5);
    let mut plain = Rig::new(FsmParams::default());
    assert_eq!(plain.step(prey, &scan).state, FSM_AVOID);

    let masked = FsmParams {
        prey_mask_half_width_deg: 20.0,
        ..Default::default()
    };
    let mut rig = Rig::new(masked.clone());
    let c = rig.step(prey, &scan);
    assert_eq!(c.state, FSM_APPROACH, "{c:?}");
    assert!(c.linear_mps > 0.0, "{c:?}");
    assert!(
        c.nearest_obstacle_m.is_infinite() || c.nearest_obstacle_m > 5.0,
        "{c:?}"
    );

    // Nearer than the standoff it is an obstacle again.
    let mut rig = Rig::new(masked.clone());
    assert_eq!(rig.step(prey, &obstacle(0, 0.3)).state, FSM_AVOID);
    // An obstacle outside the sector is one as before.
    let mut rig = Rig::new(masked.clone());
    assert_eq!(rig.step(prey, &obstacle(60, 0.5)).state, FSM_AVOID);
    // A prey seen to the left (bearing -20°, scan angle +20°) masks its own side only.
    let left = at(SIDE_LEFT, -20.0, Some(2.0));
    let mut rig = Rig::new(masked.clone());
    assert_ne!(rig.step(left, &obstacle(20, 0.5)).state, FSM_AVOID);
    let mut rig = Rig::new(masked);
    assert_eq!(rig.step(left, &obstacle(-20, 0.5)).state, FSM_AVOID);
}

#[test]
fn a_lost_prey_stays_masked_for_the_hold_turned_by_the_yaw_since() {
    let prey = at(SIDE_CENTER, 0.0, Some(2.0));
    let near = obstacle(0, 0.5);
    let masked = |hold_s: f64, half_width_deg: f64| FsmParams {
        prey_mask_half_width_deg: half_width_deg,
        prey_mask_hold_s: hold_s,
        ..Default::default()
    };
    // No hold: the moment perception drops the prey, its body is an obstacle.
    let mut rig = Rig::new(masked(0.0, 20.0));
    assert_eq!(rig.step(prey, &near).state, FSM_APPROACH);
    assert_eq!(rig.step(gone(), &near).state, FSM_AVOID);

    // A hold of 0.5 s: masked for 0.5 s after the last sighting, an obstacle after.
    let mut rig = Rig::new(masked(0.5, 20.0));
    assert_eq!(rig.step(prey, &near).state, FSM_APPROACH);
    let seen = rig.now;
    while rig.now + TICK <= seen + Duration::from_millis(500) {
        let c = rig.step(gone(), &near);
        assert_ne!(
            c.state,
            FSM_AVOID,
            "{:?} after the sighting",
            rig.now - seen
        );
    }
    assert_eq!(rig.step(gone(), &near).state, FSM_AVOID);

    // The robot turned 20 degrees to the left since: the prey's sector is now 20 degrees to the
    // right (scan angle -20), and straight ahead is no longer the prey.
    for (scan_deg, masked_there) in [(-20, true), (0, false)] {
        let mut rig = Rig::new(masked(0.5, 10.0));
        rig.yaw = Some(0.0);
        assert_eq!(rig.step(prey, &obstacle(80, 5.0)).state, FSM_APPROACH);
        rig.yaw = Some(20f64.to_radians());
        let c = rig.step(gone(), &obstacle(scan_deg, 0.5));
        assert_eq!(
            c.state == FSM_AVOID,
            !masked_there,
            "scan {scan_deg}: {c:?}"
        );
    }
}
