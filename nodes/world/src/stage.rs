//! What the world stage does between the world and its ports, as pure functions: the ROS 2
//! messages of the robot side ([`laser_scan`], [`odometry`], [`twist_from_ros`]), the
//! iceoryx2 payloads ([`fill_world_state`], [`fill_chase_summary`], [`SummaryGate`]) and the
//! pacing of sim time by wall time ([`Pacer`]). `node.rs` only moves data between them.

use std::time::Duration;

use predator_controller::ros::msg;
use predator_messages::{
    BodyState as WireBody, ChaseSummary, Obstacle as WireObstacle, WorldState, BODY_PERSON,
    BODY_PREDATOR, BODY_PREY, CHASE_MAX_CAPTURES, OBSTACLE_BOX, OBSTACLE_CYLINDER,
    PREY_BEHAVIOUR_NAMES, WORLD_MAX_BODIES, WORLD_MAX_OBSTACLES,
};

use crate::kinematics::Twist;
use crate::laser::Scan;
use crate::params::WorldParams;
use crate::scene::{
    Obstacle, Scene, BODY_HEIGHT_M, BODY_LENGTH_M, BODY_WIDTH_M, PERSON_HEIGHT_M, PERSON_RADIUS_M,
};
use crate::snapshot::{BodyKind, Odometry, Snapshot};
use crate::stats::ChaseStats;

/// `header.frame_id` of the scans.
pub const LASER_FRAME: &str = "laser";
/// `header.frame_id` of the odometry (the world frame: the odometry is perfect).
pub const ODOM_FRAME: &str = "odom";
/// `child_frame_id` of the odometry: the predator's body (ROS REP 105).
pub const BASE_FRAME: &str = "base_link";

/// A ROS 2 time stamp from sim time in µs (negative times read as 0).
pub fn ros_time(t_us: i64) -> msg::Time {
    msg::Time::from_ns(u64::try_from(t_us).unwrap_or(0).saturating_mul(1000))
}

/// The scan as `sensor_msgs/msg/LaserScan`, field by field: stamped with its sim time, in
/// [`LASER_FRAME`], without intensities. Out-of-range beams keep their `±inf` (REP 117).
pub fn laser_scan(scan: Scan) -> msg::LaserScan {
    msg::LaserScan {
        header: msg::Header {
            stamp: ros_time(scan.t_us),
            frame_id: LASER_FRAME.into(),
        },
        angle_min: scan.angle_min_rad,
        angle_max: scan.angle_max_rad,
        angle_increment: scan.angle_increment_rad,
        time_increment: scan.time_increment_s,
        scan_time: scan.scan_time_s,
        range_min: scan.range_min_m,
        range_max: scan.range_max_m,
        ranges: scan.ranges_m,
        intensities: Vec::new(),
    }
}

/// The odometry as `nav_msgs/msg/Odometry`: the pose in [`ODOM_FRAME`] (z = 0, yaw as a
/// quaternion), the body-frame twist in [`BASE_FRAME`], zero covariances (the simulated
/// odometry has no error), stamped with its sim time.
pub fn odometry(odom: &Odometry) -> msg::Odometry {
    msg::Odometry {
        header: msg::Header {
            stamp: ros_time(odom.t_us),
            frame_id: ODOM_FRAME.into(),
        },
        child_frame_id: BASE_FRAME.into(),
        pose: msg::PoseWithCovariance {
            pose: msg::Pose {
                position: msg::Point {
                    x: odom.pose.x_m,
                    y: odom.pose.y_m,
                    z: 0.0,
                },
                orientation: msg::Quaternion::from_yaw(odom.pose.yaw_rad),
            },
            covariance: [0.0; 36],
        },
        twist: msg::TwistWithCovariance {
            twist: msg::Twist {
                linear: msg::Vector3 {
                    x: odom.velocity.vx_mps,
                    y: odom.velocity.vy_mps,
                    z: 0.0,
                },
                angular: msg::Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: odom.velocity.wz_radps,
                },
            },
            covariance: [0.0; 36],
        },
    }
}

/// Why a `cmd_vel` was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CmdVelError {
    /// A component that is NaN or infinite.
    #[error("cmd_vel {field} = {value} is not finite")]
    NotFinite {
        /// The field (`linear.x`).
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

/// The base's command from a `geometry_msgs/msg/Twist`: `linear.x`, `linear.y` (m/s) and
/// `angular.z` (rad/s); the other three are ignored by a planar base, but a non-finite value
/// anywhere marks the message as malformed and it is refused.
pub fn twist_from_ros(t: &msg::Twist) -> Result<Twist, CmdVelError> {
    let fields = [
        ("linear.x", t.linear.x),
        ("linear.y", t.linear.y),
        ("linear.z", t.linear.z),
        ("angular.x", t.angular.x),
        ("angular.y", t.angular.y),
        ("angular.z", t.angular.z),
    ];
    if let Some(&(field, value)) = fields.iter().find(|(_, v)| !v.is_finite()) {
        return Err(CmdVelError::NotFinite { field, value });
    }
    Ok(Twist::new(t.linear.x, t.linear.y, t.angular.z))
}

/// Writes the whole world state (every field, unused slots zero) from a snapshot and the
/// scene: the predator first, then the prey, then the people; the obstacles in config order.
/// Bodies and obstacles beyond what a message holds are left out (validated parameters never
/// have more).
pub fn fill_world_state(m: &mut WorldState, snapshot: &Snapshot, scene: &Scene) {
    *m = WorldState {
        sim_time_us: snapshot.t_us,
        arena_width_m: scene.arena.width_m as f32,
        arena_depth_m: scene.arena.height_m as f32,
        wall_height_m: scene.arena.wall_height_m as f32,
        ..WorldState::default()
    };
    let bodies = snapshot.bodies.iter().take(WORLD_MAX_BODIES);
    for (slot, b) in m.bodies.iter_mut().zip(bodies) {
        let (kind, length_m, width_m, height_m) = match b.kind {
            BodyKind::Predator => (BODY_PREDATOR, BODY_LENGTH_M, BODY_WIDTH_M, BODY_HEIGHT_M),
            BodyKind::Prey => (BODY_PREY, BODY_LENGTH_M, BODY_WIDTH_M, BODY_HEIGHT_M),
            BodyKind::Person => (
                BODY_PERSON,
                2.0 * PERSON_RADIUS_M,
                2.0 * PERSON_RADIUS_M,
                PERSON_HEIGHT_M,
            ),
        };
        *slot = WireBody {
            kind,
            reserved: [0; 7],
            x_m: b.pose.x_m,
            y_m: b.pose.y_m,
            yaw_rad: b.pose.yaw_rad,
            vx_mps: b.velocity.vx_mps as f32,
            vy_mps: b.velocity.vy_mps as f32,
            wz_radps: b.velocity.wz_radps as f32,
            length_m: length_m as f32,
            width_m: width_m as f32,
            height_m: height_m as f32,
        };
    }
    m.body_count = snapshot.bodies.len().min(WORLD_MAX_BODIES) as u32;
    let obstacles = scene.obstacles.iter().take(WORLD_MAX_OBSTACLES);
    for (slot, o) in m.obstacles.iter_mut().zip(obstacles) {
        *slot = match *o {
            Obstacle::Box {
                x_m,
                y_m,
                half_x_m,
                half_y_m,
                yaw_rad,
                height_m,
            } => WireObstacle {
                kind: OBSTACLE_BOX,
                x_m,
                y_m,
                yaw_rad,
                half_x_m: half_x_m as f32,
                half_y_m: half_y_m as f32,
                height_m: height_m as f32,
                ..WireObstacle::default()
            },
            Obstacle::Cylinder {
                x_m,
                y_m,
                radius_m,
                height_m,
            } => WireObstacle {
                kind: OBSTACLE_CYLINDER,
                x_m,
                y_m,
                yaw_rad: 0.0,
                half_x_m: radius_m as f32,
                half_y_m: radius_m as f32,
                height_m: height_m as f32,
                ..WireObstacle::default()
            },
        };
    }
    m.obstacle_count = scene.obstacles.len().min(WORLD_MAX_OBSTACLES) as u32;
}

/// Writes the whole chase summary (every field) from the statistics at sim time `t_us`: the
/// first [`CHASE_MAX_CAPTURES`] times to capture are listed, the counts are complete
/// (saturating at `u32::MAX`).
pub fn fill_chase_summary(m: &mut ChaseSummary, stats: &ChaseStats, t_us: i64) {
    let count = |n: u64| u32::try_from(n).unwrap_or(u32::MAX);
    *m = ChaseSummary {
        sim_time_us: t_us,
        captures: count(stats.captures),
        collisions: count(stats.collisions.total),
        predator_collisions: count(stats.collisions.predator),
        predator_distance_m: stats.distance_m,
        prey_behaviour: PREY_BEHAVIOUR_NAMES
            .iter()
            .position(|n| *n == stats.prey_behaviour.name())
            .unwrap_or(0) as u8,
        prey_speed_mps: stats.prey_speed_mps as f32,
        ..ChaseSummary::default()
    };
    let listed = stats.time_to_capture_s.iter().take(CHASE_MAX_CAPTURES);
    for (slot, t) in m.time_to_capture_s.iter_mut().zip(listed) {
        *slot = *t as f32;
    }
    m.listed_captures = stats.time_to_capture_s.len().min(CHASE_MAX_CAPTURES) as u32;
}

/// When a chase summary is due: at the first step, whenever the captures or collisions
/// changed, and once per simulated second.
#[derive(Debug, Clone, Default)]
pub struct SummaryGate {
    /// Captures and collisions in the last summary (`None` before the first).
    last: Option<(u64, u64)>,
    /// Sim time the next periodic summary is due, in µs.
    next_us: i64,
}

/// Sim time between periodic chase summaries, in µs.
pub const SUMMARY_PERIOD_US: i64 = 1_000_000;

impl SummaryGate {
    /// Whether a summary is due now; if so, counts it as sent.
    pub fn due(&mut self, stats: &ChaseStats, t_us: i64) -> bool {
        let now = (stats.captures, stats.collisions.total);
        let changed = self.last != Some(now);
        let periodic = t_us >= self.next_us;
        if !(changed || periodic) {
            return false;
        }
        self.last = Some(now);
        if periodic {
            // The next whole second after now (missed ones are skipped, not repeated).
            self.next_us = (t_us.div_euclid(SUMMARY_PERIOD_US) + 1) * SUMMARY_PERIOD_US;
        }
        true
    }
}

/// Fewest wall ms between two wake-ups of the stage (a finer step takes several per wake).
pub const MIN_TICK_MS: f64 = 1.0;
/// Most wall ms between two wake-ups, so a slow world still takes `cmd_vel` promptly.
pub const MAX_TICK_MS: f64 = 20.0;
/// A wake may take this many times the steps one tick is due, to catch up after a late wake.
pub const CATCH_UP_FACTOR: f64 = 4.0;
/// The world may lag behind wall time by this much (wall ms) before the lag is given up: sim
/// time then runs slower than `realtime_factor`, never in larger steps or in a burst.
pub const MAX_LAG_MS: f64 = 100.0;

/// What [`Pacer::plan`] asks of one wake.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    /// Steps to take now.
    pub steps: u32,
    /// Sim time still due after those steps, in µs (more than a step: the world is behind).
    pub lag_us: i64,
    /// Sim time given up in this wake (beyond [`MAX_LAG_MS`]), in µs.
    pub slipped_us: i64,
}

impl Plan {
    /// Whether sim time was given up in this wake: the world lagged wall time by more than
    /// [`MAX_LAG_MS`] (x `realtime_factor`) and now runs slower than asked.
    pub fn behind(&self) -> bool {
        self.slipped_us > 0
    }
}

/// Paces sim time by wall time: sim time due = `realtime_factor` x wall time since the
/// start, taken in whole steps of `step_ms`, at most [`Pacer::max_steps`] per wake. Lag beyond
/// [`MAX_LAG_MS`] is given up, so after a stall the world goes on at its rate instead of
/// racing to catch up.
#[derive(Debug, Clone)]
pub struct Pacer {
    step_us: i64,
    realtime_factor: f64,
    max_steps: u32,
    max_lag_us: i64,
    /// Host time (ns) and sim time (µs) that correspond.
    anchor: (u64, i64),
    slipped_us: i64,
}

impl Pacer {
    /// A pacer for `params` (validated), starting now: sim time `sim_us` is host time
    /// `now_host_ns`.
    pub fn new(params: &WorldParams, now_host_ns: u64, sim_us: i64) -> Self {
        let step_us = params.step_us().max(1);
        let per_tick = tick_period(params).as_secs_f64() * 1e6 * params.realtime_factor;
        let max_steps = (CATCH_UP_FACTOR * per_tick / step_us as f64)
            .ceil()
            .max(1.0) as u32;
        let max_lag_us = (MAX_LAG_MS * 1000.0 * params.realtime_factor) as i64;
        Self {
            step_us,
            realtime_factor: params.realtime_factor,
            max_steps,
            max_lag_us: max_lag_us.max(step_us),
            anchor: (now_host_ns, sim_us),
            slipped_us: 0,
        }
    }

    /// Most steps one wake takes.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// The step, in µs of sim time.
    pub fn step_us(&self) -> i64 {
        self.step_us
    }

    /// Sim time given up so far, in µs.
    pub fn slipped_us(&self) -> i64 {
        self.slipped_us
    }

    /// Sim time wall time asks for at host time `now_host_ns`, in µs.
    pub fn target_us(&self, now_host_ns: u64) -> i64 {
        let (host, sim) = self.anchor;
        let wall_us = now_host_ns.saturating_sub(host) as f64 / 1000.0;
        sim + (wall_us * self.realtime_factor) as i64
    }

    /// The steps to take at host time `now_host_ns` with the world at sim time `sim_us`.
    pub fn plan(&mut self, now_host_ns: u64, sim_us: i64) -> Plan {
        let due_us = (self.target_us(now_host_ns) - sim_us).max(0);
        let steps = (due_us / self.step_us).min(i64::from(self.max_steps));
        let mut lag_us = due_us - steps * self.step_us;
        let mut slipped_us = 0;
        if lag_us > self.max_lag_us {
            slipped_us = lag_us - self.max_lag_us;
            lag_us = self.max_lag_us;
            self.slipped_us += slipped_us;
            // From now on, wall time maps to sim time as if the world had been on time with
            // `max_lag_us` to go.
            self.anchor = (now_host_ns, sim_us + steps * self.step_us + lag_us);
        }
        Plan {
            steps: steps as u32,
            lag_us,
            slipped_us,
        }
    }
}

/// The stage's wake-up period in wall time: one step's wall time (`step_ms /
/// realtime_factor`), within [`MIN_TICK_MS`]..=[`MAX_TICK_MS`].
pub fn tick_period(params: &WorldParams) -> Duration {
    let ms = (params.step_ms / params.realtime_factor).clamp(MIN_TICK_MS, MAX_TICK_MS);
    Duration::from_secs_f64(ms / 1000.0)
}

/// Lets something through at most once per `period` of host time (warnings that would
/// otherwise flood the log).
#[derive(Debug, Clone)]
pub struct RateLimit {
    period_ns: u64,
    last_ns: Option<u64>,
}

impl RateLimit {
    /// At most once per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period_ns: period.as_nanos().min(u128::from(u64::MAX)) as u64,
            last_ns: None,
        }
    }

    /// Whether to go ahead at host time `now_ns` (then the period starts again).
    pub fn ready(&mut self, now_ns: u64) -> bool {
        let ready = self
            .last_ns
            .is_none_or(|last| now_ns.saturating_sub(last) >= self.period_ns);
        if ready {
            self.last_ns = Some(now_ns);
        }
        ready
    }
}

#[cfg(test)]
mod tests;
