//! Accumulator benchmark: events/s through the background-activity filter and the 5k-event DVS
//! histograms on one thread, against dv-processing's `BackgroundActivityNoiseFilter` on the same
//! events in the same run; then the latency the accumulator adds per CNN input.
//!
//! `cargo bench -p predator-accumulator --bench throughput` (add `-- --json` for one JSON object
//! at the end).
//!
//! The input is 10 s of the synthetic DAVIS240 scene with its default parameters (about 3 M
//! events), generated once and kept in memory. The peer runs from the venv of the workspace
//! (`$PREDATOR_PEER_PYTHON`, else `<workspace>/.venv/bin/python`), with the peers folder at
//! `$PREDATOR_PEERS`, else `<workspace>/../shared/peers`; without it predator's numbers are still
//! printed.

use std::hint::black_box;
use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use predator_accumulator::{Accumulator, AccumulatorParams, BackgroundActivityFilter};
use predator_messages::{CnnInput, DvsEvent};
use predator_sensor::{SyntheticParams, SyntheticSource};
use serde_json::{json, Value};

/// The bench's own topic: CNN inputs with the pipeline's settings.
const BENCH_TOPIC: predator_messages::topic::Topic<CnnInput> =
    predator_messages::topic::Topic::new("bench/cnn", predator_messages::STAGE_QOS);

/// Sensor time of the benchmark stream, in s.
const DURATION_S: f64 = 10.0;
/// Timed runs of each throughput measurement.
const RUNS: usize = 5;
/// Passes over the stream for the latency measurement (each with a fresh accumulator).
const LATENCY_PASSES: usize = 5;
/// The goals: predator at least this many times dv-processing's rate ...
const GOAL_RATIO: f64 = 3.0;
/// ... and at least this many M events/s.
const GOAL_MEPS: f64 = 100.0;

/// The benchmark input: every event in time order, and the sensor's batches (1 ms each) as
/// ranges of `events`.
struct Stream {
    events: Vec<DvsEvent>,
    batches: Vec<Range<usize>>,
    width: u16,
    height: u16,
}

fn generate() -> Stream {
    let params = SyntheticParams {
        duration_s: DURATION_S,
        ..Default::default()
    };
    let mut source = SyntheticSource::new(params).expect("default synthetic parameters are valid");
    let mut batch = Vec::with_capacity(source.events_per_batch_max());
    let (mut events, mut batches) = (Vec::new(), Vec::new());
    while source.next_batch(&mut batch).is_some() {
        let start = events.len();
        events.extend_from_slice(&batch);
        batches.push(start..events.len());
    }
    Stream {
        events,
        batches,
        width: source.width(),
        height: source.height(),
    }
}

/// Best and median of a set of timed runs over `events` events.
#[derive(Debug, Clone, Copy)]
struct Rate {
    best_meps: f64,
    median_meps: f64,
}

impl Rate {
    fn of(mut runs: Vec<Duration>, events: usize) -> Self {
        runs.sort();
        let meps = |d: Duration| events as f64 / d.as_secs_f64() / 1e6;
        Self {
            best_meps: meps(runs[0]),
            median_meps: meps(runs[runs.len() / 2]),
        }
    }

    fn to_json(self) -> Value {
        json!({ "best_meps": self.best_meps, "median_meps": self.median_meps })
    }
}

fn new_input() -> Box<CnnInput> {
    Box::default()
}

/// The whole stream through one `push_events` call of a fresh accumulator, each frame written
/// into a CNN input as the stage does; returns the time and the frames emitted.
fn time_accumulator(stream: &Stream, params: &AccumulatorParams) -> (Duration, u64) {
    let mut acc =
        Accumulator::new(params, stream.width, stream.height).expect("valid accumulator params");
    let mut input = new_input();
    let mut frames = 0u64;
    let start = Instant::now();
    acc.push_events(black_box(&stream.events), |frame| {
        frame.write_to(&mut input);
        frames += 1;
    });
    let elapsed = start.elapsed();
    black_box(&input);
    (elapsed, frames)
}

/// The filter alone, copying the passed events out (as dv-processing's `generateEvents` does);
/// returns the time and the events passed.
fn time_filter(
    stream: &Stream,
    params: &AccumulatorParams,
    out: &mut Vec<DvsEvent>,
) -> (Duration, usize) {
    let mut filter = BackgroundActivityFilter::new(
        stream.width,
        stream.height,
        params.filter_dt_us(),
        params.filter_subsample_shift,
        params.filter_let_first_event_through,
    );
    out.clear();
    let start = Instant::now();
    let counts = filter.filter_into(black_box(&stream.events), out);
    let elapsed = start.elapsed();
    black_box(&out);
    (elapsed, counts.passed)
}

fn workspace_root() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    root.canonicalize().unwrap_or(root)
}

/// What dv-processing's filter did on the stream, or why it could not run.
enum Peer {
    Ran { median_meps: f64, passed: u64 },
    Missing(String),
}

/// Writes `events` as the peers' raw records (16-byte little-endian: i64 t_us, u16 x, u16 y,
/// u8 polarity, 3 zero bytes), spelled out field by field rather than by casting the slice so
/// the file is little-endian whatever the host.
fn write_raw(path: &Path, events: &[DvsEvent]) -> std::io::Result<()> {
    let mut w = BufWriter::new(std::fs::File::create(path)?);
    for e in events {
        w.write_all(&e.t_us.to_le_bytes())?;
        w.write_all(&e.x.to_le_bytes())?;
        w.write_all(&e.y.to_le_bytes())?;
        w.write_all(&[e.polarity, 0, 0, 0])?;
    }
    w.flush()
}

fn run_peer(stream: &Stream, dt_ms: f64) -> Peer {
    let root = workspace_root();
    let python = std::env::var_os("PREDATOR_PEER_PYTHON")
        .map_or_else(|| root.join(".venv/bin/python"), PathBuf::from);
    let peers = std::env::var_os("PREDATOR_PEERS")
        .map_or_else(|| root.join("../shared/peers"), PathBuf::from);
    let script = peers.join("dv_ba_filter.py");
    if !python.exists() {
        return Peer::Missing(format!("no python at {}", python.display()));
    }
    if !script.exists() {
        return Peer::Missing(format!("no peer script at {}", script.display()));
    }
    let file = std::env::temp_dir().join(format!("predator-throughput-{}.bin", std::process::id()));
    if let Err(e) = write_raw(&file, &stream.events) {
        return Peer::Missing(format!("cannot write {}: {e}", file.display()));
    }
    let output = Command::new(&python)
        .arg(&script)
        .arg(&file)
        .arg(stream.width.to_string())
        .arg(stream.height.to_string())
        .arg(dt_ms.to_string())
        .output();
    let _ = std::fs::remove_file(&file);
    let output = match output {
        Ok(o) if o.status.success() => o,
        Ok(o) => {
            let stderr = String::from_utf8_lossy(&o.stderr);
            let last = stderr.lines().last().unwrap_or("").trim();
            return Peer::Missing(format!(
                "{} failed ({}): {last}",
                script.display(),
                o.status
            ));
        }
        Err(e) => return Peer::Missing(format!("cannot run {}: {e}", python.display())),
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    let parsed = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str::<Value>(l.trim()).ok());
    let field = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    match parsed {
        Some(v) => match (field(&v, "median_meps"), field(&v, "passed")) {
            (Some(median_meps), Some(passed)) => Peer::Ran {
                median_meps,
                passed: passed as u64,
            },
            _ => Peer::Missing(format!("unexpected peer output: {v}")),
        },
        None => Peer::Missing(format!("no JSON line in the peer's output: {stdout}")),
    }
}

/// Nearest-rank percentile of sorted samples.
fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Per frame: from the start of the `push_events` call that completed it (a 1 ms sensor batch)
/// to the CNN input published into iceoryx2 shared memory (loan, fill in place, send, notify),
/// as the live stage does it, with a reader attached. Sorted.
fn latencies(stream: &Stream, params: &AccumulatorParams) -> Vec<Duration> {
    use iceoryx2::prelude::ipc;
    let instance =
        predator_runtime::Instance::new(&format!("accbench{}", std::process::id()), None)
            .expect("bench instance");
    let node = predator_runtime::StageNode::<ipc::Service>::new(instance, "accumulator")
        .expect("bench node");
    let output = node.output(BENCH_TOPIC).expect("bench output");
    let reader = node.input(BENCH_TOPIC, None).expect("bench reader");
    let origin = predator_messages::Stamp::default();
    let mut samples = Vec::with_capacity(LATENCY_PASSES * stream.events.len() / 5000 + 16);
    for _ in 0..LATENCY_PASSES {
        let mut acc = Accumulator::new(params, stream.width, stream.height)
            .expect("valid accumulator params");
        for batch in &stream.batches {
            let events = &stream.events[batch.clone()];
            let start = Instant::now();
            acc.push_events(black_box(events), |frame| {
                output
                    .publish(&origin, |out| frame.write_to(out))
                    .expect("publish");
                samples.push(start.elapsed());
            });
            // The reader keeps up, as the inferencer would.
            reader
                .drain(64, |m| {
                    black_box(m.event_count);
                    Ok(())
                })
                .expect("drain");
        }
    }
    samples.sort();
    samples
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn main() {
    let json_out = std::env::args().any(|a| a == "--json");
    let stream = generate();
    let n = stream.events.len();
    let params = AccumulatorParams::default();
    let hist_only = AccumulatorParams {
        filter_enabled: false,
        ..params.clone()
    };
    println!(
        "stream: {n} events, {:.1} s of synthetic {}x{} sensor time in {} batches of 1 ms (default \
         SyntheticParams); dt {} ms, {}-event frames; one thread, {RUNS} runs each",
        DURATION_S,
        stream.width,
        stream.height,
        stream.batches.len(),
        params.filter_dt_ms,
        params.events_per_frame + 1,
    );

    // Warm-up: page in the stream, settle the clock.
    let _ = time_accumulator(&stream, &params);

    let mut frames = 0;
    let full: Vec<Duration> = (0..RUNS)
        .map(|_| {
            let (d, f) = time_accumulator(&stream, &params);
            frames = f;
            d
        })
        .collect();
    let full = Rate::of(full, n);

    let mut out = Vec::with_capacity(n);
    let mut passed = 0;
    let filter: Vec<Duration> = (0..RUNS)
        .map(|_| {
            let (d, p) = time_filter(&stream, &params, &mut out);
            passed = p;
            d
        })
        .collect();
    let filter = Rate::of(filter, n);

    let hist: Vec<Duration> = (0..RUNS)
        .map(|_| time_accumulator(&stream, &hist_only).0)
        .collect();
    let hist = Rate::of(hist, n);

    // For reading the passed counts: jAER's first-event rule is one of the differences with
    // dv-processing (see the docs of `predator_accumulator::filter`).
    let passed_without_first = BackgroundActivityFilter::new(
        stream.width,
        stream.height,
        params.filter_dt_us(),
        params.filter_subsample_shift,
        false,
    )
    .count(&stream.events)
    .passed;

    let peer = run_peer(&stream, params.filter_dt_ms);

    println!();
    println!(
        "{:<44} {:>12} {:>14} {:>12}",
        "", "best M ev/s", "median M ev/s", "passed"
    );
    let row = |name: &str, r: Rate, passed: String| {
        println!(
            "{name:<44} {:>12.1} {:>14.1} {passed:>12}",
            r.best_meps, r.median_meps
        );
    };
    row(
        &format!("predator filter+histogram ({frames} frames)"),
        full,
        passed.to_string(),
    );
    row("predator filter only", filter, passed.to_string());
    row("predator histogram only (filter off)", hist, n.to_string());
    let goal_meps = full.median_meps >= GOAL_MEPS;
    let mut peer_json = Value::Null;
    match &peer {
        Peer::Ran {
            median_meps,
            passed: dv_passed,
        } => {
            println!(
                "{:<44} {:>12} {median_meps:>14.1} {dv_passed:>12}",
                "dv-processing BA filter", "-"
            );
            let ratio_full = full.median_meps / median_meps;
            let ratio_filter = filter.median_meps / median_meps;
            let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
            println!();
            println!(
                "ratio predator/dv (medians): filter+histogram {ratio_full:.1}x, filter only \
                 {ratio_filter:.1}x (goal >= {GOAL_RATIO}x: {})",
                verdict(ratio_full >= GOAL_RATIO)
            );
            println!(
                "rate goal >= {GOAL_MEPS} M ev/s (filter+histogram median): {}",
                verdict(goal_meps)
            );
            peer_json = json!({
                "median_meps": median_meps,
                "passed": dv_passed,
                "ratio_filter_histogram": ratio_full,
                "ratio_filter_only": ratio_filter,
            });
        }
        Peer::Missing(why) => {
            println!(
                "dv-processing BA filter: not measured: {why}\n  install the peer: cd {} && \
                 python3 -m venv .venv && .venv/bin/pip install dv-processing numpy\n  (or set \
                 PREDATOR_PEER_PYTHON to a python with dv_processing, PREDATOR_PEERS to the \
                 peers folder)",
                workspace_root().display()
            );
            println!(
                "rate goal >= {GOAL_MEPS} M ev/s (filter+histogram median): {}",
                if goal_meps { "met" } else { "NOT met" }
            );
        }
    }
    println!(
        "passed counts differ by definition: predator passes the first event of each \
         never-stamped pixel; with that off it passes {passed_without_first}"
    );

    let lat = latencies(&stream, &params);
    let (p50, p99, max) = (
        percentile(&lat, 50.0),
        percentile(&lat, 99.0),
        lat[lat.len() - 1],
    );
    println!();
    println!(
        "latency, start of the push_events call (1 ms batch) -> CNN input published (iceoryx2), {} frames over \
         {LATENCY_PASSES} passes: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        lat.len(),
        us(p50),
        us(p99),
        us(max)
    );

    if json_out {
        let report = json!({
            "events": n,
            "sensor_time_s": DURATION_S,
            "width": stream.width,
            "height": stream.height,
            "filter_dt_ms": params.filter_dt_ms,
            "events_per_frame": params.events_per_frame,
            "runs": RUNS,
            "frames": frames,
            "predator_filter_histogram": full.to_json(),
            "predator_filter_only": filter.to_json(),
            "predator_histogram_only": hist.to_json(),
            "predator_passed": passed,
            "predator_passed_without_first_events": passed_without_first,
            "dv_processing": peer_json,
            "dv_processing_missing": match &peer {
                Peer::Missing(why) => Value::from(why.as_str()),
                Peer::Ran { .. } => Value::Null,
            },
            "goal_ratio": GOAL_RATIO,
            "goal_meps": GOAL_MEPS,
            "latency_us": {
                "frames": lat.len(),
                "p50": us(p50),
                "p99": us(p99),
                "max": us(max),
            },
        });
        println!("{report}");
    }
}
