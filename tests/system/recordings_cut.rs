//! Recordings that are cut short, corrupt in the middle, or whose time jumps: read up to where
//! they can be, reported once with their place, and replayed to a clean end (exit 0, no
//! restart).

use crate::harness::*;
use crate::recordings::{replay_config, synth};

/// An AEDAT 3.1 packet of polarity events at `times` with `overflow`.
fn aedat3_packet(overflow: i32, times: &[i32]) -> Vec<u8> {
    let n = times.len() as i32;
    let mut out = Vec::new();
    out.extend_from_slice(&1i16.to_le_bytes());
    out.extend_from_slice(&1i16.to_le_bytes());
    for field in [8, 4, overflow, n, n, n] {
        out.extend_from_slice(&field.to_le_bytes());
    }
    for (i, &t) in times.iter().enumerate() {
        let (x, y) = (i as u32 % 240, i as u32 % 180);
        out.extend_from_slice(&(x << 17 | y << 2 | 3).to_le_bytes());
        out.extend_from_slice(&t.to_le_bytes());
    }
    out
}

const AEDAT3_HEADER: &[u8] =
    b"#!AER-DAT3.1\r\n#Format: RAW\r\n#Source 1: DAVIS240C\r\n#!END-HEADER\r\n";

/// A replay config that waits for the accumulator and a probe, so the probe sees the end.
fn probed_replay_config(path: &std::path::Path) -> String {
    replay_config(path).replace(
        "max_batch_span_ms = 20.0",
        "max_batch_span_ms = 20.0\nwait_for_readers = 2",
    )
}

/// Replays `config` with a probe on `dvs/events`: waits for the end of the stream on the probe
/// and for the sensor to exit; the sensor's status and the log.
fn replay_to_its_end(s: &Scratch, config: &str) -> (serde_json::Value, String) {
    let cfg = s.write("replay.toml", config);
    let log = s.dir.join("launch.log");
    let mut l = Launch::start_logged(&cfg, &s.name, &log);
    l.wait_running(&["accumulator"]);
    let events = Stream::start(&s.name, "dvs/events");
    loop {
        if events.next()["end_of_stream"] == true {
            break;
        }
    }
    let st = wait_for("the sensor to exit", || {
        status(&s.name).filter(|st| node(st, "sensor").unwrap()["state"] == "exited")
    });
    assert_eq!(node(&st, "accumulator").unwrap()["state"], "running");
    let sensor = node(&st, "sensor").unwrap().clone();
    drop(l);
    (sensor, std::fs::read_to_string(&log).unwrap())
}

#[test]
fn a_recording_cut_inside_a_record_is_read_to_the_cut_and_replayed_to_one_clean_end() {
    let s = Scratch::new("cut");
    let path = synth(&s, "0.5");
    // Cut the body in the middle of an 8-byte record.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    let out = run_ok(&["recording", "info", path.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cut = (bytes.len() - 8) as u64;
    assert_eq!(info["truncated"]["offset"], cut, "{info}");
    assert_eq!(info["truncated"]["missing_bytes"], 3, "{info}");
    assert_eq!(info["skipped"], 1, "the partial record is counted: {info}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("cut short").count(), 1, "warned once: {err}");
    let text = run_ok(&["recording", "info", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains(&format!("truncated   at byte {cut}")),
        "{text}"
    );
    // `frames` reads it to the cut too.
    let frames = run_ok(&["frames", path.to_str().unwrap(), "--json"]);
    assert!(!json_lines(&frames.stdout).is_empty());

    let (sensor, log) = replay_to_its_end(&s, &probed_replay_config(&path));
    assert_eq!(
        sensor["restarts"], 0,
        "the end of a cut file is no crash: {sensor}"
    );
    assert_eq!(log.matches("cut short").count(), 1, "{log}");

    // A missing recording is a config error: file, line and key.
    let missing = s.write("missing.toml", &replay_config(&s.dir.join("nope.aedat")));
    let out = run(&["check", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("missing.toml:") && err.contains("nodes.sensor.params.path"),
        "{err}"
    );
}

#[test]
fn a_recording_corrupt_in_the_middle_is_refused_once_with_its_place_and_its_replay_ends_cleanly() {
    let s = Scratch::new("corrupt");
    let mut bytes = AEDAT3_HEADER.to_vec();
    bytes.extend(aedat3_packet(
        0,
        &(0..200).map(|i| i * 1000).collect::<Vec<_>>(),
    ));
    let bad = bytes.len();
    // A packet header with a negative event size: nothing after it can be framed.
    let mut broken = aedat3_packet(0, &[300_000]);
    broken[4..8].copy_from_slice(&(-8i32).to_le_bytes());
    bytes.extend(broken);
    let path = s.dir.join("corrupt.aedat");
    std::fs::write(&path, &bytes).unwrap();
    let out = run(&["recording", "info", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("corrupt.aedat") && err.contains(&format!("byte {bad}")),
        "{err}"
    );
    // Each level of the chain once: no "X: msg: msg".
    let levels: Vec<&str> = err.trim().split(": ").collect();
    for (i, a) in levels.iter().enumerate() {
        assert!(!levels[i + 1..].contains(a), "{a:?} twice in {err}");
    }

    let (sensor, log) = replay_to_its_end(&s, &probed_replay_config(&path));
    assert_eq!(
        sensor["restarts"], 0,
        "a decode error ends the replay, no crash: {sensor}"
    );
    assert!(
        sensor["samples_out"].as_u64().unwrap() >= 1,
        "the events before it were published: {sensor}"
    );
    let reason = format!("cannot be read past byte {bad}");
    assert_eq!(log.matches(&reason).count(), 1, "{log}");
}

#[test]
fn a_file_whose_time_jumps_far_ahead_is_summarised_in_bounds_and_replayed_without_waiting() {
    let s = Scratch::new("jump");
    let mut bytes = AEDAT3_HEADER.to_vec();
    bytes.extend(aedat3_packet(0, &[10, 20]));
    let second = bytes.len();
    // The overflow field alone moves time 2^62 µs ahead.
    bytes.extend(aedat3_packet(i32::MAX, &[30]));
    let path = s.dir.join("jump.aedat");
    std::fs::write(&path, &bytes).unwrap();
    let out = run_ok(&["recording", "info", path.to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(info["rate_hz"].as_array().unwrap().len() <= 4096, "{info}");
    assert!(
        info["rate_bin_us"].as_i64().unwrap() >= (1 << 62) / 4096,
        "{info}"
    );
    let jumps = &info["time_jumps"];
    assert_eq!(
        (jumps["forward"].as_u64(), jumps["backward"].as_u64()),
        (Some(1), Some(0))
    );
    assert_eq!(jumps["first"][0]["offset"], second as u64, "{info}");
    assert_eq!(jumps["first"][0]["from_t_us"], 20, "{info}");
    let text = run_ok(&["recording", "info", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("time jumps  1 forward"), "{text}");
    assert!(text.contains(&format!("at byte {second:>10}")), "{text}");

    // The replay skips the gap (2^62 µs) instead of sleeping through it, and says so once.
    let (sensor, log) = replay_to_its_end(&s, &probed_replay_config(&path));
    assert_eq!(sensor["restarts"], 0, "{sensor}");
    assert_eq!(log.matches("skipped, not waited out").count(), 1, "{log}");
    assert!(
        log.contains(&format!("in the packet at byte {second}")),
        "{log}"
    );
}
