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
/// loopback in its own domain), runs every stage it lists and stops cleanly with a report.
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
        ["sensor", "accumulator", "extractor", "controller"],
        "{report}"
    );
    for node in nodes {
        assert_eq!(node["state"], "running", "{node}");
        assert_eq!(node["restarts"], 0, "{node}");
    }
    // The sensor published, and the controller reported its state (holding zero velocity
    // without an inferencer).
    assert!(nodes[0]["samples_out"].as_u64().unwrap() > 0, "{report}");
    assert!(nodes[3]["samples_out"].as_u64().unwrap() > 0, "{report}");
}
