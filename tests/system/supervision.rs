//! Crashed nodes come back per policy; the others are never touched.

use std::time::{Duration, Instant};

use crate::harness::*;

#[test]
fn a_killed_middle_node_comes_back_alone_upstream_has_no_gap_and_downstream_resumes() {
    let s = Scratch::new("kill");
    // 50 batches/s: the probe's 32-sample buffer covers 640 ms of its own scheduling delays.
    let cfg = s.write("p.toml", &pipeline_config(20.0, 500));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let before = l.wait_running(&["sensor", "accumulator"]);
    let sensor_pid = pid_of(&before, "sensor");
    let victim = pid_of(&before, "accumulator");

    let upstream = Stream::start(&s.name, "dvs/events");
    let first = upstream.next()["seq"].as_u64().unwrap();

    let killed_at = Instant::now();
    rustix::process::kill_process(
        rustix::process::Pid::from_raw(victim as i32).unwrap(),
        rustix::process::Signal::KILL,
    )
    .unwrap();
    let after = wait_for("the accumulator to run again", || {
        status(&s.name).filter(|st| {
            let n = node(st, "accumulator").unwrap();
            n["state"] == "running" && n["pid"].as_u64().is_some_and(|p| p != victim && p != 0)
        })
    });
    // How fast it is back is measured by `cargo bench --bench pipeline`, not asserted here.
    eprintln!(
        "accumulator back in {:?} (status polling: an upper bound)",
        killed_at.elapsed()
    );
    assert_eq!(
        pid_of(&after, "sensor"),
        sensor_pid,
        "the sensor was touched"
    );
    assert_eq!(node(&after, "accumulator").unwrap()["restarts"], 1);

    // Downstream resumes: the new accumulator publishes CNN inputs.
    let resumed = probe(&s.name, "cnn/input", 2);
    assert_eq!(resumed.len(), 2);

    // Upstream never stopped: every seq from before the kill until well after it (at least
    // 1.5 s of 50 Hz batches, however slowly the probe reads), no gap.
    let mut seqs = vec![first];
    while killed_at.elapsed() < Duration::from_millis(1500) || seqs.len() < 75 {
        seqs.push(upstream.next()["seq"].as_u64().unwrap());
    }
    let gaps: Vec<_> = seqs.windows(2).filter(|w| w[1] != w[0] + 1).collect();
    assert!(gaps.is_empty(), "gaps in the sensor's seq: {gaps:?}");
    drop(upstream);
}

#[test]
fn a_node_that_keeps_crashing_is_given_up_while_the_others_keep_running() {
    let s = Scratch::new("crash");
    let cfg = format!(
        "{}\n[nodes.flaky]\ncommand = [\"sh\", \"-c\", \"exit 3\"]\nrestart = {{ policy = \"on-failure\", max = 2, window_s = 60, backoff_ms = 20 }}\n",
        pipeline_config(5.0, 1000)
    );
    let cfg = s.write("p.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let (sensor, acc) = (pid_of(&st, "sensor"), pid_of(&st, "accumulator"));
    let st = wait_for("the flaky node to be given up", || {
        status(&s.name).filter(|st| node(st, "flaky").unwrap()["state"] == "failed")
    });
    assert_eq!(node(&st, "flaky").unwrap()["restarts"], 2);
    assert_eq!(pid_of(&st, "sensor"), sensor);
    assert_eq!(pid_of(&st, "accumulator"), acc);
    assert_eq!(
        probe(&s.name, "cnn/input", 1).len(),
        1,
        "the pipeline still flows"
    );
}

#[test]
fn a_dead_upstream_is_reported_stale_and_its_consumer_keeps_running() {
    let s = Scratch::new("stale");
    let cfg = pipeline_config(2.0, 1000).replacen(
        "restart = { policy = \"on-failure\", max = 20, window_s = 60, backoff_ms = 100 }",
        "restart = { policy = \"never\" }",
        1,
    );
    let cfg = s.write("p.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let acc = pid_of(&st, "accumulator");
    rustix::process::kill_process(
        rustix::process::Pid::from_raw(pid_of(&st, "sensor") as i32).unwrap(),
        rustix::process::Signal::KILL,
    )
    .unwrap();
    let st = wait_for("the accumulator to report its input stale", || {
        status(&s.name).filter(|st| {
            let a = node(st, "accumulator").unwrap();
            a["stale"].as_u64().is_some_and(|n| n > 0)
        })
    });
    assert_eq!(node(&st, "sensor").unwrap()["state"], "exited");
    assert_eq!(pid_of(&st, "accumulator"), acc);
    assert_eq!(node(&st, "accumulator").unwrap()["state"], "running");
}
