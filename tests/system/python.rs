//! Stages written in Python with the kit (`bindings/python`) on PyPI's iceoryx2: the example
//! inferencer drives the Rust stages whichever process opens the services first, its rates show
//! in `status`, and the example probe prints the controller's state.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

use crate::harness::*;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The peer Python with PyPI's iceoryx2, or None (the test skips, see `tests/peers.rs`).
fn kit_python() -> Option<PathBuf> {
    peer_python("import iceoryx2", "iceoryx2==0.10.0")
}

/// A DDS domain of this test process for the controller: the fourth of the 4 slots the chase
/// tests give each process (they use the first two).
fn domain() -> u32 {
    120 + (std::process::id() % 20) * 4 + 3
}

/// A launch config node running `script` of the repository with the kit on its path.
fn python_node(node: &str, python: &Path, script: &str, args: &[&str], params: &str) -> String {
    let mut command = vec![
        python.display().to_string(),
        repo().join(script).display().to_string(),
    ];
    command.extend(args.iter().map(|a| a.to_string()));
    let command: Vec<String> = command.iter().map(|c| format!("{c:?}")).collect();
    format!(
        "[nodes.{node}]\ncommand = [{}]\nrestart = {{ policy = \"never\" }}\nenv = {{ PYTHONPATH = {:?} }}\nparams = {params}\n",
        command.join(", "),
        repo().join("bindings/python").display().to_string()
    )
}

const EXTRACTOR: &str = "[nodes.extractor]\nstage = \"extractor\"\n";
const SCRIPT: &str = "{ steps = [{ class = \"R:XL\", ms = 1000 }] }";

/// Waits until the extractor's output says what the script says (right, extra large), then
/// until `status` shows the Python node's counters with its rate.
fn check_the_pipeline_follows(name: &str) -> Value {
    let positions = Stream::start(name, "prey/position");
    wait_for("prey/position to follow the Python inferencer", || {
        let p = positions.next();
        (p["side"] == 2 && p["size"] == 2).then_some(())
    });
    wait_for("the Python inferencer's rates in status", || {
        let s = status(name)?;
        let py = node(&s, "inferencer")?;
        (py["has_stats"] == true && py["out_rate_hz"].as_f64()? > 10.0).then_some(s)
    })
}

fn stop_and_check_nothing_is_left(launch: Launch, name: &str) {
    run_ok(&["stop", "--name", name]);
    let out = launch.wait_exit();
    assert!(out.status.success(), "{out:?}");
    assert_eq!(instance_files(name), Vec::<PathBuf>::new());
}

#[test]
fn a_python_inferencer_and_a_foreign_process_with_iceoryx2_defaults_opening_first_cannot_break_the_rust_stages(
) {
    let Some(python) = kit_python() else { return };
    let s = Scratch::new("pyfirst");
    let ready = s.dir.join("READY");
    let exe = env!("CARGO_BIN_EXE_predator");
    // The extractor starts only once the foreign process holds cnn/output and the Python
    // inferencer publishes its counters (its ports are open): the Rust stage opens last.
    let wrapper = s.write(
        "extractor.sh",
        &format!(
            "while [ ! -e {r} ] || ! {exe} status --json --name {n} | grep -q '\"has_stats\":true'; do sleep 0.05; done\nexec {exe} node extractor\n",
            r = ready.display(),
            n = s.name
        ),
    );
    let extractor = format!(
        "[nodes.extractor]\ncommand = [\"sh\", {:?}]\nrestart = {{ policy = \"on-failure\", max = 5, window_s = 60, backoff_ms = 50 }}\n",
        wrapper.display().to_string()
    );
    let config = format!(
        "name = \"unused\"\nstop_timeout_ms = 5000\n{}{}{extractor}",
        python_node(
            "naive",
            &python,
            "tests/py/iceoryx2_defaults.py",
            &[&ready.display().to_string()],
            "{}"
        ),
        python_node(
            "inferencer",
            &python,
            "examples/python/inferencer.py",
            &[],
            SCRIPT
        ),
    );
    let mut launch = Launch::start(&s.write("launch.toml", &config), &s.name, &[]);
    launch.wait_running(&["naive", "inferencer", "extractor"]);
    let status = check_the_pipeline_follows(&s.name);
    assert_eq!(
        node(&status, "extractor").unwrap()["restarts"],
        0,
        "{status}"
    );
    stop_and_check_nothing_is_left(launch, &s.name);
}

#[test]
fn a_python_inferencer_started_after_the_rust_stages_drives_them_and_the_python_probe_prints_their_state(
) {
    let Some(python) = kit_python() else { return };
    let s = Scratch::new("pyafter");
    let controller = format!(
        "[nodes.controller]\nstage = \"controller\"\n[nodes.controller.params.ros2]\ndomain_id = {}\n",
        domain()
    );
    let config = format!(
        "name = \"unused\"\nstop_timeout_ms = 5000\n{EXTRACTOR}{controller}{}",
        python_node(
            "inferencer",
            &python,
            "examples/python/inferencer.py",
            &[],
            SCRIPT
        ),
    );
    let mut launch = Launch::start(&s.write("launch.toml", &config), &s.name, &[]);
    launch.wait_running(&["extractor", "controller", "inferencer"]);
    check_the_pipeline_follows(&s.name);

    let out = Command::new(&python)
        .arg(repo().join("examples/python/probe.py"))
        .args([s.name.as_str(), "--count", "3"])
        .env("PYTHONPATH", repo().join("bindings/python"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    for line in lines {
        let fsm = line.split_whitespace().nth(2).unwrap_or_default();
        assert!(predator_messages::FSM_NAMES.contains(&fsm), "{line}");
    }
    stop_and_check_nothing_is_left(launch, &s.name);
}

#[test]
fn a_python_stage_outside_a_running_instance_fails_to_open_and_says_why() {
    let Some(python) = kit_python() else { return };
    let s = Scratch::new("pynone");
    let out = Command::new(&python)
        .arg(repo().join("examples/python/probe.py"))
        .arg(&s.name)
        .env("PYTHONPATH", repo().join("bindings/python"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("is the launcher of instance"), "{err}");
}

fn signal(child: &std::process::Child, signal: rustix::process::Signal) {
    rustix::process::kill_process(rustix::process::Pid::from_child(child), signal).unwrap();
}

fn process_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.split(") ").nth(1)?.chars().next()
}

#[test]
fn a_python_stage_stops_on_sigterm_alone_and_exits_cleanly() {
    use rustix::process::Signal;
    let Some(python) = kit_python() else { return };
    let s = Scratch::new("pysig");
    let config = format!("name = \"unused\"\n{EXTRACTOR}");
    let mut launch = Launch::start(&s.write("launch.toml", &config), &s.name, &[]);
    launch.wait_running(&["extractor"]);
    // Started by hand with the launcher's environment, so this test sees its exit status.
    let mut stage = Command::new(&python)
        .arg(repo().join("examples/python/inferencer.py"))
        .env("PYTHONPATH", repo().join("bindings/python"))
        .env(predator_messages::env::INSTANCE, &s.name)
        .env(predator_messages::env::NODE, "handmade")
        .env(predator_messages::env::PARAMS, "{\"rate_hz\": 200}")
        .env(
            predator_messages::env::IOX2_PREFIX,
            predator_messages::iceoryx2_prefix(&s.name),
        )
        .spawn()
        .unwrap();
    let outputs = Stream::start(&s.name, "cnn/output");
    outputs.next();
    for other in [Signal::CONT, Signal::USR1, Signal::USR2, Signal::URG] {
        signal(&stage, other);
    }
    // Ctrl-Z suspends it as any program; SIGCONT resumes it.
    signal(&stage, Signal::TSTP);
    wait_for("the stage to be suspended", || {
        (process_state(stage.id()) == Some('T')).then_some(())
    });
    signal(&stage, Signal::CONT);
    let before = outputs.next()["seq"].as_u64().unwrap();
    let mut after = before;
    for _ in 0..5 {
        after = outputs.next()["seq"].as_u64().unwrap();
    }
    assert!(after > before, "it publishes after the signals");
    assert!(
        stage.try_wait().unwrap().is_none(),
        "a signal other than SIGINT/SIGTERM stopped it"
    );

    signal(&stage, Signal::TERM);
    let exit = wait_for("the stage to exit on SIGTERM", || stage.try_wait().unwrap());
    assert!(exit.success(), "{exit:?}");
    drop(outputs);
    stop_and_check_nothing_is_left(launch, &s.name);
}
