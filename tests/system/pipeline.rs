//! Data flows through the stages and the probe sees it.

use std::path::Path;

use serde_json::Value;

use crate::harness::*;

#[test]
fn probe_returns_the_asked_number_of_samples_with_increasing_seq() {
    let s = Scratch::new("pipe");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 2000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    for service in ["dvs/events", "cnn/input"] {
        let lines = probe(&s.name, service, 5);
        assert_eq!(lines.len(), 5, "{service}: {lines:?}");
        let seqs: Vec<u64> = lines.iter().map(|l| l["seq"].as_u64().unwrap()).collect();
        assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{service}: {seqs:?}");
        for l in &lines {
            assert_eq!(l["service"], service);
            assert!(l["latency_us"].as_f64().unwrap() >= 0.0);
        }
    }
    // The CNN inputs are real histograms of the configured size.
    let input = &probe(&s.name, "cnn/input", 1)[0];
    assert_eq!(input["event_count"], 2001);
    assert_eq!(input["side"], 36);
    assert_eq!(input["values"].as_array().unwrap().len(), 36);
}

#[test]
fn the_probe_lists_services_with_types_and_rates() {
    let s = Scratch::new("list");
    let cfg = s.write("p.toml", &pipeline_config(2.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let lines = wait_for("both data services listed with a rate", || {
        let out = run(&["probe", "--json", "--name", &s.name]);
        assert!(out.status.success());
        let lines = json_lines(&out.stdout);
        let rate = |topic: &str| {
            lines
                .iter()
                .find(|l| l["topic"] == topic)
                .and_then(|l| l["rate_hz"].as_f64())
        };
        (rate("dvs/events").is_some_and(|r| r > 0.0) && rate("cnn/input").is_some_and(|r| r > 0.0))
            .then_some(lines)
    });
    let events = lines.iter().find(|l| l["topic"] == "dvs/events").unwrap();
    assert_eq!(events["type_name"], "predator::v1::DvsEvent");
}

#[test]
fn an_external_command_can_stand_in_for_a_stage() {
    let s = Scratch::new("swap");
    let exe = env!("CARGO_BIN_EXE_predator");
    let cfg = pipeline_config(1.0, 1000).replace(
        "stage = \"accumulator\"",
        &format!("command = [\"{exe}\", \"node\", \"accumulator\"]"),
    );
    let cfg = s.write("p.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let status = l.wait_running(&["sensor", "accumulator"]);
    assert_eq!(node(&status, "accumulator").unwrap()["stage"], "predator");
    assert_eq!(probe(&s.name, "cnn/input", 2).len(), 2);
}

#[test]
fn a_frozen_probe_never_slows_the_stage() {
    let s = Scratch::new("frozen");
    let cfg = s.write("p.toml", &pipeline_config(10.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let frozen = Stream::start(&s.name, "dvs/events");
    frozen.next();
    frozen.stop_process();
    // While the frozen probe's buffer overflows, another reader sees every batch, in order.
    let live = Stream::start(&s.name, "dvs/events");
    let mut seqs = vec![live.next()["seq"].as_u64().unwrap()];
    while seqs.len() < 120 {
        seqs.push(live.next()["seq"].as_u64().unwrap());
    }
    let gaps: Vec<_> = seqs.windows(2).filter(|w| w[1] != w[0] + 1).collect();
    assert!(gaps.is_empty(), "the sensor stalled or skipped: {gaps:?}");
    frozen.continue_process();
}

#[test]
fn probe_show_draws_cnn_inputs_in_the_terminal() {
    let s = Scratch::new("show");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let out = run(&[
        "probe",
        "cnn/input",
        "--show",
        "--count",
        "1",
        "--name",
        &s.name,
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    // One summary line, then 18 rows of 36 half blocks (two pixel rows each).
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 18, "{text}");
    assert!(rows.iter().all(|r| r.matches('▀').count() == 36), "{text}");
    assert!(text.contains("\x1b[38;2;"), "24-bit grey levels");
}

/// The README's default: `launch config/sim.toml --duration N`, as shipped (its DDS on
/// loopback in its own domain), runs every stage it lists and stops cleanly with a report that
/// scores the chase.
#[test]
fn the_shipped_default_config_runs_and_reports() {
    let s = Scratch::new("default");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim.toml");
    let out = run_ok(&[
        "launch",
        config.to_str().unwrap(),
        "--duration",
        "5",
        "--json",
        "--name",
        &s.name,
    ]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    let nodes = report["nodes"].as_array().unwrap();
    let names: Vec<&str> = nodes.iter().map(|n| n["node"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "world",
            "sensor",
            "accumulator",
            "inferencer",
            "extractor",
            "controller"
        ],
        "{report}"
    );
    for node in nodes {
        assert_eq!(node["state"], "running", "{node}");
        assert_eq!(node["restarts"], 0, "{node}");
        assert!(node["samples_out"].as_u64().unwrap() > 0, "{node}");
    }
    assert_report_keys(&report);
}

/// Every key of the chase report is there, and each is a finite number, or `null` exactly
/// when what it averages is empty.
fn assert_report_keys(report: &Value) {
    let chase = &report["chase"];
    for key in [
        "sim_time_s",
        "captures",
        "collisions",
        "distance_m",
        "prey_speed_mps",
    ] {
        assert!(
            chase[key].as_f64().is_some_and(f64::is_finite),
            "chase.{key}: {report}"
        );
    }
    assert!(chase["time_to_capture_s"].is_array(), "{report}");
    assert!(chase["prey_behaviour"].is_string(), "{report}");
    let p = &report["perception"];
    for (key, count) in [
        ("cnn_accuracy", "cnn_inputs"),
        ("cnn_accuracy_dvs", "cnn_inputs_dvs"),
        ("cnn_accuracy_aps", "cnn_inputs_aps"),
        ("bearing_mae_deg", "bearing_samples"),
        ("bearing_mae_pct_fov", "bearing_samples"),
    ] {
        let n = p[count]
            .as_u64()
            .unwrap_or_else(|| panic!("perception.{count}: {report}"));
        if n == 0 {
            assert!(p[key].is_null(), "perception.{key} over nothing: {report}");
        } else {
            assert!(
                p[key].as_f64().is_some_and(f64::is_finite),
                "perception.{key}: {report}"
            );
        }
    }
    assert!(report["camera"]["fell_behind"].is_boolean(), "{report}");
    let l = &report["latency_us"];
    if l["samples"].as_u64().unwrap() > 0 {
        for key in ["p50", "p99"] {
            assert!(
                l[key].as_f64().is_some_and(f64::is_finite),
                "latency_us.{key}: {report}"
            );
        }
    }
}

/// The closed loop with perfect perception against a slow wandering prey: the predator drives,
/// catches the prey at least once, and the report and the picture say so.
#[test]
fn a_simulated_chase_catches_a_slow_prey() {
    let s = Scratch::new("chase-sim");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim-oracle.toml");
    let plot = s.dir.join("chase.svg");
    let out = run_ok(&[
        "launch",
        config.to_str().unwrap(),
        "--duration",
        "30",
        "--json",
        "--name",
        &s.name,
        "--seed",
        "3",
        // The prey starts 4.5 m straight ahead and wanders slowly: the first chase is short.
        "--set",
        "nodes.world.params.predator_start={ x_m = 2.0, y_m = 3.35, yaw_rad = 0.0 }",
        "--set",
        "nodes.world.params.prey_start={ x_m = 6.5, y_m = 3.35, yaw_rad = 0.0 }",
        "--set",
        "nodes.world.params.prey_behaviour=wander",
        "--set",
        "nodes.world.params.prey_speed_mps=0.2",
        // A lighter camera for a loaded test machine (the oracle needs only its truth).
        "--set",
        "nodes.sensor.params.camera.render_hz=250",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_report_keys(&report);
    let chase = &report["chase"];
    eprintln!("chase: {chase}");
    assert!(chase["distance_m"].as_f64().unwrap() > 2.0, "{report}");
    assert!(chase["captures"].as_u64().unwrap() >= 1, "{report}");
    // Perfect perception, scored against the truth the launcher read beside it.
    assert!(
        report["perception"]["cnn_accuracy"].as_f64().unwrap() > 0.9,
        "{report}"
    );
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("<polyline"),
        "{svg}"
    );
}
