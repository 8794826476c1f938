//! Forward-pass latency, batch 1, one thread: each input side and instruction-set path, warm
//! and with 8 MiB written between frames (cold), against onnxruntime on the exported ONNX in
//! the same run, and the bound from the multiply-add count at the core's measured peak FMA rate.
//! Each median is the lowest of 3 rounds, ours and onnxruntime's alike.
//!
//! `cargo bench -p predator-inferencer --bench forward` prints a table; `-- --json` prints one
//! object for the 36x36 network on the best path:
//! `{"warm": {"predator_us", "onnxruntime_us"}, "cold": {...}, "limit_us", "isa", "shipped"}`,
//! `shipped` holding `warm` and `cold` again for the shipped weights on recorded inputs (the
//! rest: random weights on a random frame, whose inputs to each layer are rarely zero).
//! The peer is `$PREDATOR_PEER_PYTHON` (else `.venv/bin/python` of the workspace) running
//! `onnxruntime_bench.py` from `$PREDATOR_PEERS_DIR` (else `../shared/peers/` beside the
//! workspace); without it the table says the peer was skipped.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use predator_inferencer::{export_onnx, Arch, Inferencer, Isa, Model, SplitMix64};

const WARMUP: usize = 200;
const WARM_FRAMES: usize = 4000;
const COLD_FRAMES: usize = 2000;
const FLUSH_BYTES: usize = 8 << 20;
/// Rounds per measurement, ours and the peer's alike; the round of the lowest median counts
/// (this host is shared: a whole round can run beside a neighbour's burst).
const ROUNDS: usize = 3;

/// Median and 99th percentile in µs.
#[derive(Debug, Clone, Copy)]
struct Stats {
    median_us: f64,
    p99_us: f64,
}

fn stats(mut us: Vec<f64>) -> Stats {
    us.sort_by(f64::total_cmp);
    let at = |q: f64| us[((us.len() - 1) as f64 * q).round() as usize];
    Stats {
        median_us: at(0.5),
        p99_us: at(0.99),
    }
}

/// Times `frames` frames, the inputs in turn, writing `FLUSH_BYTES` between frames when
/// `flush`.
fn time(inf: &mut Inferencer, inputs: &[Vec<f32>], frames: usize, flush: bool) -> Stats {
    let mut out = vec![0.0f32; inf.outputs()];
    let mut junk = vec![0u8; if flush { FLUSH_BYTES } else { 0 }];
    for k in 0..WARMUP {
        inf.infer_slice(&inputs[k % inputs.len()], &mut out)
            .expect("infer");
    }
    let mut us = Vec::with_capacity(frames);
    for k in 0..frames {
        let input = &inputs[k % inputs.len()];
        for b in junk.iter_mut() {
            *b = b.wrapping_add(1);
        }
        std::hint::black_box(&mut junk);
        let t = Instant::now();
        inf.infer_slice(std::hint::black_box(input), &mut out)
            .expect("infer");
        std::hint::black_box(&mut out);
        us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    stats(us)
}

/// The peer's python and benchmark script, if both are there and it imports onnxruntime.
fn peer() -> Option<(PathBuf, PathBuf)> {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = std::env::var_os("PREDATOR_PEER_PYTHON")
        .map_or_else(|| workspace.join(".venv/bin/python"), PathBuf::from);
    let dir = std::env::var_os("PREDATOR_PEERS_DIR")
        .map_or_else(|| workspace.join("../shared/peers"), PathBuf::from);
    let script = dir.join("onnxruntime_bench.py");
    let works = Command::new(&python)
        .args(["-c", "import onnxruntime, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    (works && script.is_file()).then_some((python, script))
}

/// The round of the lowest median of [`ROUNDS`] runs of `run`.
fn best_round(mut run: impl FnMut() -> Option<Stats>) -> Option<Stats> {
    (0..ROUNDS)
        .filter_map(|_| run())
        .min_by(|a, b| a.median_us.total_cmp(&b.median_us))
}

/// onnxruntime's median and p99 on `onnx`, warm or flushed.
fn onnxruntime(peer: &(PathBuf, PathBuf), onnx: &Path, flush: bool) -> Option<Stats> {
    let mut cmd = Command::new(&peer.0);
    cmd.arg(&peer.1).arg(onnx);
    if flush {
        cmd.arg("--flush");
    }
    let out = cmd.output().ok().filter(|o| o.status.success())?;
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    Some(Stats {
        median_us: v["median_us"].as_f64()?,
        p99_us: v["p99_us"].as_f64()?,
    })
}

/// Peak multiply-adds per second of one core on `isa`: 12 independent FMA chains, the best of
/// 40 short runs (a shared machine preempts some of them).
fn peak_fma_per_s(isa: Isa) -> f64 {
    const ITERS: u64 = 2_000_000;
    let mut best = 0.0f64;
    for _ in 0..40 {
        let t = Instant::now();
        let lanes = fma_chains(isa, ITERS);
        best = best.max((lanes * 12 * ITERS) as f64 / t.elapsed().as_secs_f64());
    }
    best
}

/// Runs `iters` rounds of 12 independent FMAs; returns the lanes per FMA.
fn fma_chains(isa: Isa, iters: u64) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx512 {
            // SAFETY: `Isa::Avx512` comes from `Isa::best()`, which detected AVX-512F.
            unsafe { x86::chains512(iters) };
            return 16;
        }
        if isa == Isa::Avx2 {
            // SAFETY: `Isa::Avx2` comes from `Isa::best()`, which detected AVX2 and FMA.
            unsafe { x86::chains256(iters) };
            return 8;
        }
    }
    let mut acc = [[1.0f32; 4]; 12];
    let (a, b) = (
        std::hint::black_box(0.999_99f32),
        std::hint::black_box(1e-6f32),
    );
    for _ in 0..iters {
        for v in acc.iter_mut() {
            for x in v.iter_mut() {
                *x = x.mul_add(a, b);
            }
        }
    }
    std::hint::black_box(acc);
    4
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    macro_rules! chains {
        ($name:ident, $feat:literal, $t:ty, $set1:ident, $fma:ident) => {
            #[target_feature(enable = $feat)]
            pub unsafe fn $name(iters: u64) {
                let a = $set1(std::hint::black_box(0.999_99));
                let b = $set1(std::hint::black_box(1e-6));
                let mut acc: [$t; 12] = [$set1(1.0); 12];
                for _ in 0..iters {
                    for v in acc.iter_mut() {
                        *v = $fma(*v, a, b);
                    }
                }
                std::hint::black_box(acc);
            }
        };
    }
    chains!(
        chains256,
        "avx2,fma",
        __m256,
        _mm256_set1_ps,
        _mm256_fmadd_ps
    );
    chains!(
        chains512,
        "avx512f",
        __m512,
        _mm512_set1_ps,
        _mm512_fmadd_ps
    );
}

fn random_frame(n: usize) -> Vec<f32> {
    let mut rng = SplitMix64::new(0);
    (0..n).map(|_| rng.unit()).collect()
}

/// The shipped weights and 16 CNN inputs of the held-out simulator recording (seed 201, never
/// trained on; `predator frames sim-seed201.aedat --json`, every 190th from the 95th, as f32):
/// the network and the inputs the pipeline runs, whose zeros the FC kernel skips.
fn shipped() -> (Model, Vec<Vec<f32>>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = Model::load(root.join("../../models/pred18.safetensors")).expect("shipped weights");
    let bytes = std::fs::read(root.join("benches/heldout-seed201.f32")).expect("bench inputs");
    let side = model.arch().input_side;
    let frames = bytes
        .chunks_exact(4 * side * side)
        .map(|f| {
            f.chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        })
        .collect();
    (model, frames)
}

fn main() {
    let json = std::env::args().any(|a| a == "--json");
    let best = Isa::best();
    let peak = peak_fma_per_s(best);
    let peer = peer();
    let dir = std::env::temp_dir().join(format!("predator-forward-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    let sides: &[usize] = if json { &[36] } else { &[36, 54, 72] };
    if !json {
        println!(
            "peak FMA rate of one core ({best}, 12 independent chains): {:.1} G multiply-adds/s",
            peak / 1e9
        );
        if peer.is_none() {
            println!("onnxruntime peer skipped (set PREDATOR_PEER_PYTHON to a python with onnxruntime and numpy)");
        }
        println!(
            "{:>5} {:>9} {:>6} {:>10} {:>9} {:>9} {:>9} {:>9} {:>7} {:>8} {:>7}",
            "net",
            "path",
            "cache",
            "MACs",
            "median",
            "p99",
            "ort med",
            "ort p99",
            "ort/us",
            "limit",
            "us/lim"
        );
    }
    // The random network on a random frame (every side), then the shipped one on recorded
    // inputs (36).
    let mut cases: Vec<(String, Model, Vec<Vec<f32>>)> = sides
        .iter()
        .map(|&side| {
            let model = Model::random(&Arch::pred18(side), 1).expect("model");
            (side.to_string(), model, vec![random_frame(side * side)])
        })
        .collect();
    let (model, frames) = shipped();
    cases.push(("36s".into(), model, frames));
    let mut report = serde_json::Map::new();
    for (label, model, inputs) in &cases {
        let macs = model.arch().macs();
        let limit_us = macs as f64 / peak * 1e6;
        let onnx = dir.join(format!("pred18-{label}.onnx"));
        export_onnx(model, &onnx).expect("export");
        let ort = |flush| best_round(|| peer.as_ref().and_then(|p| onnxruntime(p, &onnx, flush)));
        let (ort_warm, ort_cold) = (ort(false), ort(true));
        let isas = if json { vec![best] } else { Isa::available() };
        for isa in isas {
            let mut inf = Inferencer::with_isa(model, isa).expect("available");
            let mut time = |frames, flush| {
                best_round(|| Some(time(&mut inf, inputs, frames, flush))).expect("rounds")
            };
            let warm = time(WARM_FRAMES, false);
            let cold = time(COLD_FRAMES, true);
            if json {
                let o = |s: Option<Stats>| s.map(|s| s.median_us);
                let v = serde_json::json!({
                    "warm": {"predator_us": warm.median_us, "onnxruntime_us": o(ort_warm)},
                    "cold": {"predator_us": cold.median_us, "onnxruntime_us": o(ort_cold)},
                });
                if label == "36s" {
                    report.insert("shipped".into(), v);
                } else {
                    report.extend(v.as_object().cloned().unwrap_or_default());
                    report.insert("limit_us".into(), limit_us.into());
                    report.insert("isa".into(), isa.name().into());
                }
                continue;
            }
            for (cache, s, o) in [("warm", warm, ort_warm), ("cold", cold, ort_cold)] {
                let (om, op, ratio) = match o {
                    Some(o) => (
                        format!("{:.1}", o.median_us),
                        format!("{:.1}", o.p99_us),
                        format!("{:.2}x", o.median_us / s.median_us),
                    ),
                    None => ("skipped".into(), "-".into(), "-".into()),
                };
                println!("{label:>5} {isa:>9} {cache:>6} {macs:>10} {:>9.1} {:>9.1} {om:>9} {op:>9} {ratio:>7} {limit_us:>8.1} {:>7.2}",
                    s.median_us, s.p99_us, s.median_us / limit_us);
            }
        }
    }
    if json {
        println!("{}", serde_json::Value::Object(report));
        if peer.is_none() {
            eprintln!("onnxruntime peer skipped");
        }
    } else {
        println!("net 36, 54, 72: random weights, one random frame; 36s: the shipped weights on 16 recorded inputs in turn");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
