//! The chase end of the pipeline: a scripted inferencer, the real extractor and controller, and
//! a robot on ROS 2 (DDS on loopback only): ros2-client in this process, or Eclipse Cyclone DDS
//! in a Python process as an independent implementation.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use predator_controller::fsm::{Controller, Inputs, Prey};
use predator_controller::ros::msg::{LaserScan, Twist};
use predator_controller::ros::{RobotLink, Ros2Params};
use predator_controller::ControllerParams;
use predator_extractor::{Extractor, ExtractorParams};
use predator_messages::{CnnOutput, CNN_OUTPUTS, CNN_OUTPUT_NAMES};
use serde_json::Value;

use crate::harness::*;

/// A DDS domain for one test: tests in this process and other test processes stay apart, and
/// away from domain 0, where a developer's own ROS 2 nodes live.
///
/// 120..=199 (4 slots per process; the Python tests take the fourth), apart from the ROS 2 link test's 100..=119 and the chase
/// bench's 200..=229.
fn private_domain(slot: u16) -> u16 {
    120 + (std::process::id() % 20) as u16 * 4 + slot
}

/// The scripted inferencer example, built beside the test binary by `cargo test`.
fn scripted_inferencer() -> PathBuf {
    let deps = std::env::current_exe().unwrap();
    let exe = deps
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .join("examples/scripted_inferencer");
    assert!(
        exe.exists(),
        "{} is missing: `cargo test` builds the examples (run it without --test filters)",
        exe.display()
    );
    exe
}

/// The probabilities the scripted inferencer publishes for `class` (its default confidence).
fn scripted_output(class: &str) -> CnnOutput {
    let i = CNN_OUTPUT_NAMES.iter().position(|n| *n == class).unwrap();
    let mut out = CnnOutput {
        probabilities: [(1.0 - 0.91) / (CNN_OUTPUTS - 1) as f32; CNN_OUTPUTS],
        ..CnnOutput::default()
    };
    out.probabilities[i] = 0.91;
    out
}

fn chase_config(domain: u16, class: &str) -> String {
    format!(
        r#"
name = "unused"
stop_timeout_ms = 5000
[nodes.inferencer]
command = ["{exe}"]
restart = {{ policy = "never" }}
[nodes.inferencer.params]
rate_hz = 100.0
steps = [{{ class = "{class}", ms = 1000 }}]

[nodes.extractor]
stage = "extractor"

[nodes.controller]
stage = "controller"
[nodes.controller.params.ros2]
domain_id = {domain}
"#,
        exe = scripted_inferencer().display()
    )
}

/// The test robot's laser: 360 rays from -pi, counter-clockwise, every one `range` m (as the
/// Cyclone robot's `clear`).
fn open_scan(range: f32) -> LaserScan {
    LaserScan::all_around(360, range)
}

/// A robot on ros2-client in a thread of this process: publishes scans at 20 Hz while
/// `scanning`, and passes on every Twist with the time it arrived.
struct TestRobot {
    twists: mpsc::Receiver<(Instant, Twist)>,
    scanning: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TestRobot {
    fn start(domain: u16) -> Self {
        let (tx, twists) = mpsc::channel();
        let scanning = Arc::new(AtomicBool::new(true));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, q) = (scanning.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let params = Ros2Params {
                domain_id: Some(domain),
                ..Ros2Params::default()
            };
            let mut robot = RobotLink::connect(&params, domain, "test_robot").unwrap();
            let mut next_scan = Instant::now();
            while !q.load(Ordering::SeqCst) {
                if Instant::now() >= next_scan {
                    next_scan += Duration::from_millis(50);
                    if s.load(Ordering::SeqCst) {
                        robot.send_scan(open_scan(8.0)).unwrap();
                    }
                }
                let wait = next_scan
                    .saturating_duration_since(Instant::now())
                    .min(Duration::from_millis(10));
                let mut next = robot.wait_cmd_vel(wait);
                while let Some(t) = next {
                    if tx.send((Instant::now(), t)).is_err() {
                        return;
                    }
                    next = robot.take_cmd_vel();
                }
            }
        });
        Self {
            twists,
            scanning,
            stop,
            thread: Some(thread),
        }
    }

    /// Drops the Twists that arrived so far.
    fn forget(&self) {
        while self.twists.try_recv().is_ok() {}
    }

    /// The first Twist for which `f` holds, with its arrival time.
    fn wait_twist(&self, what: &str, f: impl Fn(&Twist) -> bool) -> (Instant, Twist) {
        let deadline = Instant::now() + PATIENCE;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.twists.recv_timeout(left) {
                Ok((at, t)) if f(&t) => return (at, t),
                Ok(_) => {}
                Err(_) => panic!("timed out waiting for a Twist: {what}"),
            }
        }
    }
}

impl Drop for TestRobot {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn zero(t: &Twist) -> bool {
    t.linear.x == 0.0 && t.angular.z == 0.0
}

fn controller_state(name: &str) -> Value {
    probe(name, "controller/state", 1).remove(0)
}

fn kill(pid: u64) {
    let pid = rustix::process::Pid::from_raw(pid as i32).unwrap();
    rustix::process::kill_process(pid, rustix::process::Signal::KILL).unwrap();
}

#[test]
fn a_dead_inferencer_or_a_silent_laser_stops_the_robot() {
    let s = Scratch::new("chase");
    let domain = private_domain(0);
    let config = s.write("chase.toml", &chase_config(domain, "L:M"));
    let mut launch = Launch::start(&config, &s.name, &[]);
    let robot = TestRobot::start(domain);
    let status = launch.wait_running(&["inferencer", "extractor", "controller"]);

    // Prey on the left: approach, turning left.
    robot.wait_twist("approach turning left", |t| {
        t.linear.x > 0.0 && t.angular.z > 0.0
    });

    // Kill the inferencer: the positions stop, and so does the robot. How soon (the issue's
    // 250 ms) is the chase bench's to measure, and the deadline logic is unit-tested in
    // virtual time; here the time is only printed.
    robot.forget();
    kill(pid_of(&status, "inferencer"));
    let killed = Instant::now();
    let (at, _) = robot.wait_twist("zero velocity after the kill", zero);
    eprintln!(
        "zero velocity {:?} after the inferencer died",
        at.duration_since(killed)
    );
    // ... and stays stopped: the keep-alive repeats the stop, never motion.
    for _ in 0..3 {
        let (_, t) = robot.wait_twist("the keep-alive of the stop", |_| true);
        assert!(zero(&t), "the robot moved on a dead pipeline: {t:?}");
    }
    let state = controller_state(&s.name);
    assert_eq!(state["fsm"], "safe_stop", "{state}");
    assert_eq!(state["stop_reason"], "perception_dead", "{state}");

    // Fresh positions return: the chase resumes.
    run_ok(&["restart", "inferencer", "--name", &s.name]);
    robot.wait_twist("approach again", |t| t.linear.x > 0.0);

    // The laser goes quiet: never drive blind.
    robot.scanning.store(false, Ordering::SeqCst);
    robot.forget();
    robot.wait_twist("zero velocity without scans", zero);
    let state = wait_for("the controller to report a dead scan", || {
        let st = controller_state(&s.name);
        (st["stop_reason"] == "scan_dead").then_some(st)
    });
    assert_eq!(state["fsm"], "safe_stop", "{state}");
    robot.scanning.store(true, Ordering::SeqCst);
    robot.wait_twist("motion once scans return", |t| t.linear.x > 0.0);

    // Stopping the controller: its last word is zero velocity.
    run_ok(&["stop", "--name", &s.name]);
    wait_for("the launcher to exit", || (!launch.running()).then_some(()));
    // The robot was moving; the controller is gone, so a zero Twist now is its last word
    // (cmd_vel is reliable, so nothing it sent before can come after).
    robot.wait_twist("zero velocity on stopping", zero);
    while let Ok((_, t)) = robot.twists.recv_timeout(Duration::from_millis(200)) {
        assert!(
            zero(&t),
            "a Twist after the last zero moved the robot: {t:?}"
        );
    }
}

/// The Cyclone DDS robot process and its output lines.
struct CycloneRobot {
    child: Child,
    lines: mpsc::Receiver<Value>,
}

impl CycloneRobot {
    fn start(python: &PathBuf, domain: u16) -> Self {
        let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/py/cyclone_robot.py");
        let mut child = Command::new(python)
            .arg(script)
            .args(["--domain", &domain.to_string(), "--timeout-s", "300"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let v: Value = serde_json::from_str(&line).unwrap();
                if tx.send(v).is_err() {
                    break;
                }
            }
        });
        let robot = Self { child, lines };
        let ready = robot.next();
        assert_eq!(ready["event"], "ready", "{ready}");
        robot
    }

    fn next(&self) -> Value {
        self.lines
            .recv_timeout(PATIENCE)
            .expect("the Cyclone robot said nothing")
    }

    fn say(&mut self, line: &str) {
        let stdin = self.child.stdin.as_mut().unwrap();
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
    }

    /// Waits for `want` Twists in a row in `scene` that equal `expect` (linear x, angular z).
    fn wait_steady(&self, scene: &str, expect: (f64, f64), want: usize) {
        let mut run = 0;
        let mut last = Value::Null;
        let deadline = Instant::now() + PATIENCE;
        while run < want {
            assert!(
                Instant::now() < deadline,
                "no steady {expect:?} in scene {scene}; last: {last}"
            );
            let v = self.next();
            if v["event"] != "twist" || v["scene"] != scene {
                continue;
            }
            let got = (
                v["linear"][0].as_f64().unwrap(),
                v["angular"][2].as_f64().unwrap(),
            );
            let others = [
                &v["linear"][1],
                &v["linear"][2],
                &v["angular"][0],
                &v["angular"][1],
            ];
            assert!(others.iter().all(|x| x.as_f64() == Some(0.0)), "{v}");
            let close = (got.0 - expect.0).abs() < 1e-9 && (got.1 - expect.1).abs() < 1e-9;
            run = if close { run + 1 } else { 0 };
            last = v;
        }
    }
}

impl Drop for CycloneRobot {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// What the extractor and controller libraries decide for a steady class and scan: the
/// stages must send exactly this.
struct Expected {
    controller: Controller,
    prey: Prey,
    now: Duration,
}

impl Expected {
    fn new(class: &str) -> Self {
        let mut extractor = Extractor::new(&ExtractorParams::default()).unwrap();
        let mut out = scripted_output(class);
        let mut position = None;
        for i in 0..5 {
            out.stamp.origin_t_us = i * 10_000;
            position = extractor.push(&out, 0).unwrap().or(position);
        }
        let prey = Prey::from_position(&position.unwrap());
        let params = ControllerParams::default();
        let controller = Controller::new(&params.fsm, &params.field, &params.safety).unwrap();
        Self {
            controller,
            prey,
            now: Duration::from_secs(1),
        }
    }

    fn command(&mut self, scan: &LaserScan) -> (f64, f64) {
        let mut last = (f64::NAN, f64::NAN);
        for _ in 0..5 {
            self.now += Duration::from_millis(10);
            let c = self.controller.step(&Inputs {
                now: self.now,
                prey: Some((self.prey, Duration::from_millis(1))),
                scan: Some((scan.view(), Duration::from_millis(1))),
                odom_yaw_rad: None,
            });
            last = (c.linear_mps, c.angular_radps);
        }
        last
    }
}

/// The scan the Cyclone robot sends for `obstacle D B W`.
fn obstacle_scan(d: f32, bearing_deg: f64, width_deg: f64) -> LaserScan {
    let mut scan = open_scan(8.0);
    let (b, w) = (bearing_deg.to_radians(), width_deg.to_radians());
    for (i, r) in scan.ranges.iter_mut().enumerate() {
        let a = -std::f64::consts::PI + i as f64 * 2.0 * std::f64::consts::PI / 360.0;
        let diff = (a - b).sin().atan2((a - b).cos());
        if diff.abs() <= w / 2.0 {
            *r = d;
        }
    }
    scan
}

#[test]
fn a_cyclone_dds_robot_gets_the_commands_the_libraries_compute() {
    let Some(python) = peer_python("import cyclonedds.domain", "cyclonedds") else {
        return;
    };
    let s = Scratch::new("cyclone");
    let domain = private_domain(1);
    let config = s.write("chase.toml", &chase_config(domain, "L:M"));
    let mut robot = CycloneRobot::start(&python, domain);
    let mut launch = Launch::start(&config, &s.name, &[]);
    launch.wait_running(&["inferencer", "extractor", "controller"]);
    let mut expected = Expected::new("L:M");

    // Open space, prey on the left: approach turning left, values exactly the libraries'.
    let approach = expected.command(&open_scan(8.0));
    assert!(approach.0 > 0.0 && approach.1 > 0.0, "{approach:?}");
    robot.wait_steady("clear", approach, 10);

    // A wall 0.5 m ahead (inside the 0.7 m safety zone): stop and turn away.
    let line = "obstacle 0.5 0 40";
    robot.say(line);
    let avoid = expected.command(&obstacle_scan(0.5, 0.0, 40.0));
    assert_eq!(avoid.0, 0.0, "{avoid:?}");
    assert!(avoid.1 != 0.0, "{avoid:?}");
    robot.wait_steady(line, avoid, 10);

    // The laser goes quiet: zero velocity.
    robot.say("silent");
    robot.wait_steady("silent", (0.0, 0.0), 3);
    robot.say("quit");
}
