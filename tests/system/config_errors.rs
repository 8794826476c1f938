//! A bad config is refused whole: a clear error with file, line and key, nothing started.

use crate::harness::*;

fn refused(s: &Scratch, text: &str, line: usize, key: &str) {
    let cfg = s.write("bad.toml", text);
    let out = predator()
        .args(["launch", cfg.to_str().unwrap(), "--name", &s.name])
        .output()
        .unwrap();
    assert!(!out.status.success(), "accepted:\n{text}");
    let err = String::from_utf8_lossy(&out.stderr);
    let place = format!("{}:{line}:", cfg.display());
    assert!(err.contains(&place), "no `{place}` in: {err}");
    assert!(err.contains(key), "no `{key}` in: {err}");
    assert!(instance_files(&s.name).is_empty(), "something started");
    assert!(status(&s.name).is_none(), "a launcher answers");
}

#[test]
fn an_unknown_key_is_refused_with_file_line_and_key() {
    let s = Scratch::new("cfgk");
    refused(
        &s,
        "name = \"x\"\n[nodes.sensor]\nstage = \"sensor\"\nrestart_policy = \"always\"\n",
        4,
        "nodes.sensor.restart_policy",
    );
    refused(
        &s,
        "name = \"x\"\n[nodes.sensor]\nstage = \"sensor\"\n[nodes.sensor.params]\nsource = \"synthetic\"\nevent_rte_hz = 1.0\n",
        6,
        "nodes.sensor.params.event_rte_hz",
    );
}

#[test]
fn a_wrong_type_is_refused_with_file_line_and_key() {
    let s = Scratch::new("cfgt");
    refused(
        &s,
        "name = \"x\"\n[nodes.acc]\nstage = \"accumulator\"\n[nodes.acc.params]\nside = \"big\"\n",
        5,
        "nodes.acc.params.side",
    );
    refused(
        &s,
        "name = \"x\"\nstop_timeout_ms = true\n[nodes.s]\nstage = \"sensor\"\n",
        2,
        "stop_timeout_ms",
    );
}

#[test]
fn an_unknown_stage_is_refused_with_file_line_and_key() {
    let s = Scratch::new("cfgs");
    refused(
        &s,
        "name = \"x\"\n\n[nodes.brain]\nstage = \"telepathy\"\n",
        4,
        "nodes.brain.stage",
    );
}

#[test]
fn a_missing_config_file_is_named() {
    let out = run(&["launch", "/nonexistent/predator.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/predator.toml"));
}
