//! The prey's own driver: its behaviour (`waypoints`, `wander`, `evasive`) picks a heading and a
//! speed every `prey.control_period_s`, steering clear of walls, obstacles, people and the
//! predator; the heading becomes a body-frame twist that goes through the same kinematics and
//! limits as the predator's commands.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::geom::{wrap_angle, Pose, Vec2};
use crate::kinematics::Twist;
use crate::params::{BodyParams, PreyBehaviour, PreyParams, WorldParams};
use crate::rng::Rng;
use crate::steering::{best_heading, turn_margin_m, Plan, Surroundings};

/// How long a blocked prey backs off without turning, in µs.
const RECOVER_US: i64 = 500_000;
/// A prey that wants to move but stayed within [`STUCK_M`] for this long backs off too, in µs.
const STUCK_US: i64 = 2_000_000;
/// See [`STUCK_US`], in m.
const STUCK_M: f64 = 0.05;
/// Weight of free travel against the goal in the heading score.
const FREE_WEIGHT: f64 = 1.5;
/// Weight of keeping the current heading (against dithering).
const KEEP_WEIGHT: f64 = 0.2;
/// An evasive prey stops fleeing beyond this multiple of the trigger radius.
const FLEE_HYSTERESIS: f64 = 1.2;

/// The prey's driver state.
#[derive(Debug, Clone)]
pub(crate) struct PreyDriver {
    behaviour: PreyBehaviour,
    speed_mps: f64,
    params: PreyParams,
    waypoints: Vec<Vec2>,
    next_waypoint: usize,
    waypoints_reached: u64,
    arrived_at: Option<usize>,
    goal_heading: f64,
    plan: Plan,
    fleeing: bool,
    next_decision_us: i64,
    recover_until_us: i64,
    anchor: (Vec2, i64),
    rng: Rng,
}

impl PreyDriver {
    /// A driver for the prey starting at `pose`.
    pub(crate) fn new(params: &WorldParams, rng: Rng, pose: Pose) -> Self {
        Self {
            behaviour: params.prey_behaviour,
            speed_mps: params.prey_speed_mps,
            params: params.prey.clone(),
            waypoints: params.waypoints(),
            next_waypoint: 0,
            waypoints_reached: 0,
            arrived_at: None,
            goal_heading: pose.yaw_rad,
            plan: Plan::stop(pose.position(), pose.yaw_rad),
            fleeing: false,
            next_decision_us: 0,
            recover_until_us: i64::MIN,
            anchor: (pose.position(), 0),
            rng,
        }
    }

    /// Waypoints reached so far (`waypoints` behaviour).
    pub(crate) fn waypoints_reached(&self) -> u64 {
        self.waypoints_reached
    }

    /// Whether an evasive prey is fleeing now.
    pub(crate) fn fleeing(&self) -> bool {
        self.fleeing
    }

    /// After a respawn: a fresh heading from the new pose, a new decision at once.
    pub(crate) fn respawned(&mut self, pose: Pose, t_us: i64) {
        self.goal_heading = pose.yaw_rad;
        self.plan = Plan::stop(pose.position(), pose.yaw_rad);
        self.fleeing = false;
        self.next_decision_us = t_us;
        self.recover_until_us = i64::MIN;
        self.anchor = (pose.position(), t_us);
    }

    /// Whether a decision is due at `t_us`; `blocked` says the prey's last move was refused
    /// (it touched something), which starts a back-off and makes a decision due at once.
    pub(crate) fn due(&mut self, t_us: i64, blocked: bool) -> bool {
        if blocked && t_us >= self.recover_until_us {
            self.recover_until_us = t_us + RECOVER_US;
            self.next_decision_us = t_us;
        }
        t_us >= self.next_decision_us
    }

    /// Picks heading and speed at `t_us` (call when [`Self::due`]).
    pub(crate) fn update(
        &mut self,
        t_us: i64,
        pose: Pose,
        velocity: Twist,
        predator: Vec2,
        s: &Surroundings<'_>,
        limits: &BodyParams,
    ) {
        let period_us = (self.params.control_period_s * 1e6).round() as i64;
        self.next_decision_us = t_us + period_us.max(1);
        let p = &self.params;
        let from = pose.position();
        let look = p.look_ahead_m;
        let clearance = p.clearance_m;
        let prev = self.plan.heading_rad;
        if from.distance(self.anchor.0) > STUCK_M || self.plan.speed_mps == 0.0 {
            self.anchor = (from, t_us);
        } else if t_us - self.anchor.1 > STUCK_US {
            self.anchor = (from, t_us);
            self.recover_until_us = t_us + RECOVER_US;
        }
        if t_us < self.recover_until_us {
            // Backing off: the freest heading, with no clearance kept (it may be what holds
            // the prey), a random preference breaking ties.
            let pull = self.rng.uniform(-PI, PI);
            let (h, free) = best_heading(s, pose, 0.0, look, None, |h, free| {
                free + 0.1 * (h - pull).cos()
            });
            self.set(pose, h, free, 0.5 * self.speed_mps, false);
            return;
        }
        match self.behaviour {
            PreyBehaviour::Waypoints => self.waypoint_step(pose, prev, s),
            PreyBehaviour::Wander => self.wander_step(pose, prev, self.speed_mps, s),
            PreyBehaviour::Evasive => {
                let d = from.distance(predator);
                let trigger = self.params.evasive_trigger_m;
                self.fleeing = d < trigger || (self.fleeing && d < trigger * FLEE_HYSTERESIS);
                if self.fleeing {
                    let away = (from - predator).angle();
                    let (h, free) =
                        best_heading(s, pose, clearance, look, Some(away), |h, free| {
                            let to = from + Vec2::from_angle(h).scale(free);
                            to.distance(predator) / look
                                + FREE_WEIGHT * free / look
                                + KEEP_WEIGHT * (h - prev).cos()
                        });
                    self.goal_heading = h;
                    self.set(pose, h, free, self.speed_mps, true);
                } else {
                    let calm = self.params.calm_speed_fraction * self.speed_mps;
                    self.wander_step(pose, prev, calm, s);
                }
            }
        }
        // Near walls and bodies the prey translates without turning (a mecanum base), so its
        // corners never sweep into what is beside it.
        let period = self.params.control_period_s;
        let margin = turn_margin_m(self.speed_mps, period);
        self.plan.turn = self.plan.turn && s.turn_room(pose, margin);
        // Half the clearance: braking is the last resort, steering the first.
        if s.must_brake(pose, velocity, 0.5 * clearance, limits, period) {
            self.plan.speed_mps = 0.0;
        }
    }

    fn set(&mut self, pose: Pose, heading_rad: f64, free_m: f64, speed_mps: f64, turn: bool) {
        self.plan = Plan {
            heading_rad,
            speed_mps,
            free_m,
            turn,
            from: pose.position(),
        };
    }

    fn waypoint_step(&mut self, pose: Pose, prev: f64, s: &Surroundings<'_>) {
        let from = pose.position();
        let Some(&wp) = self.waypoints.get(self.next_waypoint) else {
            self.set(pose, prev, 0.0, 0.0, false);
            return;
        };
        let wp = if from.distance(wp) < self.params.waypoint_tolerance_m {
            if self.arrived_at != Some(self.next_waypoint) {
                self.arrived_at = Some(self.next_waypoint);
                self.waypoints_reached += 1;
            }
            self.next_waypoint = (self.next_waypoint + 1) % self.waypoints.len();
            self.waypoints[self.next_waypoint]
        } else {
            wp
        };
        let d = from.distance(wp);
        if d < self.params.waypoint_tolerance_m {
            // A single waypoint (or two on top of each other): hold position.
            self.set(pose, prev, 0.0, 0.0, false);
            return;
        }
        let goal = (wp - from).angle();
        let need = d.min(self.params.look_ahead_m).max(0.3);
        let (h, free) = best_heading(
            s,
            pose,
            self.params.clearance_m,
            self.params.look_ahead_m,
            Some(goal),
            |h, free| {
                (h - goal).cos()
                    + FREE_WEIGHT * free.min(need) / need
                    + KEEP_WEIGHT * (h - prev).cos()
            },
        );
        // Slow down on the last metre so the prey does not circle its waypoint.
        let speed = self.speed_mps.min((d + 0.2).max(0.3));
        self.set(pose, h, free, speed, true);
    }

    fn wander_step(&mut self, pose: Pose, prev: f64, speed: f64, s: &Surroundings<'_>) {
        let p = &self.params;
        if self.rng.unit() < p.control_period_s / p.wander_turn_period_s {
            self.goal_heading =
                wrap_angle(self.goal_heading + self.rng.uniform(-FRAC_PI_2, FRAC_PI_2));
        }
        let goal = self.goal_heading;
        let look = p.look_ahead_m;
        let clearance = p.clearance_m;
        let (h, free) = best_heading(s, pose, clearance, look, Some(goal), |h, free| {
            (h - goal).cos() + FREE_WEIGHT * free / look + KEEP_WEIGHT * (h - prev).cos()
        });
        if s.free_distance(pose, goal, clearance) < 0.5 * look {
            self.goal_heading = h;
        }
        self.set(pose, h, free, speed, true);
    }

    /// The twist for this step from the last decision (recomputed every step, as the body
    /// turns, so that the motion keeps the chosen world heading).
    pub(crate) fn twist(&self, pose: Pose, limits: &BodyParams) -> Twist {
        self.plan.twist(pose, limits)
    }
}
