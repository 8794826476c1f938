//! What a chase did: captures, collisions, distance, and trajectories sampled for a top-down
//! plot. All of it serialises (e.g. to the chase report's JSON).

use serde::{Deserialize, Serialize};

use crate::geom::Pose;
use crate::params::PreyBehaviour;
use crate::scene::Contact;
use crate::snapshot::BodyKind;

/// A capture: the prey stayed in the capture zone for `capture_hold_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaptureEvent {
    /// Sim time of the capture, in s.
    pub t_s: f64,
    /// Time since the chase began (the start, or the last respawn), in s.
    pub time_to_capture_s: f64,
    /// The predator at the capture.
    pub predator: Pose,
    /// The prey at the capture.
    pub prey: Pose,
    /// Where the prey respawned (`None` when no free spot was found yet; it is placed at the
    /// next step that finds one).
    pub respawn: Option<Pose>,
}

/// The start of a contact episode of one body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CollisionEvent {
    /// Sim time, in s.
    pub t_s: f64,
    /// The body whose move was refused.
    pub body: BodyKind,
    /// Its pose (where it stopped).
    pub pose: Pose,
    /// What it touched.
    pub with: Contact,
}

/// Collision counts: contact episodes, each counted once however many steps it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Collisions {
    /// Both robots together.
    pub total: u64,
    /// The predator's.
    pub predator: u64,
    /// The prey's.
    pub prey: u64,
}

/// One trajectory sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySample {
    /// Sim time, in s.
    pub t_s: f64,
    /// The predator's pose.
    pub predator: Pose,
    /// The prey's pose.
    pub prey: Pose,
}

/// The chase so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChaseStats {
    /// Sim time, in s.
    pub sim_time_s: f64,
    /// Captures.
    pub captures: u64,
    /// Time to each capture, in s, in order.
    pub time_to_capture_s: Vec<f64>,
    /// Collision counts.
    pub collisions: Collisions,
    /// Distance the predator travelled, in m.
    pub distance_m: f64,
    /// Distance the prey travelled, in m.
    pub prey_distance_m: f64,
    /// The prey's behaviour.
    pub prey_behaviour: PreyBehaviour,
    /// The prey's speed parameter, in m/s.
    pub prey_speed_mps: f64,
    /// Period of `trajectory`, in s.
    pub trajectory_period_s: f64,
    /// Both robots every `trajectory_period_s` (from t = 0).
    pub trajectory: Vec<TrajectorySample>,
    /// Every capture.
    pub capture_events: Vec<CaptureEvent>,
    /// The start of every contact episode.
    pub collision_events: Vec<CollisionEvent>,
}

impl ChaseStats {
    /// Empty statistics for a chase with this prey.
    pub(crate) fn new(behaviour: PreyBehaviour, speed_mps: f64, period_s: f64) -> Self {
        Self {
            sim_time_s: 0.0,
            captures: 0,
            time_to_capture_s: Vec::new(),
            collisions: Collisions::default(),
            distance_m: 0.0,
            prey_distance_m: 0.0,
            prey_behaviour: behaviour,
            prey_speed_mps: speed_mps,
            trajectory_period_s: period_s,
            trajectory: Vec::new(),
            capture_events: Vec::new(),
            collision_events: Vec::new(),
        }
    }

    /// Records the start of a contact episode.
    pub(crate) fn collision(&mut self, event: CollisionEvent) {
        self.collisions.total += 1;
        match event.body {
            BodyKind::Predator => self.collisions.predator += 1,
            BodyKind::Prey => self.collisions.prey += 1,
            BodyKind::Person => {}
        }
        self.collision_events.push(event);
    }

    /// Records a capture.
    pub(crate) fn capture(&mut self, event: CaptureEvent) {
        self.captures += 1;
        self.time_to_capture_s.push(event.time_to_capture_s);
        self.capture_events.push(event);
    }

    /// The median time to capture, in s (`None` before the first).
    pub fn median_time_to_capture_s(&self) -> Option<f64> {
        let mut t = self.time_to_capture_s.clone();
        if t.is_empty() {
            return None;
        }
        t.sort_by(f64::total_cmp);
        let n = t.len();
        Some(if n % 2 == 1 {
            t[n / 2]
        } else {
            0.5 * (t[n / 2 - 1] + t[n / 2])
        })
    }
}
