//! A driver for the predator without a controller (for recordings): it wanders, steering clear
//! of walls, obstacles and people, and turns towards the prey whenever the prey is within
//! `chase_cone_deg` of its heading and not hidden behind a wall or an obstacle, so the camera's
//! views are those of a chase.

use std::f64::consts::FRAC_PI_2;

use predator_runtime::{Bounds, ParamError};
use serde::{Deserialize, Serialize};

use crate::geom::{wrap_angle, Vec2};
use crate::kinematics::Twist;
use crate::rng::Rng;
use crate::snapshot::BodyKind;
use crate::steering::{best_heading, turn_margin_m, Plan, Surroundings};
use crate::world::World;

/// Parameters of [`PredatorAutopilot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotParams {
    /// Seed of the wandering. Default 0.
    pub seed: u64,
    /// Speed while chasing, in m/s; `0..=3`. Default 1.0.
    pub chase_speed_mps: f64,
    /// Speed while wandering, in m/s; `0..=3`. Default 0.6.
    pub wander_speed_mps: f64,
    /// The prey within this angle of the heading is chased, in degrees; `0..=180`.
    /// Default 60.
    pub chase_cone_deg: f64,
    /// While chasing, the predator slows down to stop at this distance from the prey's centre,
    /// in m; `0..=10`. Default 0.9.
    pub stop_distance_m: f64,
    /// A new random wander heading on average this often, in s; `0.1..=600`. Default 3.0.
    pub wander_turn_period_s: f64,
    /// Decisions this often, in s of sim time; `0.001..=1`. Default 0.05.
    pub control_period_s: f64,
    /// How far ahead it looks for what is in the way, in m; `0.5..=10`. Default 1.5.
    pub look_ahead_m: f64,
    /// Gap kept to what is around, in m; `0..=1`. Default 0.15.
    pub clearance_m: f64,
}

impl Default for AutopilotParams {
    fn default() -> Self {
        Self {
            seed: 0,
            chase_speed_mps: 1.0,
            wander_speed_mps: 0.6,
            chase_cone_deg: 60.0,
            stop_distance_m: 0.9,
            wander_turn_period_s: 3.0,
            control_period_s: 0.05,
            look_ahead_m: 1.5,
            clearance_m: 0.15,
        }
    }
}

impl AutopilotParams {
    /// Checks every parameter; the first one out of range is reported, named by its field
    /// (`chase_speed_mps`; a table that holds these parameters nests the name with
    /// [`ParamError::nested`], e.g. `autopilot.chase_speed_mps`).
    pub fn validate(&self) -> Result<(), ParamError> {
        let checks = [
            ("chase_speed_mps", self.chase_speed_mps, 0.0, 3.0),
            ("wander_speed_mps", self.wander_speed_mps, 0.0, 3.0),
            ("chase_cone_deg", self.chase_cone_deg, 0.0, 180.0),
            ("stop_distance_m", self.stop_distance_m, 0.0, 10.0),
            (
                "wander_turn_period_s",
                self.wander_turn_period_s,
                0.1,
                600.0,
            ),
            ("control_period_s", self.control_period_s, 0.001, 1.0),
            ("look_ahead_m", self.look_ahead_m, 0.5, 10.0),
            ("clearance_m", self.clearance_m, 0.0, 1.0),
        ];
        for (name, value, min, max) in checks {
            ParamError::check(name, value, Bounds::closed(min, max))?;
        }
        Ok(())
    }
}

/// The predator's autopilot: call [`PredatorAutopilot::twist`] every step and pass the result
/// to [`World::set_predator_cmd`].
#[derive(Debug, Clone)]
pub struct PredatorAutopilot {
    params: AutopilotParams,
    rng: Rng,
    goal: Option<f64>,
    plan: Plan,
    chasing: bool,
    next_decision_us: i64,
    anchor: (Vec2, i64),
    escape_until_us: i64,
    shapes: Vec<crate::geom::Shape>,
}

/// Stuck within [`STUCK_M`] for this long, the autopilot wanders off for as long, in µs.
const STUCK_US: i64 = 2_000_000;
/// See [`STUCK_US`], in m.
const STUCK_M: f64 = 0.05;

impl PredatorAutopilot {
    /// An autopilot with `params` (validated here).
    pub fn new(params: &AutopilotParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            params: params.clone(),
            rng: Rng::new(params.seed, 0xa070),
            goal: None,
            plan: Plan::stop(Vec2::default(), 0.0),
            chasing: false,
            next_decision_us: 0,
            anchor: (Vec2::default(), 0),
            escape_until_us: i64::MIN,
            shapes: Vec::new(),
        })
    }

    /// Whether it chased the prey at its last decision.
    pub fn chasing(&self) -> bool {
        self.chasing
    }

    /// The command for the predator now.
    pub fn twist(&mut self, world: &World) -> Twist {
        let pose = world.predator().pose;
        let t = world.time_us();
        if t >= self.next_decision_us {
            let period = (self.params.control_period_s * 1e6).round().max(1.0) as i64;
            self.next_decision_us = t + period;
            self.decide(world);
        }
        self.plan.twist(pose, &world.params().body)
    }

    fn decide(&mut self, world: &World) {
        let p = self.params.clone();
        let pose = world.predator().pose;
        let from = pose.position();
        let prey = world.prey().pose.position();
        let mut shapes = std::mem::take(&mut self.shapes);
        let caster = world.surroundings_of(BodyKind::Predator, &mut shapes);
        let s = Surroundings {
            caster,
            dynamic: &shapes,
        };
        let to_prey = prey - from;
        let d = to_prey.norm();
        let bearing = wrap_angle(to_prey.angle() - pose.yaw_rad);
        let dir = Vec2::from_angle(to_prey.angle());
        // Hidden when a wall or an obstacle is nearer than the prey's near side.
        let visible = caster.ray(from, dir, &[]) > d - 0.3;
        let t = world.time_us();
        if from.distance(self.anchor.0) > STUCK_M {
            self.anchor = (from, t);
        } else if t - self.anchor.1 > STUCK_US {
            self.anchor = (from, t);
            self.escape_until_us = t + STUCK_US;
            self.goal = Some(
                self.rng
                    .uniform(-std::f64::consts::PI, std::f64::consts::PI),
            );
        }
        let escaping = t < self.escape_until_us;
        let clearance = if escaping { 0.0 } else { p.clearance_m };
        self.chasing = bearing.abs() <= p.chase_cone_deg.to_radians() && visible && !escaping;
        let prev = self.plan.heading_rad;
        let look = p.look_ahead_m;
        let goal = if self.chasing {
            to_prey.angle()
        } else {
            let mut g = self.goal.unwrap_or(pose.yaw_rad);
            if self.rng.unit() < p.control_period_s / p.wander_turn_period_s {
                g = wrap_angle(g + self.rng.uniform(-FRAC_PI_2, FRAC_PI_2));
            }
            g
        };
        let (h, free) = best_heading(&s, pose, clearance, look, Some(goal), |h, free| {
            (h - goal).cos() + 1.5 * free / look + 0.2 * (h - prev).cos()
        });
        let margin = turn_margin_m(
            p.chase_speed_mps.max(p.wander_speed_mps),
            p.control_period_s,
        );
        let mut plan = Plan {
            heading_rad: h,
            speed_mps: p.wander_speed_mps,
            free_m: free,
            // The prey (the last shape) does not keep it from turning towards it.
            turn: Surroundings {
                caster,
                dynamic: &shapes[..shapes.len() - 1],
            }
            .turn_room(pose, margin),
            from,
        };
        if self.chasing {
            if d < 2.0 {
                // Close by: straight at the prey, so that it faces it.
                plan.heading_rad = goal;
                plan.free_m = s.free_distance(pose, goal, 0.0).min(look);
            }
            // Slows down to stop at `stop_distance_m` from the prey's centre.
            plan.free_m = plan.free_m.min((d - p.stop_distance_m).max(0.0) + 0.05);
            plan.speed_mps = p.chase_speed_mps * (d - p.stop_distance_m).clamp(0.0, 1.0);
        } else {
            let blocked = s.free_distance(pose, goal, clearance) < 0.5 * look;
            self.goal = Some(if blocked { h } else { goal });
        }
        let limits = &world.params().body;
        let velocity = world.predator().velocity;
        if s.must_brake(
            pose,
            velocity,
            0.5 * p.clearance_m,
            limits,
            p.control_period_s,
        ) {
            plan.speed_mps = 0.0;
        }
        self.plan = plan;
        self.shapes = shapes;
    }
}
