//! Heading choice for a self-driving body (the prey, the predator's autopilot): candidate
//! headings scored by their free travel and a goal, and the body-frame twist that follows a
//! chosen heading with a mecanum base.

use std::f64::consts::TAU;

use crate::geom::{wrap_angle, Pose, Shape, Vec2};
use crate::kinematics::Twist;
use crate::params::BodyParams;
use crate::scene::{body_rect, Caster, BODY_LENGTH_M, BODY_WIDTH_M};

/// Candidate headings, evenly spaced around the circle (15 degrees apart).
pub const CANDIDATES: usize = 24;

/// Gain from heading error (rad) to yaw rate (rad/s).
const TURN_GAIN_PER_S: f64 = 3.0;
/// Largest yaw rate a self-driving body asks for, in rad/s (low, so that it stops turning
/// within a few degrees when it comes near something).
const MAX_TURN_RADPS: f64 = 1.5;

/// Half the body's diagonal: the farthest any part of the footprint reaches from its centre,
/// in m.
pub fn body_radius_m() -> f64 {
    0.5 * BODY_LENGTH_M.hypot(BODY_WIDTH_M)
}

/// What a body sees around itself: the static scene and the moving bodies other than itself.
pub struct Surroundings<'a> {
    /// Walls and obstacles.
    pub caster: &'a Caster,
    /// People and the other robot.
    pub dynamic: &'a [Shape],
}

/// Sample points per footprint edge whose rays find what is in the way (0.28 m apart on a
/// long side grown by 0.2 m: a person, 0.5 m wide, cannot pass between two).
const EDGE_SAMPLES: usize = 5;

impl Surroundings<'_> {
    /// How far the body at `pose` can translate along the world heading `heading_rad`
    /// before its footprint, grown by `clearance_m`, would touch something, in m (0 when it
    /// already does): the shortest ray from the points of the edges that face the motion.
    /// Obstacles thinner than the sample spacing can pass between the rays; the world's
    /// collision test still stops the body.
    pub fn free_distance(&self, pose: Pose, heading_rad: f64, clearance_m: f64) -> f64 {
        let rect = body_rect(pose).inflated(clearance_m);
        let dir = Vec2::from_angle(heading_rad);
        let (hx, hy) = (rect.half_x_m, rect.half_y_m);
        let local_dir = dir.rotate(-pose.yaw_rad);
        let mut nearest = f64::INFINITY;
        // Edges as (normal in body frame, start, end).
        let edges = [
            (Vec2::new(1.0, 0.0), Vec2::new(hx, -hy), Vec2::new(hx, hy)),
            (
                Vec2::new(-1.0, 0.0),
                Vec2::new(-hx, -hy),
                Vec2::new(-hx, hy),
            ),
            (Vec2::new(0.0, 1.0), Vec2::new(-hx, hy), Vec2::new(hx, hy)),
            (
                Vec2::new(0.0, -1.0),
                Vec2::new(-hx, -hy),
                Vec2::new(hx, -hy),
            ),
        ];
        for (normal, a, b) in edges {
            if normal.dot(local_dir) <= 1e-9 {
                continue;
            }
            for k in 0..EDGE_SAMPLES {
                let f = k as f64 / (EDGE_SAMPLES - 1) as f64;
                let local = a + (b - a).scale(f);
                let origin = pose.to_world(local);
                nearest = nearest.min(self.caster.ray(origin, dir, self.dynamic));
            }
        }
        nearest
    }

    /// Whether the body at `pose` can turn in place: nothing within its circumscribed circle
    /// grown by `margin_m`, looking along the candidate headings from its centre.
    pub fn turn_room(&self, pose: Pose, margin_m: f64) -> bool {
        let from = pose.position();
        let room = body_radius_m() + margin_m;
        (0..CANDIDATES).all(|k| {
            let dir = Vec2::from_angle(k as f64 * TAU / CANDIDATES as f64);
            self.caster.ray(from, dir, self.dynamic) > room
        })
    }

    /// Whether the body at `pose`, moving at the body-frame `velocity`, must brake now: along
    /// its present direction of motion it would not stop, at the acceleration limit, within
    /// the free distance after one more `period_s` of travel (a change of heading alone
    /// turns the velocity vector too slowly to avoid what is ahead).
    pub fn must_brake(
        &self,
        pose: Pose,
        velocity: Twist,
        clearance_m: f64,
        limits: &BodyParams,
        period_s: f64,
    ) -> bool {
        let speed = velocity.speed_mps();
        if speed < 1e-3 {
            return false;
        }
        let dir = Vec2::new(velocity.vx_mps, velocity.vy_mps)
            .rotate(pose.yaw_rad)
            .angle();
        let stop = speed * speed / (2.0 * limits.max_linear_accel_mps2) + speed * period_s + 0.05;
        self.free_distance(pose, dir, clearance_m) < stop
    }

    /// The free distances of the [`CANDIDATES`] headings `k * 2 pi / CANDIDATES`, capped at
    /// `cap_m`.
    pub fn candidates(&self, pose: Pose, clearance_m: f64, cap_m: f64) -> [(f64, f64); CANDIDATES] {
        std::array::from_fn(|k| {
            let h = wrap_angle(k as f64 * TAU / CANDIDATES as f64);
            (h, self.free_distance(pose, h, clearance_m).min(cap_m))
        })
    }
}

/// The candidate heading (rad) that maximises `score(heading, free_m)`, with the heading
/// `extra` (e.g. straight to a goal) considered beside the fixed ones.
pub fn best_heading(
    s: &Surroundings<'_>,
    pose: Pose,
    clearance_m: f64,
    cap_m: f64,
    extra: Option<f64>,
    mut score: impl FnMut(f64, f64) -> f64,
) -> (f64, f64) {
    let mut best = (0.0, 0.0, f64::NEG_INFINITY);
    let extra = extra.map(|h| (h, s.free_distance(pose, h, clearance_m).min(cap_m)));
    for (h, free) in s
        .candidates(pose, clearance_m, cap_m)
        .into_iter()
        .chain(extra)
    {
        let v = score(h, free);
        if v > best.2 {
            best = (h, free, v);
        }
    }
    (best.0, best.1)
}

/// The body-frame twist that moves a body at `pose` along the world heading `heading_rad` at
/// `speed_mps` (no faster than it can stop within `free_m`, less 5 cm, at the acceleration
/// limit) while it
/// turns to face that heading; with `turn` false it translates without turning (a mecanum base
/// backing off without sweeping its corners).
pub fn follow(
    pose: Pose,
    heading_rad: f64,
    speed_mps: f64,
    free_m: f64,
    limits: &BodyParams,
    turn: bool,
) -> Twist {
    let stop_speed = (2.0 * limits.max_linear_accel_mps2 * (free_m - 0.05).max(0.0)).sqrt();
    let speed = speed_mps.min(stop_speed);
    let rel = wrap_angle(heading_rad - pose.yaw_rad);
    let v = Vec2::from_angle(rel).scale(speed);
    let wz = if turn {
        (TURN_GAIN_PER_S * rel).clamp(-MAX_TURN_RADPS, MAX_TURN_RADPS)
    } else {
        0.0
    };
    Twist::new(v.x, v.y, wz)
}

/// A heading decision held between two decisions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// World heading to move along, in rad.
    pub heading_rad: f64,
    /// Target speed, in m/s.
    pub speed_mps: f64,
    /// Free travel along the heading at the decision, in m.
    pub free_m: f64,
    /// Whether the body may turn.
    pub turn: bool,
    /// Where the body was at the decision.
    pub from: Vec2,
}

impl Plan {
    /// Standing still.
    pub fn stop(from: Vec2, heading_rad: f64) -> Self {
        Self {
            heading_rad,
            speed_mps: 0.0,
            free_m: 0.0,
            turn: false,
            from,
        }
    }

    /// The twist at `pose`: [`follow`] with the free travel less what was travelled since.
    pub fn twist(&self, pose: Pose, limits: &BodyParams) -> Twist {
        let left = self.free_m - pose.position().distance(self.from);
        follow(
            pose,
            self.heading_rad,
            self.speed_mps,
            left,
            limits,
            self.turn,
        )
    }
}

/// The margin a body keeps around its turning circle so that, moving at `speed_mps` for one
/// `period_s` between decisions, it has not reached anything when it next decides, in m.
pub fn turn_margin_m(speed_mps: f64, period_s: f64) -> f64 {
    0.05 + speed_mps * period_s
}
