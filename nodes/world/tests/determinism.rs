use predator_world::{
    AutopilotParams, PeopleParams, PredatorAutopilot, PreyBehaviour, World, WorldParams,
};

/// 20 s of a chase with the autopilot and people: every trajectory sample, every scan's
/// ranges and the final snapshot, as bits.
fn chase(seed: u64) -> (Vec<u64>, Vec<u32>) {
    let params = WorldParams {
        seed,
        prey_behaviour: PreyBehaviour::Evasive,
        people: PeopleParams {
            count: 2,
            ..PeopleParams::default()
        },
        ..WorldParams::default()
    };
    let mut world = World::new(&params).expect("valid");
    let mut pilot = PredatorAutopilot::new(&AutopilotParams {
        seed,
        ..AutopilotParams::default()
    })
    .expect("valid autopilot");
    let mut ranges = Vec::new();
    for _ in 0..20_000 {
        let cmd = pilot.twist(&world);
        world.set_predator_cmd(cmd, world.time_us());
        if let Some(scan) = world.step(0.001).expect("valid").scan {
            ranges.extend(scan.ranges_m.iter().map(|r| r.to_bits()));
        }
    }
    let mut bits = Vec::new();
    for s in &world.stats().trajectory {
        for p in [s.predator, s.prey] {
            bits.extend([p.x_m.to_bits(), p.y_m.to_bits(), p.yaw_rad.to_bits()]);
        }
    }
    for b in world.snapshot().bodies {
        bits.extend([b.pose.x_m.to_bits(), b.velocity.vx_mps.to_bits()]);
    }
    (bits, ranges)
}

#[test]
fn the_same_seed_and_commands_give_a_bit_identical_run_and_another_seed_does_not() {
    let a = chase(42);
    let b = chase(42);
    assert_eq!(a.0.len(), 6 * 401 + 2 * 4); // 401 samples, 4 bodies
    assert!(a.0 == b.0, "trajectories differ");
    assert!(a.1 == b.1, "scans differ");
    let c = chase(43);
    assert!(a.0 != c.0);
}

#[test]
fn random_start_poses_are_free_and_at_least_4_m_apart() {
    for seed in 0..50 {
        let params = WorldParams {
            seed,
            ..WorldParams::default()
        };
        let world = World::new(&params).expect("valid");
        let (p, q) = (world.predator().pose, world.prey().pose);
        assert!(p.position().distance(q.position()) >= 4.0, "seed {seed}");
        for pose in [p, q] {
            let r = predator_world::scene::body_rect(pose);
            assert!(world.scene().static_contact(&r).is_none());
        }
    }
}
