//! Extractor benchmark: CNN outputs per second through [`Extractor::push`] on one thread, for
//! a few configurations, printed as a markdown table.
//!
//! `cargo bench -p predator-extractor --bench throughput`
//!
//! The input is a fixed pseudo-random sequence (same seed every run) of softmax outputs whose
//! winning class wanders between neighbours, at 100 outputs per second of sensor and host time.

use std::hint::black_box;
use std::time::{Duration, Instant};

use predator_extractor::{Extractor, ExtractorParams};
use predator_messages::{CnnOutput, CNN_OUTPUTS};

/// Outputs in the sequence.
const OUTPUTS: usize = 400_000;
/// Timed passes per configuration (after one warm-up pass).
const RUNS: usize = 7;
/// Sensor and host time between two outputs: 10 ms.
const STEP_US: i64 = 10_000;

/// xorshift64*: small, fast, and the same sequence everywhere.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in `0..1`.
    fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// The sequence: a class that stays with probability 0.95 and otherwise moves to a random class,
/// its logit raised by 3 over unit-range noise on all ten, then softmax.
fn generate() -> Vec<CnnOutput> {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut class = 3usize;
    (0..OUTPUTS)
        .map(|i| {
            if rng.unit() > 0.95 {
                class = (rng.next_u64() % CNN_OUTPUTS as u64) as usize;
            }
            let mut logits = [0f32; CNN_OUTPUTS];
            for (k, l) in logits.iter_mut().enumerate() {
                *l = 2.0 * rng.unit() + if k == class { 3.0 } else { 0.0 };
            }
            let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let exp = logits.map(|l| (l - max).exp());
            let sum: f32 = exp.iter().sum();
            let mut out = CnnOutput {
                probabilities: exp.map(|e| (e / sum).min(1.0)),
                ..Default::default()
            };
            out.stamp.seq = i as u64;
            out.stamp.origin_t_us = i as i64 * STEP_US;
            out
        })
        .collect()
}

/// One pass over `outputs` with a fresh extractor: the time and the positions published.
fn pass(outputs: &[CnnOutput], params: &ExtractorParams) -> (Duration, usize) {
    let mut extractor = Extractor::new(params).expect("valid params");
    let mut published = 0usize;
    let start = Instant::now();
    for out in black_box(outputs) {
        let host_ns = out.stamp.origin_t_us as u64 * 1000;
        if let Some(p) = extractor.push(out, host_ns).expect("valid outputs") {
            black_box(&p);
            published += 1;
        }
    }
    (start.elapsed(), published)
}

fn main() {
    let outputs = generate();
    let defaults = ExtractorParams::default();
    let off = ExtractorParams::unfiltered();
    let on_change = ExtractorParams {
        quantize: true,
        publish_on_change_only: true,
        ..Default::default()
    };
    let configurations = [
        ("defaults", defaults),
        ("all filters and constraints off", off),
        ("defaults + quantised + on-change", on_change),
    ];

    println!("{OUTPUTS} pseudo-random CNN outputs at 100/s, one thread, median of {RUNS} passes\n");
    println!("| configuration | outputs/s | ns per output | published |");
    println!("|---|---:|---:|---:|");
    for (name, params) in &configurations {
        let _ = pass(&outputs, params);
        let mut published = 0;
        let mut runs: Vec<Duration> = (0..RUNS)
            .map(|_| {
                let (d, p) = pass(&outputs, params);
                published = p;
                d
            })
            .collect();
        runs.sort();
        let median = runs[RUNS / 2].as_secs_f64();
        println!(
            "| {name} | {:.1} M | {:.1} | {published} |",
            OUTPUTS as f64 / median / 1e6,
            median * 1e9 / OUTPUTS as f64,
        );
    }
}
