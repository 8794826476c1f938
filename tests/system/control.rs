//! Live control from another terminal: status, restart, stop, and a clean end.

use crate::harness::*;

#[test]
fn restart_changes_that_nodes_pid_only_and_applies_its_new_params() {
    let s = Scratch::new("rst");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let before = l.wait_running(&["sensor", "accumulator"]);
    assert_eq!(probe(&s.name, "cnn/input", 1)[0]["event_count"], 1001);

    // Change a parameter in the file, then restart only that node.
    s.write("p.toml", &pipeline_config(1.0, 3000));
    run_ok(&["restart", "accumulator", "--name", &s.name]);
    let after = status(&s.name).unwrap();
    assert_ne!(
        pid_of(&after, "accumulator"),
        pid_of(&before, "accumulator")
    );
    assert_ne!(pid_of(&after, "accumulator"), 0);
    assert_eq!(pid_of(&after, "sensor"), pid_of(&before, "sensor"));
    wait_for("CNN inputs with the new parameter", || {
        (probe(&s.name, "cnn/input", 1)[0]["event_count"] == 3001).then_some(())
    });

    let out = run(&["restart", "nosuchnode", "--name", &s.name]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nosuchnode"));
}

#[test]
fn stop_leaves_no_process_and_no_iceoryx2_file_of_the_instance() {
    let s = Scratch::new("stop");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    assert!(
        !instance_files(&s.name).is_empty(),
        "a running instance has files"
    );
    let pids = [
        pid_of(&st, "sensor"),
        pid_of(&st, "accumulator"),
        l.pid() as u64,
    ];
    run_ok(&["stop", "--name", &s.name]);
    let out = l.wait_exit();
    assert!(out.status.success());
    for pid in pids {
        assert!(!alive(pid), "process {pid} is still alive");
    }
    assert_eq!(instance_files(&s.name), Vec::<std::path::PathBuf>::new());
    assert!(status(&s.name).is_none());
}

#[test]
fn duration_stops_cleanly_with_a_report() {
    let s = Scratch::new("dur");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &["--duration", "3", "--json"]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let pids = [pid_of(&st, "sensor"), pid_of(&st, "accumulator")];
    let out = l.wait_exit();
    assert!(out.status.success());
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["instance"], s.name.as_str());
    let acc = node(&report, "accumulator").unwrap();
    assert!(acc["samples_out"].as_u64().unwrap() > 0, "{report}");
    for pid in pids {
        assert!(!alive(pid), "process {pid} is still alive");
    }
    assert_eq!(instance_files(&s.name), Vec::<std::path::PathBuf>::new());
}

#[test]
fn control_commands_without_a_launcher_say_so() {
    let s = Scratch::new("none");
    for cmd in ["status", "stop"] {
        let out = run(&[cmd, "--name", &s.name]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("no launcher is running"), "{cmd}: {err}");
    }
}

#[test]
fn ctrl_c_on_the_launcher_stops_everything_cleanly() {
    let s = Scratch::new("sigint");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let pids = [pid_of(&st, "sensor"), pid_of(&st, "accumulator")];
    let launcher = rustix::process::Pid::from_raw(l.pid() as i32).unwrap();
    rustix::process::kill_process(launcher, rustix::process::Signal::INT).unwrap();
    let out = l.wait_exit();
    assert!(out.status.success(), "{:?}", out.status);
    for pid in pids {
        assert!(!alive(pid), "process {pid} is still alive");
    }
    assert_eq!(instance_files(&s.name), Vec::<std::path::PathBuf>::new());
}

#[test]
fn a_killed_launcher_takes_its_nodes_along_and_the_next_launch_cleans_up() {
    let s = Scratch::new("orphan");
    let cfg = s.write("p.toml", &pipeline_config(1.0, 1000));
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator"]);
    let pids = [pid_of(&st, "sensor"), pid_of(&st, "accumulator")];
    let launcher = rustix::process::Pid::from_raw(l.pid() as i32).unwrap();
    rustix::process::kill_process(launcher, rustix::process::Signal::KILL).unwrap();
    let _ = l.wait_exit();
    // The nodes get SIGTERM when their launcher dies, and exit cleanly.
    wait_for("the orphaned nodes to exit", || {
        pids.iter().all(|p| !alive(*p)).then_some(())
    });
    // The launcher's own records are stale now; a new launch of the same instance removes them.
    let mut again = Launch::start(&cfg, &s.name, &["--duration", "2"]);
    again.wait_running(&["sensor", "accumulator"]);
    assert!(again.wait_exit().status.success());
    assert_eq!(instance_files(&s.name), Vec::<std::path::PathBuf>::new());
}

#[test]
fn a_node_that_ignores_sigterm_is_killed_after_the_stop_timeout() {
    let s = Scratch::new("stubborn");
    let cfg = format!(
        "{}\n[nodes.stubborn]\ncommand = [\"sh\", \"-c\", \"trap '' TERM; while true; do sleep 0.1; done\"]\n",
        pipeline_config(5.0, 1000).replace("stop_timeout_ms = 5000", "stop_timeout_ms = 500")
    );
    let cfg = s.write("p.toml", &cfg);
    let mut l = Launch::start(&cfg, &s.name, &[]);
    let st = l.wait_running(&["sensor", "accumulator", "stubborn"]);
    let stubborn = pid_of(&st, "stubborn");
    run_ok(&["stop", "--name", &s.name]);
    assert!(l.wait_exit().status.success());
    assert!(!alive(stubborn), "the stubborn node survived");
    assert_eq!(instance_files(&s.name), Vec::<std::path::PathBuf>::new());
}
