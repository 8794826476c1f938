//! The chase state machine of PRED18, with its safety layer.
//!
//! Three layers decide each [`Command`], the higher one first:
//!
//! 1. **Safety**: no fresh prey position, or no fresh laser scan → [`FSM_SAFE_STOP`], zero
//!    velocity. A fresh position that says "not visible" is *not* a stop.
//! 2. **Avoid** ([`FSM_AVOID`]): a return inside the hard safety zone → stand and turn towards
//!    the direction of least repulsion until the zone (plus a margin) is clear.
//! 3. **Chase**: [`FSM_WANDER`] (search spin towards where the prey was last seen, then drive
//!    forward steered by the field), [`FSM_APPROACH`] (turn towards the prey and drive), and
//!    [`FSM_GOAL_ACHIEVED`] (stand still for a while so that the prey can escape).
//!
//! The chase layer keeps running underneath Avoid (its transitions and its goal timer go on),
//! so that the robot resumes the chase where it stands once the obstacle is behind it. A safe
//! stop resets it to Wander, keeping the memory of where the prey was last seen.
//!
//! Robot frame (ROS REP 103): x forward, y left, a positive angular velocity turns left. The
//! prey's bearing is positive to the *right* (as the extractor publishes it), hence the minus
//! signs below.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI, TAU};
use std::time::Duration;

use nalgebra::Vector2;
use predator_messages::{
    FSM_APPROACH, FSM_AVOID, FSM_GOAL_ACHIEVED, FSM_SAFE_STOP, FSM_WANDER, SIDE_CENTER, SIDE_LEFT,
    SIDE_RIGHT, SIZE_XL,
};
use serde::{Deserialize, Serialize};

use crate::field::{
    repulsion_without_prey, wrap_angle, FieldParams, PreySector, Repulsion, ScanView, Zone,
};
use predator_runtime::{Bounds, ParamError, Relation};

/// Largest forward speed of the robot in m/s (the Summit XL's limit as this project takes it);
/// `max_linear_mps` may not exceed it.
pub const ROBOT_MAX_LINEAR_MPS: f64 = 2.0;

/// Largest angular speed in rad/s any parameter may ask for (our own bound, half a turn per
/// second; not a figure from the robot's data sheet).
pub const ROBOT_MAX_ANGULAR_RADPS: f64 = PI;

/// Half the camera's horizontal field of view in degrees: the extractor's bearing lies in
/// `-HALF_FOV_DEG..=HALF_FOV_DEG`, and PRED18's analog steering turns at full approach speed at
/// its edge.
pub const HALF_FOV_DEG: f64 = predator_messages::BEARING_MAX_DEG;

/// Largest time parameter in seconds (one hour).
pub const MAX_TIME_S: f64 = 3600.0;

/// Largest deadline in ms (one day).
pub const MAX_DEADLINE_MS: f64 = 86_400_000.0;

/// Largest gain or weight parameter.
pub const MAX_GAIN: f64 = 1e6;

/// Parameters of the chase state machine: speeds, gains and timeouts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FsmParams {
    /// Forward speed when approaching, and the limit of every forward command, in m/s;
    /// `(0, 2]` (2 m/s is the robot's limit). Default 1.5.
    pub max_linear_mps: f64,
    /// Limit of every angular command in rad/s; `(0, pi]`. Default pi/2.
    pub max_angular_radps: f64,
    /// Turn rate towards a prey seen left or right, in rad/s (PRED18: pi/3); `(0, pi]`, at most
    /// `max_angular_radps`. Default pi/3.
    pub approach_angular_radps: f64,
    /// Use the extractor's analog bearing and distance instead of the digital side and size.
    /// Default true.
    pub analog: bool,
    /// Analog mode: the prey distance at which the approach stops and, with the prey centred,
    /// the goal is achieved, in metres; `(0, 100]`, above the field's `safety_radius_m` (or
    /// the prey itself would trigger Avoid first). Default 1.2: above the nearest distance the
    /// extractor gives without help from N, `1/(9 kappa)` = 1.11 m for a sure XL at the default
    /// `kappa` 0.1, so a prey the CNN sees as XL and centred is caught.
    pub goal_distance_m: f64,
    /// Analog mode: forward speed per metre of distance beyond `goal_distance_m`, in 1/s
    /// (`linear = gain * (distance - goal_distance)`, clamped to `0..=max_linear_mps`);
    /// `(0, 100]`. Default 1.0.
    pub approach_distance_gain_per_s: f64,
    /// Weight of the repulsive force against the unit vector towards the prey when approaching
    /// in the soft zone, in metres (the force is in 1/m); `[0, 1e6]`. Default 0: the nearest
    /// obstacle of a chase is mostly the prey itself, which the field would steer away from,
    /// so by default the soft zone only slows the approach down.
    pub approach_field_weight: f64,
    /// How long the robot stands still once the goal is achieved, ignoring the prey so that it
    /// can escape, in seconds; `[0, 3600]`. Default 3.
    pub goal_timeout_s: f64,
    /// Turn rate of the search spin, in rad/s (PRED18: pi/2); `(0, pi]`, at most
    /// `max_angular_radps`. Default pi/2.
    pub search_angular_radps: f64,
    /// How far the search spin turns, by odometry yaw, in radians; `[0, 100]`. Default 2 pi.
    pub search_turn_rad: f64,
    /// How long the search spin lasts without odometry, in seconds; with odometry, twice this
    /// ends a spin whose yaw does not advance. `[0, 3600]`. Default 4 (one turn at pi/2 rad/s).
    pub search_time_s: f64,
    /// Forward speed when wandering, in m/s; `[0, 2]`, at most `max_linear_mps`. Default 0.5.
    pub wander_linear_mps: f64,
    /// Weight of the repulsive force against the unit vector straight ahead when wandering, in
    /// metres; `[0, 1e6]`. Default 1.
    pub field_weight: f64,
    /// Angular speed per radian of heading error when steering by the field, in 1/s;
    /// `[0, 100]`. Default 1.5.
    pub heading_gain_per_s: f64,
    /// Turn rate when avoiding, in rad/s; `(0, pi]`, at most `max_angular_radps`. Default 1.
    pub avoid_angular_radps: f64,
    /// Avoid ends once the nearest return lies beyond `safety_radius_m` plus this, in metres
    /// (hysteresis); `[0, 100]`. Default 0.1.
    pub avoid_release_margin_m: f64,
    /// When avoiding, the robot stops turning once the escape heading is within this of straight
    /// ahead, in radians; `[0, pi]`. Default 0.1.
    pub avoid_aligned_rad: f64,
    /// When avoiding and facing the escape heading with no return ahead inside the hard zone,
    /// creep forward at this speed in m/s; `[0, 2]`, at most `max_linear_mps`. Default 0.1: with
    /// PRED18's pure rotation (0) an obstacle close behind the robot would hold it still until
    /// the obstacle moved; creeping away from it only happens with nothing ahead in the hard zone.
    pub avoid_escape_linear_mps: f64,
    /// Half-width of the sector around a visible prey's bearing whose laser returns are the
    /// prey itself and so no obstacle, in degrees; `[0, 90]`. Default 0 (PRED18: the prey is an
    /// obstacle like any other, so the hard zone stops the approach at `safety_radius_m` from
    /// it). With a sector, the approach can close to `prey_standoff_m`.
    pub prey_mask_half_width_deg: f64,
    /// Returns in the prey's sector nearer than this still count as obstacles, in metres;
    /// `(0, 100]`. Default 0.35.
    pub prey_standoff_m: f64,
    /// How long the prey's sector stays masked after the prey was last seen, in seconds, turned
    /// by the odometry's yaw since (a body does not vanish when perception misses it for a few
    /// frames: without the hold a CNN that drops the prey near the goal sees it as an obstacle
    /// and turns away from it); `[0, 10]`. Default 0 (the sector only while the prey is seen).
    pub prey_mask_hold_s: f64,
}

impl Default for FsmParams {
    fn default() -> Self {
        Self {
            max_linear_mps: 1.5,
            max_angular_radps: FRAC_PI_2,
            approach_angular_radps: FRAC_PI_3,
            analog: true,
            goal_distance_m: 1.2,
            approach_distance_gain_per_s: 1.0,
            approach_field_weight: 0.0,
            goal_timeout_s: 3.0,
            search_angular_radps: FRAC_PI_2,
            search_turn_rad: TAU,
            search_time_s: 4.0,
            wander_linear_mps: 0.5,
            field_weight: 1.0,
            heading_gain_per_s: 1.5,
            avoid_angular_radps: 1.0,
            avoid_release_margin_m: 0.1,
            avoid_aligned_rad: 0.1,
            avoid_escape_linear_mps: 0.1,
            prey_mask_half_width_deg: 0.0,
            prey_standoff_m: 0.35,
            prey_mask_hold_s: 0.0,
        }
    }
}

impl FsmParams {
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        let angular = Bounds::positive(ROBOT_MAX_ANGULAR_RADPS);
        let linear = Bounds::closed(0.0, ROBOT_MAX_LINEAR_MPS);
        let time = Bounds::closed(0.0, MAX_TIME_S);
        let weight = Bounds::closed(0.0, MAX_GAIN);
        ParamError::check(
            "max_linear_mps",
            self.max_linear_mps,
            Bounds::positive(ROBOT_MAX_LINEAR_MPS),
        )?;
        ParamError::check("max_angular_radps", self.max_angular_radps, angular)?;
        for (name, value) in [
            ("approach_angular_radps", self.approach_angular_radps),
            ("search_angular_radps", self.search_angular_radps),
            ("avoid_angular_radps", self.avoid_angular_radps),
        ] {
            ParamError::check(name, value, angular)?;
            ParamError::check_order(
                name,
                value,
                Relation::AtMost,
                "max_angular_radps",
                self.max_angular_radps,
            )?;
        }
        for (name, value) in [
            ("wander_linear_mps", self.wander_linear_mps),
            ("avoid_escape_linear_mps", self.avoid_escape_linear_mps),
        ] {
            ParamError::check(name, value, linear)?;
            ParamError::check_order(
                name,
                value,
                Relation::AtMost,
                "max_linear_mps",
                self.max_linear_mps,
            )?;
        }
        ParamError::check(
            "goal_distance_m",
            self.goal_distance_m,
            Bounds::positive(100.0),
        )?;
        ParamError::check(
            "approach_distance_gain_per_s",
            self.approach_distance_gain_per_s,
            Bounds::positive(100.0),
        )?;
        ParamError::check("approach_field_weight", self.approach_field_weight, weight)?;
        ParamError::check("goal_timeout_s", self.goal_timeout_s, time)?;
        ParamError::check(
            "search_turn_rad",
            self.search_turn_rad,
            Bounds::closed(0.0, 100.0),
        )?;
        ParamError::check("search_time_s", self.search_time_s, time)?;
        ParamError::check("field_weight", self.field_weight, weight)?;
        ParamError::check(
            "heading_gain_per_s",
            self.heading_gain_per_s,
            Bounds::closed(0.0, 100.0),
        )?;
        ParamError::check(
            "avoid_release_margin_m",
            self.avoid_release_margin_m,
            Bounds::closed(0.0, 100.0),
        )?;
        ParamError::check(
            "avoid_aligned_rad",
            self.avoid_aligned_rad,
            Bounds::closed(0.0, PI),
        )?;
        ParamError::check(
            "prey_mask_half_width_deg",
            self.prey_mask_half_width_deg,
            Bounds::closed(0.0, 90.0),
        )?;
        ParamError::check(
            "prey_standoff_m",
            self.prey_standoff_m,
            Bounds::positive(100.0),
        )?;
        ParamError::check(
            "prey_mask_hold_s",
            self.prey_mask_hold_s,
            Bounds::closed(0.0, 10.0),
        )?;
        Ok(())
    }
}

/// Deadlines of the safety layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyParams {
    /// A prey position older than this (from its origin) means perception is dead, in ms;
    /// `(0, 86400000]`. Default 200.
    pub perception_deadline_ms: f64,
    /// A laser scan older than this (since received) means the scan is dead, in ms;
    /// `(0, 86400000]`. Default 300.
    pub scan_deadline_ms: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            perception_deadline_ms: 200.0,
            scan_deadline_ms: 300.0,
        }
    }
}

impl SafetyParams {
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        let deadline = Bounds::positive(MAX_DEADLINE_MS);
        ParamError::check(
            "perception_deadline_ms",
            self.perception_deadline_ms,
            deadline,
        )?;
        ParamError::check("scan_deadline_ms", self.scan_deadline_ms, deadline)?;
        Ok(())
    }
}

/// Where the prey is: the extractor's final decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prey {
    /// One of the `SIDE_*` constants; any other value counts as `SIDE_NONE` (not visible).
    pub side: u8,
    /// One of the `SIZE_*` constants.
    pub size: u8,
    /// Filtered bearing in degrees, positive when the prey is to the RIGHT.
    pub bearing_deg: f32,
    /// Filtered distance in metres, when the extractor has one.
    pub distance_m: Option<f32>,
}

impl Prey {
    /// The prey as the extractor's `position` gives it (its distance only when flagged valid).
    pub fn from_position(position: &predator_messages::PreyPosition) -> Self {
        Self {
            side: position.side,
            size: position.size,
            bearing_deg: position.bearing_deg,
            distance_m: (position.flags & predator_messages::POSITION_HAS_DISTANCE != 0)
                .then_some(position.distance_m),
        }
    }
}

/// What one [`Controller::step`] sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs<'a> {
    /// Host monotonic time.
    pub now: Duration,
    /// The newest prey position and its age (now minus its origin time).
    pub prey: Option<(Prey, Duration)>,
    /// The newest laser scan and its age (since received).
    pub scan: Option<(ScanView<'a>, Duration)>,
    /// The newest odometry yaw in radians, if odometry arrives.
    pub odom_yaw_rad: Option<f64>,
}

/// Why the controller stopped the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum StopReason {
    /// Not stopped.
    #[default]
    None,
    /// No prey position, or the newest is older than `perception_deadline_ms`.
    PerceptionDead,
    /// No laser scan, or the newest is older than `scan_deadline_ms`.
    ScanDead,
}

/// The velocity to send and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Forward velocity in m/s, in `0..=max_linear_mps`.
    pub linear_mps: f64,
    /// Angular velocity in rad/s, positive turns left, within `±max_angular_radps`.
    pub angular_radps: f64,
    /// One of the `FSM_*` constants.
    pub state: u8,
    /// Why the robot is stopped ([`StopReason::None`] unless `state` is [`FSM_SAFE_STOP`]).
    pub stop_reason: StopReason,
    /// Nearest valid laser return in metres ([`f32::INFINITY`] when none or no fresh scan).
    pub nearest_obstacle_m: f32,
}

/// The search spin after the prey is lost. Its progress counts only while it is commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Spin {
    /// +1 turns left, -1 right.
    direction: f64,
    /// How long the spin has been commanded.
    elapsed: Duration,
    /// Odometry yaw turned in `direction`, in radians.
    turned_rad: f64,
    /// Whether any odometry arrived during the spin.
    odometry_seen: bool,
    /// `now` and the newest yaw at the previous step that commanded the spin; `None` before
    /// the first one and after an interruption by Avoid.
    last: Option<(Duration, Option<f64>)>,
}

impl Spin {
    fn new(direction: f64) -> Self {
        Self {
            direction,
            elapsed: Duration::ZERO,
            turned_rad: 0.0,
            odometry_seen: false,
            last: None,
        }
    }

    /// Accounts for the time and yaw since the previous spin step; true when the spin is done.
    fn advance(&mut self, now: Duration, yaw: Option<f64>, params: &FsmParams) -> bool {
        let yaw = yaw.filter(|y| y.is_finite());
        let mut newest = yaw;
        if let Some((then, last_yaw)) = self.last {
            self.elapsed += now.saturating_sub(then);
            if let (Some(a), Some(b)) = (last_yaw, yaw) {
                // Steps are ~10 ms apart: the yaw moves far less than half a turn between them.
                self.turned_rad += wrap_angle(b - a) * self.direction;
            }
            newest = yaw.or(last_yaw);
        }
        self.odometry_seen |= yaw.is_some();
        self.last = Some((now, newest));
        let time_limit_s = if self.odometry_seen {
            // A backstop for odometry that stops advancing (wheels slipping, a stuck driver).
            2.0 * params.search_time_s
        } else {
            params.search_time_s
        };
        (self.odometry_seen && self.turned_rad >= params.search_turn_rad)
            || self.elapsed.as_secs_f64() >= time_limit_s
    }
}

/// The chase layer.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Chase {
    /// Wandering; with a search spin first when it holds one.
    Wander(Option<Spin>),
    /// Approaching the visible prey.
    Approach,
    /// Goal achieved at `since`.
    Goal { since: Duration },
}

/// PRED18's controller: call [`Controller::step`] on every new position and on a timer.
#[derive(Debug, Clone)]
pub struct Controller {
    fsm: FsmParams,
    field: FieldParams,
    perception_deadline: Duration,
    scan_deadline: Duration,
    chase: Chase,
    /// Avoid is active; `Some(direction)` once a turn direction is latched.
    avoiding: Option<Option<f64>>,
    /// The previous step was a safe stop (true before the first step).
    stopped: bool,
    /// Which way the prey left the view: +1 left, -1 right; `None` until it is first seen.
    last_seen_direction: Option<f64>,
    /// The prey's sector when it was last seen, when, and the odometry yaw then.
    last_sector: Option<(PreySector, Duration, Option<f64>)>,
    state: u8,
}

impl Controller {
    /// A controller in [`FSM_SAFE_STOP`] until the first step with fresh inputs; every
    /// parameter set is validated first.
    pub fn new(
        fsm: &FsmParams,
        field: &FieldParams,
        safety: &SafetyParams,
    ) -> Result<Controller, ParamError> {
        fsm.validate()?;
        field.validate()?;
        safety.validate()?;
        Ok(Self {
            fsm: fsm.clone(),
            field: field.clone(),
            perception_deadline: Duration::from_secs_f64(safety.perception_deadline_ms / 1e3),
            scan_deadline: Duration::from_secs_f64(safety.scan_deadline_ms / 1e3),
            chase: Chase::Wander(None),
            avoiding: None,
            stopped: true,
            last_seen_direction: None,
            last_sector: None,
            state: FSM_SAFE_STOP,
        })
    }

    /// The state of the newest command (one of the `FSM_*` constants).
    pub fn state(&self) -> u8 {
        self.state
    }

    /// Decides the velocity for `inputs`. Cheap (one pass over the scan), and repeated identical
    /// inputs give identical commands, except that timers advance with `inputs.now`.
    pub fn step(&mut self, inputs: &Inputs) -> Command {
        let prey = inputs
            .prey
            .filter(|(_, age)| *age <= self.perception_deadline)
            .map(|(prey, _)| prey);
        let sector = match prey.and_then(|p| self.prey_sector(&p)) {
            Some(seen) => {
                self.last_sector = Some((seen, inputs.now, inputs.odom_yaw_rad));
                Some(seen)
            }
            None => self.held_sector(inputs),
        };
        let scan = inputs
            .scan
            .filter(|(_, age)| *age <= self.scan_deadline)
            .map(|(scan, _)| repulsion_without_prey(&self.field, &scan, sector.as_ref()));
        let nearest = scan.map_or(f32::INFINITY, |f| f.nearest_m);
        let (prey, field) = match (prey, scan) {
            (Some(prey), Some(field)) => (prey, field),
            (None, _) => return self.safe_stop(StopReason::PerceptionDead, nearest),
            (Some(_), None) => return self.safe_stop(StopReason::ScanDead, nearest),
        };
        if self.stopped {
            // Resume in Wander; a prey seen before the stop is searched for where it was.
            self.stopped = false;
            self.chase = Chase::Wander(self.last_seen_direction.map(Spin::new));
        }
        let visible = matches!(prey.side, SIDE_LEFT | SIDE_CENTER | SIDE_RIGHT);
        if visible {
            self.last_seen_direction = Some(prey_direction(&prey));
        }
        self.update_chase(inputs.now, &prey, visible);
        self.update_avoid(&field);

        let (linear, angular, state) = match self.avoiding {
            Some(latched) => {
                if let Chase::Wander(Some(spin)) = &mut self.chase {
                    spin.last = None;
                }
                let (linear, angular, direction) = self.avoid(&field, latched);
                self.avoiding = Some(direction);
                (linear, angular, FSM_AVOID)
            }
            None => self.chase_command(inputs, &prey, &field),
        };
        self.state = state;
        Command {
            linear_mps: clamp_or_zero(linear, 0.0, self.fsm.max_linear_mps),
            angular_radps: clamp_or_zero(
                angular,
                -self.fsm.max_angular_radps,
                self.fsm.max_angular_radps,
            ),
            state,
            stop_reason: StopReason::None,
            nearest_obstacle_m: nearest,
        }
    }

    /// The sector of the prey last seen, within `prey_mask_hold_s` of then, turned by the yaw
    /// since when odometry gave both yaws.
    fn held_sector(&self, inputs: &Inputs) -> Option<PreySector> {
        let (mut sector, seen, yaw) = self.last_sector?;
        if inputs.now.saturating_sub(seen).as_secs_f64() > self.fsm.prey_mask_hold_s {
            return None;
        }
        if let (Some(then), Some(now)) = (yaw, inputs.odom_yaw_rad) {
            // The robot turned by `now - then` to the left: a fixed direction turned right.
            sector.centre_rad = wrap_angle(sector.centre_rad - (now - then));
        }
        Some(sector)
    }

    /// The laser sector that is the prey, when it is visible and masking is on.
    fn prey_sector(&self, prey: &Prey) -> Option<PreySector> {
        let half_width = self.fsm.prey_mask_half_width_deg;
        if half_width <= 0.0 {
            return None;
        }
        let bearing_deg = match prey.side {
            _ if !matches!(prey.side, SIDE_LEFT | SIDE_CENTER | SIDE_RIGHT) => return None,
            _ if prey.bearing_deg.is_finite() => f64::from(prey.bearing_deg),
            SIDE_LEFT => -HALF_FOV_DEG * 2.0 / 3.0,
            SIDE_RIGHT => HALF_FOV_DEG * 2.0 / 3.0,
            _ => 0.0,
        };
        Some(PreySector {
            // The bearing is positive to the right, the scan's angles to the left.
            centre_rad: -bearing_deg.to_radians(),
            half_width_rad: half_width.to_radians(),
            standoff_m: self.fsm.prey_standoff_m,
        })
    }

    fn safe_stop(&mut self, reason: StopReason, nearest: f32) -> Command {
        self.stopped = true;
        self.chase = Chase::Wander(None);
        self.avoiding = None;
        self.state = FSM_SAFE_STOP;
        Command {
            linear_mps: 0.0,
            angular_radps: 0.0,
            state: FSM_SAFE_STOP,
            stop_reason: reason,
            nearest_obstacle_m: nearest,
        }
    }

    /// The chase transitions, in an order that lets one step pass several of them.
    fn update_chase(&mut self, now: Duration, prey: &Prey, visible: bool) {
        if let Chase::Goal { since } = self.chase {
            if now.saturating_sub(since).as_secs_f64() >= self.fsm.goal_timeout_s {
                // Back to wander, without a search: the prey was caught, not lost.
                self.chase = Chase::Wander(None);
            }
        }
        if visible && matches!(self.chase, Chase::Wander(_)) {
            self.chase = Chase::Approach;
        }
        if self.chase == Chase::Approach {
            if !visible {
                let direction = self.last_seen_direction.unwrap_or(1.0);
                self.chase = Chase::Wander(Some(Spin::new(direction)));
            } else if self.goal_reached(prey) {
                self.chase = Chase::Goal { since: now };
            }
        }
    }

    /// Centred and close: by the analog distance when analog mode has one, else by size XL.
    fn goal_reached(&self, prey: &Prey) -> bool {
        if prey.side != SIDE_CENTER {
            return false;
        }
        match (self.fsm.analog, valid_distance(prey)) {
            (true, Some(d)) => d < self.fsm.goal_distance_m,
            _ => prey.size == SIZE_XL,
        }
    }

    fn update_avoid(&mut self, field: &Repulsion) {
        if field.zone == Zone::Hard {
            if self.avoiding.is_none() {
                self.avoiding = Some(None);
            }
        } else if f64::from(field.nearest_m)
            > self.field.safety_radius_m + self.fsm.avoid_release_margin_m
        {
            self.avoiding = None;
        }
    }

    /// Linear, angular, and the turn direction to latch.
    fn avoid(&self, field: &Repulsion, latched: Option<f64>) -> (f64, f64, Option<f64>) {
        let heading = field.escape_heading_rad;
        if heading.abs() <= self.fsm.avoid_aligned_rad {
            let ahead_clear = f64::from(field.nearest_ahead_m) > self.field.safety_radius_m;
            let linear = if ahead_clear {
                self.fsm.avoid_escape_linear_mps
            } else {
                0.0
            };
            return (linear, 0.0, latched);
        }
        // Turn the short way, but once turning keep the direction while the escape heading
        // lies behind (beyond ±90°): there its sign flips with noise (an obstacle dead ahead),
        // and dithering would never get the robot out.
        let short_way = if heading >= 0.0 { 1.0 } else { -1.0 };
        let direction = match latched {
            Some(d) if heading.abs() > FRAC_PI_2 => d,
            _ => short_way,
        };
        (
            0.0,
            direction * self.fsm.avoid_angular_radps,
            Some(direction),
        )
    }

    /// Linear, angular and state of the chase layer.
    fn chase_command(&mut self, inputs: &Inputs, prey: &Prey, field: &Repulsion) -> (f64, f64, u8) {
        let p = &self.fsm;
        match &mut self.chase {
            Chase::Goal { .. } => (0.0, 0.0, FSM_GOAL_ACHIEVED),
            Chase::Wander(spin) => {
                if let Some(s) = spin {
                    if s.advance(inputs.now, inputs.odom_yaw_rad, p) {
                        *spin = None;
                    } else {
                        // Turning in place approaches nothing: no scaling, no field.
                        return (0.0, s.direction * p.search_angular_radps, FSM_WANDER);
                    }
                }
                let angular = p.heading_gain_per_s * bend(0.0, field.force, p.field_weight);
                (p.wander_linear_mps * field.speed_scale, angular, FSM_WANDER)
            }
            Chase::Approach => {
                let (mut linear, mut angular, heading) = self.approach(prey);
                linear *= field.speed_scale;
                angular *= field.speed_scale;
                if field.zone == Zone::Soft {
                    // The field's correction is not scaled: it must stay strong near obstacles.
                    angular += self.fsm.heading_gain_per_s
                        * bend(heading, field.force, self.fsm.approach_field_weight);
                }
                (linear, angular, FSM_APPROACH)
            }
        }
    }

    /// Linear, angular and the prey's heading (radians, robot frame) of PRED18's approach.
    fn approach(&self, prey: &Prey) -> (f64, f64, f64) {
        let p = &self.fsm;
        let (digital_angular, digital_heading) = match prey.side {
            SIDE_LEFT => (
                p.approach_angular_radps,
                (HALF_FOV_DEG * 2.0 / 3.0).to_radians(),
            ),
            SIDE_RIGHT => (
                -p.approach_angular_radps,
                -(HALF_FOV_DEG * 2.0 / 3.0).to_radians(),
            ),
            _ => (0.0, 0.0),
        };
        if !p.analog {
            return (p.max_linear_mps, digital_angular, digital_heading);
        }
        let bearing = f64::from(prey.bearing_deg);
        let (angular, heading) = if bearing.is_finite() {
            let w = p.approach_angular_radps;
            (
                (-(bearing / HALF_FOV_DEG) * w).clamp(-w, w),
                -bearing.to_radians(),
            )
        } else {
            (digital_angular, digital_heading)
        };
        let linear = valid_distance(prey).map_or(p.max_linear_mps, |d| {
            (p.approach_distance_gain_per_s * (d - p.goal_distance_m)).clamp(0.0, p.max_linear_mps)
        });
        (linear, angular, heading)
    }
}

/// Which way to search for a prey last seen as `prey`: +1 left, -1 right. Seen at the centre,
/// it left on the side its bearing leaned to (left when exactly ahead).
fn prey_direction(prey: &Prey) -> f64 {
    match prey.side {
        SIDE_LEFT => 1.0,
        SIDE_RIGHT => -1.0,
        _ if prey.bearing_deg > 0.0 => -1.0,
        _ => 1.0,
    }
}

fn valid_distance(prey: &Prey) -> Option<f64> {
    prey.distance_m
        .map(f64::from)
        .filter(|d| d.is_finite() && *d >= 0.0)
}

/// How far the repulsive `force`, weighted by `weight`, bends the direction `goal_rad` (robot
/// frame): the angle from the goal to the sum of its unit vector and the weighted force, in
/// `-pi..=pi`. Zero when the two cancel out.
fn bend(goal_rad: f64, force: Vector2<f64>, weight: f64) -> f64 {
    let sum = Vector2::new(goal_rad.cos(), goal_rad.sin()) + force * weight;
    let norm = sum.norm();
    if norm.is_nan() || norm <= 1e-9 {
        return 0.0;
    }
    wrap_angle(sum.y.atan2(sum.x) - goal_rad)
}

/// `value` clamped to `min..=max`, and 0 for NaN (which a valid configuration never gives).
fn clamp_or_zero(value: f64, min: f64, max: f64) -> f64 {
    if value.is_nan() {
        0.0
    } else {
        value.clamp(min, max)
    }
}

#[cfg(test)]
mod tests;
