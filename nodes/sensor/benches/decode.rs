//! Decode throughput of recordings from page cache, in events per second.
//!
//! `cargo bench -p predator-sensor --bench decode` (`-- --json` for one JSON object at the end).
//! - AEDAT 2.0: the synthetic scene written by predator's own writer, one core.
//! - AEDAT 4.0: files dv-processing writes (uncompressed, LZ4, Zstd), read by predator
//!   (sequentially, and with packets decoded in parallel while order is kept) and, in the same
//!   run, by dv-processing's `MonoCameraRecording` through `../shared/peers/dv_read_aedat4.py`
//!   (the peers folder: `$PREDATOR_PEERS`, else `<workspace>/../shared/peers`).
//!
//! Every file is read once before timing, so all readers see it in the page cache. The AEDAT 4.0
//! readers take turns in rounds, so that load from elsewhere on a shared machine falls on all.

// The peer helpers of the interop tests (the bench uses only some of them).
#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use predator_sensor::aedat4::{Aedat4Reader, ParallelOptions};
use serde_json::{json, Value};

use predator_messages::DvsEvent;
use predator_sensor::aedat2::{Aedat2Reader, Aedat2Writer};
use predator_sensor::Packet;
use predator_sensor::{SyntheticParams, SyntheticSource};

const RUNS: usize = 5;
/// Rounds of the AEDAT 4.0 readers, each `RUNS` runs of predator's two and of dv-processing.
const ROUNDS: usize = 5;
/// Events per packet, as the replay asks for them.
const PACKET_EVENTS: usize = 8192;

fn write_aedat2(path: &Path, seconds: f64) -> u64 {
    let params = SyntheticParams {
        duration_s: seconds,
        event_rate_hz: 1_000_000.0,
        ..SyntheticParams::default()
    };
    let mut source = SyntheticSource::new(params).expect("synthetic params");
    let file = std::fs::File::create(path).expect("temp file");
    let mut writer = Aedat2Writer::new(std::io::BufWriter::new(file)).expect("writer");
    let mut batch: Vec<DvsEvent> = Vec::new();
    let mut n = 0;
    while source.next_batch(&mut batch).is_some() {
        writer.write_events(&batch).expect("write");
        n += batch.len() as u64;
    }
    writer.finish().expect("finish");
    n
}

fn read_aedat2(path: &Path) -> (u64, Duration) {
    let start = Instant::now();
    let file = std::fs::File::open(path).expect("open");
    let mut reader = Aedat2Reader::new(file).expect("header");
    let mut packet = Packet::default();
    let mut n = 0u64;
    let mut checksum = 0i64;
    while reader
        .next_packet(PACKET_EVENTS, &mut packet)
        .expect("decode")
    {
        n += packet.events.len() as u64;
        checksum = checksum.wrapping_add(packet.events.last().map_or(0, |e| e.t_us));
    }
    std::hint::black_box(checksum);
    (n, start.elapsed())
}

fn read_aedat4(path: &Path, workers: usize) -> (u64, Duration) {
    let start = Instant::now();
    let file = std::fs::File::open(path).expect("open");
    // The file itself: the reader buffers it (a BufReader around it would cost a copy).
    let mut reader = Aedat4Reader::new(file).expect("header");
    let mut n = 0u64;
    if workers <= 1 {
        let mut packet = Packet::default();
        while reader.next_packet(&mut packet).expect("decode") {
            n += packet.events.len() as u64;
        }
    } else {
        let options = ParallelOptions {
            workers,
            ahead: 4 * workers,
        };
        reader
            .for_each_parallel(options, |_, packet| {
                n += packet.events.len() as u64;
                ControlFlow::Continue(())
            })
            .expect("decode");
    }
    (n, start.elapsed())
}

/// The median of `values` (not empty).
fn median(values: &[f64]) -> f64 {
    let mut values = values.to_vec();
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Median of `RUNS` runs of `f` (events, time) in M events/s.
fn median_meps(mut f: impl FnMut() -> (u64, Duration), expect: u64) -> f64 {
    let _ = f(); // page cache, allocations
    let runs: Vec<f64> = (0..RUNS)
        .map(|_| {
            let (n, t) = f();
            assert_eq!(n, expect, "every event decoded");
            n as f64 / t.as_secs_f64() / 1e6
        })
        .collect();
    median(&runs)
}

fn peer_meps(python: &Path, path: &Path) -> Option<f64> {
    let peers = std::env::var_os("PREDATOR_PEERS")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::workspace().join("../shared/peers"));
    let out = std::process::Command::new(python)
        .arg(peers.join("dv_read_aedat4.py"))
        .arg(path)
        .output()
        .ok()?;
    if !out.status.success() {
        eprintln!("peer failed: {}", String::from_utf8_lossy(&out.stderr));
        return None;
    }
    let v: Value = serde_json::from_slice(&out.stdout).ok()?;
    v["median_meps"].as_f64()
}

/// Decoding threads of the parallel reader: the machine's cores, at least 2.
fn decoders() -> usize {
    std::thread::available_parallelism()
        .map_or(2, usize::from)
        .max(2)
}

/// One AEDAT 4.0 file's figures, in M events/s: each round's median of `RUNS` runs.
struct Aedat4Row {
    compression: &'static str,
    goal: f64,
    sequential: Vec<f64>,
    parallel: Vec<f64>,
    /// Empty when a dv-processing round failed.
    dv_processing: Vec<f64>,
}

impl Aedat4Row {
    /// The better of predator's two medians over dv-processing's.
    fn ratio(&self) -> Option<f64> {
        (!self.dv_processing.is_empty()).then(|| {
            median(&self.sequential).max(median(&self.parallel)) / median(&self.dv_processing)
        })
    }
}

/// `min-max` of `values`.
fn spread(values: &[f64]) -> String {
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{min:.1}-{max:.1}")
}

/// The AEDAT 4.0 files dv-processing writes, each read in `ROUNDS` rounds.
fn aedat4_rows(dir: &Path, events: u64) -> Vec<Aedat4Row> {
    let Some(python) = common::peer_python() else {
        println!("AEDAT 4.0: skipped, it needs dv-processing to write the files");
        return Vec::new();
    };
    let out = dir.to_str().expect("a UTF-8 temporary path");
    common::run_script(
        &python,
        &common::script("write_aedat4.py"),
        &[out, "--bench", &events.to_string()],
    );
    [("NONE", 1.0), ("LZ4", 1.5), ("ZSTD", 1.5)]
        .into_iter()
        .map(|(compression, goal)| {
            let path = dir.join(format!("bench_{compression}.aedat4"));
            // The three readers take turns, so that a burst of load on this shared machine
            // falls on all of them alike.
            let mut row = Aedat4Row {
                compression,
                goal,
                sequential: Vec::new(),
                parallel: Vec::new(),
                dv_processing: Vec::new(),
            };
            for _ in 0..ROUNDS {
                row.sequential
                    .push(median_meps(|| read_aedat4(&path, 1), events));
                row.parallel
                    .push(median_meps(|| read_aedat4(&path, decoders()), events));
                match peer_meps(&python, &path) {
                    Some(peer) => row.dv_processing.push(peer),
                    None => row.dv_processing.clear(),
                }
            }
            if row.dv_processing.len() < ROUNDS {
                row.dv_processing.clear();
            }
            row
        })
        .collect()
}

fn main() {
    let json = std::env::args().any(|a| a == "--json");
    let dir = std::env::temp_dir().join(format!("predator-decode-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("scene.aedat");
    let written = write_aedat2(&path, 20.0);
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = read_aedat2(&path); // into the page cache
    let mut runs: Vec<f64> = (0..RUNS)
        .map(|_| {
            let (n, t) = read_aedat2(&path);
            assert_eq!(n, written, "every event decoded");
            n as f64 / t.as_secs_f64() / 1e6
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    let (aedat2_best, aedat2_median) = (runs[RUNS - 1], runs[RUNS / 2]);
    println!(
        "decode from page cache, one core: {written} events ({:.0} MB), {RUNS} runs",
        bytes as f64 / 1e6
    );
    println!(
        "{:<28} {:>14} {:>14}",
        "format", "best M ev/s", "median M ev/s"
    );
    println!(
        "{:<28} {aedat2_best:>14.1} {aedat2_median:>14.1}   (goal: 150)",
        "AEDAT 2.0 (jAER)"
    );
    let aedat4_events = 5_000_000;
    let rows = aedat4_rows(&dir, aedat4_events);
    if !rows.is_empty() {
        println!();
        println!(
            "AEDAT 4.0 written by dv-processing, {aedat4_events} events, median M ev/s of {ROUNDS} \
             rounds ({} cores):",
            std::thread::available_parallelism().map_or(2, usize::from)
        );
        println!(
            "sequential: Aedat4Reader::next_packet on one thread; parallel: \
             Aedat4Reader::for_each_parallel ({} decoding threads); ratio: the better of the two \
             over dv-processing",
            decoders()
        );
        println!(
            "{:<8} {:>12} {:>12} {:>15} {:>10} {:>6}",
            "packets", "sequential", "parallel", "dv-processing", "ratio", "goal"
        );
        for row in &rows {
            let (peer, ratio) = match row.ratio() {
                Some(r) => (
                    format!("{:.1}", median(&row.dv_processing)),
                    format!("{r:.2}x"),
                ),
                None => ("-".into(), "-".into()),
            };
            println!(
                "{:<8} {:>12.1} {:>12.1} {peer:>15} {ratio:>10} {:>5.1}x",
                row.compression,
                median(&row.sequential),
                median(&row.parallel),
                row.goal
            );
        }
        // The rounds' spread: where the parallel reader moves while the one-thread readers do
        // not, the host took the other cores for a while.
        println!();
        println!("rounds, min-max M ev/s; parallel over sequential in the same round:");
        for row in &rows {
            let speedup: Vec<f64> = row
                .parallel
                .iter()
                .zip(&row.sequential)
                .map(|(p, s)| p / s)
                .collect();
            println!(
                "{:<8} sequential {:>13}  parallel {:>13}  dv-processing {:>13}  parallel/sequential {:.2}-{:.2}x",
                row.compression,
                spread(&row.sequential),
                spread(&row.parallel),
                if row.dv_processing.is_empty() { "-".to_string() } else { spread(&row.dv_processing) },
                speedup.iter().copied().fold(f64::INFINITY, f64::min),
                speedup.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            );
        }
    }
    if json {
        let aedat4: Vec<Value> = rows
            .iter()
            .map(|row| {
                let peer = (!row.dv_processing.is_empty()).then(|| median(&row.dv_processing));
                json!({"compression": row.compression,
                       "predator_meps": median(&row.sequential),
                       "predator_parallel_meps": median(&row.parallel),
                       "dv_processing_meps": peer, "ratio": row.ratio(), "goal_ratio": row.goal,
                       "rounds": {"predator": row.sequential, "predator_parallel": row.parallel,
                                  "dv_processing": row.dv_processing}})
            })
            .collect();
        println!(
            "{}",
            json!({"aedat2": {"events": written, "bytes": bytes, "best_meps": aedat2_best, "median_meps": aedat2_median},
                   "aedat4": aedat4})
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
