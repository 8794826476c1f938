//! The commands as a hostile new user meets them: probes of what is not there, configs that
//! `check` must refuse as `launch` would, two instances that must not drive each other's robot.

use std::process::Output;

use crate::harness::*;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A running pipeline (synthetic sensor and accumulator, no CNN) of `s`, light on the CPU: the
/// chase tests beside it need the machine.
fn pipeline(s: &Scratch) -> Launch {
    let cfg = s.write(
        "p.toml",
        &pipeline_config(20.0, 1000).replace("event_rate_hz = 100000.0", "event_rate_hz = 5000.0"),
    );
    let mut launch = Launch::start(&cfg, &s.name, &[]);
    launch.wait_running(&["sensor", "accumulator"]);
    // The accumulator's output service is there once it runs; wait for it to be listed.
    wait_for("cnn/input listed", || {
        let out = run(&["probe", "--json", "--name", &s.name]);
        String::from_utf8_lossy(&out.stdout)
            .contains("cnn/input")
            .then_some(())
    });
    launch
}

#[test]
fn a_probe_of_an_unknown_topic_fails_at_once_listing_the_instances_services() {
    let s = Scratch::new("prbu");
    let _launch = pipeline(&s);
    // With a long --wait: the error must not come from waiting it out.
    let out = run(&["probe", "no/such-topic", "--wait", "300", "--name", &s.name]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("`no/such-topic` is neither"), "{err}");
    assert!(
        err.contains("dvs/events") && err.contains("cnn/input"),
        "{err}"
    );
}

#[test]
fn a_probe_of_a_silent_known_topic_says_once_what_it_waits_for_and_for_whom() {
    let s = Scratch::new("prbs");
    let _launch = pipeline(&s);
    // No inferencer here: cnn/output never appears. The probe says so, then gives up at --wait.
    let out = run(&["probe", "cnn/output", "--wait", "1", "--name", &s.name]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    let note = format!("probe: waiting for `cnn/output` of instance `{}`", s.name);
    assert_eq!(err.matches(&note).count(), 1, "{err}");
    assert!(err.contains("inferencer or oracle stage"), "{err}");
    // The synthetic sensor opens no APS output: a known topic without its service.
    let out = run(&[
        "probe",
        "aps/frames",
        "--duration",
        "1",
        "--wait",
        "1",
        "--name",
        &s.name,
    ]);
    let err = stderr(&out);
    assert_eq!(
        err.matches("probe: waiting for `aps/frames`").count(),
        1,
        "{err}"
    );
    assert!(err.contains("node `sensor` (sensor stage)"), "{err}");
}

#[test]
fn a_probe_of_an_instance_without_services_exits_1() {
    let s = Scratch::new("prbn");
    for args in [
        vec!["probe", "--name", &s.name],
        vec!["probe", "--json", "--name", &s.name],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(
            err.contains("has no services") && err.contains("not running"),
            "{err}"
        );
    }
    // A known topic of a stopped instance: said once, then given up at --wait.
    let out = run(&["probe", "dvs/events", "--wait", "0.5", "--name", &s.name]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert_eq!(
        err.matches("the instance is not running").count(),
        1,
        "{err}"
    );
    assert!(err.contains("the sensor stage"), "{err}");
    assert!(instance_files(&s.name).is_empty(), "the probe left files");
}

/// `check` and `launch` both refuse `text` (as `file`), naming `line` and `key`, and the
/// launch leaves nothing behind.
fn check_and_launch_refuse(s: &Scratch, text: &str, file: &str, line: usize, key: &str) {
    let cfg = s.write("c.toml", text);
    for verb in ["check", "launch"] {
        let out = predator()
            .args([verb, cfg.to_str().unwrap(), "--name", &s.name])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{verb} accepted:\n{text}");
        let err = stderr(&out);
        let place = format!("{}:{line}:", s.dir.join(file).display());
        assert!(
            err.contains(&place) && err.contains(key),
            "{verb}: no {place} {key} in {err}"
        );
        assert_eq!(err.lines().count(), 1, "{verb}: one line: {err}");
    }
    assert!(instance_files(&s.name).is_empty(), "something started");
}

#[test]
fn check_refuses_what_launch_would_refuse() {
    let s = Scratch::new("chk");
    s.write(
        "iox.toml",
        "[global.node]\ncleanup-dead-nodes-on-creation = 1\n",
    );
    let sensor = "[nodes.s]\nstage = \"sensor\"\nparams = { source = \"synthetic\" }\n";
    check_and_launch_refuse(
        &s,
        &format!("name = \"x\"\niceoryx2_config = \"iox.toml\"\n{sensor}"),
        "iox.toml",
        2,
        "global.node.cleanup-dead-nodes-on-creation",
    );
    s.write(
        "ro.toml",
        "[global]\nroot-path = \"/proc/predator-not-here/\"\n",
    );
    check_and_launch_refuse(
        &s,
        &format!("name = \"x\"\niceoryx2_config = \"ro.toml\"\n{sensor}"),
        "ro.toml",
        2,
        "global.root-path",
    );
    s.write("notes.aedat", "these are notes, not events\n");
    std::fs::create_dir_all(s.dir.join("rec.aedat")).unwrap();
    for (path, says) in [("notes.aedat", "AEDAT"), ("rec.aedat", "is a directory")] {
        let text = format!(
            "name = \"x\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\nsource = \"aedat\"\npath = \"{path}\"\n"
        );
        check_and_launch_refuse(&s, &text, "c.toml", 6, "nodes.s.params.path");
        let out = run(&["check", s.dir.join("c.toml").to_str().unwrap()]);
        assert!(stderr(&out).contains(says), "{}", stderr(&out));
    }
    check_and_launch_refuse(
        &s,
        "name = \"x\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s]\nstage = \"accumulator\"\n",
        "c.toml",
        4,
        "nodes.s",
    );
    check_and_launch_refuse(
        &s,
        "name = \"x\"\n[nodes.s]\nstage = \"sensor\"\n[nodes.s.params]\nsource = \"synthetic\"\nwidth = 100000\n",
        "c.toml",
        6,
        "nodes.s.params.width",
    );
}

/// `predator launch CONFIG --name NAME` run to its end (killed, and the test failed, if it
/// does not end within [`PATIENCE`]), its stdout and stderr captured.
fn launch_to_its_end(config: &std::path::Path, name: &str) -> Output {
    let mut child = predator()
        .arg("launch")
        .arg(config)
        .args(["--name", name])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + PATIENCE;
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("launch {name} did not end");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// A config with one controller on DDS `domain` (loopback only) publishing `topic`.
fn controller_config(domain: u16, topic: &str, extra: &str) -> String {
    format!(
        "name = \"unused\"\nros_domain_id = {domain}\n{extra}\n[nodes.controller]\nstage = \"controller\"\n\
         [nodes.controller.params.ros2]\nloopback_only = true\ncmd_vel_topic = \"{topic}\"\n"
    )
}

#[test]
fn a_second_instance_whose_controller_shares_a_domain_and_cmd_vel_is_refused_unless_shared() {
    let a = Scratch::new("rosa");
    let b = Scratch::new("rosb");
    let c = Scratch::new("rosc");
    // 230..=232: no other test or bench uses them; the topic is this process's own.
    let domain = 230 + (std::process::id() % 3) as u16;
    let topic = format!("/t{}/cmd_vel", std::process::id());
    let cfg_a = a.write("a.toml", &controller_config(domain, &topic, ""));
    let mut la = Launch::start(&cfg_a, &a.name, &[]);
    la.wait_running(&["controller"]);

    let cfg_b = b.write("b.toml", &controller_config(domain, &topic, ""));
    // `check` passes the file (nothing is wrong with it) and says what a launch now would meet.
    let out = run_ok(&["check", cfg_b.to_str().unwrap(), "--name", &b.name]);
    let note = stderr(&out);
    assert!(
        note.contains("would be refused") && note.contains(&format!("`{}`", a.name)),
        "{note}"
    );
    let out = launch_to_its_end(&cfg_b, &b.name);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr(&out);
    for part in [
        format!("`{}`", a.name),
        format!("`{}`", b.name),
        format!("domain {domain}"),
        topic.clone(),
        "share_ros_domain".into(),
    ] {
        assert!(err.contains(&part), "no {part} in {err}");
    }
    assert!(
        instance_files(&b.name).is_empty(),
        "the refused launch left files"
    );
    assert!(status(&b.name).is_none(), "the refused instance answers");

    let cfg_c = c.write(
        "c.toml",
        &controller_config(domain, &topic, "share_ros_domain = true"),
    );
    let mut lc = Launch::start(&cfg_c, &c.name, &[]);
    lc.wait_running(&["controller"]);
    assert!(la.running());
}

#[test]
fn a_node_that_exited_before_the_stop_is_not_reported_as_running() {
    let s = Scratch::new("exrep");
    // The node exits; a child it leaves behind waits until it is a zombie (exited, not yet
    // reaped by the launcher) and then stops the launcher, which reports at once.
    let script = "L=$PPID; P=$$; ( while s=$(cut -d' ' -f3 /proc/$P/stat 2>/dev/null) \
                  && [ \"$s\" != Z ]; do :; done; kill -TERM $L ) & exit 0";
    let cfg = s.write(
        "e.toml",
        &format!(
            "name = \"unused\"\n[nodes.quitter]\ncommand = [\"sh\", \"-c\", {script:?}]\n\
             restart = {{ policy = \"never\" }}\n[nodes.stays]\ncommand = [\"sleep\", \"600\"]\n"
        ),
    );
    let out = Launch::start(&cfg, &s.name, &["--json"]).wait_exit();
    let report: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)));
    let quitter = node(&report, "quitter").unwrap();
    assert_eq!(quitter["state"], "exited", "{report}");
    assert_eq!(quitter["pid"], 0, "{report}");
}

#[test]
fn frames_with_max_0_writes_nothing() {
    let s = Scratch::new("fmax");
    let rec = s.dir.join("scene.aedat");
    run_ok(&[
        "recording",
        "synth",
        rec.to_str().unwrap(),
        "--seconds",
        "1",
    ]);
    let out_dir = s.dir.join("frames");
    let out = run_ok(&[
        "frames",
        rec.to_str().unwrap(),
        "--json",
        "--max",
        "0",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let written = std::fs::read_dir(&out_dir).map_or(0, |d| d.count());
    assert_eq!(written, 0, "files in {}", out_dir.display());
    // And --max 1 writes one, so the flag is what stops it.
    let out = run_ok(&["frames", rec.to_str().unwrap(), "--json", "--max", "1"]);
    assert_eq!(json_lines(&out.stdout).len(), 1);
}
