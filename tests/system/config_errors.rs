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

/// Weights the inferencer cannot run are refused by `check` and by `launch` before anything
/// starts: the config's place and key, the file, and the tensor (or the sides that differ).
#[test]
fn weights_the_inferencer_cannot_run_are_refused_naming_the_file_and_the_tensor() {
    use predator_inferencer::{Arch, Model};
    let s = Scratch::new("cfgw");
    let good = Model::random(&Arch::pred18(36), 1)
        .unwrap()
        .to_safetensors();
    let header_len = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&good[8..8 + header_len]).unwrap();
    let bias = 8 + header_len + header["conv1.bias"]["data_offsets"][0].as_u64().unwrap() as usize;
    let mut nan = good.clone();
    nan[bias + 4..bias + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut steering = Arch::pred18(36);
    steering.fc.last_mut().unwrap().out_features = 4;
    let four = Model::random(&steering, 1).unwrap().to_safetensors();
    let wide = Model::random(&Arch::pred18(54), 1)
        .unwrap()
        .to_safetensors();
    let cases: [(&str, &[u8], &str); 4] = [
        ("truncated", &good[..good.len() - 100], "fc2.weight"),
        ("nan", &nan, "conv1.bias"),
        ("four-outputs", &four, "fc2.weight: 4 outputs"),
        (
            "side-54",
            &wide,
            "takes 54x54 inputs; the accumulator `acc` makes 36x36",
        ),
    ];
    let config = |weights: &std::path::Path| {
        format!(
            "name = \"x\"\n[nodes.acc]\nstage = \"accumulator\"\n[nodes.inf]\nstage = \"inferencer\"\n\
             [nodes.inf.params]\nweights = \"{}\"\n",
            weights.display()
        )
    };
    for (name, bytes, says) in cases {
        let weights = s.dir.join(format!("{name}.safetensors"));
        std::fs::write(&weights, bytes).unwrap();
        let cfg = s.write("weights.toml", &config(&weights));
        let out = run(&["check", cfg.to_str().unwrap()]);
        assert!(!out.status.success(), "{name}: accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        let place = format!("{}:7:", cfg.display());
        assert!(err.contains(&place), "{name}: no `{place}` in: {err}");
        assert!(err.contains("nodes.inf.params.weights"), "{name}: {err}");
        assert!(
            err.contains(&format!("{name}.safetensors")),
            "{name}: {err}"
        );
        assert!(err.contains(says), "{name}: no `{says}` in: {err}");
        refused(&s, &config(&weights), 7, says);
    }
    // The same file with the good weights is accepted: the check is of the file, not the config.
    let weights = s.dir.join("good.safetensors");
    std::fs::write(&weights, &good).unwrap();
    let cfg = s.write("weights.toml", &config(&weights));
    let out = run(&["check", cfg.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
