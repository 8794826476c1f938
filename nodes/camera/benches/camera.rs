//! The camera alone: real-time factor at 240x180 and render_hz 1000 on one core, events per
//! simulated second, ns per pixel per render, with the render and the DVS model timed apart.
//! The scene is [`Scene::demo`] with the prey crossing the view at 1 m/s and the camera turning
//! at 0.1 rad/s (one row at 1 rad/s, for a high event rate). `cargo bench -p predator-camera --bench camera [-- SECONDS [ROUNDS]]` (default 2 s, 5
//! rounds); the table gives the best round by thread CPU time (ns per pixel of the best),
//! the median, and the best round's wall-clock factor.

use std::hint::black_box;
use std::time::Instant;

use predator_camera::render::Renderer;
use predator_camera::{CameraParams, DavisSim, Scene, PIXELS};

/// The scene at render `i` (1 ms apart): the prey moving to the camera's right at 1 m/s,
/// back and forth over 3 m, the camera turning at 0.1 rad/s (back and forth over 0.4 rad).
/// `turn` is the camera's turn rate in rad/s; `None` is a still scene.
fn scene_at(base: &Scene, i: i64, turn: Option<f64>) -> Scene {
    let mut s = base.clone();
    if let Some(rate) = turn {
        let t = i as f64 * 1e-3;
        let tri = |t: f64, period: f64| {
            let f = (t / period).fract();
            if f < 0.5 {
                f * 2.0
            } else {
                2.0 - f * 2.0
            }
        };
        if let Some(p) = s.prey.as_mut() {
            p.y = 5.0 - 3.0 * tri(t, 6.0);
        }
        s.camera.yaw = -0.2 + 0.4 * tri(t, 0.8 / rate);
    }
    s
}

/// CPU time of this thread, in seconds: what the camera used even when the shared host is
/// busy (wall time is also kept).
fn cpu_s() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// The camera's slow turn, rad/s.
const SLOW: Option<f64> = Some(0.1);

struct Row {
    name: &'static str,
    wall_s: f64,
    cpu_s: f64,
    sim_s: f64,
    events: usize,
}

fn run(name: &'static str, params: &CameraParams, moving: Option<f64>, renders: i64) -> Row {
    let base = Scene::demo();
    let mut sim = DavisSim::new(params).expect("valid params");
    let mut events = Vec::with_capacity(1 << 20);
    let mut total = 0;
    // Warm up: one step to start the pixels.
    sim.step(&scene_at(&base, 0, moving), 0, &mut events)
        .expect("first");
    let (start, cpu) = (Instant::now(), cpu_s());
    for i in 1..=renders {
        let scene = scene_at(&base, i, moving);
        events.clear();
        let truth = sim.step(&scene, i * 1000, &mut events).expect("increasing");
        black_box(truth);
        while let Some(frame) = sim.take_aps_frame() {
            black_box(frame);
        }
        total += events.len();
    }
    Row {
        name,
        wall_s: start.elapsed().as_secs_f64(),
        cpu_s: cpu_s() - cpu,
        sim_s: renders as f64 * 1e-3,
        events: total,
    }
}

fn render_only(renders: i64) -> Row {
    let base = Scene::demo();
    let mut r = Renderer::new(CameraParams::default().focal_px(), 0);
    let (start, cpu) = (Instant::now(), cpu_s());
    for i in 1..=renders {
        r.render(&scene_at(&base, i, SLOW), 1.0, 1.0);
        black_box(&r.image);
    }
    Row {
        name: "render only (moving)",
        wall_s: start.elapsed().as_secs_f64(),
        cpu_s: cpu_s() - cpu,
        sim_s: renders as f64 * 1e-3,
        events: 0,
    }
}

/// Best and median of `rounds` runs of `case`, by CPU time (a burst of load on the shared
/// host slows a round, never speeds one up).
fn rounds(rounds: usize, mut case: impl FnMut() -> Row) -> (Row, f64) {
    let mut all: Vec<Row> = (0..rounds).map(|_| case()).collect();
    all.sort_by(|a, b| a.cpu_s.total_cmp(&b.cpu_s));
    let median = all[all.len() / 2].cpu_s;
    (all.swap_remove(0), median)
}

fn main() {
    let mut args = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse::<f64>().ok());
    let seconds = args.next().unwrap_or(2.0);
    let n_rounds = args.next().unwrap_or(5.0).max(1.0) as usize;
    let renders = (seconds * 1000.0) as i64;
    let noisy = CameraParams::default();
    let quiet = CameraParams::noiseless();
    let smooth = CameraParams {
        subcolumns: 2,
        ..CameraParams::default()
    };
    let rows = [
        rounds(n_rounds, || {
            run("noise on, moving (goal >= 4x)", &noisy, SLOW, renders)
        }),
        rounds(n_rounds, || run("noise on, static", &noisy, None, renders)),
        rounds(n_rounds, || run("noise off, moving", &quiet, SLOW, renders)),
        rounds(n_rounds, || {
            run("noise on, moving, subcolumns 2", &smooth, SLOW, renders)
        }),
        rounds(n_rounds, || {
            run("noise on, turning at 1 rad/s", &noisy, Some(1.0), renders)
        }),
        rounds(n_rounds, || render_only(renders)),
    ];
    println!(
        "camera bench: 240x180, render_hz 1000, {seconds} simulated s per round, {n_rounds} rounds, one thread"
    );
    println!("x realtime = simulated s / CPU s of the thread (best round, median); wall = same by wall clock (best round)");
    println!(
        "{:<31} {:>10} {:>9} {:>7} {:>13} {:>15}",
        "case", "x realtime", "(median)", "(wall)", "events/sim s", "ns/pixel/render"
    );
    for (r, median) in &rows {
        let ns = r.cpu_s * 1e9 / (r.sim_s * 1000.0 * PIXELS as f64);
        println!(
            "{:<31} {:>10.2} {:>9.2} {:>7.2} {:>13.0} {:>15.2}",
            r.name,
            r.sim_s / r.cpu_s,
            r.sim_s / median,
            r.sim_s / r.wall_s,
            r.events as f64 / r.sim_s,
            ns
        );
    }
}
