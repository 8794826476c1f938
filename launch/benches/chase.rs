//! Chase benchmark: latency from a CNN output published (iceoryx2) to the Twist it causes
//! arriving at a ROS 2 robot (DDS on loopback), through the real extractor and controller
//! processes under the launcher; in the same run, a bare ros2-client Twist hop for scale.
//!
//! `cargo bench -p predator --bench chase` (`-- --quick` for a short run, `-- --json` for one
//! JSON line at the end). Extractor throughput: `cargo bench -p predator-extractor`.
//!
//! One CNN output at a time: the next is published once the previous one's Twist arrived (plus a
//! pause), so each latency is one output's and queues never build up. The robot's receive time
//! is taken when its mio poll wakes, on the same host clock as the publish time.

use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::ipc;
use predator_controller::ros::{msg::LaserScan, ControllerLink, RobotLink, Ros2Params};
use predator_messages::{topic, CnnOutput, Stamp, CNN_OUTPUTS};
use predator_runtime::{clock, Instance, StageNode};

/// A Twist at the robot: arrival time (host ns), linear and angular velocity.
type Arrival = (u64, f64, f64);

/// A robot in a thread: scans at 20 Hz, and every Twist with its arrival time on a channel.
fn robot(
    domain: u16,
    stop: mpsc::Receiver<()>,
) -> (mpsc::Receiver<Arrival>, std::thread::JoinHandle<()>) {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let params = Ros2Params {
            domain_id: Some(domain),
            ..Ros2Params::default()
        };
        let mut link = RobotLink::connect(&params, domain, "bench_robot").unwrap();
        let mut next_scan = Instant::now();
        // Until the sender says stop or goes away.
        while matches!(stop.try_recv(), Err(mpsc::TryRecvError::Empty)) {
            if Instant::now() >= next_scan {
                next_scan += Duration::from_millis(50);
                link.send_scan(LaserScan::all_around(360, 8.0)).unwrap();
            }
            let wait = next_scan.saturating_duration_since(Instant::now());
            let mut got = link.wait_cmd_vel(wait);
            while let Some(t) = got {
                if tx
                    .send((clock::now_host_ns(), t.linear.x, t.angular.z))
                    .is_err()
                {
                    return;
                }
                got = link.take_cmd_vel();
            }
        }
    });
    (rx, handle)
}

struct Stats {
    n: usize,
    p50: f64,
    p99: f64,
    max: f64,
}

fn stats(mut v: Vec<f64>) -> Stats {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Stats {
        n: v.len(),
        p50: q(0.5),
        p99: q(0.99),
        max: *v.last().unwrap(),
    }
}

fn drain(rx: &mpsc::Receiver<Arrival>) {
    while rx.try_recv().is_ok() {}
}

/// The chain: CNN output -> extractor -> controller -> DDS -> robot, in µs per output; then, in
/// ms, how long after the last CNN output of a 100 Hz stream the robot got zero velocity (the
/// perception deadline is 200 ms), over `stops` trials.
fn chain(samples: usize, stops: usize, domain: u16) -> (Vec<f64>, Vec<f64>) {
    let name = format!("bchase{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("predator-bench-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("chase.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"{name}\"\n[nodes.extractor]\nstage = \"extractor\"\n\
             [nodes.controller]\nstage = \"controller\"\n\
             [nodes.controller.params.ros2]\ndomain_id = {domain}\n"
        ),
    )
    .unwrap();
    let mut launcher: Child = Command::new(env!("CARGO_BIN_EXE_predator"))
        .arg("launch")
        .arg(&config)
        .env("PREDATOR_LOG", "warn")
        .stdout(Stdio::null())
        .spawn()
        .unwrap();

    let (stop_tx, stop_rx) = mpsc::channel();
    let (twists, robot_thread) = robot(domain, stop_rx);
    let node =
        StageNode::<ipc::Service>::new(Instance::new(&name, None).unwrap(), "bench").unwrap();
    let output = node.output::<CnnOutput>(topic::CNN_OUTPUT).unwrap();
    let publish = |class: usize, t_us: i64| -> u64 {
        let origin = Stamp {
            origin_t_us: t_us,
            origin_host_ns: clock::now_host_ns(),
            ..Stamp::default()
        };
        output
            .publish(&origin, |m| {
                m.input_seq = 0;
                m.inference_us = 0;
                m.input_origin = 0;
                m.reserved = [0; 3];
                m.probabilities = [0.01; CNN_OUTPUTS];
                m.probabilities[class] = 0.91;
            })
            .unwrap();
        origin.origin_host_ns
    };

    // Warm up until the whole chain answers (processes started, DDS discovered).
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut t_us = 0i64;
    loop {
        assert!(Instant::now() < deadline, "the chain never answered");
        t_us += 10_000;
        publish(3, t_us);
        if twists.recv_timeout(Duration::from_millis(50)).is_ok() {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(500));

    let mut lat = Vec::with_capacity(samples);
    let mut lost = 0;
    for i in 0..samples {
        drain(&twists);
        t_us += 10_000;
        // C:S and C:M by turns: the command changes every time.
        let sent = publish(if i % 2 == 0 { 3 } else { 4 }, t_us);
        match twists.recv_timeout(Duration::from_secs(1)) {
            Ok((at, _, _)) => lat.push(at.saturating_sub(sent) as f64 / 1000.0),
            Err(_) => lost += 1,
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    if lost > 0 {
        eprintln!("warning: {lost} outputs got no Twist within 1 s");
    }

    // The pipeline dies: a stream of outputs stops, and the robot must get zero velocity.
    let mut stop_ms = Vec::with_capacity(stops);
    for _ in 0..stops {
        let mut last = 0;
        for _ in 0..30 {
            t_us += 10_000;
            last = publish(4, t_us);
            std::thread::sleep(Duration::from_millis(10));
        }
        drain(&twists);
        loop {
            match twists.recv_timeout(Duration::from_secs(5)) {
                Ok((at, v, w)) if v == 0.0 && w == 0.0 => {
                    stop_ms.push(at.saturating_sub(last) as f64 / 1e6);
                    break;
                }
                Ok(_) => {}
                Err(_) => panic!("no zero velocity within 5 s of the last CNN output"),
            }
        }
        // Let the safety stop settle before the next trial.
        std::thread::sleep(Duration::from_millis(300));
    }
    drop(stop_tx);
    robot_thread.join().unwrap();
    let _ = Command::new(env!("CARGO_BIN_EXE_predator"))
        .args(["stop", "--name", &name])
        .status();
    let _ = launcher.wait();
    let _ = std::fs::remove_dir_all(&dir);
    (lat, stop_ms)
}

/// A bare ros2-client hop: a Twist published to its arrival at the robot, in µs.
fn bare_dds(samples: usize, domain: u16) -> Vec<f64> {
    let params = Ros2Params {
        domain_id: Some(domain),
        ..Ros2Params::default()
    };
    let controller = ControllerLink::connect(&params).unwrap();
    let (stop_tx, stop_rx) = mpsc::channel();
    let (twists, robot_thread) = robot(domain, stop_rx);
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < deadline, "the robot never answered");
        controller.send(0.0, 0.0).unwrap();
        if twists.recv_timeout(Duration::from_millis(50)).is_ok() {
            break;
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    let mut lat = Vec::with_capacity(samples);
    for i in 0..samples {
        drain(&twists);
        let sent = clock::now_host_ns();
        controller.send(i as f64 * 1e-3, 0.0).unwrap();
        if let Ok((at, _, _)) = twists.recv_timeout(Duration::from_secs(1)) {
            lat.push(at.saturating_sub(sent) as f64 / 1000.0);
        }
        std::thread::sleep(Duration::from_millis(3));
    }
    drop(stop_tx);
    robot_thread.join().unwrap();
    lat
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return; // `cargo bench -- --list` and test harness probes
    }
    let quick = args.iter().any(|a| a == "--quick");
    let json = args.iter().any(|a| a == "--json");
    let samples = if quick { 200 } else { 2000 };
    let stops = if quick { 3 } else { 20 };
    // 200..=229: apart from the tests' domains (100..=199).
    let domain = 200 + (std::process::id() % 30) as u16;
    predator_runtime::logging::init("bench");

    eprintln!("chase: {samples} CNN outputs through extractor and controller ...");
    let (chain, stop_ms) = chain(samples, stops, domain);
    let (chain, stop) = (stats(chain), stats(stop_ms));
    eprintln!("bare ros2-client Twist hop: {samples} ...");
    let bare = stats(bare_dds(samples, domain + 1));

    println!();
    println!("| path (one output at a time) | n | p50 µs | p99 µs | max µs |");
    println!("|---|---:|---:|---:|---:|");
    for (label, s) in [
        (
            "CNN output (iceoryx2) -> extractor -> controller -> Twist at the robot (DDS)",
            &chain,
        ),
        ("bare ros2-client Twist, publish -> robot", &bare),
    ] {
        println!(
            "| {label} | {} | {:.0} | {:.0} | {:.0} |",
            s.n, s.p50, s.p99, s.max
        );
    }
    println!(
        "\nthe two iceoryx2 hops and both stages add {:.0} µs at the median over the bare DDS hop",
        chain.p50 - bare.p50
    );
    println!(
        "\nperception dies (a 100 Hz CNN stream stops): zero velocity at the robot after \
         p50 {:.1} ms, max {:.1} ms over {} trials (deadline 200 ms; the issue's limit 250 ms)",
        stop.p50, stop.max, stop.n
    );
    if json {
        println!(
            "{}",
            serde_json::json!({
                "chain_us": {"n": chain.n, "p50": chain.p50, "p99": chain.p99, "max": chain.max},
                "bare_dds_us": {"n": bare.n, "p50": bare.p50, "p99": bare.p99, "max": bare.max},
                "stop_ms": {"n": stop.n, "p50": stop.p50, "max": stop.max},
            })
        );
    }
}
