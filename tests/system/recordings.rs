//! Recordings: made, inspected, turned into CNN inputs offline, and replayed through the live
//! stages with the same result.

use std::collections::HashMap;

use crate::harness::*;

pub(crate) fn synth(s: &Scratch, seconds: &str) -> std::path::PathBuf {
    synth_with(s, seconds, "0")
}

pub(crate) fn synth_with(s: &Scratch, seconds: &str, aps_hz: &str) -> std::path::PathBuf {
    let path = s.dir.join("scene.aedat");
    run_ok(&[
        "recording",
        "synth",
        path.to_str().unwrap(),
        "--seconds",
        seconds,
        "--aps-hz",
        aps_hz,
    ]);
    path
}

pub(crate) fn replay_config(path: &std::path::Path) -> String {
    format!(
        r#"
name = "unused"
[nodes.sensor]
stage = "sensor"
restart = {{ policy = "on-failure", max = 3, window_s = 60, backoff_ms = 100 }}
[nodes.sensor.params]
source = "aedat"
path = "{}"
# 50 batches a second: a reader's 32-sample buffer covers 640 ms of its scheduling delays.
max_batch_span_ms = 20.0

[nodes.accumulator]
stage = "accumulator"
"#,
        path.display()
    )
}

#[test]
fn recording_info_counts_what_the_synthetic_recording_holds() {
    let s = Scratch::new("info");
    let path = synth(&s, "2");
    let out = run_ok(&["recording", "info", path.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["events"], 600_000, "{info}");
    assert_eq!(
        (info["width"].as_u64(), info["height"].as_u64()),
        (Some(240), Some(180))
    );
    assert!(
        (info["duration_s"].as_f64().unwrap() - 2.0).abs() < 0.01,
        "{info}"
    );
    assert_eq!(info["rate_hz"].as_array().unwrap().len(), 20);
    assert_eq!(info["skipped"], 0);
    assert_eq!(info["format"], "AEDAT 2.0 (jAER)");
}

#[test]
fn the_live_stage_makes_the_same_cnn_inputs_as_predator_frames() {
    let s = Scratch::new("e2e");
    let path = synth(&s, "3");
    // Offline, with the same code and default parameters.
    let out = run_ok(&["frames", path.to_str().unwrap(), "--json"]);
    let offline: HashMap<i64, serde_json::Value> = json_lines(&out.stdout)
        .into_iter()
        .map(|l| (l["first_t_us"].as_i64().unwrap(), l))
        .collect();
    assert!(offline.len() > 100, "{} offline inputs", offline.len());
    assert!(
        offline.values().all(|l| l["class"].is_u64()),
        "labels beside the recording give classes"
    );

    // Live: the recording replayed in real time through sensor -> accumulator.
    let cfg = s.write("replay.toml", &replay_config(&path));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let live = probe(&s.name, "cnn/input", 30);
    let st = status(&s.name).unwrap();
    assert_eq!(
        node(&st, "accumulator").unwrap()["dropped"],
        0,
        "the accumulator lost batches"
    );
    for input in &live {
        let first = input["first_t_us"].as_i64().unwrap();
        let twin = offline
            .get(&first)
            .unwrap_or_else(|| panic!("no offline input starting at {first} µs"));
        for key in ["last_t_us", "event_count", "filtered_events", "values"] {
            assert_eq!(
                input[key], twin[key],
                "{key} differs for the input starting at {first} µs"
            );
        }
    }
}

#[test]
fn a_replay_ends_its_stream_and_the_sensor_exits_cleanly() {
    let s = Scratch::new("eos");
    let path = synth(&s, "0.5");
    let cfg = s.write("replay.toml", &replay_config(&path));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["accumulator"]);
    let st = wait_for("the sensor to finish the recording", || {
        status(&s.name).filter(|st| node(st, "sensor").unwrap()["state"] == "exited")
    });
    let sensor = node(&st, "sensor").unwrap();
    assert_eq!(
        sensor["restarts"], 0,
        "a finished replay is not a crash: {sensor}"
    );
    assert!(
        sensor["samples_out"].as_u64().unwrap() >= 25,
        "0.5 s in 20 ms batches: {sensor}"
    );
    assert_eq!(node(&st, "accumulator").unwrap()["state"], "running");
}

#[test]
fn the_shipped_replay_config_checks_once_its_recording_exists() {
    let s = Scratch::new("cfgr");
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    let config_dir = s.dir.join("config");
    std::fs::create_dir_all(&config_dir).unwrap();
    let configs = [
        "replay.toml",
        "sim.toml",
        "sim-oracle.toml",
        "sim-aps15.toml",
        "robot.toml",
    ];
    for f in configs.iter().chain(&["iceoryx2.toml"]) {
        std::fs::copy(shipped.join(f), config_dir.join(f)).unwrap();
    }
    // The simulation's configs name the shipped weights beside the config folder.
    std::fs::create_dir_all(s.dir.join("models")).unwrap();
    std::fs::copy(
        shipped.join("../models/pred18.safetensors"),
        s.dir.join("models/pred18.safetensors"),
    )
    .unwrap();
    let replay = config_dir.join("replay.toml");
    let out = run(&["check", replay.to_str().unwrap()]);
    assert!(!out.status.success(), "a missing recording must not check");
    assert!(String::from_utf8_lossy(&out.stderr).contains("nodes.sensor.params.path"));
    std::fs::create_dir_all(s.dir.join("recordings")).unwrap();
    let rec = s.dir.join("recordings/scene.aedat");
    run_ok(&[
        "recording",
        "synth",
        rec.to_str().unwrap(),
        "--seconds",
        "0.2",
    ]);
    for f in configs {
        run_ok(&["check", config_dir.join(f).to_str().unwrap()]);
    }
}

#[test]
fn a_labelled_recording_publishes_its_ground_truth_beside_the_events() {
    let s = Scratch::new("truth");
    let path = synth(&s, "3");
    let labels = std::fs::read_to_string(s.dir.join("scene-targets.txt")).unwrap();
    let lines: std::collections::HashMap<i64, Vec<f64>> = labels
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let cols: Vec<f64> = l.split_whitespace().map(|c| c.parse().unwrap()).collect();
            (cols[1] as i64, cols)
        })
        .collect();
    let cfg = s.write("replay.toml", &replay_config(&path));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let truth = probe(&s.name, "truth/labels", 20);
    for t in &truth {
        let cols = &lines[&t["origin_t_us"].as_i64().unwrap()];
        assert_eq!(t["has_target"], true);
        assert_eq!(t["label_frame"].as_f64().unwrap(), cols[0]);
        assert_eq!(t["x_px"].as_f64().unwrap(), cols[2]);
        assert_eq!(t["y_px"].as_f64().unwrap(), cols[3]);
        assert_eq!(t["width_px"].as_f64().unwrap(), cols[5]);
        assert_eq!(t["valid_for_us"], 50_000);
    }
}

#[test]
fn an_aedat4_recording_from_dv_processing_is_inspected_and_replayed() {
    let Some(python) = peer_python("import dv_processing, numpy", "dv-processing numpy") else {
        return;
    };
    let s = Scratch::new("dv4");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../nodes/sensor/tests/py/write_aedat4.py");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&s.dir)
        .args(["--bench", "200000"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = s.dir.join("bench_LZ4.aedat4");
    let out = run_ok(&["recording", "info", path.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["format"], "AEDAT 4.0 (DV)");
    assert_eq!(info["events"], 200_000, "{info}");
    // The same recording through the live stages; the replay waits for the accumulator and the
    // probe, so the probe cannot miss a short recording.
    let cfg = replay_config(&path).replace("max_batch_span_ms = 20.0", "wait_for_readers = 2");
    let cfg = s.write("replay.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["accumulator"]);
    let batches = probe(&s.name, "dvs/events", 5);
    assert!(
        batches.iter().all(|b| b["width"] == info["width"]),
        "{batches:?}"
    );
}

#[test]
fn aps_frames_of_a_recording_become_the_same_cnn_inputs_live_and_offline() {
    let s = Scratch::new("aps");
    let path = synth_with(&s, "3", "20");
    let out = run_ok(&["frames", path.to_str().unwrap(), "--json"]);
    let offline: HashMap<i64, serde_json::Value> = json_lines(&out.stdout)
        .into_iter()
        .filter(|l| l["origin"] == "aps")
        .map(|l| (l["first_t_us"].as_i64().unwrap(), l))
        .collect();
    assert!(offline.len() >= 50, "{} APS inputs offline", offline.len());

    let cfg = s.write("replay.toml", &replay_config(&path));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    let live: Vec<_> = probe(&s.name, "cnn/input", 40)
        .into_iter()
        .filter(|i| i["origin"] == "aps")
        .collect();
    assert!(
        live.len() >= 3,
        "{} APS inputs among 40 live ones",
        live.len()
    );
    for input in &live {
        let first = input["first_t_us"].as_i64().unwrap();
        let twin = offline
            .get(&first)
            .unwrap_or_else(|| panic!("no offline APS input at {first} µs"));
        assert_eq!(
            input["values"], twin["values"],
            "APS input at {first} µs differs"
        );
        assert_eq!(input["last_t_us"], twin["last_t_us"]);
    }
}

#[test]
fn a_live_dv_stream_flows_through_the_sensor_across_a_server_restart() {
    let Some(python) = peer_python("import dv_processing, numpy", "dv-processing numpy") else {
        return;
    };
    let s = Scratch::new("dvtcp");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../nodes/sensor/tests/py/serve_dv_stream.py");
    let mut server = std::process::Command::new(&python)
        .arg(&script)
        .arg(s.dir.join("served.json"))
        .arg(port.to_string())
        .args(["--rounds", "2", "--events", "20000", "--gap-s", "0.5"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let cfg = format!(
        r#"
name = "unused"
[nodes.sensor]
stage = "sensor"
[nodes.sensor.params]
source = "dv_tcp"
events = "127.0.0.1:{port}"
[nodes.accumulator]
stage = "accumulator"
"#
    );
    let cfg = s.write("live.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["sensor", "accumulator"]);
    // Both rounds come through the same sensor process (it reconnects by itself): each round is
    // 20000 events in 1 ms batches, about 200. (The test server sends a round in one burst, so
    // newest-wins downstream keeps only what the accumulator's buffer holds; a camera sends at
    // its own pace.)
    let st = wait_for("the sensor to publish both rounds", || {
        status(&s.name).filter(|st| {
            node(st, "sensor").unwrap()["samples_out"]
                .as_u64()
                .unwrap_or(0)
                >= 300
        })
    });
    assert_eq!(node(&st, "sensor").unwrap()["restarts"], 0);
    assert!(
        node(&st, "accumulator").unwrap()["samples_in"]
            .as_u64()
            .unwrap()
            > 0
    );
    let _ = server.kill();
    let _ = server.wait();
}

#[test]
fn a_replay_paced_by_the_pipeline_loses_nothing_and_ignores_the_timestamps() {
    let s = Scratch::new("flow");
    let path = synth(&s, "10");
    let out = run_ok(&["frames", path.to_str().unwrap(), "--json"]);
    let offline = json_lines(&out.stdout).len() as u64;
    assert!(offline > 500, "{offline} offline inputs");

    let cfg = s.write(
        "flow.toml",
        &format!(
            r#"
name = "unused"
[nodes.sensor]
stage = "sensor"
[nodes.sensor.params]
source = "aedat"
path = "{}"
pacing = "pipeline"
# Pipeline pacing ignores the timestamps: at this speed, pacing by them would take 10,000 s
# and the test would time out waiting for the end of the recording.
speed = 0.001
max_batch_span_ms = 5.0
[nodes.accumulator]
stage = "accumulator"
"#,
            path.display()
        ),
    );
    let started = std::time::Instant::now();
    let mut l = Launch::start(&cfg, &s.name, &[]);
    l.wait_running(&["accumulator"]);
    wait_for("the sensor to finish the recording", || {
        status(&s.name).filter(|st| node(st, "sensor").unwrap()["state"] == "exited")
    });
    let took = started.elapsed();
    // Every histogram of the recording came out of the live accumulator: nothing was dropped on
    // the way, however fast the replay went.
    let st = wait_for("the accumulator's counters to show every CNN input", || {
        let st = status(&s.name)?;
        let acc = node(&st, "accumulator")?;
        (acc["samples_out"].as_u64()? >= offline).then(|| st.clone())
    });
    let acc = node(&st, "accumulator").unwrap();
    assert_eq!(acc["dropped"], 0, "{acc}");
    assert_eq!(acc["samples_out"], offline, "{acc}");
    eprintln!("10 s of recording replayed through the pipeline in {took:?}");
}

/// `predator sim record` writes PRED18's layout: an AEDAT 2.0 recording that the sensor's own
/// readers take (events and APS frames), with a TargetLabeler file beside it whose labels give
/// every CNN input a class; `predator dataset build` turns it into a dataset.
#[test]
fn a_simulated_recording_reads_back_through_the_sensors_readers_with_its_labels() {
    let s = Scratch::new("simrec");
    let dir = s.dir.join("rec");
    run_ok(&[
        "sim",
        "record",
        "--out",
        dir.to_str().unwrap(),
        "--duration",
        "2",
        "--seed",
        "5",
        "--set",
        "camera.render_hz=500",
    ]);
    let recording = dir.join("sim-seed5.aedat");
    assert!(dir.join("sim-seed5-targets.txt").is_file());
    let info: serde_json::Value = serde_json::from_slice(
        &run_ok(&["recording", "info", recording.to_str().unwrap(), "--json"]).stdout,
    )
    .unwrap();
    assert!(info["events"].as_u64().unwrap() > 1000, "{info}");
    // 15 Hz APS frames over 2 s.
    assert!(info["frames"].as_u64().unwrap() >= 25, "{info}");
    let out = run_ok(&["frames", recording.to_str().unwrap(), "--json"]);
    let inputs = json_lines(&out.stdout);
    assert!(inputs.len() > 10, "{} inputs", inputs.len());
    assert!(
        inputs.iter().all(|i| i["class"].is_u64()),
        "every input is labelled"
    );
    let dataset = s.dir.join("ds");
    run_ok(&[
        "dataset",
        "build",
        recording.to_str().unwrap(),
        "--out",
        dataset.to_str().unwrap(),
    ]);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dataset.join("dataset.json")).unwrap()).unwrap();
    assert!(meta["train"]["total"].as_u64().unwrap() > 0, "{meta}");
    assert!(meta["test"]["total"].as_u64().unwrap() > 0, "{meta}");
}

/// `frames --json --weights W` adds W's 10 probabilities to every input: the inferencer's own
/// numbers for the input printed beside them. `--weights` without a file runs the shipped ones.
#[test]
fn frames_with_weights_gives_each_input_the_cnns_probabilities() {
    let s = Scratch::new("fweights");
    let path = synth(&s, "1");
    let shipped =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/pred18.safetensors");
    let rec = path.to_str().unwrap();
    let frames = |extra: &[&str]| {
        let mut args = vec!["frames", rec, "--json", "--max", "12"];
        args.extend_from_slice(extra);
        json_lines(&run_ok(&args).stdout)
    };
    let given = frames(&["--weights", shipped.to_str().unwrap()]);
    assert_eq!(given.len(), 12);
    let model = predator_inferencer::Model::load(&shipped).unwrap();
    let mut network = predator_inferencer::Inferencer::new(&model);
    for line in &given {
        let values: Vec<f32> = line["values"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|row| row.as_array().unwrap().iter())
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let printed: Vec<f32> = line["probabilities"]
            .as_array()
            .unwrap_or_else(|| panic!("no probabilities: {line}"))
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let mut expected = [0.0f32; 10];
        network.infer(&values, &mut expected).unwrap();
        assert_eq!(printed.len(), 10);
        for (p, e) in printed.iter().zip(expected) {
            assert!((p - e).abs() <= 1e-6, "{printed:?} against {expected:?}");
        }
        let sum: f32 = printed.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "{printed:?}");
    }
    // The same for `--weights` alone, before another flag or last.
    for extra in [
        &["--weights", "--node", "accumulator"][..],
        &["--weights"][..],
    ] {
        let shipped_default = frames(extra);
        let p = |lines: &[serde_json::Value]| -> Vec<serde_json::Value> {
            lines.iter().map(|l| l["probabilities"].clone()).collect()
        };
        assert_eq!(p(&shipped_default), p(&given), "{extra:?}");
    }
    // Without --weights, no network runs.
    assert!(frames(&[]).iter().all(|l| l.get("probabilities").is_none()));
    // A weights file that is not one: the error names it.
    let bad = s.dir.join("not-weights.safetensors");
    std::fs::write(&bad, b"nonsense").unwrap();
    let out = run(&["frames", rec, "--json", "--weights", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not-weights.safetensors"), "{err}");
}
