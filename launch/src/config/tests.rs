//! The launch config checks, one behaviour each.

use super::*;

fn parse_str(text: &str) -> Result<LaunchConfig, ConfigError> {
    parse(Path::new("test.toml"), text)
}

const GOOD: &str = r#"
name = "t1"
[nodes.sensor]
stage = "sensor"
restart = { policy = "always", max = 3, window_s = 10, backoff_ms = 50 }
[nodes.sensor.params]
source = "synthetic"
event_rate_hz = 1000.0

[nodes.accumulator]
stage = "accumulator"
"#;

#[test]
fn overrides_change_keys_and_seeds_and_refuse_unknown_keys_by_name() {
    let dir = std::env::temp_dir().join(format!("predator-overrides-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("o.toml");
    std::fs::write(
        &path,
        "name = \"o1\"\n[nodes.sensor]\nstage = \"sensor\"\n[nodes.sensor.params]\n\
         source = \"synthetic\"\nseed = 1\n[nodes.accumulator]\nstage = \"accumulator\"\n",
    )
    .unwrap();
    let sets = |pairs: &[&str]| Overrides {
        seed: Some(7),
        sets: pairs
            .iter()
            .map(|p| Overrides::parse_set(p).unwrap())
            .collect(),
    };
    let cfg = load_with(
        &path,
        &sets(&["nodes.accumulator.params.side=54", "name=o2"]),
    )
    .unwrap();
    assert_eq!(cfg.name, "o2");
    assert_eq!(cfg.path, path);
    let params = |n: &str| cfg.node(n).unwrap().params_json.clone();
    assert!(
        params("sensor").contains("\"seed\":7"),
        "{}",
        params("sensor")
    );
    assert!(
        params("accumulator").contains("\"side\":54"),
        "{}",
        params("accumulator")
    );
    let e = load_with(&path, &sets(&["nodes.accumulator.params.sides=54"])).unwrap_err();
    assert_eq!(e.key, "nodes.accumulator.params.sides", "{e}");
    assert!(e.path.contains("--set"), "{e}");
    let e = load_with(&path, &sets(&["nodes.accumulator.params.side=40"])).unwrap_err();
    assert_eq!(e.key, "nodes.accumulator.params.side", "{e}");
    assert!(Overrides::parse_set("no-equals").is_err());
    assert!(Overrides::parse_set("a..b=1").is_err());
    std::fs::write(
        &path,
        "name = \"o3\"\n[nodes.accumulator]\nstage = \"accumulator\"\n",
    )
    .unwrap();
    let e = load_with(
        &path,
        &Overrides {
            seed: Some(1),
            sets: vec![],
        },
    )
    .unwrap_err();
    assert_eq!(e.key, "--seed");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_good_config_keeps_file_order_and_defaults() {
    let c = parse_str(GOOD).unwrap();
    assert_eq!(c.name, "t1");
    let names: Vec<_> = c.nodes.iter().map(|n| n.name.as_str()).collect();
    assert_eq!(names, ["sensor", "accumulator"]);
    assert_eq!(c.nodes[0].restart.policy, Policy::Always);
    assert_eq!(c.nodes[1].restart, RestartPolicy::default());
    assert!(c.nodes[0].params_json.contains("\"event_rate_hz\":1000.0"));
    assert_eq!(c.stop_timeout, Duration::from_secs(3));
}

#[test]
fn an_unknown_top_level_key_names_line_and_key() {
    let e = parse_str("name = \"a\"\nbogus = 1\n[nodes.s]\nstage = \"sensor\"\n").unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (2, "bogus"), "{e}");
    assert!(e.message.contains("unknown field"), "{e}");
}

#[test]
fn an_unknown_node_key_names_line_and_key() {
    let e = parse_str("name = \"a\"\n[nodes.s]\nstage = \"sensor\"\nrestrat = 1\n").unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (4, "nodes.s.restrat"), "{e}");
}

#[test]
fn an_unknown_stage_parameter_names_line_and_key() {
    let text = "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\nsource = \"synthetic\"\nevent_rat_hz = 5.0\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(e.line, 6, "{e}");
    assert_eq!(e.key, "nodes.s.params.event_rat_hz", "{e}");
}

#[test]
fn a_wrong_type_names_line_and_key() {
    let e = parse_str("name = \"a\"\nstop_timeout_ms = \"soon\"\n[nodes.s]\nstage = \"sensor\"\n")
        .unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (2, "stop_timeout_ms"), "{e}");
    let text = "name = \"a\"\n[nodes.s]\nstage = \"accumulator\"\n[nodes.s.params]\nevents_per_frame = \"many\"\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(
        (e.line, e.key.as_str()),
        (5, "nodes.s.params.events_per_frame"),
        "{e}"
    );
}

#[test]
fn an_unknown_stage_lists_the_known_ones() {
    let e = parse_str("name = \"a\"\n[nodes.x]\nstage = \"teleporter\"\n").unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (3, "nodes.x.stage"), "{e}");
    assert!(e.message.contains("sensor"), "{e}");
}

#[test]
fn a_missing_program_or_file_is_an_error() {
    let e = parse_str("name = \"a\"\n[nodes.x]\ncommand = [\"./no-such-program\"]\n").unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (3, "nodes.x.command"), "{e}");
    let e =
        parse_str("name = \"a\"\niceoryx2_config = \"nope.toml\"\n[nodes.x]\nstage = \"sensor\"\n")
            .unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (2, "iceoryx2_config"), "{e}");
}

#[test]
fn semantic_parameter_errors_point_at_the_parameter() {
    let text = "name = \"a\"\n[nodes.s]\nstage = \"accumulator\"\n[nodes.s.params]\nside = 40\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(e.key, "nodes.s.params.side", "{e}");
    assert_eq!(e.line, 5, "{e}");
}

#[test]
fn errors_in_nested_parameter_tables_point_at_the_nested_key() {
    let text = "name = \"a\"\n[nodes.c]\nstage = \"controller\"\n[nodes.c.params.field]\n\
                safety_radius_m = 0.7\nsoft_radius_m = 0.5\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(e.key, "nodes.c.params.field.soft_radius_m", "{e}");
    assert_eq!(e.line, 6, "{e}");
    let text = "name = \"a\"\n[nodes.c]\nstage = \"controller\"\n\
                [nodes.c.params.ros2]\nnamespace = \"robot\"\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(e.key, "nodes.c.params.ros2.namespace", "{e}");
    assert_eq!(e.line, 5, "{e}");
}

#[test]
fn external_commands_take_any_params() {
    let text =
        "name = \"a\"\n[nodes.x]\ncommand = [\"sh\", \"-c\", \"true\"]\nparams = { gain = 2 }\n";
    let c = parse_str(text).unwrap();
    assert!(matches!(c.nodes[0].kind, NodeKind::Command { .. }));
    assert_eq!(c.nodes[0].params_json, r#"{"gain":2}"#);
}

#[test]
fn bad_names_and_empty_node_sets_are_refused() {
    assert!(parse_str("name = \"a b\"\n[nodes.s]\nstage = \"sensor\"\n").is_err());
    assert!(parse_str("name = \"a\"\n[nodes]\n").is_err());
    let e =
        parse_str("name = \"a\"\n[nodes.s]\nstage = \"sensor\"\ncommand = [\"sh\"]\n").unwrap_err();
    assert!(e.message.contains("not both"), "{e}");
}

#[test]
fn a_duplicate_node_or_key_names_the_key() {
    let cases = [
        (
            "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s]\nstage = \"accumulator\"\n",
            4,
            "nodes.s",
        ),
        (
            "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\nstage = \"accumulator\"\n",
            4,
            "nodes.s.stage",
        ),
        (
            "name = \"a\"\n[nodes.s.params]\nseed = 1\nseed = 2\n",
            4,
            "nodes.s.params.seed",
        ),
    ];
    for (text, line, key) in cases {
        let e = parse_str(text).unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (line, key), "{text}: {e}");
        assert!(e.message.contains("duplicate"), "{e}");
    }
}

#[test]
fn a_wrong_value_in_a_tagged_parameter_table_names_its_key() {
    // The sensor's parameters are tagged by `source`: serde reads them without spans.
    let text = "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\n\
                source = \"synthetic\"\nseed = 1\nwidth = 100000\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!((e.line, e.key.as_str()), (7, "nodes.s.params.width"), "{e}");
    let text = "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n\
                params = { source = \"synthetic\", height = -3 }\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(
        (e.line, e.key.as_str()),
        (4, "nodes.s.params.height"),
        "{e}"
    );
    // The world's obstacles are tagged by `kind`.
    let text = "name = \"a\"\n[nodes.w]\nstage = \"world\"\n[[nodes.w.params.obstacles]]\n\
                kind = \"cylinder\"\nx_m = 2.0\ny_m = 2.0\nradius_m = \"wide\"\nheight_m = 1.0\n";
    let e = parse_str(text).unwrap_err();
    assert_eq!(
        (e.line, e.key.as_str()),
        (8, "nodes.w.params.obstacles.0.radius_m"),
        "{e}"
    );
}

#[test]
fn a_stage_without_params_that_needs_one_names_the_node() {
    let e = parse_str("name = \"a\"\n\n[nodes.cam]\nstage = \"sensor\"\n").unwrap_err();
    assert_eq!(e.line, 3, "{e}");
    assert!(e.key.starts_with("nodes.cam"), "{e}");
}

#[test]
fn a_directory_given_as_a_file_says_it_is_a_directory() {
    let dir = std::env::temp_dir().join(format!("predator-cfg-dirs-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let path = dir.join("c.toml");
    let cases = [
        ("name = \"a\"\niceoryx2_config = \"sub\"\n[nodes.s]\nstage = \"accumulator\"\n", "iceoryx2_config"),
        ("name = \"a\"\n[nodes.s]\nstage = \"inferencer\"\nparams = { weights = \"sub\" }\n", "nodes.s.params.weights"),
        ("name = \"a\"\n[nodes.s]\nstage = \"sensor\"\nparams = { source = \"aedat\", path = \"sub\" }\n", "nodes.s.params.path"),
    ];
    for (text, key) in cases {
        let e = parse(&path, text).unwrap_err();
        assert_eq!(e.key, key, "{e}");
        assert!(e.message.contains("is a directory"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_replayed_file_that_is_not_a_recording_is_refused_at_its_path() {
    let dir = std::env::temp_dir().join(format!("predator-cfg-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("notes.aedat"), "just some text\n").unwrap();
    std::fs::write(dir.join("cut.aedat"), "#!AER-DAT3.1\r\n#Format: RAW\r\n").unwrap();
    for file in ["notes.aedat", "cut.aedat"] {
        let text = format!(
            "name = \"a\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\nsource = \"aedat\"\npath = \"{file}\"\n"
        );
        let e = parse(&dir.join("c.toml"), &text).unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (6, "nodes.s.params.path"), "{e}");
        assert!(e.message.contains(file), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ros_domain_id_gives_every_node_one_domain_and_refuses_a_second_setting() {
    let text =
        "name = \"a\"\nros_domain_id = \"per-instance\"\n[nodes.c]\nstage = \"controller\"\n\
                [nodes.x]\ncommand = [\"sh\", \"-c\", \"true\"]\n";
    let mut c = parse_str(text).unwrap();
    assert_eq!(c.ros_domain, RosDomain::PerInstance);
    assert!(!c.share_ros_domain);
    c.apply_ros_domain("inst7");
    let want = crate::ros_domain::per_instance_domain("inst7").to_string();
    for node in &c.nodes {
        assert_eq!(node.env.get("ROS_DOMAIN_ID"), Some(&want), "{}", node.name);
    }
    let c = parse_str(&text.replace("\"per-instance\"", "17")).unwrap();
    assert_eq!(c.ros_domain, RosDomain::Fixed(17));
    let links = crate::ros_domain::robot_links(&c, "a", Some("3")).unwrap();
    assert_eq!(
        (links[0].domain, links[0].cmd_vel.as_str()),
        (17, "/cmd_vel")
    );
    for bad in ["233", "-1", "\"each\"", "true"] {
        let e = parse_str(&text.replace("\"per-instance\"", bad)).unwrap_err();
        assert_eq!((e.line, e.key.as_str()), (2, "ros_domain_id"), "{bad}: {e}");
    }
    let twice = format!("{text}[nodes.c.params.ros2]\ndomain_id = 42\n");
    let e = parse_str(&twice).unwrap_err();
    assert_eq!(
        (e.line, e.key.as_str()),
        (8, "nodes.c.params.ros2.domain_id"),
        "{e}"
    );
    assert!(e.message.contains("line 2"), "{e}");
    let env = text.replace(
        "stage = \"controller\"\n",
        "stage = \"controller\"\nenv = { ROS_DOMAIN_ID = \"5\" }\n",
    );
    let e = parse_str(&env).unwrap_err();
    assert_eq!(e.key, "nodes.c.env.ROS_DOMAIN_ID", "{e}");
    // Without the key, each node keeps its own domain.
    let own = "name = \"a\"\n[nodes.c]\nstage = \"controller\"\nenv = { ROS_DOMAIN_ID = \"9\" }\n";
    let mut c = parse_str(own).unwrap();
    c.apply_ros_domain("a");
    let links = crate::ros_domain::robot_links(&c, "a", Some("3")).unwrap();
    assert_eq!(links[0].domain, 9);
}
