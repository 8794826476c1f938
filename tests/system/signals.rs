//! Only SIGINT and SIGTERM stop: SIGCONT (a freeze and resume, `fg`) leaves nodes and the
//! launcher running; a frozen node is shown `unresponsive`, reported, and restarted by its
//! watchdog when it has one.

use rustix::process::{kill_process, Pid, Signal};

use crate::harness::*;

fn signal(pid: u64, signal: Signal) {
    kill_process(Pid::from_raw(pid as i32).unwrap(), signal).unwrap();
}

/// The state letter of `/proc/PID/stat` (`T`: stopped).
fn process_state(pid: u64) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(") ")?.1.chars().next()
}

fn status_after_resume(name: &str) -> serde_json::Value {
    wait_for("the resumed launcher to answer", || status(name))
}

fn samples_in(st: &serde_json::Value, n: &str) -> u64 {
    node(st, n).unwrap()["samples_in"].as_u64().unwrap()
}

#[test]
fn sigcont_leaves_nodes_and_the_launcher_running_and_a_frozen_node_is_shown_unresponsive() {
    let s = Scratch::new("sig");
    let cfg = s.write("p.toml", &pipeline_config(10.0, 500));
    let mut l = Launch::start(&cfg, &s.name, &["--json"]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let (sensor, acc) = (pid_of(&st, "sensor"), pid_of(&st, "accumulator"));

    // SIGCONT, as every resume sends it, to a node and to the launcher: nobody stops.
    for _ in 0..3 {
        signal(acc, Signal::CONT);
        signal(sensor, Signal::CONT);
        signal(l.pid() as u64, Signal::CONT);
    }
    let counted = samples_in(
        &status(&s.name).expect("the launcher answers"),
        "accumulator",
    );
    let st = wait_for(
        "the accumulator's counters to move on after SIGCONT",
        || status(&s.name).filter(|st| samples_in(st, "accumulator") > counted),
    );
    assert!(l.running(), "the launcher stopped on SIGCONT");
    for (n, pid) in [("sensor", sensor), ("accumulator", acc)] {
        let v = node(&st, n).unwrap();
        assert_eq!(v["state"], "running", "{v}");
        assert_eq!(pid_of(&st, n), pid, "{n} was restarted");
        assert_eq!(v["restarts"], 0, "{v}");
    }

    // Ctrl-Z (SIGTSTP) suspends the launcher as in any program, and `fg` (SIGCONT) resumes it.
    let launcher = l.pid() as u64;
    signal(launcher, Signal::TSTP);
    wait_for("the launcher to be suspended by SIGTSTP", || {
        process_state(launcher).filter(|c| *c == 'T')
    });
    signal(launcher, Signal::CONT);
    status_after_resume(&s.name);
    assert!(l.running(), "the launcher stopped on SIGTSTP and SIGCONT");

    // Frozen: shown unresponsive with rates 0 and the age of its last counters.
    signal(acc, Signal::STOP);
    let st = wait_for("the frozen accumulator to be shown unresponsive", || {
        status(&s.name).filter(|st| node(st, "accumulator").unwrap()["state"] == "unresponsive")
    });
    let a = node(&st, "accumulator").unwrap();
    assert_eq!(a["in_rate_hz"], 0.0, "{a}");
    assert!(a["stats_age_s"].as_f64().unwrap() >= 3.0, "{a}");
    assert_eq!(pid_of(&st, "accumulator"), acc);
    assert_eq!(node(&st, "sensor").unwrap()["state"], "running");

    // Resumed: running again, and the time it was silent is kept.
    signal(acc, Signal::CONT);
    let st = wait_for("the resumed accumulator to run again", || {
        status(&s.name).filter(|st| node(st, "accumulator").unwrap()["state"] == "running")
    });
    let silent = node(&st, "accumulator").unwrap()["unresponsive_s"]
        .as_f64()
        .unwrap();
    assert!(silent >= 3.0, "{st}");
    assert_eq!(pid_of(&st, "accumulator"), acc);

    // The report at stop says it too.
    run_ok(&["stop", "--name", &s.name]);
    let out = l.wait_exit();
    assert!(out.status.success(), "{out:?}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON report");
    let a = node(&report, "accumulator").unwrap();
    assert!(a["unresponsive_s"].as_f64().unwrap() >= silent, "{a}");
    assert_eq!(node(&report, "sensor").unwrap()["unresponsive_s"], 0.0);
}

#[test]
fn a_watchdog_restarts_a_node_that_stays_frozen() {
    let s = Scratch::new("dog");
    let cfg = pipeline_config(10.0, 500).replace(
        "restart = { policy = \"on-failure\", max = 20, window_s = 60, backoff_ms = 100 }\n[nodes.accumulator.params]",
        "restart = { policy = \"on-failure\", max = 20, window_s = 60, backoff_ms = 100, unresponsive_s = 3 }\n[nodes.accumulator.params]",
    );
    assert!(
        cfg.contains("unresponsive_s = 3"),
        "the config changed shape"
    );
    let cfg = s.write("p.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let (sensor, acc) = (pid_of(&st, "sensor"), pid_of(&st, "accumulator"));
    wait_for("the accumulator's first counters", || {
        status(&s.name).filter(|st| node(st, "accumulator").unwrap()["has_stats"] == true)
    });
    signal(acc, Signal::STOP);
    let st = wait_for("the watchdog to restart the frozen accumulator", || {
        status(&s.name).filter(|st| {
            let a = node(st, "accumulator").unwrap();
            a["state"] == "running" && a["pid"].as_u64().is_some_and(|p| p != acc && p != 0)
        })
    });
    assert_eq!(node(&st, "accumulator").unwrap()["restarts"], 1);
    assert_eq!(pid_of(&st, "sensor"), sensor, "the sensor was touched");
    assert!(!alive(acc), "the frozen process is still there");
}
