//! Recorder benchmark: `predator record` on the shipped simulation running at full rate (the
//! world, the simulated DAVIS at 1 kHz renders, the accumulator, the CNN, the extractor and the
//! controller over ROS 2, all in release): what the recorder writes (messages/s, MB/s, drops),
//! and the pipeline's own latency from the sensor to the Twist on the DDS wire without and with
//! the recorder, in the same run, phases taking turns so that drift hits both alike.
//!
//! `cargo bench -p predator --bench record` (`-- --quick` for a short run, `-- --json` for one
//! JSON line at the end). Goal (issue 12): the recorder adds under 5% to the p50.
//!
//! The latency is the controller's, as `predator status --latency --json` reports it each
//! second (the p50 of the Twists answering new positions in that second); a phase's figure is
//! the median of its seconds.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn predator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_predator"));
    c.env("PREDATOR_LOG", "error");
    c
}

fn status(name: &str) -> Option<Value> {
    let out = predator()
        .args(["status", "--latency", "--json", "--name", name])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| serde_json::from_slice(&out.stdout).ok())
        .flatten()
}

/// The controller's p50 and p99 latency (µs) and its sample count in the last interval.
fn controller_latency(status: &Value) -> Option<(f64, f64, u64)> {
    let l = status["latency"]
        .as_array()?
        .iter()
        .find(|l| l["stage"] == "controller")?;
    Some((
        l["p50_us"].as_f64()?,
        l["p99_us"].as_f64()?,
        l["samples"].as_u64()?,
    ))
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// One phase's seconds: p50 and p99 of each (µs), and the Twists counted.
#[derive(Default)]
struct Phase {
    p50: Vec<f64>,
    p99: Vec<f64>,
    samples: u64,
}

impl Phase {
    /// Samples the controller's latency once a second for `length`; `until` ends it early.
    fn sample(&mut self, name: &str, length: Duration, mut until: impl FnMut() -> bool) {
        let start = Instant::now();
        let mut next = start + Duration::from_secs(1);
        while start.elapsed() < length && !until() {
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
            next += Duration::from_secs(1);
            if let Some((p50, p99, n)) = status(name).as_ref().and_then(controller_latency) {
                if n > 0 {
                    self.p50.push(p50);
                    self.p99.push(p99);
                    self.samples += n;
                }
            }
        }
    }
}

/// What the recorder's summaries add up to.
#[derive(Default)]
struct Written {
    seconds: f64,
    messages: u64,
    bytes: u64,
    file_bytes: u64,
    drops: u64,
}

impl Written {
    fn add(&mut self, summary: &Value) {
        self.seconds += summary["seconds"].as_f64().unwrap_or(0.0);
        self.file_bytes += summary["file_bytes"].as_u64().unwrap_or(0);
        for c in summary["channels"].as_array().into_iter().flatten() {
            self.messages += c["messages"].as_u64().unwrap_or(0);
            self.bytes += c["bytes"].as_u64().unwrap_or(0);
            self.drops += c["drops"].as_u64().unwrap_or(0);
        }
    }
}

struct Instance {
    name: String,
    child: Child,
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = predator().args(["stop", "--name", &self.name]).output();
        let _ = self.child.wait();
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let json = args.iter().any(|a| a == "--json");
    let (rounds, length) = if quick {
        (2, Duration::from_secs(5))
    } else {
        (4, Duration::from_secs(15))
    };
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim.toml");
    let name = format!("benchrec{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("predator-bench-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let instance = Instance {
        child: predator()
            .arg("launch")
            .arg(&config)
            .args(["--name", &name])
            .stdout(Stdio::null())
            .spawn()
            .expect("start predator launch"),
        name: name.clone(),
    };
    let deadline = Instant::now() + Duration::from_secs(120);
    while status(&name)
        .as_ref()
        .and_then(controller_latency)
        .is_none_or(|(_, _, n)| n == 0)
    {
        assert!(
            Instant::now() < deadline,
            "the simulation never reached the controller"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    eprintln!(
        "recorder bench: {rounds} rounds of {} s without and with `predator record`, on {}",
        length.as_secs(),
        config.display()
    );
    // Warm up: the world and the camera settle, caches fill.
    std::thread::sleep(Duration::from_secs(if quick { 2 } else { 5 }));

    let (mut without, mut with) = (Phase::default(), Phase::default());
    let mut written = Written::default();
    for round in 0..rounds {
        without.sample(&name, length, || false);
        let file: PathBuf = dir.join(format!("round{round}.mcap"));
        let mut recorder = predator()
            .args(["record", "--json", "--name", &name, "--out"])
            .arg(&file)
            .args(["--duration", &length.as_secs().to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start predator record");
        with.sample(&name, length + Duration::from_secs(2), || {
            matches!(recorder.try_wait(), Ok(Some(_)))
        });
        let out = recorder.wait_with_output().unwrap();
        assert!(out.status.success(), "predator record failed");
        let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
        written.add(&summary);
        let _ = std::fs::remove_file(&file);
        eprintln!("  round {} of {rounds} done", round + 1);
    }
    drop(instance);
    let _ = std::fs::remove_dir_all(&dir);

    let (p50_without, p50_with) = (median(&mut without.p50), median(&mut with.p50));
    let (p99_without, p99_with) = (median(&mut without.p99), median(&mut with.p99));
    let added_pct = 100.0 * (p50_with - p50_without) / p50_without;
    let mb = |b: u64| b as f64 / 1e6;
    let per_s = |v: f64| v / written.seconds.max(1e-9);
    println!("\nsensor -> Twist latency (controller, median of per-second percentiles)");
    println!("| phase            | seconds | twists | p50 µs  | p99 µs  |");
    println!("|------------------|---------|--------|---------|---------|");
    for (label, p, p50, p99) in [
        ("without recorder", &without, p50_without, p99_without),
        ("with recorder", &with, p50_with, p99_with),
    ] {
        println!(
            "| {label:<16} | {:>7} | {:>6} | {p50:>7.0} | {p99:>7.0} |",
            p.p50.len(),
            p.samples
        );
    }
    println!("added p50: {added_pct:+.1}% (goal: under +5%)");
    println!("\nrecorder throughput ({:.0} s recorded)", written.seconds);
    println!("| messages/s | MB/s (data) | MB/s (file, zstd) | drops |");
    println!("|------------|-------------|-------------------|-------|");
    println!(
        "| {:>10.0} | {:>11.1} | {:>17.1} | {:>5} |",
        per_s(written.messages as f64),
        per_s(mb(written.bytes)),
        per_s(mb(written.file_bytes)),
        written.drops
    );
    if json {
        println!(
            "{}",
            serde_json::json!({
                "p50_us_without": p50_without,
                "p50_us_with": p50_with,
                "p99_us_without": p99_without,
                "p99_us_with": p99_with,
                "added_p50_pct": added_pct,
                "messages_per_s": per_s(written.messages as f64),
                "data_mb_per_s": per_s(mb(written.bytes)),
                "file_mb_per_s": per_s(mb(written.file_bytes)),
                "drops": written.drops,
                "seconds_recorded": written.seconds,
            })
        );
    }
}
