use predator_world::scene::body_rect;
use predator_world::{
    Obstacle, PeopleParams, Pose, PreyBehaviour, PreyParams, Twist, Vec2, World, WorldParams,
};

use crate::run;

fn obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle::Box {
            x_m: 4.75,
            y_m: 3.35,
            half_x_m: 0.5,
            half_y_m: 0.8,
            yaw_rad: 0.3,
            height_m: 1.0,
        },
        Obstacle::Cylinder {
            x_m: 2.0,
            y_m: 2.0,
            radius_m: 0.3,
            height_m: 1.0,
        },
    ]
}

#[test]
fn a_waypoints_prey_visits_its_waypoints_in_order_round_and_round() {
    let waypoints = [[7.5, 1.5], [7.5, 5.2], [2.0, 5.2], [2.0, 1.0]];
    let params = WorldParams {
        prey_behaviour: PreyBehaviour::Waypoints,
        prey_speed_mps: 1.0,
        prey: PreyParams {
            waypoints: waypoints.to_vec(),
            ..PreyParams::default()
        },
        predator_start: Some(Pose::new(4.75, 3.35, 0.0)),
        prey_start: Some(Pose::new(4.0, 1.2, 0.0)),
        obstacles: vec![obstacles()[1]],
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    run(&mut world, 60.0);
    // The loop is about 20 m: about 2.5 laps at 1 m/s with its turns.
    assert!(
        world.prey_waypoints_reached() >= 8,
        "{}",
        world.prey_waypoints_reached()
    );
    // The trajectory passes the waypoints in order.
    let mut next = 0;
    for s in &world.stats().trajectory {
        let [x, y] = waypoints[next % 4];
        if s.prey.position().distance(Vec2::new(x, y)) < 0.45 {
            next += 1;
        }
    }
    assert!(next >= 8, "{next}");
    assert_eq!(world.stats().collisions.total, 0);
}

#[test]
fn an_evasive_prey_flees_an_approaching_predator_and_gains_distance() {
    let params = WorldParams {
        prey_behaviour: PreyBehaviour::Evasive,
        prey_speed_mps: 1.0,
        predator_start: Some(Pose::new(3.0, 3.35, 0.0)),
        prey_start: Some(Pose::new(5.0, 3.35, 0.0)),
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    let start = 2.0;
    let mut fled = false;
    for _ in 0..4000 {
        // Pursuit at 0.7 m/s, always facing the prey.
        let p = world.predator().pose;
        let rel = p.to_body(world.prey().pose.position());
        let cmd = Twist::new(0.7, 0.0, 2.0 * rel.y.atan2(rel.x));
        world.set_predator_cmd(cmd, world.time_us());
        world.step(0.001).expect("valid");
        fled |= world.prey_fleeing();
    }
    assert!(fled);
    let d = world
        .prey()
        .pose
        .position()
        .distance(world.predator().pose.position());
    assert!(d > start + 0.5, "{d}");
    assert_eq!(world.stats().captures, 0);
}

#[test]
fn an_evasive_prey_in_a_corner_escapes_along_a_wall_instead_of_pinning_itself() {
    let params = WorldParams {
        prey_behaviour: PreyBehaviour::Evasive,
        prey_speed_mps: 1.0,
        predator_start: Some(Pose::new(3.2, 2.6, std::f64::consts::PI + 0.6)),
        prey_start: Some(Pose::new(1.0, 1.0, -2.4)),
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    let mut nearest = f64::INFINITY;
    for _ in 0..6000 {
        let p = world.predator().pose;
        let rel = p.to_body(world.prey().pose.position());
        let cmd = Twist::new(0.6, 0.0, 2.0 * rel.y.atan2(rel.x));
        world.set_predator_cmd(cmd, world.time_us());
        world.step(0.001).expect("valid");
        let d = world
            .prey()
            .pose
            .position()
            .distance(world.predator().pose.position());
        nearest = nearest.min(d);
    }
    let corner = world.prey().pose.position().distance(Vec2::new(0.0, 0.0));
    assert!(corner > 2.5, "still near the corner: {corner}");
    assert_eq!(world.stats().captures, 0);
    assert!(nearest > 0.9, "{nearest}");
}

#[test]
fn a_wandering_prey_roams_the_whole_time_and_never_leaves_the_arena() {
    for seed in 0..3 {
        let params = WorldParams {
            seed,
            prey_behaviour: PreyBehaviour::Wander,
            prey_speed_mps: 1.5,
            obstacles: obstacles(),
            people: PeopleParams {
                count: 2,
                ..PeopleParams::default()
            },
            ..WorldParams::default()
        };
        let mut world = World::new(&params).expect("valid");
        run(&mut world, 60.0);
        let stats = world.stats();
        let arena = world.scene().arena;
        for s in &stats.trajectory {
            assert!(
                body_rect(s.prey).inside_arena(arena.width_m, arena.height_m),
                "{s:?}"
            );
        }
        assert!(
            stats.prey_distance_m > 30.0,
            "seed {seed}: {}",
            stats.prey_distance_m
        );
        // It steers clear of walls, obstacles, people and the parked predator by itself (in
        // these runs; a person can still step in within its braking distance).
        assert_eq!(
            stats.collisions.total, 0,
            "seed {seed}: {:?}",
            stats.collision_events
        );
    }
}

#[test]
fn people_walk_at_their_speed_and_never_overlap_a_robot_or_each_other() {
    let params = WorldParams {
        seed: 5,
        prey_behaviour: PreyBehaviour::Wander,
        obstacles: obstacles(),
        people: PeopleParams {
            count: 4,
            speed_mps: 1.2,
            ..PeopleParams::default()
        },
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    let mut walked = 0.0;
    let mut last: Vec<Pose> = world.people().map(|p| p.pose).collect();
    for _ in 0..20_000 {
        world.step(0.001).expect("valid");
        let now: Vec<Pose> = world.people().map(|p| p.pose).collect();
        for (a, b) in last.iter().zip(&now) {
            let step = a.position().distance(b.position());
            assert!(step <= 1.2 * 0.001 + 1e-12);
            walked += step;
        }
        let robots = [
            body_rect(world.predator().pose),
            body_rect(world.prey().pose),
        ];
        for (i, p) in now.iter().enumerate() {
            assert!(robots
                .iter()
                .all(|r| !r.overlaps_circle(p.position(), 0.25)));
            assert!(world.scene().circle_free(p.position(), 0.25));
            for q in &now[i + 1..] {
                assert!(p.position().distance(q.position()) >= 0.5 - 1e-9);
            }
        }
        last = now;
    }
    assert!(walked > 4.0 * 10.0, "{walked}"); // 4 people, 20 s, mostly walking
    assert_eq!(world.snapshot().bodies.len(), 6);
}
