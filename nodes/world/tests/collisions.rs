use std::f64::consts::PI;

use predator_world::scene::BODY_LENGTH_M;
use predator_world::{Contact, Obstacle, Pose, Twist, World};

use crate::{drive, placed};

fn obstacle_world(obstacle: Obstacle) -> World {
    let mut params = placed(Pose::new(1.5, 3.35, 0.0), Pose::new(8.5, 1.0, 0.0));
    params.obstacles = vec![obstacle];
    World::new(&params).expect("valid")
}

#[test]
fn a_body_driving_into_a_wall_stops_and_counts_one_collision_however_long_it_pushes() {
    let mut world =
        World::new(&placed(Pose::new(1.0, 3.35, PI), Pose::new(8.0, 1.0, 0.0))).expect("valid");
    drive(&mut world, Twist::new(1.0, 0.0, 0.0), 3.0);
    let p = world.predator();
    assert_eq!(p.velocity, Twist::ZERO);
    let front = p.pose.x_m - BODY_LENGTH_M / 2.0;
    assert!(front > 0.0 && front < 0.002, "stopped at the wall: {front}");
    let stats = world.stats();
    assert_eq!(stats.collisions.predator, 1);
    assert_eq!(stats.collisions.prey, 0);
    assert_eq!(stats.collisions.total, 1);
    assert_eq!(stats.collision_events[0].with, Contact::Wall);
}

#[test]
fn backing_off_and_driving_in_again_is_a_second_contact_episode() {
    let mut world =
        World::new(&placed(Pose::new(1.0, 3.35, PI), Pose::new(8.0, 1.0, 0.0))).expect("valid");
    drive(&mut world, Twist::new(1.0, 0.0, 0.0), 2.0);
    drive(&mut world, Twist::ZERO, 0.5);
    drive(&mut world, Twist::new(0.02, 0.0, 0.0), 1.0); // creeping against the wall: same one
    assert_eq!(world.stats().collisions.predator, 1);
    drive(&mut world, Twist::new(-0.5, 0.0, 0.0), 1.0);
    drive(&mut world, Twist::new(1.0, 0.0, 0.0), 2.0);
    assert_eq!(world.stats().collisions.predator, 2);
}

#[test]
fn a_rotated_box_stops_a_body_at_its_face() {
    let mut world = obstacle_world(Obstacle::Box {
        x_m: 3.5,
        y_m: 3.35,
        half_x_m: 0.3,
        half_y_m: 0.6,
        yaw_rad: 0.2,
        height_m: 1.0,
    });
    drive(&mut world, Twist::new(0.8, 0.0, 0.0), 3.0);
    let p = world.predator();
    assert_eq!(world.stats().collisions.predator, 1);
    assert_eq!(world.stats().collision_events[0].with, Contact::Obstacle(0));
    // The near face, tilted by 0.2 rad, recedes with y: the body's front-left corner
    // (y = 3.35 + 0.305) meets it first, at face parameter s along the face.
    let (sin, cos) = 0.2f64.sin_cos();
    let s = (0.305 + 0.3 * sin) / cos;
    let face = 3.5 - 0.3 * cos - s * sin;
    let front = p.pose.x_m + BODY_LENGTH_M / 2.0;
    assert!(front < face && front > face - 0.002, "{front} vs {face}");
    assert_eq!(p.velocity, Twist::ZERO);
}

#[test]
fn a_cylinder_stops_a_body_where_its_front_touches_it() {
    let mut world = obstacle_world(Obstacle::Cylinder {
        x_m: 3.5,
        y_m: 3.35,
        radius_m: 0.2,
        height_m: 1.0,
    });
    drive(&mut world, Twist::new(0.8, 0.0, 0.0), 3.0);
    let front = world.predator().pose.x_m + BODY_LENGTH_M / 2.0;
    assert!(front < 3.3 && front > 3.298, "{front}");
    assert_eq!(world.stats().collision_events[0].with, Contact::Obstacle(0));
    assert_eq!(world.stats().collisions.total, 1);
}

#[test]
fn the_predator_driving_into_the_prey_stops_and_only_the_predator_counts_it() {
    let mut params = placed(Pose::new(2.0, 3.35, 0.0), Pose::new(4.0, 3.35, PI / 2.0));
    params.capture_hold_s = 60.0; // no capture: the prey stays put
    let mut world = World::new(&params).expect("valid");
    drive(&mut world, Twist::new(1.0, 0.0, 0.0), 3.0);
    let gap = world.prey().pose.x_m - world.predator().pose.x_m;
    // Nose (0.365) against the prey's side (0.305).
    assert!(gap > 0.67 && gap < 0.672, "{gap}");
    let stats = world.stats();
    assert_eq!(stats.collisions.predator, 1);
    assert_eq!(stats.collisions.prey, 0);
    assert_eq!(stats.collision_events[0].with, Contact::Robot);
    assert_eq!(
        world.prey().pose,
        Pose::new(4.0, 3.35, PI / 2.0),
        "the prey did not move"
    );
    assert_eq!(
        world.prey_waypoints_reached(),
        1,
        "holding at its one waypoint"
    );
}

#[test]
fn a_body_turning_in_place_against_a_wall_is_stopped_by_its_corners() {
    // Parallel to the bottom wall, 5 cm from it: turning sweeps a corner into it.
    let y = 0.305 + 0.05;
    let mut world =
        World::new(&placed(Pose::new(3.0, y, 0.0), Pose::new(8.0, 5.0, 0.0))).expect("valid");
    drive(&mut world, Twist::new(0.0, 0.0, 1.0), 2.0);
    assert_eq!(world.stats().collisions.predator, 1);
    assert!(
        world.predator().pose.yaw_rad.abs() < 0.2,
        "{:?}",
        world.predator().pose
    );
}
