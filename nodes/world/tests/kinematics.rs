use predator_world::kinematics::{accelerate, integrate};
use predator_world::{BodyParams, Pose, Twist, World};

use crate::{drive, placed, run};

#[test]
fn the_planar_velocity_changes_no_faster_than_the_linear_acceleration_limit() {
    let limits = BodyParams::default(); // 2 m/s^2
    let mut v = Twist::ZERO;
    for _ in 0..250 {
        v = accelerate(v, Twist::new(1.5, 0.0, 0.0), &limits, 0.001);
    }
    assert!((v.vx_mps - 0.5).abs() < 1e-9, "{v:?}"); // 0.25 s at 2 m/s^2
                                                     // A diagonal command: the vector, not each axis, is limited.
    let v = accelerate(Twist::ZERO, Twist::new(1.0, 1.0, 0.0), &limits, 0.1);
    assert!((v.speed_mps() - 0.2).abs() < 1e-12, "{v:?}");
    assert!((v.vx_mps - v.vy_mps).abs() < 1e-12);
    let w = accelerate(Twist::ZERO, Twist::new(0.0, 0.0, 3.0), &limits, 0.1);
    assert!((w.wz_radps - 0.6).abs() < 1e-12, "{w:?}"); // 6 rad/s^2
}

#[test]
fn commands_beyond_the_caps_are_clipped_to_2_mps_and_the_angular_cap() {
    let limits = BodyParams::default();
    let mut v = Twist::ZERO;
    for _ in 0..5000 {
        v = accelerate(v, Twist::new(3.0, 3.0, 10.0), &limits, 0.001);
    }
    assert!((v.speed_mps() - 2.0).abs() < 1e-9, "{v:?}");
    assert!((v.vx_mps - v.vy_mps).abs() < 1e-9, "direction kept: {v:?}");
    assert!((v.wz_radps - 3.0).abs() < 1e-9, "{v:?}");
    let nan = Twist::new(f64::NAN, f64::INFINITY, f64::NAN).capped(&limits);
    assert_eq!(nan, Twist::ZERO);
}

#[test]
fn the_base_brakes_to_a_stop_when_no_command_came_for_the_timeout() {
    let mut world =
        World::new(&placed(Pose::new(2.0, 3.35, 0.0), Pose::new(8.0, 1.0, 0.0))).expect("valid");
    world.set_predator_cmd(Twist::new(1.0, 0.0, 0.0), 0);
    run(&mut world, 0.5);
    let v = world.predator().velocity.vx_mps;
    assert!((v - 1.0).abs() < 1e-9, "reached 1 m/s in 0.5 s: {v}");
    run(&mut world, 0.25);
    let v = world.predator().velocity.vx_mps;
    assert!(v < 0.55 && v > 0.45, "braking at 2 m/s^2 since 0.5 s: {v}");
    run(&mut world, 0.5);
    assert_eq!(world.predator().velocity, Twist::ZERO);
    let x = world.predator().pose.x_m;
    run(&mut world, 1.0);
    assert_eq!(world.predator().pose.x_m, x, "stopped for good");
    // 0.25 m accelerating, 0 m at speed (the command is 0.5 s old when braking starts at
    // 0.5 s), 0.25 m braking.
    assert!((x - 2.5).abs() < 0.01, "{x}");
}

#[test]
fn a_mecanum_base_drives_sideways_without_turning() {
    let mut world =
        World::new(&placed(Pose::new(4.0, 2.0, 0.0), Pose::new(8.5, 6.0, 0.0))).expect("valid");
    drive(&mut world, Twist::new(0.0, 0.5, 0.0), 2.0);
    let p = world.predator();
    assert_eq!(p.pose.x_m, 4.0);
    assert_eq!(p.pose.yaw_rad, 0.0);
    // 0.25 s accelerating (0.0625 m), then 1.75 s at 0.5 m/s.
    assert!(
        (p.pose.y_m - (2.0 + 0.0625 + 0.875)).abs() < 1e-3,
        "{:?}",
        p.pose
    );
    assert!((p.velocity.vy_mps - 0.5).abs() < 1e-9);
    // Facing +y, the body's left is the world's -x.
    let facing_up = integrate(
        Pose::new(4.0, 2.0, std::f64::consts::FRAC_PI_2),
        Twist::new(0.0, 1.0, 0.0),
        0.1,
    );
    assert!((facing_up.x_m - 3.9).abs() < 1e-12 && (facing_up.y_m - 2.0).abs() < 1e-12);
}

#[test]
fn turning_while_driving_follows_a_circle_of_radius_v_over_w() {
    let mut pose = Pose::new(5.0, 3.0, 0.0);
    let v = Twist::new(1.0, 0.0, 1.0);
    for _ in 0..(std::f64::consts::TAU * 1000.0).round() as usize {
        pose = integrate(pose, v, 0.001);
    }
    // A full turn of a 1 m circle ends where it began.
    assert!(
        (pose.x_m - 5.0).abs() < 2e-3 && (pose.y_m - 3.0).abs() < 2e-3,
        "{pose:?}"
    );
}
