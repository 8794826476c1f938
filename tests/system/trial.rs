//! `predator record`: a running instance recorded into MCAP, read back by the PyPI `mcap` and
//! `mcap-ros2-support` packages (readers independent of predator's).

use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

use serde_json::Value;

use crate::harness::*;

const PACKAGES: &str = "mcap mcap-ros2-support";

fn reader() -> Option<PathBuf> {
    peer_python("import mcap, mcap_ros2.decoder", PACKAGES)
}

/// `tests/py/read_trial.py FILE [--killed --counts]`: what the independent reader found, or its
/// error. A killed file is only counted (decoding a growing file could take longer than it
/// grows).
fn try_read_trial(python: &Path, file: &Path, killed: bool) -> Result<Value, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/py/read_trial.py");
    let mut c = std::process::Command::new(python);
    c.arg(script).arg(file);
    if killed {
        c.args(["--killed", "--counts"]);
    }
    let out = c.output().unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())
}

fn read_trial(python: &Path, file: &Path, killed: bool) -> Value {
    try_read_trial(python, file, killed).unwrap_or_else(|e| panic!("read_trial.py: {e}"))
}

fn started(s: &Scratch) -> Launch {
    let cfg = s.write("p.toml", &pipeline_config(1.0, 2000));
    let mut launch = Launch::start(&cfg, &s.name, &[]);
    launch.wait_running(&["sensor", "accumulator"]);
    // The pipeline publishes before the recorder starts.
    probe(&s.name, "cnn/input", 1);
    launch
}

fn record(s: &Scratch, file: &Path, extra: &[&str]) -> Output {
    let out = predator()
        .args(["record", "--json", "--name", &s.name, "--out"])
        .arg(file)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "predator record: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn channel<'a>(summary: &'a Value, topic: &str) -> &'a Value {
    summary["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == topic)
        .unwrap_or_else(|| panic!("no channel {topic} in {summary}"))
}

#[test]
fn a_recording_reads_back_in_the_mcap_readers_with_every_message_schema_and_cnn_input() {
    let Some(python) = reader() else { return };
    let s = Scratch::new("rec");
    let _launch = started(&s);
    let file = s.dir.join("trial.mcap");
    // A probe beside the recorder sees what was published.
    let published = Stream::start(&s.name, "cnn/input");
    let out = record(&s, &file, &["--duration", "3"]);
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["ended_by"], "duration");
    let mut probed = Vec::new();
    while let Ok(line) = published.lines.try_recv() {
        probed.push(line);
    }
    drop(published);

    let read = read_trial(&python, &file, false);
    let channels = read["channels"].as_object().unwrap();
    // Every channel the recorder counted, with as many messages, in the reader and in the
    // summary section.
    for c in summary["channels"].as_array().unwrap() {
        let topic = c["topic"].as_str().unwrap();
        let count = c["messages"].as_u64().unwrap();
        let got = channels
            .get(topic)
            .map_or(0, |r| r["count"].as_u64().unwrap());
        assert_eq!(got, count, "{topic}");
        let stats = read["statistics"]["channel_message_counts"][topic].as_u64();
        assert_eq!(stats.unwrap_or(0), count, "{topic}: statistics");
    }
    for topic in ["dvs/events", "cnn/input", "runtime/stats"] {
        assert!(
            channel(&summary, topic)["messages"].as_u64().unwrap() > 0,
            "{topic}"
        );
        let r = &channels[topic];
        assert_eq!(r["schema_encoding"], "jsonschema", "{topic}");
        assert_eq!(r["message_encoding"], "json", "{topic}");
    }
    assert_eq!(channels["cnn/input"]["schema"], "predator::v1::CnnInput");
    assert_eq!(channels["dvs/events"]["schema"], "predator::v1::DvsEvent");
    let image = &channels["cnn/input/image"];
    assert_eq!(image["schema"], "sensor_msgs/msg/Image");
    assert_eq!(image["schema_encoding"], "ros2msg");
    assert_eq!(image["message_encoding"], "cdr");
    assert_eq!(image["count"], channels["cnn/input"]["count"]);

    // Drops are what the publisher sent and the file lacks: one publisher of cnn/input, so its
    // seqs from the first to the last are the messages and the drops.
    let seqs: Vec<u64> = channels["cnn/input"]["seqs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let (first, last) = (seqs[0], *seqs.last().unwrap());
    let c = channel(&summary, "cnn/input");
    assert_eq!(
        last - first + 1,
        c["messages"].as_u64().unwrap() + c["drops"].as_u64().unwrap(),
        "seqs {first}..={last}"
    );

    // The CNN inputs, decoded from the CDR images, are the published values: those of the JSON
    // channel, and those the probe printed, sample by sample.
    let images: Vec<&Value> = read["images"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|i| i["topic"] == "cnn/input/image")
        .collect();
    assert!(!images.is_empty());
    let as_f32 = |v: &Value| -> Vec<f32> {
        v.as_array()
            .unwrap()
            .iter()
            .flat_map(|x| match x {
                Value::Array(row) => row.iter().map(|y| y.as_f64().unwrap() as f32).collect(),
                y => vec![y.as_f64().unwrap() as f32],
            })
            .collect()
    };
    let json_inputs = read["cnn_json"].as_array().unwrap();
    let mut matched_probe = 0;
    for image in &images {
        assert_eq!(
            (image["width"].as_u64(), image["encoding"].as_str()),
            (Some(36), Some("32FC1"))
        );
        assert_eq!(image["stamp_ns"], image["publish_time"]);
        let seq = image["seq"].as_u64().unwrap();
        let values = as_f32(&image["values"]);
        assert_eq!(values.len(), 36 * 36);
        let json = json_inputs.iter().find(|j| j["seq"] == seq).unwrap();
        assert_eq!(values, as_f32(&json["values"]), "seq {seq}: image and JSON");
        if let Some(p) = probed.iter().find(|p| p["seq"] == seq) {
            assert_eq!(values, as_f32(&p["values"]), "seq {seq}: image and probe");
            matched_probe += 1;
        }
    }
    assert!(matched_probe > 0, "no CNN input both probed and recorded");
    // The launcher's nodes and config are channels too.
    let nodes = channels["launcher/nodes"]["last"]["nodes"]
        .as_array()
        .unwrap();
    for n in ["sensor", "accumulator"] {
        let node = nodes.iter().find(|v| v["node"] == n).unwrap();
        assert_eq!(node["state"], "running", "{n}");
    }
    let config = channels["launcher/config"]["last"]["text"]
        .as_str()
        .unwrap();
    assert!(config.contains("[nodes.accumulator]"), "{config}");
    // The launch config is attached, and the metadata names the instance.
    assert_eq!(read["attachments"], serde_json::json!(["p.toml"]));
    assert_eq!(read["metadata"]["predator"]["instance"], s.name.as_str());

    // `recording info` reads the trial.
    let info = run_ok(&["recording", "info", file.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["format"], "mcap");
    assert_eq!(info["messages"], summary["messages"]);
    assert!(info["truncated"].is_null());
}

#[test]
fn a_recorder_killed_mid_run_leaves_a_file_the_reader_reads_up_to_its_last_chunk() {
    let Some(python) = reader() else { return };
    let s = Scratch::new("kill");
    let _launch = started(&s);
    let file = s.dir.join("killed.mcap");
    let mut recorder = predator()
        .args(["record", "--name", &s.name, "--out"])
        .arg(&file)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Chunks close every second: wait until a few are in the file.
    wait_for("the recorder to close a few chunks", || {
        let read = try_read_trial(&python, &file, true).ok()?;
        let n = read["channels"]["cnn/input"]["count"].as_u64().unwrap_or(0);
        (n >= 60).then_some(())
    });
    recorder.kill().unwrap();
    recorder.wait().unwrap();
    let read = read_trial(&python, &file, true);
    assert!(
        read["channels"]["cnn/input"]["count"].as_u64().unwrap() >= 60,
        "{}",
        read["channels"]
    );
    assert!(read["channels"]["dvs/events"]["count"].as_u64().unwrap() > 0);
    assert!(!read["error"].is_null(), "a killed recording has no footer");
    // predator's own reader agrees on what the file holds.
    let info = run_ok(&["recording", "info", file.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_slice(&info.stdout).unwrap();
    assert!(!info["truncated"].is_null());
    let total: u64 = read["channels"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c["count"].as_u64().unwrap())
        .sum();
    assert_eq!(info["messages"].as_u64().unwrap(), total);
}

/// `predator record` in the background, returned once it says it has subscribed.
fn recorder(name: &str, file: &Path, services: &[&str]) -> std::process::Child {
    use std::io::BufRead;
    let mut child = predator()
        .args(["record", "--json", "--name", name, "--out"])
        .arg(file)
        .args(services)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut lines = std::io::BufReader::new(stderr).lines();
    let mut said = Vec::new();
    loop {
        let line = lines
            .next()
            .unwrap_or_else(|| panic!("the recorder ended: {said:?}"))
            .unwrap();
        if line.starts_with("record: recording") {
            break;
        }
        said.push(line);
    }
    // The rest of its log goes on being read, so the recorder never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines.map_while(Result::ok) {});
    child
}

fn digests(read: &Value, topic: &str) -> Vec<(u64, String)> {
    let c = &read["channels"][topic];
    let seqs = c["seqs"].as_array().unwrap();
    let digests = c["digests"].as_array().unwrap();
    seqs.iter()
        .zip(digests)
        .map(|(s, d)| (s.as_u64().unwrap(), d.as_str().unwrap().to_string()))
        .collect()
}

#[test]
fn a_replayed_trial_feeds_a_fresh_instances_stage_the_recorded_samples_in_order() {
    let Some(python) = reader() else { return };
    let a = Scratch::new("rpa");
    let trial = a.dir.join("a.mcap");
    {
        let _launch = started(&a);
        record(&a, &trial, &["--duration", "2", "dvs/events"]);
    }
    let recorded = read_trial(&python, &trial, false);
    let original = digests(&recorded, "dvs/events");
    assert!(original.len() > 100, "{} batches", original.len());

    // A fresh instance with the accumulator alone: the replayed events are its input.
    let b = Scratch::new("rpb");
    let cfg = b.write(
        "b.toml",
        "name = \"unused\"\n[nodes.accumulator]\nstage = \"accumulator\"\n\
         [nodes.accumulator.params]\nevents_per_frame = 2000\n",
    );
    let mut launch = Launch::start(&cfg, &b.name, &[]);
    launch.wait_running(&["accumulator"]);
    let seen = b.dir.join("b.mcap");
    let rec = recorder(&b.name, &seen, &["dvs/events", "cnn/input"]);
    let summary = replay(&b.name, &trial, &[]);
    assert_eq!(summary["ended_by"], "end of trial");
    assert_eq!(
        summary["published"]["dvs/events"].as_u64().unwrap(),
        original.len() as u64
    );
    // The accumulator made CNN inputs of the replayed events: wait until it has made its last.
    let pid = rustix::process::Pid::from_child(&rec);
    wait_for("the accumulator's CNN inputs from the replay", || {
        let s = status(&b.name)?;
        let n = node(&s, "accumulator")?;
        (n["samples_out"].as_u64()? > 0 && n["out_rate_hz"].as_f64()? == 0.0).then_some(())
    });
    rustix::process::kill_process(pid, rustix::process::Signal::INT).unwrap();
    let out = rec.wait_with_output().unwrap();
    assert!(out.status.success());
    let replayed = read_trial(&python, &seen, false);
    // Each replayed batch is the recorded one with the same place in the sequence: seq k of the
    // replay is the k-th recorded batch, events and header alike (the stamp is the replay's).
    let got = digests(&replayed, "dvs/events");
    assert!(!got.is_empty());
    for (seq, digest) in &got {
        assert_eq!(digest, &original[*seq as usize].1, "batch {seq}");
    }
    let inputs = replayed["channels"]["cnn/input"]["count"]
        .as_u64()
        .unwrap_or(0);
    assert!(
        inputs > 0,
        "the accumulator published nothing from the replay"
    );
}

/// `(origin_t_us, probabilities)` of every `cnn/output` the reader decoded.
fn cnn_outputs(read: &Value) -> std::collections::BTreeMap<i64, Vec<f64>> {
    read["cnn_outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            let p = o["probabilities"].as_array().unwrap();
            (
                o["origin_t_us"].as_i64().unwrap(),
                p.iter().map(|v| v.as_f64().unwrap()).collect(),
            )
        })
        .collect()
}

/// A simulated chase, recorded with the ROS 2 topics between its controller and its robot;
/// then its recorded ground truth replayed into a fresh instance that runs the oracle alone,
/// whose outputs must be the recorded instance's, input by input.
#[test]
fn a_simulated_chase_is_recorded_with_its_ros_topics_and_its_truth_replays_to_the_same_outputs() {
    let Some(python) = reader() else { return };
    let a = Scratch::new("rosrec");
    let trial = a.dir.join("chase.mcap");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim-oracle.toml");
    {
        let mut launch = Launch::start(
            &config,
            &a.name,
            // A lighter camera for a loaded test machine (the oracle needs only its truth).
            &["--set", "nodes.sensor.params.camera.render_hz=250"],
        );
        launch.wait_running(&["world", "sensor", "oracle", "extractor", "controller"]);
        // The controller is deciding before the recorder starts.
        probe(&a.name, "controller/state", 1);
        let out = record(&a, &trial, &["--duration", "4"]);
        let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
        for (topic, schema) in [
            ("/cmd_vel", "geometry_msgs/msg/Twist"),
            ("/scan", "sensor_msgs/msg/LaserScan"),
            ("/odom", "nav_msgs/msg/Odometry"),
        ] {
            let c = channel(&summary, topic);
            assert_eq!(c["schema"], schema, "{topic}");
            assert_eq!(c["encoding"], "cdr", "{topic}");
            assert!(c["messages"].as_u64().unwrap() > 0, "{topic}: {summary}");
        }
    }
    let read = read_trial(&python, &trial, false);
    let channels = read["channels"].as_object().unwrap();
    for topic in ["/cmd_vel", "/scan", "/odom"] {
        assert_eq!(channels[topic]["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(channels[topic]["message_encoding"], "cdr", "{topic}");
    }
    // Decoded by the independent reader: every Twist is a command the controller reported
    // (its state goes out with each Twist), but for the few at the recording's two edges.
    let commands: Vec<(f32, f32)> = read["commands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (c[0].as_f64().unwrap() as f32, c[1].as_f64().unwrap() as f32))
        .collect();
    let twists = read["ros"]["twists"].as_array().unwrap();
    assert_eq!(
        twists.len() as u64,
        channels["/cmd_vel"]["count"].as_u64().unwrap()
    );
    let unmatched = twists
        .iter()
        .filter(|t| {
            let (x, z) = (t[0].as_f64().unwrap() as f32, t[2].as_f64().unwrap() as f32);
            assert_eq!(t[1].as_f64().unwrap(), 0.0, "a differential command");
            !commands.contains(&(x, z))
        })
        .count();
    assert!(
        unmatched <= 3,
        "{unmatched} of {} Twists were never reported by the controller",
        twists.len()
    );
    assert!(read["ros"]["scan_rays"]
        .as_array()
        .unwrap()
        .iter()
        .all(|n| n.as_u64().unwrap() > 100));
    assert!(read["ros"]["odom_quaternion_norms"]
        .as_array()
        .unwrap()
        .iter()
        .all(|n| (n.as_f64().unwrap() - 1.0).abs() < 1e-6));
    let recorded = cnn_outputs(&read);
    assert!(recorded.len() > 5, "{} oracle outputs", recorded.len());

    // The recorded truth into a fresh oracle: the same outputs for the same inputs.
    let b = Scratch::new("rosrpl");
    let cfg = b.write(
        "b.toml",
        "name = \"unused\"\n[nodes.oracle]\nstage = \"oracle\"\n",
    );
    let mut launch = Launch::start(&cfg, &b.name, &[]);
    launch.wait_running(&["oracle"]);
    let seen = b.dir.join("b.mcap");
    let rec = recorder(&b.name, &seen, &["cnn/output"]);
    let summary = replay(&b.name, &trial, &["--services", "truth/labels"]);
    let truths = summary["published"]["truth/labels"].as_u64().unwrap();
    assert_eq!(truths, channels["truth/labels"]["count"].as_u64().unwrap());
    wait_for("the oracle's outputs from the replay", || {
        let s = status(&b.name)?;
        let n = node(&s, "oracle")?;
        (n["samples_out"].as_u64()? > 0 && n["out_rate_hz"].as_f64()? == 0.0).then_some(())
    });
    let pid = rustix::process::Pid::from_child(&rec);
    rustix::process::kill_process(pid, rustix::process::Signal::INT).unwrap();
    assert!(rec.wait_with_output().unwrap().status.success());
    let replayed = cnn_outputs(&read_trial(&python, &seen, false));
    let both: Vec<i64> = replayed
        .keys()
        .filter(|t| recorded.contains_key(t))
        .copied()
        .collect();
    // The truths replayed are those recorded; the recorded outputs lack the few answered after
    // the recording ended.
    assert!(
        both.len() + 3 >= recorded.len().min(replayed.len()),
        "{} recorded, {} replayed, {} in both",
        recorded.len(),
        replayed.len(),
        both.len()
    );
    eprintln!(
        "oracle outputs: {} recorded, {} replayed, {} compared; {} Twists",
        recorded.len(),
        replayed.len(),
        both.len(),
        twists.len()
    );
    for t in &both {
        assert_eq!(
            recorded[t], replayed[t],
            "the outputs for the truth at {t} µs"
        );
    }
}
