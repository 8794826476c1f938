//! Pipeline runtime benchmark: per-hop latency and sustained rate of 36x36 CNN inputs through a
//! chain of 4 processes built on the node runtime, against a bare iceoryx2 publisher/subscriber
//! pair in the same run; then how fast a killed node is back to publishing under the launcher.
//!
//! `cargo bench -p predator --bench pipeline` (add `-- --json` for one JSON line at the end,
//! `-- --quick` for a short run). The bench binary re-runs itself for each process role.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use predator_messages::topic::Topic;
use predator_messages::{CnnInput, Stamp, CNN_SIDE_PRED18, STAGE_QOS};
use predator_runtime::{clock, Flow, Instance, StageNode, Wake};

const SIDE: usize = CNN_SIDE_PRED18 as usize;
const TOPICS: [Topic<CnnInput>; 4] = [
    Topic::new("bench/h0", STAGE_QOS),
    Topic::new("bench/h1", STAGE_QOS),
    Topic::new("bench/h2", STAGE_QOS),
    Topic::new("bench/h3", STAGE_QOS),
];
/// How long the flat-out runs publish.
const FLAT_OUT: Duration = Duration::from_secs(2);

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn fill(out: &mut CnnInput, seq: u64) {
    out.side = SIDE as u16;
    out.origin = 0;
    out.event_count = 5001;
    out.filtered_events = 0;
    out.first_t_us = seq as i64;
    out.last_t_us = seq as i64;
    out.reserved = [0; 5];
    let v = (seq % 255) as f32 / 255.0;
    for x in &mut out.values[..SIDE * SIDE] {
        *x = v;
    }
}

fn write_latencies(path: &str, lat: &[f32]) {
    std::fs::write(path, serde_json::to_vec(lat).unwrap()).unwrap();
}

// ------------------------------------------------------------------ roles on the node runtime

fn runtime_role(args: &[String]) {
    let role = arg(args, "--role").unwrap();
    let instance = Instance::new(&arg(args, "--instance").unwrap(), None).unwrap();
    let hop: usize = arg(args, "--hop").unwrap().parse().unwrap();
    let count: u64 = arg(args, "--count").map_or(u64::MAX, |c| c.parse().unwrap());
    let period_us: u64 = arg(args, "--period-us").map_or(1000, |c| c.parse().unwrap());
    let out_path = arg(args, "--out");
    let node = StageNode::<ipc::Service>::new(instance, &format!("{role}{hop}")).unwrap();
    let mut lat: Vec<f32> = Vec::with_capacity(count.min(1 << 20) as usize);
    if role == "source" {
        let output = node.output(TOPICS[0]).unwrap();
        let mut seq = 0u64;
        if period_us == 0 {
            // Flat out for FLAT_OUT: the sustained rate is what the far end receives.
            let start = Instant::now();
            while start.elapsed() < FLAT_OUT {
                let origin = Stamp {
                    origin_host_ns: clock::now_host_ns(),
                    ..Stamp::default()
                };
                output.publish(&origin, |o| fill(o, seq)).unwrap();
                seq += 1;
            }
            println!("{seq}");
            return;
        }
        node.run(&[], Some(Duration::from_micros(period_us)), |_| {
            let origin = Stamp {
                origin_host_ns: clock::now_host_ns(),
                ..Stamp::default()
            };
            output.publish(&origin, |o| fill(o, seq))?;
            seq += 1;
            Ok(if seq >= count {
                Flow::Stop
            } else {
                Flow::Continue
            })
        })
        .unwrap();
        return;
    }
    let input = node.input(TOPICS[hop - 1], None).unwrap();
    let output = (role == "relay").then(|| node.output(TOPICS[hop]).unwrap());
    let mut received = 0u64;
    node.run(&[&input], None, |wake| {
        if let Wake::Input(_) = wake {
            input.drain(64, |s| {
                let now = clock::now_host_ns();
                lat.push(now.saturating_sub(s.stamp.published_host_ns) as f32 / 1000.0);
                received += 1;
                if let Some(o) = &output {
                    o.publish(&s.stamp, |out| {
                        out.side = s.side;
                        out.origin = s.origin;
                        out.event_count = s.event_count;
                        out.filtered_events = s.filtered_events;
                        out.first_t_us = s.first_t_us;
                        out.last_t_us = s.last_t_us;
                        out.reserved = [0; 5];
                        out.values[..SIDE * SIDE].copy_from_slice(&s.values[..SIDE * SIDE]);
                    })?;
                }
                Ok(())
            })?;
        }
        Ok(if received >= count {
            Flow::Stop
        } else {
            Flow::Continue
        })
    })
    .unwrap();
    if let Some(p) = out_path {
        write_latencies(&p, &lat);
    }
}

// --------------------------------------------------------------- bare iceoryx2 pub/sub pair

fn bare_role(args: &[String]) {
    let role = arg(args, "--role").unwrap();
    let prefix = arg(args, "--instance").unwrap();
    let count: u64 = arg(args, "--count").unwrap().parse().unwrap();
    let period_us: u64 = arg(args, "--period-us").map_or(1000, |c| c.parse().unwrap());
    let mut config = iceoryx2::config::Config::default();
    config.global.prefix = FileName::new(format!("bare_{prefix}_").as_bytes()).unwrap();
    let node = NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .unwrap();
    let name: ServiceName = "bench/bare".try_into().unwrap();
    let service = node
        .service_builder(&name)
        .publish_subscribe::<CnnInput>()
        .history_size(1)
        .subscriber_max_buffer_size(32)
        .enable_safe_overflow(true)
        .open_or_create()
        .unwrap();
    let event = node
        .service_builder(&name)
        .event()
        .open_or_create()
        .unwrap();
    if role == "bare-pub" {
        let publisher = service.publisher_builder().create().unwrap();
        let notifier = event.notifier_builder().create().unwrap();
        let mut seq = 0u64;
        let send = |seq: u64| {
            let mut slot = publisher.loan_uninit().unwrap();
            // SAFETY: CnnInput is plain integers and floats (any bit pattern is valid) and the
            // slot is initialised shared memory, as in the runtime's Output::publish.
            let msg: &mut CnnInput = unsafe { &mut *slot.payload_mut().as_mut_ptr() };
            fill(msg, seq);
            let now = clock::now_host_ns();
            msg.stamp = Stamp {
                seq,
                origin_t_us: 0,
                origin_host_ns: now,
                published_host_ns: now,
            };
            // SAFETY: see above.
            unsafe { slot.assume_init() }.send().unwrap();
            notifier.notify().unwrap();
        };
        if period_us == 0 {
            let start = Instant::now();
            while start.elapsed() < FLAT_OUT {
                send(seq);
                seq += 1;
            }
            println!("{seq}");
            return;
        }
        let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
        let _tick = waitset
            .attach_interval(Duration::from_micros(period_us))
            .unwrap();
        waitset
            .wait_and_process(|_| {
                send(seq);
                seq += 1;
                if seq >= count {
                    CallbackProgression::Stop
                } else {
                    CallbackProgression::Continue
                }
            })
            .unwrap();
        return;
    }
    let sub = service
        .subscriber_builder()
        .buffer_size(32)
        .create()
        .unwrap();
    let listener: Listener<ipc::Service> = event.listener_builder().create().unwrap();
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let guard = waitset.attach_notification(&listener).unwrap();
    let mut lat = Vec::with_capacity(count.min(1 << 20) as usize);
    let mut received = 0u64;
    waitset
        .wait_and_process(|id| {
            if id.has_event_from(&guard) {
                let _ = listener.try_wait(|_| {});
                while let Some(s) = sub.receive().unwrap() {
                    let now = clock::now_host_ns();
                    lat.push(now.saturating_sub(s.stamp.published_host_ns) as f32 / 1000.0);
                    received += 1;
                }
            }
            if received >= count {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        })
        .unwrap();
    write_latencies(&arg(args, "--out").unwrap(), &lat);
}

// ------------------------------------------------------------------------------- the driver

struct Stats {
    p50: f32,
    p99: f32,
    n: usize,
}

fn stats(mut v: Vec<f32>) -> Stats {
    v.sort_by(f32::total_cmp);
    let q = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Stats {
        p50: q(0.5),
        p99: q(0.99),
        n: v.len(),
    }
}

fn me() -> PathBuf {
    std::env::current_exe().unwrap()
}

fn spawn(args: &[&str]) -> Child {
    Command::new(me()).args(args).spawn().unwrap()
}

fn read_lat(path: &Path) -> Vec<f32> {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn term(child: &mut Child) {
    let _ = rustix::process::kill_process(
        rustix::process::Pid::from_child(child),
        rustix::process::Signal::TERM,
    );
    let _ = child.wait();
}

/// A runtime chain of `hops + 1` processes; returns the per-hop latencies and the sink's rate.
fn runtime_chain(
    tag: &str,
    count: u64,
    period_us: u64,
    dir: &Path,
    hops: usize,
) -> (Vec<f32>, Rate) {
    let instance = format!("bench{tag}{}", std::process::id());
    let c = count.to_string();
    let p = period_us.to_string();
    let outs: Vec<PathBuf> = (1..=hops)
        .map(|h| dir.join(format!("{tag}-hop{h}.json")))
        .collect();
    let mut downstream = Vec::new();
    let roles: Vec<(usize, &str)> = (1..=hops)
        .rev()
        .map(|h| (h, if h == hops { "sink" } else { "relay" }))
        .collect();
    for (hop, role) in roles {
        let out = outs[hop - 1].to_str().unwrap().to_string();
        let h = hop.to_string();
        // Downstream counts are upper bounds: newest-wins may skip samples when flat out.
        downstream.push(spawn(&[
            "--role",
            role,
            "--instance",
            &instance,
            "--hop",
            &h,
            "--out",
            &out,
            "--count",
            if period_us == 0 {
                "18446744073709551615"
            } else {
                &c
            },
        ]));
    }
    std::thread::sleep(Duration::from_millis(500)); // let the chain connect before the source
    let start = Instant::now();
    let published = run_source(&[
        "--role",
        "source",
        "--instance",
        &instance,
        "--hop",
        "0",
        "--count",
        &c,
        "--period-us",
        &p,
    ]);
    let elapsed_source = start.elapsed();
    if period_us == 0 {
        std::thread::sleep(Duration::from_millis(500));
        for d in &mut downstream {
            term(d);
        }
    } else {
        for d in &mut downstream {
            let deadline = Instant::now() + Duration::from_secs(10);
            while d.try_wait().unwrap().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            term(d);
        }
    }
    let mut all = Vec::new();
    for o in &outs {
        all.extend(read_lat(o));
    }
    let sink_received = read_lat(&outs[hops - 1]).len();
    let secs = if period_us == 0 {
        FLAT_OUT
    } else {
        elapsed_source
    }
    .as_secs_f64();
    let published = published.unwrap_or(count) as f64;
    (
        all,
        Rate {
            received: sink_received as f64 / secs,
            published: published / secs,
        },
    )
}

/// Samples per second at the far end, and published by the source.
struct Rate {
    received: f64,
    published: f64,
}

/// Runs a publishing role to its end; returns the samples it published (flat-out mode prints it).
fn run_source(args: &[&str]) -> Option<u64> {
    let out = Command::new(me()).args(args).output().unwrap();
    assert!(out.status.success(), "source failed");
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

fn bare_pair(tag: &str, count: u64, period_us: u64, dir: &Path) -> (Vec<f32>, Rate) {
    let instance = format!("bare{tag}{}", std::process::id());
    let out = dir.join(format!("{tag}-bare.json"));
    let c = count.to_string();
    let p = period_us.to_string();
    let mut sub = spawn(&[
        "--role",
        "bare-sub",
        "--instance",
        &instance,
        "--out",
        out.to_str().unwrap(),
        "--count",
        if period_us == 0 {
            "18446744073709551615"
        } else {
            &c
        },
    ]);
    std::thread::sleep(Duration::from_millis(500));
    let start = Instant::now();
    let published = run_source(&[
        "--role",
        "bare-pub",
        "--instance",
        &instance,
        "--count",
        &c,
        "--period-us",
        &p,
    ]);
    let elapsed = if period_us == 0 {
        FLAT_OUT
    } else {
        start.elapsed()
    };
    if period_us == 0 {
        std::thread::sleep(Duration::from_millis(500));
        // The subscriber writes its file on SIGTERM too: the WaitSet returns on the signal.
        term(&mut sub);
    } else {
        let deadline = Instant::now() + Duration::from_secs(10);
        while sub.try_wait().unwrap().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        term(&mut sub);
    }
    let lat = read_lat(&out);
    let secs = elapsed.as_secs_f64();
    let rate = Rate {
        received: lat.len() as f64 / secs,
        published: published.unwrap_or(count) as f64 / secs,
    };
    (lat, rate)
}

/// Kills the first relay of a launched chain `kills` times; returns how long each took until the
/// restarted relay published again.
fn kill_recovery(kills: usize, dir: &Path) -> Vec<f64> {
    let instance_name = format!("benchk{}", std::process::id());
    let exe = me();
    let exe = exe.to_str().unwrap();
    let config = format!(
        r#"name = "{instance_name}"
[nodes.source]
command = ["{exe}", "--role", "source", "--instance", "{instance_name}", "--hop", "0", "--period-us", "1000"]
restart = {{ policy = "on-failure", max = {max}, window_s = 600, backoff_ms = 200 }}
[nodes.relay]
command = ["{exe}", "--role", "relay", "--instance", "{instance_name}", "--hop", "1"]
restart = {{ policy = "always", max = {max}, window_s = 600, backoff_ms = 200 }}
"#,
        max = kills + 5
    );
    let path = dir.join("kill.toml");
    std::fs::write(&path, config).unwrap();
    let mut launcher = Reaped(
        Command::new(env!("CARGO_BIN_EXE_predator"))
            .args(["launch", path.to_str().unwrap()])
            .env("PREDATOR_LOG", "warn")
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let instance = Instance::new(&instance_name, None).unwrap();
    let node = instance.create_node::<ipc::Service>("observer").unwrap();
    let builder = node
        .service_builder(&instance.service_name(TOPICS[1].name).unwrap())
        .publish_subscribe::<CnnInput>();
    let service = predator_runtime::with_qos(builder, &predator_messages::STAGE_QOS)
        .open_or_create()
        .unwrap();
    let sub = service.subscriber_builder().create().unwrap();
    let relay_pid = || -> Option<u32> {
        let mut pid = None;
        Node::<ipc::Service>::list(instance.iox_config(), |state| {
            if let NodeState::Alive(view) = state {
                use iceoryx2::node::NodeView;
                if let Some(d) = view.details() {
                    if d.name().as_str() == format!("{instance_name}/relay1") {
                        pid = Some(d.process_id().value() as u32);
                    }
                }
            }
            CallbackProgression::Continue
        })
        .unwrap();
        pid
    };
    let mut last_seq = None;
    // Returns how long until the first sample of a restarted relay (its seq starts again at 0);
    // with `drain_only`, just takes what waits and remembers the newest seq.
    let mut wait_publishing = |since: Instant, old_pid: Option<u32>, drain_only: bool| -> f64 {
        loop {
            while let Some(s) = sub.receive().unwrap() {
                let seq = s.stamp.seq;
                let restarted = last_seq.is_some_and(|l| seq < l);
                last_seq = Some(seq);
                if !drain_only && (restarted || old_pid.is_none()) {
                    return since.elapsed().as_secs_f64();
                }
            }
            if drain_only {
                return 0.0;
            }
            assert!(
                since.elapsed() < Duration::from_secs(30),
                "the relay did not come back"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
    };
    wait_publishing(Instant::now(), None, false);
    let mut times = Vec::new();
    for _ in 0..kills {
        let pid = loop {
            if let Some(p) = relay_pid() {
                break p;
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        std::thread::sleep(Duration::from_millis(300));
        wait_publishing(Instant::now(), Some(pid), true);
        let at = Instant::now();
        rustix::process::kill_process(
            rustix::process::Pid::from_raw(pid as i32).unwrap(),
            rustix::process::Signal::KILL,
        )
        .unwrap();
        times.push(wait_publishing(at, Some(pid), false));
        std::thread::sleep(Duration::from_millis(300));
    }
    drop(sub);
    drop(service);
    drop(node);
    term(&mut launcher.0);
    times
}

/// Stops the launcher even when the bench panics, so no instance outlives it.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            term(&mut self.0);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match arg(&args, "--role").as_deref() {
        Some("source" | "relay" | "sink") => return runtime_role(&args),
        Some("bare-pub" | "bare-sub") => return bare_role(&args),
        Some(other) => panic!("unknown role {other}"),
        None => {}
    }
    let quick = args.iter().any(|a| a == "--quick");
    let json = args.iter().any(|a| a == "--json");
    let dir = std::env::temp_dir().join(format!("predator-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (paced, kills) = if quick { (1000, 3) } else { (5000, 10) };

    eprintln!("[1/7] bare iceoryx2 pair, 1 kHz, {paced} samples");
    let (bare_lat, _) = bare_pair("p", paced, 1000, &dir);
    eprintln!("[2/7] runtime pair (2 processes), 1 kHz, {paced} samples");
    let (pair_lat, _) = runtime_chain("q", paced, 1000, &dir, 1);
    eprintln!("[3/7] runtime chain of 4 processes, 1 kHz, {paced} samples");
    let (chain_lat, _) = runtime_chain("p", paced, 1000, &dir, 3);
    eprintln!("[4/7] bare iceoryx2 pair, flat out for {FLAT_OUT:?}");
    let (_, bare_rate) = bare_pair("f", 0, 0, &dir);
    eprintln!("[5/7] runtime pair, flat out for {FLAT_OUT:?}");
    let (_, pair_rate) = runtime_chain("g", 0, 0, &dir, 1);
    eprintln!("[6/7] runtime chain of 4, flat out for {FLAT_OUT:?}");
    let (_, chain_rate) = runtime_chain("f", 0, 0, &dir, 3);
    eprintln!("[7/7] kill -9 the first relay under the launcher, {kills} times");
    let mut recov = kill_recovery(kills, &dir);
    recov.sort_by(f64::total_cmp);
    let median = recov[recov.len() / 2];

    let rows = [
        (
            "bare iceoryx2 pub/sub (2 procs)",
            stats(bare_lat),
            bare_rate,
        ),
        (
            "predator runtime pair (2 procs)",
            stats(pair_lat),
            pair_rate,
        ),
        (
            "predator runtime chain (4 procs)",
            stats(chain_lat),
            chain_rate,
        ),
    ];
    let overhead = (rows[2].1.p50 / rows[0].1.p50 - 1.0) * 100.0;
    println!("predator pipeline runtime benchmark: 36x36 f32 CNN inputs, one run on this machine");
    println!("per-hop latency at 1 kHz (publish -> receive, WaitSet + event wake-up):");
    println!("  {:<34} {:>10} {:>10} {:>7}", "path", "p50", "p99", "hops");
    for (label, st, _) in &rows {
        println!(
            "  {label:<34} {:>7.1} µs {:>7.1} µs {:>7}",
            st.p50, st.p99, st.n
        );
    }
    println!("  runtime chain p50 hop vs bare pair: {overhead:+.1}% (goal: at most +10%)");
    println!(
        "sustained rate, source flat out for {} s (newest wins: a slower far end skips samples):",
        FLAT_OUT.as_secs()
    );
    println!(
        "  {:<34} {:>14} {:>14} {:>9}",
        "path", "far end /s", "published /s", "delivered"
    );
    for (label, _, rate) in &rows {
        println!(
            "  {label:<34} {:>14.0} {:>14.0} {:>8.1}%",
            rate.received,
            rate.published,
            100.0 * rate.received / rate.published.max(1.0)
        );
    }
    println!(
        "killed relay back to publishing: median {:.0} ms over {} kills (min {:.0}, max {:.0}; goal: < 1000 ms; restart backoff 200 ms)",
        median * 1e3,
        recov.len(),
        recov[0] * 1e3,
        recov[recov.len() - 1] * 1e3
    );
    if json {
        let row = |st: &Stats, rate: &Rate| {
            serde_json::json!({"p50_us": st.p50, "p99_us": st.p99, "hops": st.n,
                "flat_out_received_per_s": rate.received, "flat_out_published_per_s": rate.published})
        };
        println!(
            "{}",
            serde_json::json!({
                "bare_pair": row(&rows[0].1, &rows[0].2),
                "runtime_pair": row(&rows[1].1, &rows[1].2),
                "runtime_chain4": row(&rows[2].1, &rows[2].2),
                "p50_overhead_pct": overhead,
                "kill_recovery_ms": recov.iter().map(|t| t * 1e3).collect::<Vec<_>>(),
                "kill_recovery_median_ms": median * 1e3,
            })
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
