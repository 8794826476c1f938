//! World benchmark: [`World::step`] at the stage's 1 ms step, and one laser scan, on one
//! thread, printed as a markdown table (median of several timed passes after a warm-up).
//!
//! `cargo bench -p predator-world`
//!
//! The scene is the default arena with two obstacles and an evasive prey at 1 m/s, the
//! predator driven by [`PredatorAutopilot`] (its time is not counted in the world step: its
//! commands are recorded in a first pass and replayed), the same seed every run.

use std::hint::black_box;
use std::time::{Duration, Instant};

use predator_world::{
    AutopilotParams, Obstacle, PeopleParams, PredatorAutopilot, Twist, World, WorldParams,
};

/// Steps per pass: 20 s of sim time at 1 ms.
const STEPS: usize = 20_000;
/// Timed passes per row (after one warm-up pass).
const RUNS: usize = 7;
/// Scans per pass in the scan row.
const SCANS: usize = 2_000;

fn params(people: usize) -> WorldParams {
    WorldParams {
        seed: 3,
        obstacles: vec![
            Obstacle::Box {
                x_m: 4.75,
                y_m: 3.35,
                half_x_m: 0.5,
                half_y_m: 0.8,
                yaw_rad: 0.3,
                height_m: 1.0,
            },
            Obstacle::Cylinder {
                x_m: 2.0,
                y_m: 2.0,
                radius_m: 0.3,
                height_m: 1.0,
            },
        ],
        people: PeopleParams {
            count: people,
            ..PeopleParams::default()
        },
        ..WorldParams::default()
    }
}

/// The autopilot's commands for a run of `params`, one per step.
fn commands(params: &WorldParams) -> Vec<Twist> {
    let mut world = World::new(params).expect("valid params");
    let mut pilot = PredatorAutopilot::new(&AutopilotParams::default()).expect("valid autopilot");
    (0..STEPS)
        .map(|_| {
            let cmd = pilot.twist(&world);
            world.set_predator_cmd(cmd, world.time_us());
            world.step(0.001).expect("valid step");
            cmd
        })
        .collect()
}

/// One pass of [`STEPS`] steps replaying `cmds`: the time, and the scans returned.
fn step_pass(params: &WorldParams, cmds: &[Twist]) -> (Duration, usize) {
    let mut world = World::new(params).expect("valid params");
    let mut scans = 0;
    let start = Instant::now();
    for cmd in cmds {
        world.set_predator_cmd(*cmd, world.time_us());
        let out = world.step(black_box(0.001)).expect("valid step");
        scans += usize::from(out.scan.is_some());
        black_box(&out);
    }
    (start.elapsed(), scans)
}

/// One pass of [`SCANS`] scans of the same state.
fn scan_pass(params: &WorldParams) -> Duration {
    let mut world = World::new(params).expect("valid params");
    let start = Instant::now();
    for _ in 0..SCANS {
        black_box(world.scan());
    }
    start.elapsed()
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    println!("| case | per call | sim-time factor |");
    println!("|---|---|---|");
    for (people, laser) in [(0usize, true), (2, true), (2, false)] {
        let mut p = params(people);
        if !laser {
            p.laser.rate_hz = 0.1; // one scan in the first step only
        }
        let cmds = commands(&p);
        step_pass(&p, &cmds);
        let times: Vec<Duration> = (0..RUNS).map(|_| step_pass(&p, &cmds).0).collect();
        let t = median(times);
        let ns = t.as_nanos() as f64 / STEPS as f64;
        // Real-time factor of the world alone: sim seconds per wall second.
        let factor = (STEPS as f64 * 1e-3) / t.as_secs_f64();
        let what = if laser {
            "laser at 40 Hz included"
        } else {
            "no laser"
        };
        println!("| world step, 1 ms, {people} people ({what}) | {ns:.0} ns/step | {factor:.0}x |");
    }
    let p = params(2);
    scan_pass(&p);
    let t = median((0..RUNS).map(|_| scan_pass(&p)).collect());
    let us = t.as_secs_f64() * 1e6 / SCANS as f64;
    println!("| laser scan, 1081 beams, 2 obstacles, 2 people, prey | {us:.1} µs/scan | - |");
}
