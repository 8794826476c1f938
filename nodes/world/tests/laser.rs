use std::f64::consts::{FRAC_PI_4, PI};

use predator_world::{LaserParams, Obstacle, PeopleParams, Pose, World, WorldParams};

use crate::{placed, run};

/// The predator at (2, 3.35) facing +x, the prey parked at `prey`, noise off.
fn world(prey: Pose, obstacles: Vec<Obstacle>, laser: LaserParams) -> World {
    let mut params = placed(Pose::new(2.0, 3.35, 0.0), prey);
    params.obstacles = obstacles;
    params.laser = LaserParams {
        noise: false,
        ..laser
    };
    World::new(&params).expect("valid")
}

/// The beam at `deg` from the heading (0.25 degree steps from -135).
fn beam(deg: f64) -> usize {
    ((deg + 135.0) / 0.25).round() as usize
}

fn close(got: f32, want: f64) {
    assert!((f64::from(got) - want).abs() < 1e-5, "{got} vs {want}");
}

#[test]
fn a_scan_has_1081_beams_over_270_degrees_in_quarter_degree_steps() {
    let mut w = world(Pose::new(8.0, 1.0, 0.0), vec![], LaserParams::default());
    let scan = w.scan();
    assert_eq!(scan.ranges_m.len(), 1081);
    assert_eq!(scan.angle_min_rad, (-135f64).to_radians() as f32);
    assert_eq!(scan.angle_max_rad, 135f64.to_radians() as f32);
    assert_eq!(scan.angle_increment_rad, 0.25f64.to_radians() as f32);
    assert_eq!(scan.scan_time_s, 0.025);
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.1, 30.0));
}

#[test]
fn walls_straight_ahead_and_to_the_sides_are_at_their_exact_distances() {
    let mut w = world(Pose::new(8.0, 1.0, 0.0), vec![], LaserParams::default());
    let scan = w.scan();
    close(scan.ranges_m[beam(0.0)], 7.5);
    close(scan.ranges_m[beam(90.0)], 3.35);
    close(scan.ranges_m[beam(-90.0)], 3.35);
    // Behind-left at 135 degrees: the left wall (x = 0) at 2 / cos 45.
    close(scan.ranges_m[beam(135.0)], 2.0 / FRAC_PI_4.cos());
}

#[test]
fn a_box_at_45_degrees_is_hit_on_its_near_face() {
    // A box turned 45 degrees, its centre 2 sqrt 2 m away along the 45 degree beam.
    let obstacles = vec![Obstacle::Box {
        x_m: 4.0,
        y_m: 5.35,
        half_x_m: 0.3,
        half_y_m: 0.5,
        yaw_rad: FRAC_PI_4,
        height_m: 1.0,
    }];
    let mut w = world(Pose::new(8.0, 1.0, 0.0), obstacles, LaserParams::default());
    let scan = w.scan();
    close(scan.ranges_m[beam(45.0)], 2.0 * 2f64.sqrt() - 0.3);
    close(scan.ranges_m[beam(0.0)], 7.5); // the box is not in the way straight ahead
}

#[test]
fn a_cylinder_to_the_right_is_hit_at_centre_distance_minus_radius() {
    let obstacles = vec![Obstacle::Cylinder {
        x_m: 2.0,
        y_m: 1.35,
        radius_m: 0.2,
        height_m: 1.0,
    }];
    let mut w = world(Pose::new(8.0, 5.5, 0.0), obstacles, LaserParams::default());
    close(w.scan().ranges_m[beam(-90.0)], 1.8);
}

#[test]
fn the_prey_ahead_is_hit_on_its_near_face_and_the_predator_never_sees_itself() {
    let mut w = world(Pose::new(4.0, 3.35, 0.0), vec![], LaserParams::default());
    let scan = w.scan();
    close(scan.ranges_m[beam(0.0)], 4.0 - 0.365 - 2.0);
    // Every beam leaves the predator's own footprint: nothing nearer than its half width.
    assert!(
        scan.ranges_m.iter().all(|r| *r > 0.3),
        "{:?}",
        &scan.ranges_m[..4]
    );
    let mut w = world(
        Pose::new(4.0, 3.35, PI / 2.0),
        vec![],
        LaserParams::default(),
    );
    close(w.scan().ranges_m[beam(0.0)], 4.0 - 0.305 - 2.0);
}

#[test]
fn a_person_is_hit_at_centre_distance_minus_radius() {
    let mut params = placed(Pose::new(2.0, 3.35, 0.0), Pose::new(8.5, 0.8, 0.0));
    params.people = PeopleParams {
        count: 1,
        ..PeopleParams::default()
    };
    params.laser.noise = false;
    params.seed = 3;
    let mut w = World::new(&params).expect("valid");
    let person = w.people().next().expect("one person").pose;
    let rel = w.predator().pose;
    let (dx, dy) = (person.x_m - rel.x_m, person.y_m - rel.y_m);
    let bearing = dy.atan2(dx).to_degrees();
    assert!(
        bearing.abs() <= 135.0,
        "seed 3 puts the person in view: {bearing}"
    );
    let got = f64::from(w.scan().ranges_m[beam(bearing)]);
    let want = dx.hypot(dy) - 0.25;
    assert!(got >= want - 1e-6 && got < want + 0.01, "{got} vs {want}");
}

#[test]
fn range_noise_is_gaussian_with_the_configured_sigma_and_switchable() {
    let laser = LaserParams::default();
    let mut params = placed(Pose::new(2.0, 3.35, 0.0), Pose::new(8.0, 1.0, 0.0));
    params.laser = laser;
    let mut noisy = World::new(&params).expect("valid");
    let mut clean = world(Pose::new(8.0, 1.0, 0.0), vec![], LaserParams::default());
    let truth = clean.scan();
    let mut errors = Vec::new();
    for _ in 0..20 {
        let scan = noisy.scan();
        for (r, t) in scan.ranges_m.iter().zip(&truth.ranges_m) {
            errors.push(f64::from(*r) - f64::from(*t));
        }
    }
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let sd = (errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 5e-4, "{mean}");
    assert!((sd - 0.01).abs() < 5e-4, "{sd}");
    assert_ne!(
        noisy.scan().ranges_m,
        noisy.scan().ranges_m,
        "fresh noise per scan"
    );
    assert_eq!(
        clean.scan().ranges_m,
        truth.ranges_m,
        "noise off: the same ranges"
    );
}

#[test]
fn ranges_beyond_range_max_read_infinity_and_below_range_min_minus_infinity() {
    let laser = LaserParams {
        range_min_m: 1.7,
        range_max_m: 5.0,
        ..LaserParams::default()
    };
    let mut w = world(Pose::new(4.0, 3.35, 0.0), vec![], laser);
    let scan = w.scan();
    assert_eq!(scan.ranges_m[beam(0.0)], f32::NEG_INFINITY); // the prey at 1.635 m
    assert_eq!(scan.ranges_m[beam(-30.0)], f32::INFINITY); // the bottom wall at 6.7 m
    close(scan.ranges_m[beam(90.0)], 3.35);
}

#[test]
fn scans_fall_due_at_40_hz_and_odometry_at_50_hz_of_sim_time() {
    let mut w = World::new(&WorldParams::default()).expect("valid");
    let (mut scans, mut odoms) = (Vec::new(), Vec::new());
    for _ in 0..999 {
        let out = w.step(0.001).expect("valid");
        if let Some(s) = out.scan {
            scans.push(s.t_us);
        }
        if let Some(o) = out.odom {
            odoms.push(o.t_us);
        }
    }
    assert_eq!(scans.len(), 40);
    assert_eq!(odoms.len(), 50);
    assert_eq!(&scans[..3], &[1000, 25_000, 50_000]);
    assert_eq!(&odoms[..3], &[1000, 20_000, 40_000]);
    // A coarse step still gives one scan per due time it passes, never a burst.
    let mut w = World::new(&WorldParams::default()).expect("valid");
    let n = (0..10)
        .filter(|_| w.step(0.1).expect("valid").scan.is_some())
        .count();
    assert_eq!(n, 10);
    run(&mut w, 0.0);
}

#[test]
fn the_laser_mount_offset_moves_the_scan_origin_in_the_body_frame() {
    let laser = LaserParams {
        mount_x_m: 0.2,
        ..LaserParams::default()
    };
    let mut w = world(Pose::new(8.0, 1.0, 0.0), vec![], laser);
    assert_eq!(w.laser_origin(), Pose::new(2.2, 3.35, 0.0));
    close(w.scan().ranges_m[beam(0.0)], 7.3);
}
