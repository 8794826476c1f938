use super::*;
use crate::geom::Pose;
use crate::params::PreyBehaviour;
use crate::scene::Arena;
use crate::snapshot::BodyState;
use crate::stats::{CaptureEvent, CollisionEvent};
use crate::Contact;

const MS: u64 = 1_000_000;

fn scan() -> Scan {
    Scan {
        t_us: 1_234_567,
        origin: Pose::new(1.0, 2.0, 0.5),
        angle_min_rad: -2.0,
        angle_max_rad: 2.0,
        angle_increment_rad: 0.5,
        time_increment_s: 0.0,
        scan_time_s: 0.025,
        range_min_m: 0.1,
        range_max_m: 30.0,
        ranges_m: vec![
            1.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            2.5,
            3.0,
            4.0,
            5.0,
            6.0,
            7.0,
        ],
    }
}

#[test]
fn a_scan_becomes_a_laser_scan_field_by_field_stamped_with_sim_time() {
    let s = laser_scan(scan());
    assert_eq!(s.header.frame_id, "laser");
    assert_eq!(
        s.header.stamp,
        msg::Time {
            sec: 1,
            nanosec: 234_567_000
        }
    );
    assert_eq!(
        (s.angle_min, s.angle_max, s.angle_increment),
        (-2.0, 2.0, 0.5)
    );
    assert_eq!((s.time_increment, s.scan_time), (0.0, 0.025));
    assert_eq!((s.range_min, s.range_max), (0.1, 30.0));
    assert_eq!(s.ranges, scan().ranges_m);
    assert!(s.intensities.is_empty());
    // The controller reads the same beams back.
    let view = s.view();
    assert_eq!(view.ranges_m.len(), 9);
    assert_eq!(view.angle_min_rad, -2.0);
}

#[test]
fn odometry_carries_the_pose_as_a_quaternion_and_the_body_twist() {
    let o = odometry(&Odometry {
        t_us: 2_000_001,
        pose: Pose::new(3.0, 4.0, -2.5),
        velocity: Twist::new(0.5, -0.25, 1.5),
    });
    assert_eq!(
        (o.header.frame_id.as_str(), o.child_frame_id.as_str()),
        ("odom", "base_link")
    );
    assert_eq!(
        o.header.stamp,
        msg::Time {
            sec: 2,
            nanosec: 1000
        }
    );
    let p = o.pose.pose;
    assert_eq!((p.position.x, p.position.y, p.position.z), (3.0, 4.0, 0.0));
    assert!((p.orientation.yaw() - -2.5).abs() < 1e-12);
    let t = o.twist.twist;
    assert_eq!((t.linear.x, t.linear.y, t.angular.z), (0.5, -0.25, 1.5));
    assert_eq!((t.linear.z, t.angular.x, t.angular.y), (0.0, 0.0, 0.0));
    assert_eq!(ros_time(-5), msg::Time::default());
}

#[test]
fn a_cmd_vel_with_any_non_finite_component_is_refused_naming_it() {
    let ok = msg::Twist {
        linear: msg::Vector3 {
            x: 0.5,
            y: -0.1,
            z: 0.0,
        },
        angular: msg::Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.3,
        },
    };
    assert_eq!(twist_from_ros(&ok), Ok(Twist::new(0.5, -0.1, 0.3)));
    type Set = fn(&mut msg::Twist, f64);
    let cases: [(Set, &str); 6] = [
        (|t, v| t.linear.x = v, "linear.x"),
        (|t, v| t.linear.y = v, "linear.y"),
        (|t, v| t.linear.z = v, "linear.z"),
        (|t, v| t.angular.x = v, "angular.x"),
        (|t, v| t.angular.y = v, "angular.y"),
        (|t, v| t.angular.z = v, "angular.z"),
    ];
    for (set, name) in cases {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut t = ok;
            set(&mut t, bad);
            match twist_from_ros(&t) {
                Err(CmdVelError::NotFinite { field, .. }) => assert_eq!(field, name),
                other => panic!("{name} = {bad}: {other:?}"),
            }
        }
    }
}

fn scene() -> Scene {
    Scene {
        arena: Arena {
            width_m: 9.5,
            height_m: 6.7,
            wall_height_m: 3.0,
        },
        obstacles: vec![
            Obstacle::Box {
                x_m: 4.0,
                y_m: 3.0,
                half_x_m: 0.4,
                half_y_m: 0.6,
                yaw_rad: 0.3,
                height_m: 1.0,
            },
            Obstacle::Cylinder {
                x_m: 2.0,
                y_m: 5.0,
                radius_m: 0.2,
                height_m: 1.2,
            },
        ],
    }
}

fn body(kind: BodyKind, x_m: f64) -> BodyState {
    BodyState {
        kind,
        pose: Pose::new(x_m, 1.0, 0.25),
        velocity: Twist::new(0.5, 0.1, -0.2),
    }
}

#[test]
fn the_world_state_lists_predator_prey_people_and_obstacles_and_clears_old_slots() {
    let snapshot = Snapshot {
        t_us: 42_000,
        bodies: vec![
            body(BodyKind::Predator, 1.0),
            body(BodyKind::Prey, 2.0),
            body(BodyKind::Person, 3.0),
        ],
    };
    // A slot that held a bigger world before.
    let mut m = WorldState {
        body_count: 9,
        obstacle_count: 7,
        ..WorldState::default()
    };
    m.bodies[5].x_m = 99.0;
    m.obstacles[4].height_m = 9.0;
    fill_world_state(&mut m, &snapshot, &scene());
    assert_eq!(m.sim_time_us, 42_000);
    assert_eq!(
        (m.arena_width_m, m.arena_depth_m, m.wall_height_m),
        (9.5, 6.7, 3.0)
    );
    let bodies = m.bodies().expect("in range");
    let kinds: Vec<u8> = bodies.iter().map(|b| b.kind).collect();
    assert_eq!(kinds, [BODY_PREDATOR, BODY_PREY, BODY_PERSON]);
    let prey = bodies[1];
    assert_eq!((prey.x_m, prey.y_m, prey.yaw_rad), (2.0, 1.0, 0.25));
    assert_eq!((prey.vx_mps, prey.vy_mps, prey.wz_radps), (0.5, 0.1, -0.2));
    assert_eq!((prey.length_m, prey.width_m), (0.73, 0.61));
    assert_eq!(prey.height_m, BODY_HEIGHT_M as f32);
    let person = bodies[2];
    assert_eq!((person.length_m, person.width_m), (0.5, 0.5));
    assert_eq!(person.height_m, PERSON_HEIGHT_M as f32);
    let obstacles = m.obstacles().expect("in range");
    assert_eq!(obstacles.len(), 2);
    let b = obstacles[0];
    assert_eq!(
        (b.kind, b.x_m, b.y_m, b.yaw_rad),
        (OBSTACLE_BOX, 4.0, 3.0, 0.3)
    );
    assert_eq!((b.half_x_m, b.half_y_m, b.height_m), (0.4, 0.6, 1.0));
    let c = obstacles[1];
    assert_eq!(
        (c.kind, c.x_m, c.y_m, c.yaw_rad),
        (OBSTACLE_CYLINDER, 2.0, 5.0, 0.0)
    );
    assert_eq!((c.half_x_m, c.half_y_m, c.height_m), (0.2, 0.2, 1.2));
    assert_eq!(m.bodies[5], WireBody::default());
    assert_eq!(m.obstacles[4], WireObstacle::default());
}

fn stats(behaviour: PreyBehaviour) -> ChaseStats {
    ChaseStats::new(behaviour, 0.8, 0.05)
}

fn capture(time_to_capture_s: f64) -> CaptureEvent {
    CaptureEvent {
        t_s: 10.0,
        time_to_capture_s,
        predator: Pose::default(),
        prey: Pose::default(),
        respawn: None,
    }
}

fn collision(body: BodyKind) -> CollisionEvent {
    CollisionEvent {
        t_s: 1.0,
        body,
        pose: Pose::default(),
        with: Contact::Wall,
    }
}

#[test]
fn the_chase_summary_counts_everything_and_lists_the_first_capture_times() {
    let mut s = stats(PreyBehaviour::Wander);
    s.collision(collision(BodyKind::Predator));
    s.collision(collision(BodyKind::Prey));
    s.collision(collision(BodyKind::Predator));
    s.distance_m = 12.5;
    for i in 0..300 {
        s.capture(capture(f64::from(i) + 0.5));
    }
    let mut m = ChaseSummary {
        reserved: [7; 3],
        ..ChaseSummary::default()
    };
    fill_chase_summary(&mut m, &s, 60_000_000);
    assert_eq!(m.sim_time_us, 60_000_000);
    assert_eq!(
        (m.captures, m.listed_captures),
        (300, CHASE_MAX_CAPTURES as u32)
    );
    assert_eq!((m.collisions, m.predator_collisions), (3, 2));
    assert_eq!(m.predator_distance_m, 12.5);
    assert_eq!(m.prey_speed_mps, 0.8);
    assert_eq!(m.time_to_capture_s[0], 0.5);
    assert_eq!(m.time_to_capture_s[255], 255.5);
    assert_eq!(m.reserved, [0; 3]);
    let mut m = ChaseSummary::default();
    fill_chase_summary(&mut m, &stats(PreyBehaviour::Evasive), 0);
    assert_eq!((m.captures, m.listed_captures), (0, 0));
}

#[test]
fn the_prey_behaviour_index_names_the_behaviour_in_the_message_table() {
    for b in [
        PreyBehaviour::Waypoints,
        PreyBehaviour::Wander,
        PreyBehaviour::Evasive,
    ] {
        let mut m = ChaseSummary::default();
        fill_chase_summary(&mut m, &stats(b), 0);
        assert_eq!(
            PREY_BEHAVIOUR_NAMES[usize::from(m.prey_behaviour)],
            b.name()
        );
    }
}

#[test]
fn a_summary_is_due_at_the_start_on_every_change_and_once_a_simulated_second() {
    let mut gate = SummaryGate::default();
    let mut s = stats(PreyBehaviour::Evasive);
    let mut due_at = Vec::new();
    for t_ms in 1..=2500i64 {
        if t_ms == 700 {
            s.collision(collision(BodyKind::Prey));
        }
        if t_ms == 1500 {
            s.capture(capture(1.5));
        }
        if gate.due(&s, t_ms * 1000) {
            due_at.push(t_ms);
        }
    }
    assert_eq!(due_at, [1, 700, 1000, 1500, 2000]);
    // A gap in the steps does not give a burst of late summaries.
    assert!(gate.due(&s, 7_300_000));
    assert!(!gate.due(&s, 7_900_000));
    assert!(gate.due(&s, 8_000_000));
}

fn paced(step_ms: f64, realtime_factor: f64) -> WorldParams {
    WorldParams {
        step_ms,
        realtime_factor,
        ..WorldParams::default()
    }
}

#[test]
fn the_tick_is_one_steps_wall_time_within_its_bounds() {
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    let cases = [
        (1.0, 1.0, 1.0),
        (5.0, 1.0, 5.0),
        (1.0, 20.0, MIN_TICK_MS),
        (10.0, 0.1, MAX_TICK_MS),
        (2.0, 0.5, 4.0),
    ];
    for (step, rf, tick) in cases {
        assert!(
            (ms(tick_period(&paced(step, rf))) - tick).abs() < 1e-9,
            "{step} {rf}"
        );
    }
}

/// Runs the pacer with a wake every `wake_ms` of wall time for `wall_ms`, stepping as told.
fn simulate(p: &WorldParams, wake_ms: u64, wall_ms: u64) -> (i64, Pacer) {
    let mut pacer = Pacer::new(p, 0, 0);
    let mut sim_us = 0;
    for wake in 1..=wall_ms / wake_ms {
        let plan = pacer.plan(wake * wake_ms * MS, sim_us);
        sim_us += i64::from(plan.steps) * pacer.step_us();
    }
    (sim_us, pacer)
}

#[test]
fn sim_time_follows_wall_time_times_the_realtime_factor_in_whole_steps() {
    for (step, rf, wall_ms, sim_ms) in [
        (1.0, 1.0, 10_000, 10_000),
        (1.0, 2.0, 5_000, 10_000),
        (1.0, 0.5, 10_000, 5_000),
        (0.1, 1.0, 3_000, 3_000),
        (5.0, 20.0, 1_000, 20_000),
    ] {
        let p = paced(step, rf);
        let tick_ms = (tick_period(&p).as_secs_f64() * 1000.0).round() as u64;
        let (sim_us, pacer) = simulate(&p, tick_ms, wall_ms);
        // Within one step of the target, and nothing given up.
        assert!(
            (sim_ms * 1000 - sim_us).abs() < pacer.step_us(),
            "{step} {rf}: {sim_us}"
        );
        assert_eq!(pacer.slipped_us(), 0);
    }
}

#[test]
fn a_late_wake_catches_up_within_the_step_bound_and_a_stall_is_given_up() {
    let p = paced(1.0, 1.0);
    let mut pacer = Pacer::new(&p, 0, 0);
    assert_eq!(pacer.max_steps(), 4);
    assert_eq!(
        pacer.plan(0, 0),
        Plan {
            steps: 0,
            lag_us: 0,
            slipped_us: 0
        }
    );
    assert_eq!(pacer.plan(MS, 0).steps, 1);
    // 10 ms late: 4 steps now, the rest later.
    let plan = pacer.plan(11 * MS, 1000);
    assert_eq!((plan.steps, plan.lag_us, plan.behind()), (4, 6000, false));
    assert_eq!(pacer.plan(12 * MS, 5000).steps, 4);
    // A one second stall: 4 steps, 100 ms of lag kept, the rest given up once.
    let plan = pacer.plan(1012 * MS, 9000);
    assert_eq!(plan.steps, 4);
    assert_eq!(plan.lag_us, 100_000);
    assert_eq!(plan.slipped_us, 1_003_000 - 4000 - 100_000);
    assert!(plan.behind());
    // The kept lag is worked off at up to 4 steps a wake, with no further slip.
    let mut sim_us = 13_000;
    let mut wall_ms = 1012;
    while sim_us < 113_000 + (wall_ms - 1012) as i64 * 1000 {
        wall_ms += 1;
        let plan = pacer.plan(wall_ms * MS, sim_us);
        assert_eq!(plan.slipped_us, 0);
        assert!(plan.steps <= 4);
        sim_us += i64::from(plan.steps) * 1000;
        assert!(wall_ms < 1100, "never caught up");
    }
}

#[test]
fn a_rate_limit_lets_one_through_per_period() {
    let mut r = RateLimit::new(Duration::from_secs(1));
    let passed: Vec<u64> = (0..35)
        .map(|i| i * 100 * MS)
        .filter(|&t| r.ready(t))
        .map(|t| t / (100 * MS))
        .collect();
    assert_eq!(passed, [0, 10, 20, 30]);
}
