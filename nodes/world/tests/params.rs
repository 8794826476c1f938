use predator_runtime::{Bounds, ParamError, StageParams};
use predator_world::{
    unusable_reason, Contact, Obstacle, Pose, PreyBehaviour, StepError, UnusableReason, World,
    WorldError, WorldParams,
};

fn err(p: WorldParams) -> ParamError {
    p.validate().expect_err("must be refused")
}

fn reason(e: &ParamError) -> UnusableReason {
    unusable_reason(e)
        .unwrap_or_else(|| panic!("not an unusable value: {e}"))
        .clone()
}

#[test]
fn the_defaults_are_the_documented_ones_and_valid() {
    let p = WorldParams::default();
    assert_eq!(
        (p.arena_width_m, p.arena_height_m, p.wall_height_m),
        (9.5, 6.7, 3.0)
    );
    assert_eq!(p.prey_behaviour, PreyBehaviour::Evasive);
    assert_eq!(p.prey_speed_mps, 1.0);
    assert_eq!(p.people.count, 0);
    assert_eq!(p.body.max_speed_mps, 2.0);
    assert_eq!(p.cmd_vel_timeout_s, 0.5);
    assert_eq!(
        (p.laser.fov_deg, p.laser.beams, p.laser.rate_hz),
        (270.0, 1081, 40.0)
    );
    assert_eq!((p.laser.range_min_m, p.laser.range_max_m), (0.1, 30.0));
    assert_eq!((p.laser.noise, p.laser.noise_sigma_m), (true, 0.01));
    assert_eq!(p.odom_rate_hz, 50.0);
    assert_eq!(
        (p.capture_distance_m, p.capture_cone_deg, p.capture_hold_s),
        (1.2, 20.0, 0.5)
    );
    assert_eq!(p.respawn_distance_m, 4.0);
    assert_eq!((p.step_ms, p.realtime_factor), (1.0, 1.0));
    // The robot side: the controller's ROS 2 defaults under the robot's own node name.
    let controller = predator_controller::ros::Ros2Params::default();
    assert_eq!(p.ros2.node_name, "summit_xl");
    assert_eq!(
        (p.ros2.domain_id, p.ros2.loopback_only, &p.ros2.namespace),
        (
            controller.domain_id,
            controller.loopback_only,
            &controller.namespace
        )
    );
    assert_eq!(
        (
            &p.ros2.cmd_vel_topic,
            &p.ros2.scan_topic,
            &p.ros2.odom_topic
        ),
        (
            &controller.cmd_vel_topic,
            &controller.scan_topic,
            &controller.odom_topic
        )
    );
    assert_eq!(p.validate(), Ok(()));
}

#[test]
fn each_bad_parameter_is_refused_with_its_name_value_and_range() {
    let e = err(WorldParams {
        arena_width_m: 1.0,
        ..WorldParams::default()
    });
    assert_eq!(
        e,
        ParamError::OutOfRange {
            parameter: "arena_width_m".into(),
            value: 1.0,
            bounds: Bounds::closed(2.0, 100.0),
        }
    );
    assert_eq!(
        e.to_string(),
        "arena_width_m = 1 is not a number in [2, 100]"
    );
    type Edit = fn(&mut WorldParams);
    let cases: [(Edit, &str); 16] = [
        (|p| p.laser.beams = 1, "laser.beams"),
        (|p| p.laser.range_min_m = 40.0, "laser.range_min_m"),
        (|p| p.laser.mount_y_m = 0.4, "laser.mount_y_m"),
        (|p| p.body.max_speed_mps = 5.0, "body.max_speed_mps"),
        (|p| p.cmd_vel_timeout_s = f64::NAN, "cmd_vel_timeout_s"),
        (|p| p.capture_cone_deg = -1.0, "capture_cone_deg"),
        (|p| p.people.count = 9, "people.count"),
        (|p| p.people.speed_mps = 0.0, "people.speed_mps"),
        (|p| p.prey.evasive_trigger_m = 0.0, "prey.evasive_trigger_m"),
        (|p| p.prey_speed_mps = 3.5, "prey_speed_mps"),
        (|p| p.arena_width_m = f64::INFINITY, "arena_width_m"),
        (|p| p.step_ms = 0.05, "step_ms"),
        (|p| p.step_ms = 11.0, "step_ms"),
        (|p| p.realtime_factor = 25.0, "realtime_factor"),
        (|p| p.ros2.domain_id = Some(300), "ros2.domain_id"),
        (|p| p.ros2.node_name = "9lives".into(), "ros2.node_name"),
    ];
    for (edit, name) in cases {
        let mut p = WorldParams::default();
        edit(&mut p);
        let e = err(p);
        assert_eq!(e.parameter(), name, "{e}");
        assert!(e.to_string().starts_with(name), "{e}");
    }
}

#[test]
fn a_limit_set_by_another_parameter_names_both() {
    let e = err(WorldParams {
        prey_speed_mps: 1.5,
        body: predator_world::BodyParams {
            max_speed_mps: 1.0,
            ..Default::default()
        },
        ..WorldParams::default()
    });
    assert_eq!(
        e.to_string(),
        "prey_speed_mps = 1.5 must be at most body.max_speed_mps = 1"
    );
    let mut p = WorldParams::default();
    p.laser.range_min_m = 5.0;
    p.laser.range_max_m = 4.0;
    assert_eq!(
        err(p).to_string(),
        "laser.range_min_m = 5 must be at most laser.range_max_m = 4"
    );
}

#[test]
fn list_entries_and_start_poses_are_named_with_their_place() {
    let mut p = WorldParams {
        obstacles: vec![
            Obstacle::Cylinder {
                x_m: 1.0,
                y_m: 1.0,
                radius_m: 0.2,
                height_m: 1.0,
            },
            Obstacle::Cylinder {
                x_m: 2.0,
                y_m: 2.0,
                radius_m: -0.2,
                height_m: 1.0,
            },
        ],
        ..WorldParams::default()
    };
    let e = err(p.clone());
    assert_eq!(e.parameter(), "obstacles.1.radius_m");
    assert_eq!(
        e.to_string(),
        "obstacles.1.radius_m = -0.2 is not a number in [0.01, 9.5]"
    );
    p.obstacles.truncate(1);
    p.predator_start = Some(Pose::new(1.2, 1.0, 0.0));
    let e = err(p.clone());
    assert_eq!(e.parameter(), "predator_start");
    assert_eq!(
        reason(&e),
        UnusableReason::Blocked {
            contact: Contact::Obstacle(0)
        }
    );
    assert_eq!(
        e.to_string(),
        "predator_start = { x_m = 1.2, y_m = 1, yaw_rad = 0 }: the footprint touches obstacles.0"
    );
    p.predator_start = Some(Pose::new(0.2, 3.0, 0.0));
    assert_eq!(
        reason(&err(p.clone())),
        UnusableReason::Blocked {
            contact: Contact::Wall
        }
    );
    p.predator_start = Some(Pose::new(f64::NAN, 3.0, 0.0));
    assert_eq!(reason(&err(p.clone())), UnusableReason::NotFinite);
    p.predator_start = Some(Pose::new(4.0, 3.0, 0.0));
    p.prey_start = Some(Pose::new(4.5, 3.0, 0.0));
    let e = err(p.clone());
    assert_eq!(e.parameter(), "prey_start");
    assert_eq!(
        reason(&e),
        UnusableReason::Blocked {
            contact: Contact::Robot
        }
    );
    p.prey_start = None;
    p.prey_behaviour = PreyBehaviour::Waypoints;
    let e = err(p.clone());
    assert_eq!(e.parameter(), "prey.waypoints");
    assert_eq!(reason(&e), UnusableReason::NoWaypoints);
    p.prey.waypoints = vec![[5.0, 5.0], [9.3, 1.0]];
    let e = err(p.clone());
    assert_eq!(e.parameter(), "prey.waypoints.1");
    assert!(
        matches!(reason(&e), UnusableReason::OutsideArena { .. }),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with("prey.waypoints.1 = [9.3, 1]: not at least"),
        "{e}"
    );
    // World::new checks too.
    match World::new(&p) {
        Err(WorldError::Params(e)) => assert_eq!(e.parameter(), "prey.waypoints.1"),
        other => panic!("{other:?}"),
    }
    let too_many = WorldParams {
        obstacles: vec![
            Obstacle::Cylinder {
                x_m: 9.0,
                y_m: 6.0,
                radius_m: 0.1,
                height_m: 1.0,
            };
            33
        ],
        ..WorldParams::default()
    };
    let e = err(too_many);
    assert_eq!(e.parameter(), "obstacles");
    assert_eq!(reason(&e), UnusableReason::TooMany { count: 33, max: 32 });
}

#[test]
fn a_config_parses_from_toml_and_a_misspelt_key_is_an_error() {
    let text = r#"
        seed = 7
        step_ms = 0.5
        realtime_factor = 2.0
        prey_behaviour = "waypoints"
        prey_speed_mps = 0.8
        predator_start = { x_m = 1.5, y_m = 1.5, yaw_rad = 0.0 }
        obstacles = [
            { kind = "box", x_m = 4.75, y_m = 3.35, half_x_m = 0.4, half_y_m = 0.6, height_m = 1.0 },
            { kind = "cylinder", x_m = 2.0, y_m = 5.0, radius_m = 0.2, height_m = 1.2 },
        ]
        [prey]
        waypoints = [[7.5, 1.5], [7.5, 5.2], [2.0, 5.2]]
        [people]
        count = 2
        [laser]
        noise = false
        [ros2]
        domain_id = 42
    "#;
    let p: WorldParams = toml::from_str(text).expect("parses");
    assert_eq!(p.seed, 7);
    assert_eq!((p.step_ms, p.realtime_factor, p.step_us()), (0.5, 2.0, 500));
    assert_eq!(p.obstacles.len(), 2);
    assert_eq!(p.prey.waypoints.len(), 3);
    assert!(!p.laser.noise);
    // A ros2 table without a node name still names the robot side, not the controller.
    assert_eq!(
        (p.ros2.domain_id, p.ros2.node_name.as_str()),
        (Some(42), "summit_xl")
    );
    assert_eq!(p.validate(), Ok(()));
    World::new(&p).expect("a valid world");
    for bad in [
        "prey_sped_mps = 1.0",
        "[laser]\nbeam = 3",
        "obstacles = [{ kind = \"cylinder\", x_m = 1.0, y_m = 1.0, radius_m = 0.2, height_m = 1.0, colour = 1 }]",
        "prey_behaviour = \"hide\"",
        "[ros2]\nnode = \"x\"",
    ] {
        assert!(toml::from_str::<WorldParams>(bad).is_err(), "{bad}");
    }
    // The launcher hands the parameters on as JSON: they come back the same.
    let json = serde_json::to_string(&p).expect("serialises");
    let back: WorldParams = serde_json::from_str(&json).expect("parses");
    assert_eq!(back, p);
    // And back: the statistics and the snapshot serialise for the report.
    let world = World::new(&p).expect("valid");
    let json = serde_json::to_string(world.stats()).expect("serialises");
    assert!(json.contains("\"prey_behaviour\":\"waypoints\""), "{json}");
    serde_json::to_string(&world.snapshot()).expect("serialises");
}

#[test]
fn a_ros2_node_name_other_than_the_controllers_is_kept() {
    let p: WorldParams = toml::from_str("[ros2]\nnode_name = \"prey_base\"").expect("parses");
    assert_eq!(p.ros2.node_name, "prey_base");
    let p: WorldParams =
        toml::from_str("[ros2]\nnode_name = \"predator_controller\"").expect("parses");
    assert_eq!(p.ros2.node_name, "summit_xl");
}

#[test]
fn a_step_outside_one_microsecond_to_one_second_is_refused() {
    let mut world = World::new(&WorldParams::default()).expect("valid");
    for dt_s in [0.0, -0.001, f64::NAN, 1.5, 4e-7] {
        assert!(
            matches!(world.step(dt_s), Err(StepError::Dt { .. })),
            "{dt_s}"
        );
    }
    assert_eq!(world.time_us(), 0);
    world.step(1e-6).expect("valid");
    assert_eq!(world.time_us(), 1);
}

#[test]
fn autopilot_parameters_are_checked_and_named() {
    use predator_world::{AutopilotParams, PredatorAutopilot};
    assert_eq!(AutopilotParams::default().validate(), Ok(()));
    let bad = AutopilotParams {
        chase_speed_mps: 4.0,
        ..AutopilotParams::default()
    };
    let e = PredatorAutopilot::new(&bad).expect_err("refused");
    assert_eq!(e.parameter(), "chase_speed_mps");
    assert_eq!(
        e.nested("autopilot").parameter(),
        "autopilot.chase_speed_mps"
    );
    let bad = AutopilotParams {
        control_period_s: 0.0,
        ..AutopilotParams::default()
    };
    assert_eq!(
        bad.validate().expect_err("refused").parameter(),
        "control_period_s"
    );
}
