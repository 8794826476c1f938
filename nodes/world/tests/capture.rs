use predator_world::scene::body_rect;
use predator_world::{
    AutopilotParams, Pose, PredatorAutopilot, PreyBehaviour, Twist, World, WorldParams,
};

use crate::{drive, placed, run};

#[test]
fn a_prey_held_in_the_zone_for_half_a_second_is_captured_and_respawns_4_m_away_on_free_ground() {
    let mut world = World::new(&placed(
        Pose::new(3.0, 3.35, 0.0),
        Pose::new(4.0, 3.35, 0.0),
    ))
    .expect("valid");
    let mut capture = None;
    for _ in 0..600 {
        if let Some(c) = world.step(0.001).expect("valid").capture {
            capture = Some((world.time_us(), c));
            break;
        }
    }
    let (t_us, c) = capture.expect("captured");
    // In the zone from the first step (t = 1 ms), held for 0.5 s.
    assert_eq!(t_us, 501_000);
    assert_eq!(c.time_to_capture_s, 0.501);
    let respawn = c.respawn.expect("a free spot");
    let predator = world.predator().pose;
    assert!(respawn.position().distance(predator.position()) >= 4.0);
    let rect = body_rect(respawn);
    assert!(world.scene().static_contact(&rect).is_none());
    assert!(!rect.overlaps_rect(&body_rect(predator)));
    assert_eq!(world.prey().pose, respawn);
    let stats = world.stats();
    assert_eq!(stats.captures, 1);
    assert_eq!(stats.time_to_capture_s, vec![0.501]);
    assert_eq!(stats.capture_events[0].prey, Pose::new(4.0, 3.35, 0.0));
}

#[test]
fn a_prey_outside_the_cone_or_beyond_the_distance_is_not_captured() {
    // 1.1 m away but 25 degrees off the heading.
    let a = 25f64.to_radians();
    let prey = Pose::new(3.0 + 1.1 * a.cos(), 3.35 + 1.1 * a.sin(), 0.0);
    let mut world = World::new(&placed(Pose::new(3.0, 3.35, 0.0), prey)).expect("valid");
    run(&mut world, 2.0);
    assert!(!world.prey_in_capture_zone());
    assert_eq!(world.stats().captures, 0);
    // Straight ahead but 1.3 m away.
    let mut world = World::new(&placed(
        Pose::new(3.0, 3.35, 0.0),
        Pose::new(4.3, 3.35, 0.0),
    ))
    .expect("valid");
    run(&mut world, 2.0);
    assert_eq!(world.stats().captures, 0);
    // Driving up to about 1.1 m: captured once it stayed in the zone for 0.5 s.
    drive(&mut world, Twist::new(0.3, 0.0, 0.0), 0.6);
    drive(&mut world, Twist::ZERO, 1.0);
    assert!(world.predator().pose.x_m > 3.1);
    assert_eq!(world.stats().captures, 1);
}

#[test]
fn leaving_the_zone_before_the_hold_time_restarts_the_hold() {
    let mut world = World::new(&placed(
        Pose::new(3.0, 3.35, 0.0),
        Pose::new(4.1, 3.35, 0.0),
    ))
    .expect("valid");
    run(&mut world, 0.1);
    assert!(world.prey_in_capture_zone());
    // Backing off: out of the zone (beyond 1.2 m) about 0.32 s later, before the 0.5 s hold.
    drive(&mut world, Twist::new(-1.0, 0.0, 0.0), 0.4);
    assert!(!world.prey_in_capture_zone());
    assert_eq!(world.stats().captures, 0);
    // Coming back: the hold starts again at re-entry.
    let mut entered_us = None;
    let mut captured_us = None;
    for _ in 0..3000 {
        let cmd = if entered_us.is_some() {
            Twist::ZERO
        } else {
            Twist::new(1.0, 0.0, 0.0)
        };
        world.set_predator_cmd(cmd, world.time_us());
        let out = world.step(0.001).expect("valid");
        if entered_us.is_none() && world.prey_in_capture_zone() {
            entered_us = Some(world.time_us());
        }
        if out.capture.is_some() {
            captured_us = Some(world.time_us());
            break;
        }
    }
    let (entered, captured) = (
        entered_us.expect("re-entered"),
        captured_us.expect("captured"),
    );
    assert_eq!(captured - entered, 500_000);
}

#[test]
fn a_long_chase_counts_many_captures_each_respawn_far_from_the_predator() {
    let params = WorldParams {
        seed: 11,
        prey_behaviour: PreyBehaviour::Wander,
        prey_speed_mps: 0.3,
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    let mut pilot = PredatorAutopilot::new(&AutopilotParams {
        chase_cone_deg: 180.0,
        ..AutopilotParams::default()
    })
    .expect("valid autopilot");
    for _ in 0..120_000 {
        let cmd = pilot.twist(&world);
        world.set_predator_cmd(cmd, world.time_us());
        world.step(0.001).expect("valid");
    }
    let stats = world.stats();
    assert!(stats.captures >= 3, "{} captures", stats.captures);
    for c in &stats.capture_events {
        let r = c.respawn.expect("respawned");
        assert!(r.position().distance(c.predator.position()) >= 4.0);
        assert!(world.scene().static_contact(&body_rect(r)).is_none());
        assert!(c.time_to_capture_s > 0.5);
    }
    let total: f64 = stats.time_to_capture_s.iter().sum();
    assert!(total <= stats.sim_time_s);
    assert!(stats.distance_m > 10.0);
}
