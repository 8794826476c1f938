//! The chase report of a simulated run: what the world stage scored (captures, collisions,
//! distance), how well perception did against the ground truth (10-class accuracy, bearing
//! error), the latency from the sensor to the Twist, and a top-down SVG picture of both
//! trajectories. No IPC here: the launcher feeds it the samples it reads.

use std::collections::VecDeque;
use std::fmt::Write as _;

use predator_messages::{
    ChaseSummary, CnnOutput, ControllerState, GroundTruth, Obstacle, PreyPosition, WorldState,
    BEARING_MAX_DEG, BODY_PREDATOR, BODY_PREY, CNN_OUTPUTS, INPUT_ORIGIN_APS, OBSTACLE_CYLINDER,
    PREY_BEHAVIOUR_NAMES,
};
use predator_oracle::{Oracle, OracleParams};
use serde_json::{json, Value};

/// How much sensor time of ground truth is kept to match late outputs against.
const TRUTH_WINDOW_US: i64 = 2_000_000;
/// Trajectory sample spacing in µs of simulation time.
const TRAJECTORY_STEP_US: i64 = 50_000;
/// The camera's horizontal field of view in degrees (the bearing error's scale).
pub const FOV_DEG: f64 = 2.0 * BEARING_MAX_DEG;

/// One trajectory sample: simulation time, predator pose, prey position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Simulation time in s.
    pub t_s: f64,
    /// Predator x, y in m.
    pub predator: (f64, f64),
    /// Prey x, y in m.
    pub prey: (f64, f64),
}

/// A hit counter: how many of how many.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Score {
    hits: u64,
    total: u64,
}

impl Score {
    fn add(&mut self, hit: bool) {
        self.hits += u64::from(hit);
        self.total += 1;
    }

    /// The fraction, or `None` with nothing counted.
    fn ratio(&self) -> Option<f64> {
        (self.total > 0).then(|| self.hits as f64 / self.total as f64)
    }
}

/// Collects a simulated run's samples and makes its report.
#[derive(Debug)]
pub struct ChaseRecorder {
    oracle: Oracle,
    arena_m: (f64, f64),
    obstacles: Vec<Obstacle>,
    track: Vec<TrackPoint>,
    next_sample_us: i64,
    last_pose: Option<(f64, f64)>,
    summary: Option<ChaseSummary>,
    captures_at: Vec<(f64, f64)>,
    collisions_at: Vec<(f64, f64)>,
    truths: VecDeque<(i64, usize, Option<f32>)>,
    all: Score,
    dvs: Score,
    aps: Score,
    bearing_abs_err_deg: Vec<f64>,
    latencies_us: Vec<f64>,
    last_state_origin_ns: Option<u64>,
}

impl Default for ChaseRecorder {
    fn default() -> Self {
        Self::new()
    }
}

impl ChaseRecorder {
    /// An empty recorder; truths are classed by the oracle's default rule (as the dataset is).
    pub fn new() -> Self {
        Self {
            oracle: Oracle::new(&OracleParams::default()).expect("the defaults are valid"),
            arena_m: (0.0, 0.0),
            obstacles: Vec::new(),
            track: Vec::new(),
            next_sample_us: 0,
            last_pose: None,
            summary: None,
            captures_at: Vec::new(),
            collisions_at: Vec::new(),
            truths: VecDeque::new(),
            all: Score::default(),
            dvs: Score::default(),
            aps: Score::default(),
            bearing_abs_err_deg: Vec::new(),
            latencies_us: Vec::new(),
            last_state_origin_ns: None,
        }
    }

    /// A world state: the arena, and a trajectory sample every 50 ms of simulation time.
    pub fn world(&mut self, w: &WorldState) {
        let (Some(bodies), Some(obstacles)) = (w.bodies(), w.obstacles()) else {
            return;
        };
        self.arena_m = (f64::from(w.arena_width_m), f64::from(w.arena_depth_m));
        if self.obstacles.len() != obstacles.len() {
            self.obstacles = obstacles.to_vec();
        }
        let find = |kind| bodies.iter().find(|b| b.kind == kind);
        let (Some(pred), Some(prey)) = (find(BODY_PREDATOR), find(BODY_PREY)) else {
            return;
        };
        self.last_pose = Some((pred.x_m, pred.y_m));
        if w.sim_time_us < self.next_sample_us.saturating_sub(TRAJECTORY_STEP_US) {
            // A restarted world: a new track.
            self.next_sample_us = 0;
        }
        if w.sim_time_us >= self.next_sample_us {
            self.track.push(TrackPoint {
                t_s: w.sim_time_us as f64 / 1e6,
                predator: (pred.x_m, pred.y_m),
                prey: (prey.x_m, prey.y_m),
            });
            self.next_sample_us = w.sim_time_us + TRAJECTORY_STEP_US;
        }
    }

    /// A chase summary: the newest is the score; new captures and collisions are marked where
    /// the predator is.
    pub fn summary(&mut self, s: &ChaseSummary) {
        let (captures, collisions) = self
            .summary
            .map_or((0, 0), |old| (old.captures, old.predator_collisions));
        if let Some(at) = self.last_pose {
            for _ in captures..s.captures {
                self.captures_at.push(at);
            }
            for _ in collisions..s.predator_collisions {
                self.collisions_at.push(at);
            }
        }
        self.summary = Some(*s);
    }

    /// A ground truth, to score the outputs computed from data of its time.
    pub fn truth(&mut self, g: &GroundTruth) {
        let Ok(class) = self.oracle.class(g) else {
            return;
        };
        let t = g.stamp.origin_t_us;
        if self.truths.back().is_some_and(|(last, _, _)| t < *last) {
            self.truths.clear(); // time went backwards: a new source
        }
        let bearing = (g.has_target == 1 && g.bearing_deg.is_finite()).then_some(g.bearing_deg);
        self.truths.push_back((t, class, bearing));
        while self
            .truths
            .front()
            .is_some_and(|(first, _, _)| t - first > TRUTH_WINDOW_US)
        {
            self.truths.pop_front();
        }
    }

    /// The newest truth at or before `t_us`.
    fn truth_at(&self, t_us: i64) -> Option<(usize, Option<f32>)> {
        let i = self.truths.partition_point(|(t, _, _)| *t <= t_us);
        i.checked_sub(1)
            .map(|i| (self.truths[i].1, self.truths[i].2))
    }

    /// A CNN output, scored against the truth at its input's time.
    pub fn cnn_output(&mut self, o: &CnnOutput) {
        let Some((class, _)) = self.truth_at(o.stamp.origin_t_us) else {
            return;
        };
        let best = (0..CNN_OUTPUTS)
            .max_by(|&a, &b| o.probabilities[a].total_cmp(&o.probabilities[b]))
            .unwrap_or(0);
        let hit = best == class;
        self.all.add(hit);
        if o.input_origin == INPUT_ORIGIN_APS {
            self.aps.add(hit);
        } else {
            self.dvs.add(hit);
        }
    }

    /// A prey position, its bearing scored against the true one while the prey is visible.
    pub fn position(&mut self, p: &PreyPosition) {
        if let Some((_, Some(truth))) = self.truth_at(p.stamp.origin_t_us) {
            self.bearing_abs_err_deg
                .push((f64::from(p.bearing_deg) - f64::from(truth)).abs());
        }
    }

    /// A controller state: the first for each new position is the latency from the sensor's
    /// publish of the data to the Twist written (the controller publishes its state right
    /// after writing the Twist).
    pub fn controller(&mut self, s: &ControllerState) {
        let origin = s.stamp.origin_host_ns;
        if origin == 0 || self.last_state_origin_ns == Some(origin) {
            return;
        }
        self.last_state_origin_ns = Some(origin);
        let ns = s.stamp.published_host_ns.saturating_sub(origin);
        self.latencies_us.push(ns as f64 / 1000.0);
    }

    /// The report's `chase`, `perception` and `latency_us` sections as JSON (a value that is
    /// undefined, as an accuracy over no inputs, is `null`).
    pub fn json(&self) -> Value {
        let s = self.summary.unwrap_or_default();
        let listed = (s.listed_captures as usize).min(s.time_to_capture_s.len());
        let behaviour = PREY_BEHAVIOUR_NAMES
            .get(usize::from(s.prey_behaviour))
            .copied()
            .unwrap_or("unknown");
        let mae = mean(&self.bearing_abs_err_deg);
        json!({
            "chase": {
                "sim_time_s": s.sim_time_us as f64 / 1e6,
                "captures": s.captures,
                "time_to_capture_s": &s.time_to_capture_s[..listed],
                "collisions": s.collisions,
                "predator_collisions": s.predator_collisions,
                "distance_m": s.predator_distance_m,
                "prey_behaviour": behaviour,
                "prey_speed_mps": s.prey_speed_mps,
            },
            "perception": {
                "cnn_inputs": self.all.total,
                "cnn_inputs_dvs": self.dvs.total,
                "cnn_inputs_aps": self.aps.total,
                "cnn_accuracy": self.all.ratio(),
                "cnn_accuracy_dvs": self.dvs.ratio(),
                "cnn_accuracy_aps": self.aps.ratio(),
                "bearing_samples": self.bearing_abs_err_deg.len(),
                "bearing_mae_deg": mae,
                "bearing_mae_pct_fov": mae.map(|m| 100.0 * m / FOV_DEG),
            },
            "latency_us": {
                "samples": self.latencies_us.len(),
                "p50": quantile(&self.latencies_us, 0.5),
                "p99": quantile(&self.latencies_us, 0.99),
            },
        })
    }

    /// The report's chase section for people.
    pub fn table(&self) -> String {
        let v = self.json();
        let num = |x: &Value| x.as_f64().map_or("-".to_string(), |f| format!("{f:.3}"));
        let pct = |x: &Value| {
            x.as_f64()
                .map_or("-".to_string(), |f| format!("{:.1}%", 100.0 * f))
        };
        let c = &v["chase"];
        let p = &v["perception"];
        let l = &v["latency_us"];
        let mut out = String::new();
        let _ = writeln!(
            out,
            "chase: {:.1} s simulated, {} captures, {} collisions ({} of the predator), predator drove {:.1} m, prey {} at {:.2} m/s",
            c["sim_time_s"].as_f64().unwrap_or(0.0),
            c["captures"],
            c["collisions"],
            c["predator_collisions"],
            c["distance_m"].as_f64().unwrap_or(0.0),
            c["prey_behaviour"].as_str().unwrap_or("?"),
            c["prey_speed_mps"].as_f64().unwrap_or(f64::NAN),
        );
        let times: Vec<String> = c["time_to_capture_s"]
            .as_array()
            .map(|a| a.iter().map(num).collect())
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  time to capture (s): {}",
            if times.is_empty() {
                "-".into()
            } else {
                times.join(", ")
            }
        );
        let _ = writeln!(
            out,
            "perception: {} CNN outputs, accuracy {} (DVS {} of {}, APS {} of {}), bearing error {} deg = {} of the field of view over {} outputs",
            p["cnn_inputs"],
            pct(&p["cnn_accuracy"]),
            pct(&p["cnn_accuracy_dvs"]),
            p["cnn_inputs_dvs"],
            pct(&p["cnn_accuracy_aps"]),
            p["cnn_inputs_aps"],
            num(&p["bearing_mae_deg"]),
            p["bearing_mae_pct_fov"].as_f64().map_or("-".into(), |f| format!("{f:.1}%")),
            p["bearing_samples"],
        );
        let _ = writeln!(
            out,
            "latency sensor -> Twist: p50 {} µs, p99 {} µs over {} commands",
            num(&l["p50"]),
            num(&l["p99"]),
            l["samples"],
        );
        out
    }

    /// A top-down SVG of the arena, the obstacles, both trajectories, the captures (green
    /// rings) and the predator's collisions (black crosses).
    pub fn svg(&self) -> String {
        const PX: f64 = 80.0; // pixels per metre
        const MARGIN: f64 = 20.0;
        let (w, d) = self.arena_m;
        let (width, height) = (w * PX + 2.0 * MARGIN, d * PX + 2.0 * MARGIN + 30.0);
        // World y up, SVG y down.
        let at = |x: f64, y: f64| (MARGIN + x * PX, MARGIN + (d - y) * PX);
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" \
             viewBox=\"0 0 {width:.0} {height:.0}\" font-family=\"sans-serif\" font-size=\"13\">\n\
             <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
             <rect x=\"{MARGIN}\" y=\"{MARGIN}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#f4f4f0\" \
             stroke=\"#333\" stroke-width=\"3\"/>\n",
            w * PX,
            d * PX
        );
        for o in &self.obstacles {
            let (cx, cy) = at(o.x_m, o.y_m);
            if o.kind == OBSTACLE_CYLINDER {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{:.1}\" fill=\"#999\"/>",
                    f64::from(o.half_x_m) * PX
                );
            } else {
                let (hx, hy) = (f64::from(o.half_x_m) * PX, f64::from(o.half_y_m) * PX);
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#999\" \
                     transform=\"rotate({:.1} {cx:.1} {cy:.1})\"/>",
                    cx - hx,
                    cy - hy,
                    2.0 * hx,
                    2.0 * hy,
                    -o.yaw_rad.to_degrees()
                );
            }
        }
        // One polyline per stretch: a respawn (a jump of more than 1 m between two samples 50 ms
        // apart) starts a new one instead of drawing a line across the arena.
        let stretches = |points: &mut dyn Iterator<Item = (f64, f64)>| {
            let mut lines: Vec<Vec<String>> = Vec::new();
            let mut last: Option<(f64, f64)> = None;
            for (x, y) in points {
                let jump = last.is_none_or(|(lx, ly)| (x - lx).hypot(y - ly) > 1.0);
                if jump {
                    lines.push(Vec::new());
                }
                let (px, py) = at(x, y);
                if let Some(line) = lines.last_mut() {
                    line.push(format!("{px:.1},{py:.1}"));
                }
                last = Some((x, y));
            }
            lines
        };
        for (colour, lines) in [
            ("#c0392b", stretches(&mut self.track.iter().map(|p| p.prey))),
            (
                "#2471a3",
                stretches(&mut self.track.iter().map(|p| p.predator)),
            ),
        ] {
            for points in lines {
                let _ = writeln!(
                    s,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" \
                     stroke-opacity=\"0.8\"/>",
                    points.join(" ")
                );
            }
        }
        for &(x, y) in &self.captures_at {
            let (px, py) = at(x, y);
            let _ = writeln!(
                s,
                "<circle cx=\"{px:.1}\" cy=\"{py:.1}\" r=\"9\" fill=\"none\" stroke=\"#1e8449\" stroke-width=\"3\"/>"
            );
        }
        for &(x, y) in &self.collisions_at {
            let (px, py) = at(x, y);
            let _ = writeln!(
                s,
                "<path d=\"M{:.1},{:.1} l12,12 m0,-12 l-12,12\" stroke=\"black\" stroke-width=\"3\"/>",
                px - 6.0,
                py - 6.0
            );
        }
        let summary = self.summary.unwrap_or_default();
        let _ = writeln!(
            s,
            "<text x=\"{MARGIN}\" y=\"{:.0}\">predator (blue), prey (red), {} captures (green), \
             {} predator collisions (black) in {:.1} s</text>\n</svg>",
            height - 10.0,
            summary.captures,
            summary.predator_collisions,
            summary.sim_time_us as f64 / 1e6
        );
        s
    }

    /// Trajectory samples so far.
    pub fn track(&self) -> &[TrackPoint] {
        &self.track
    }
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The `q` quantile (nearest rank) of `v`, `None` when empty.
fn quantile(v: &[f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut sorted = v.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    Some(sorted[rank - 1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_messages::{BodyState, Stamp, BODY_PERSON};

    fn stamp(t_us: i64) -> Stamp {
        Stamp {
            origin_t_us: t_us,
            ..Stamp::default()
        }
    }

    fn truth(t_us: i64, x_px: f32, width_px: f32, bearing: f32) -> GroundTruth {
        GroundTruth {
            stamp: stamp(t_us),
            has_target: 1,
            x_px,
            width_px,
            bearing_deg: bearing,
            // As a label file: sizes by the box width.
            distance_m: f32::NAN,
            ..GroundTruth::default()
        }
    }

    fn output(t_us: i64, class: usize, origin: u8) -> CnnOutput {
        let mut o = CnnOutput {
            stamp: stamp(t_us),
            input_origin: origin,
            ..CnnOutput::default()
        };
        o.probabilities[class] = 0.9;
        o
    }

    #[test]
    fn outputs_are_scored_against_the_truth_of_their_time_by_origin() {
        let mut r = ChaseRecorder::new();
        r.truth(&truth(1000, 120.0, 60.0, 0.0)); // C:M (4)
        r.truth(&truth(2000, 10.0, 60.0, -30.0)); // L:M (1)
        r.cnn_output(&output(1500, 4, 0)); // right: the truth at 1000
        r.cnn_output(&output(2500, 4, 0)); // wrong: the truth at 2000 is L:M
        r.cnn_output(&output(2500, 1, INPUT_ORIGIN_APS)); // right, APS
        r.cnn_output(&output(500, 1, 0)); // before any truth: not scored
        let p = &r.json()["perception"];
        assert_eq!(p["cnn_inputs"], 3);
        assert!((p["cnn_accuracy"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(p["cnn_accuracy_dvs"].as_f64(), Some(0.5));
        assert_eq!(p["cnn_accuracy_aps"].as_f64(), Some(1.0));
    }

    #[test]
    fn the_bearing_error_is_counted_only_while_the_prey_is_visible() {
        let mut r = ChaseRecorder::new();
        r.truth(&truth(1000, 120.0, 60.0, 10.0));
        let mut unseen = GroundTruth {
            stamp: stamp(2000),
            ..GroundTruth::default()
        };
        unseen.bearing_deg = f32::NAN;
        r.truth(&unseen);
        let at = |t, bearing| PreyPosition {
            stamp: stamp(t),
            bearing_deg: bearing,
            ..PreyPosition::default()
        };
        r.position(&at(1500, 18.1));
        r.position(&at(2500, 0.0));
        let p = &r.json()["perception"];
        assert_eq!(p["bearing_samples"], 1);
        let mae = p["bearing_mae_deg"].as_f64().unwrap();
        assert!((mae - 8.1).abs() < 1e-5, "{mae}");
        let pct = p["bearing_mae_pct_fov"].as_f64().unwrap();
        assert!((pct - 10.0).abs() < 1e-4, "{pct}");
    }

    #[test]
    fn latency_counts_the_first_state_of_each_new_position() {
        let mut r = ChaseRecorder::new();
        let state = |origin, published| ControllerState {
            stamp: Stamp {
                origin_host_ns: origin,
                published_host_ns: published,
                ..Stamp::default()
            },
            ..ControllerState::default()
        };
        r.controller(&state(1_000_000, 1_300_000));
        r.controller(&state(1_000_000, 101_000_000)); // a keep-alive: same data
        r.controller(&state(2_000_000, 2_100_000));
        let l = &r.json()["latency_us"];
        assert_eq!(l["samples"], 2);
        assert_eq!(l["p50"].as_f64(), Some(100.0));
        assert_eq!(l["p99"].as_f64(), Some(300.0));
    }

    #[test]
    fn captures_and_collisions_are_marked_where_the_predator_is_and_drawn() {
        let mut r = ChaseRecorder::new();
        let mut w = WorldState {
            arena_width_m: 9.5,
            arena_depth_m: 6.7,
            body_count: 3,
            obstacle_count: 1,
            ..WorldState::default()
        };
        w.bodies[0] = BodyState {
            kind: BODY_PREDATOR,
            x_m: 1.0,
            y_m: 2.0,
            ..BodyState::default()
        };
        w.bodies[1] = BodyState {
            kind: BODY_PREY,
            x_m: 5.0,
            y_m: 3.0,
            ..BodyState::default()
        };
        w.bodies[2].kind = BODY_PERSON;
        w.obstacles[0].half_x_m = 0.5;
        for k in 0..=20 {
            w.sim_time_us = k * 10_000;
            w.bodies[0].x_m = 1.0 + k as f64 * 0.01;
            r.world(&w);
        }
        assert_eq!(r.track().len(), 5, "every 50 ms of 200 ms");
        let mut s = ChaseSummary {
            captures: 2,
            predator_collisions: 1,
            collisions: 3,
            listed_captures: 2,
            sim_time_us: 200_000,
            prey_behaviour: 2,
            ..ChaseSummary::default()
        };
        s.time_to_capture_s[..2].copy_from_slice(&[4.5, 7.25]);
        r.summary(&s);
        r.summary(&s); // no new events
        let c = &r.json()["chase"];
        assert_eq!(c["captures"], 2);
        assert_eq!(c["collisions"], 3);
        assert_eq!(c["prey_behaviour"], "evasive");
        assert_eq!(c["time_to_capture_s"], json!([4.5, 7.25]));
        let svg = r.svg();
        assert_eq!(svg.matches("stroke=\"#1e8449\"").count(), 2);
        assert_eq!(svg.matches("stroke=\"black\"").count(), 1);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert!(svg.ends_with("</svg>\n"));
        assert!(r.table().contains("2 captures"), "{}", r.table());
    }

    #[test]
    fn quantiles_take_the_nearest_rank() {
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.99), Some(3.0));
    }
}
