//! The world's parameters, their documented defaults and their validation.
//!
//! In a launch config (every key optional; a misspelt key is an error):
//!
//! ```toml
//! seed = 7
//! step_ms = 1.0
//! realtime_factor = 1.0
//! prey_behaviour = "waypoints"
//! prey_speed_mps = 0.8
//! predator_start = { x_m = 1.5, y_m = 1.5, yaw_rad = 0.0 }
//! obstacles = [
//!     { kind = "box", x_m = 4.75, y_m = 3.35, half_x_m = 0.4, half_y_m = 0.6, height_m = 1.0 },
//!     { kind = "cylinder", x_m = 2.0, y_m = 5.0, radius_m = 0.2, height_m = 1.2 },
//! ]
//! [prey]
//! waypoints = [[7.5, 1.5], [7.5, 5.2], [2.0, 5.2]]
//! [people]
//! count = 2
//! [laser]
//! noise = false
//! [ros2]
//! domain_id = 42       # the controller's domain
//! ```

use predator_controller::ros::Ros2Params;
use predator_messages::{WORLD_MAX_BODIES, WORLD_MAX_OBSTACLES};
use predator_runtime::{Bounds, ParamError, Relation, StageParams};
use serde::{Deserialize, Deserializer, Serialize};

use crate::geom::{Pose, Vec2};
use crate::scene::{body_rect, Arena, Contact, Obstacle, Scene, BODY_LENGTH_M, BODY_WIDTH_M};

/// Most walking people: a world state holds the two robots and [`WORLD_MAX_BODIES`] - 2 others.
pub const MAX_PEOPLE: usize = WORLD_MAX_BODIES - 2;

/// The ROS 2 node name of the robot side unless `ros2.node_name` names another.
pub const ROBOT_NODE_NAME: &str = "summit_xl";

/// How the prey drives itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PreyBehaviour {
    /// Follows `prey.waypoints` in order, round and round.
    Waypoints,
    /// Drives at `prey_speed_mps` towards a heading that changes at random.
    Wander,
    /// Wanders at `prey.calm_speed_fraction` of its speed until the predator comes within
    /// `prey.evasive_trigger_m`, then flees at `prey_speed_mps` (the paper's teleoperator).
    Evasive,
}

impl PreyBehaviour {
    /// The name as a config spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Waypoints => "waypoints",
            Self::Wander => "wander",
            Self::Evasive => "evasive",
        }
    }
}

/// Parameters of the prey's behaviours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreyParams {
    /// The path of `waypoints`, `[x_m, y_m]` each, followed in order and then from the first
    /// again; every point must leave room for the body inside the arena. Default empty (so
    /// `waypoints` needs this set).
    pub waypoints: Vec<[f64; 2]>,
    /// A waypoint counts as reached within this distance of the prey's centre, in m;
    /// `0.05..=5`. Default 0.4.
    pub waypoint_tolerance_m: f64,
    /// `evasive`: the predator's centre within this distance of the prey's makes it flee, in m;
    /// `0.5..=20`. Default 3.0.
    pub evasive_trigger_m: f64,
    /// `evasive`: speed while not fleeing, as a fraction of `prey_speed_mps`; `0..=1`.
    /// Default 0.5.
    pub calm_speed_fraction: f64,
    /// `wander` (and a calm `evasive` prey): a new random goal heading, within +-90 degrees of
    /// the current one, on average this often, in s; `0.1..=600`. Default 3.0.
    pub wander_turn_period_s: f64,
    /// How far ahead the prey looks for walls, obstacles, people and the predator when it picks
    /// a heading, in m (from its centre); `0.5..=10`. Default 1.5.
    pub look_ahead_m: f64,
    /// The gap the prey keeps between its sides and what is around it, in m; `0..=1`.
    /// Default 0.2.
    pub clearance_m: f64,
    /// How often the prey picks a new heading, in s of sim time; `0.001..=1`. Default 0.05.
    pub control_period_s: f64,
}

impl Default for PreyParams {
    fn default() -> Self {
        Self {
            waypoints: Vec::new(),
            waypoint_tolerance_m: 0.4,
            evasive_trigger_m: 3.0,
            calm_speed_fraction: 0.5,
            wander_turn_period_s: 3.0,
            look_ahead_m: 1.5,
            clearance_m: 0.2,
            control_period_s: 0.05,
        }
    }
}

/// Walking people: distractors the laser hits and the camera sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeopleParams {
    /// How many; `0..=8` ([`MAX_PEOPLE`]: a world state holds ten bodies). Default 0.
    pub count: usize,
    /// Walking speed in m/s; `0.05..=3`. Default 1.0.
    pub speed_mps: f64,
    /// A person blocked for this long picks another goal, in s; `0.1..=600`. Default 3.0.
    pub patience_s: f64,
}

impl Default for PeopleParams {
    fn default() -> Self {
        Self {
            count: 0,
            speed_mps: 1.0,
            patience_s: 3.0,
        }
    }
}

/// Kinematic limits of both bodies (the base's own limits: commands beyond them are clipped).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Cap on the planar speed `hypot(vx, vy)`, in m/s; `0.1..=3` (a Summit XL's top speed).
    /// Default 2.0.
    pub max_speed_mps: f64,
    /// Cap on `|wz|`, in rad/s; `0.1..=10`. Default 3.0.
    pub max_angular_speed_radps: f64,
    /// Limit on the change of the planar velocity vector, in m/s^2; `0.1..=50`. Default 2.0.
    pub max_linear_accel_mps2: f64,
    /// Limit on the change of `wz`, in rad/s^2; `0.1..=200`. Default 6.0.
    pub max_angular_accel_radps2: f64,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            max_speed_mps: 2.0,
            max_angular_speed_radps: 3.0,
            max_linear_accel_mps2: 2.0,
            max_angular_accel_radps2: 6.0,
        }
    }
}

/// The predator's laser (a Hokuyo UTM-30LX class scanner).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LaserParams {
    /// Field of view in degrees, centred on the heading; `1..=360`. Default 270.
    pub fov_deg: f64,
    /// Beams across the field of view, both ends included; `2..=10000`. Default 1081 (0.25
    /// degree steps over 270).
    pub beams: usize,
    /// Scans per second of sim time; `0.1..=1000`. Default 40.
    pub rate_hz: f64,
    /// Nearest valid range in m; `0..=range_max_m`. Default 0.1.
    pub range_min_m: f64,
    /// Farthest valid range in m; `0.1..=1000`. Default 30.
    pub range_max_m: f64,
    /// Add Gaussian range noise. Default true.
    pub noise: bool,
    /// Standard deviation of the range noise in m; `0..=1`. Default 0.01.
    pub noise_sigma_m: f64,
    /// Mount position along the body's x axis (forward) from the footprint centre, in m;
    /// within the footprint (`-0.365..=0.365`). Default 0.
    pub mount_x_m: f64,
    /// Mount position along the body's y axis (left), in m; `-0.305..=0.305`. Default 0.
    pub mount_y_m: f64,
}

impl Default for LaserParams {
    fn default() -> Self {
        Self {
            fov_deg: 270.0,
            beams: 1081,
            rate_hz: 40.0,
            range_min_m: 0.1,
            range_max_m: 30.0,
            noise: true,
            noise_sigma_m: 0.01,
            mount_x_m: 0.0,
            mount_y_m: 0.0,
        }
    }
}

/// Parameters of the simulated world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldParams {
    /// Seed of every random choice (start poses, prey and people paths, respawns, laser
    /// noise). Default 0.
    pub seed: u64,
    /// Inner size of the arena along x, in m; `2..=100`. Default 9.5 (PRED18's room).
    pub arena_width_m: f64,
    /// Inner size along y, in m; `2..=100`. Default 6.7.
    pub arena_height_m: f64,
    /// Wall height in m (for the camera); `0.1..=20`. Default 3.0.
    pub wall_height_m: f64,
    /// Static obstacles, at most 32 (`WORLD_MAX_OBSTACLES`, what a world state holds); an
    /// error names an entry by its index (`obstacles.3.radius_m`). Default none.
    pub obstacles: Vec<Obstacle>,
    /// Start pose of the predator. Default none: a free random pose from the seed.
    pub predator_start: Option<Pose>,
    /// Start pose of the prey. Default none: a free random pose from the seed, at least
    /// `start_separation_m` from the predator.
    pub prey_start: Option<Pose>,
    /// Least distance between random start positions, in m; `0..=20`. Default 4.0.
    pub start_separation_m: f64,
    /// The prey's behaviour. Default `evasive`.
    pub prey_behaviour: PreyBehaviour,
    /// The prey's speed in m/s; `0.05..=3` and at most `body.max_speed_mps`. Default 1.0.
    pub prey_speed_mps: f64,
    /// The behaviours' parameters.
    pub prey: PreyParams,
    /// Walking people.
    pub people: PeopleParams,
    /// Kinematic limits of both robots.
    pub body: BodyParams,
    /// With no command for this long the base stops (brakes at its acceleration limits), in
    /// s of sim time; `0.001..=60`. Default 0.5.
    pub cmd_vel_timeout_s: f64,
    /// The predator's laser.
    pub laser: LaserParams,
    /// Odometry messages per second of sim time; `0.1..=1000`. Default 50.
    pub odom_rate_hz: f64,
    /// Capture distance, centre to centre, in m; `0.1..=10`. Default 1.2 (the controller's goal
    /// distance).
    pub capture_distance_m: f64,
    /// Half-angle of the capture cone around the predator's heading, in degrees; `0..=180`.
    /// Default 20.
    pub capture_cone_deg: f64,
    /// How long the prey must stay in the capture zone, in s; `0..=60`. Default 0.5.
    pub capture_hold_s: f64,
    /// Least distance of a respawned prey from the predator, in m; `0..=20`. Default 4.0.
    pub respawn_distance_m: f64,
    /// Period of the trajectory samples in the chase statistics, in s; `0.001..=10`.
    /// Default 0.05.
    pub trajectory_period_s: f64,
    /// The world step, in ms of sim time; `0.1..=10`. Default 1.0: the stage then publishes
    /// 1000 world states per simulated second (one per step).
    pub step_ms: f64,
    /// Simulated seconds per wall second; `0.1..=20`. Default 1.0 (real time). When the host
    /// cannot keep up, the world runs slower than this (and says so), never in bigger steps.
    pub realtime_factor: f64,
    /// The robot side of ROS 2: the same topics, types and QoS the controller uses with a real
    /// base (subscribes `cmd_vel`, publishes `scan` and `odom`). Default: the controller's
    /// defaults (`ROS_DOMAIN_ID` or 0, loopback only, namespace `/`) with the node name
    /// `summit_xl` ([`ROBOT_NODE_NAME`]); a `node_name` left out of the table, or set to the
    /// controller's own default `predator_controller`, reads as `summit_xl`, so the two ends
    /// never share a node name. Put it in the same domain as the controller's `ros2` table.
    #[serde(deserialize_with = "robot_side")]
    pub ros2: Ros2Params,
}

/// The controller's [`Ros2Params`] defaults with the robot's node name.
pub fn robot_ros2_params() -> Ros2Params {
    Ros2Params {
        node_name: ROBOT_NODE_NAME.into(),
        ..Ros2Params::default()
    }
}

/// A `ros2` table whose `node_name` is left out (or is the controller's default) names the
/// robot node [`ROBOT_NODE_NAME`].
fn robot_side<'de, D: Deserializer<'de>>(de: D) -> Result<Ros2Params, D::Error> {
    let mut p = Ros2Params::deserialize(de)?;
    if p.node_name == Ros2Params::default().node_name {
        p.node_name = ROBOT_NODE_NAME.into();
    }
    Ok(p)
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            seed: 0,
            arena_width_m: 9.5,
            arena_height_m: 6.7,
            wall_height_m: 3.0,
            obstacles: Vec::new(),
            predator_start: None,
            prey_start: None,
            start_separation_m: 4.0,
            prey_behaviour: PreyBehaviour::Evasive,
            prey_speed_mps: 1.0,
            prey: PreyParams::default(),
            people: PeopleParams::default(),
            body: BodyParams::default(),
            cmd_vel_timeout_s: 0.5,
            laser: LaserParams::default(),
            odom_rate_hz: 50.0,
            capture_distance_m: 1.2,
            capture_cone_deg: 20.0,
            capture_hold_s: 0.5,
            respawn_distance_m: 4.0,
            trajectory_period_s: 0.05,
            step_ms: 1.0,
            realtime_factor: 1.0,
            ros2: robot_ros2_params(),
        }
    }
}

/// Why a value of the right type cannot be used: the reason inside a
/// [`ParamError::Unusable`] (reach it with [`unusable_reason`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UnusableReason {
    /// A start pose whose footprint touches something.
    #[error("the footprint touches {contact}")]
    Blocked {
        /// What it touches.
        contact: Contact,
    },
    /// A pose or point with a non-finite coordinate.
    #[error("not finite")]
    NotFinite,
    /// A waypoint that leaves no room for the body inside the arena.
    #[error("not at least {margin_m} m inside the {width_m} x {height_m} m arena")]
    OutsideArena {
        /// The least distance from a wall, in m (half the body's diagonal).
        margin_m: f64,
        /// The arena's width, in m.
        width_m: f64,
        /// The arena's height, in m.
        height_m: f64,
    },
    /// `prey.waypoints` empty while `prey_behaviour` is `waypoints`.
    #[error("empty, but prey_behaviour is \"waypoints\"")]
    NoWaypoints,
    /// A list longer than a world state holds.
    #[error("{count} entries; a world state holds at most {max}")]
    TooMany {
        /// Entries given.
        count: usize,
        /// Most allowed.
        max: usize,
    },
}

/// The [`UnusableReason`] of a refusal from this crate, if it is one.
pub fn unusable_reason(e: &ParamError) -> Option<&UnusableReason> {
    std::error::Error::source(e).and_then(|s| s.downcast_ref::<UnusableReason>())
}

/// `Ok` when `value` lies in `min..=max`.
fn check(name: &str, value: f64, min: f64, max: f64) -> Result<(), ParamError> {
    ParamError::check(name, value, Bounds::closed(min, max))
}

/// Checks one obstacle; names are the obstacle's own fields (`radius_m`).
fn check_obstacle(o: &Obstacle, arena: &Arena) -> Result<(), ParamError> {
    let size = arena.width_m.max(arena.height_m);
    match *o {
        Obstacle::Box {
            x_m,
            y_m,
            half_x_m,
            half_y_m,
            yaw_rad,
            height_m,
        } => {
            check("x_m", x_m, 0.0, arena.width_m)?;
            check("y_m", y_m, 0.0, arena.height_m)?;
            check("half_x_m", half_x_m, 0.01, size)?;
            check("half_y_m", half_y_m, 0.01, size)?;
            check("yaw_rad", yaw_rad, -10.0, 10.0)?;
            check("height_m", height_m, 0.01, 20.0)
        }
        Obstacle::Cylinder {
            x_m,
            y_m,
            radius_m,
            height_m,
        } => {
            check("x_m", x_m, 0.0, arena.width_m)?;
            check("y_m", y_m, 0.0, arena.height_m)?;
            check("radius_m", radius_m, 0.01, size)?;
            check("height_m", height_m, 0.01, 20.0)
        }
    }
}

impl BodyParams {
    /// Checks every limit (names without the `body.` prefix).
    pub fn validate(&self) -> Result<(), ParamError> {
        check("max_speed_mps", self.max_speed_mps, 0.1, 3.0)?;
        check(
            "max_angular_speed_radps",
            self.max_angular_speed_radps,
            0.1,
            10.0,
        )?;
        check(
            "max_linear_accel_mps2",
            self.max_linear_accel_mps2,
            0.1,
            50.0,
        )?;
        check(
            "max_angular_accel_radps2",
            self.max_angular_accel_radps2,
            0.1,
            200.0,
        )
    }
}

impl PeopleParams {
    /// Checks every parameter (names without the `people.` prefix).
    pub fn validate(&self) -> Result<(), ParamError> {
        check("count", self.count as f64, 0.0, MAX_PEOPLE as f64)?;
        check("speed_mps", self.speed_mps, 0.05, 3.0)?;
        check("patience_s", self.patience_s, 0.1, 600.0)
    }
}

impl PreyParams {
    /// Checks every parameter against the arena (names without the `prey.` prefix; a
    /// waypoint by its index, `waypoints.2`).
    pub fn validate(&self, arena: &Arena) -> Result<(), ParamError> {
        check("waypoint_tolerance_m", self.waypoint_tolerance_m, 0.05, 5.0)?;
        check("evasive_trigger_m", self.evasive_trigger_m, 0.5, 20.0)?;
        check("calm_speed_fraction", self.calm_speed_fraction, 0.0, 1.0)?;
        check(
            "wander_turn_period_s",
            self.wander_turn_period_s,
            0.1,
            600.0,
        )?;
        check("look_ahead_m", self.look_ahead_m, 0.5, 10.0)?;
        check("clearance_m", self.clearance_m, 0.0, 1.0)?;
        check("control_period_s", self.control_period_s, 0.001, 1.0)?;
        let margin_m = 0.5 * BODY_LENGTH_M.hypot(BODY_WIDTH_M);
        for (index, &[x_m, y_m]) in self.waypoints.iter().enumerate() {
            let reason = if !(x_m.is_finite() && y_m.is_finite()) {
                Some(UnusableReason::NotFinite)
            } else {
                let inside = (margin_m..=arena.width_m - margin_m).contains(&x_m)
                    && (margin_m..=arena.height_m - margin_m).contains(&y_m);
                (!inside).then_some(UnusableReason::OutsideArena {
                    margin_m,
                    width_m: arena.width_m,
                    height_m: arena.height_m,
                })
            };
            if let Some(reason) = reason {
                return Err(ParamError::unusable(
                    &format!("waypoints.{index}"),
                    format!("[{x_m}, {y_m}]"),
                    reason,
                ));
            }
        }
        Ok(())
    }
}

impl LaserParams {
    /// Checks every parameter (names without the `laser.` prefix).
    pub fn validate(&self) -> Result<(), ParamError> {
        check("fov_deg", self.fov_deg, 1.0, 360.0)?;
        check("beams", self.beams as f64, 2.0, 10_000.0)?;
        check("rate_hz", self.rate_hz, 0.1, 1000.0)?;
        check("range_max_m", self.range_max_m, 0.1, 1000.0)?;
        check("range_min_m", self.range_min_m, 0.0, 1000.0)?;
        ParamError::check_order(
            "range_min_m",
            self.range_min_m,
            Relation::AtMost,
            "range_max_m",
            self.range_max_m,
        )?;
        check("noise_sigma_m", self.noise_sigma_m, 0.0, 1.0)?;
        let (hx, hy) = (BODY_LENGTH_M / 2.0, BODY_WIDTH_M / 2.0);
        check("mount_x_m", self.mount_x_m, -hx, hx)?;
        check("mount_y_m", self.mount_y_m, -hy, hy)
    }
}

impl StageParams for WorldParams {
    /// Checks every parameter; the first one at fault is reported, named as a config spells
    /// it (`laser.rate_hz`, `obstacles.3.radius_m`, `prey.waypoints.2`, `ros2.node_name`).
    fn validate(&self) -> Result<(), ParamError> {
        check("arena_width_m", self.arena_width_m, 2.0, 100.0)?;
        check("arena_height_m", self.arena_height_m, 2.0, 100.0)?;
        check("wall_height_m", self.wall_height_m, 0.1, 20.0)?;
        let scene = self.scene();
        if self.obstacles.len() > WORLD_MAX_OBSTACLES {
            return Err(ParamError::unusable(
                "obstacles",
                format!("[{} obstacles]", self.obstacles.len()),
                UnusableReason::TooMany {
                    count: self.obstacles.len(),
                    max: WORLD_MAX_OBSTACLES,
                },
            ));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            check_obstacle(o, &scene.arena).map_err(|e| e.nested(&format!("obstacles.{i}")))?;
        }
        check("start_separation_m", self.start_separation_m, 0.0, 20.0)?;
        self.body.validate().map_err(|e| e.nested("body"))?;
        check("prey_speed_mps", self.prey_speed_mps, 0.05, 3.0)?;
        ParamError::check_order(
            "prey_speed_mps",
            self.prey_speed_mps,
            Relation::AtMost,
            "body.max_speed_mps",
            self.body.max_speed_mps,
        )?;
        self.prey
            .validate(&scene.arena)
            .map_err(|e| e.nested("prey"))?;
        if self.prey_behaviour == PreyBehaviour::Waypoints && self.prey.waypoints.is_empty() {
            return Err(ParamError::unusable(
                "prey.waypoints",
                "[]",
                UnusableReason::NoWaypoints,
            ));
        }
        self.people.validate().map_err(|e| e.nested("people"))?;
        check("cmd_vel_timeout_s", self.cmd_vel_timeout_s, 0.001, 60.0)?;
        self.laser.validate().map_err(|e| e.nested("laser"))?;
        check("odom_rate_hz", self.odom_rate_hz, 0.1, 1000.0)?;
        check("capture_distance_m", self.capture_distance_m, 0.1, 10.0)?;
        check("capture_cone_deg", self.capture_cone_deg, 0.0, 180.0)?;
        check("capture_hold_s", self.capture_hold_s, 0.0, 60.0)?;
        check("respawn_distance_m", self.respawn_distance_m, 0.0, 20.0)?;
        check("trajectory_period_s", self.trajectory_period_s, 0.001, 10.0)?;
        check("step_ms", self.step_ms, 0.1, 10.0)?;
        check("realtime_factor", self.realtime_factor, 0.1, 20.0)?;
        self.ros2.validate().map_err(|e| e.nested("ros2"))?;
        self.validate_starts(&scene)
    }
}

impl WorldParams {
    /// The static scene these parameters describe.
    pub fn scene(&self) -> Scene {
        Scene {
            arena: Arena {
                width_m: self.arena_width_m,
                height_m: self.arena_height_m,
                wall_height_m: self.wall_height_m,
            },
            obstacles: self.obstacles.clone(),
        }
    }

    /// The world step in whole µs (`step_ms` rounded).
    pub fn step_us(&self) -> i64 {
        (self.step_ms * 1000.0).round() as i64
    }

    fn validate_starts(&self, scene: &Scene) -> Result<(), ParamError> {
        let mut placed = Vec::new();
        for (param, start) in [
            ("predator_start", self.predator_start),
            ("prey_start", self.prey_start),
        ] {
            let Some(pose) = start else { continue };
            let finite = pose.x_m.is_finite() && pose.y_m.is_finite() && pose.yaw_rad.is_finite();
            let rect = body_rect(Pose::new(pose.x_m, pose.y_m, pose.yaw_rad));
            let reason = if finite {
                scene
                    .static_contact(&rect)
                    .or_else(|| {
                        placed
                            .iter()
                            .any(|r| rect.overlaps_rect(r))
                            .then_some(Contact::Robot)
                    })
                    .map(|contact| UnusableReason::Blocked { contact })
            } else {
                Some(UnusableReason::NotFinite)
            };
            if let Some(reason) = reason {
                let value = format!(
                    "{{ x_m = {}, y_m = {}, yaw_rad = {} }}",
                    pose.x_m, pose.y_m, pose.yaw_rad
                );
                return Err(ParamError::unusable(param, value, reason));
            }
            placed.push(rect);
        }
        Ok(())
    }

    /// The waypoints as points.
    pub fn waypoints(&self) -> Vec<Vec2> {
        self.prey
            .waypoints
            .iter()
            .map(|&[x, y]| Vec2::new(x, y))
            .collect()
    }
}
