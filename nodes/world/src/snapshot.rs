//! The world state for publishing (`sim/world`) and the odometry message's content.

use serde::{Deserialize, Serialize};

use crate::geom::Pose;
use crate::kinematics::Twist;

/// What a body is (its shape follows: a Summit XL footprint for the robots, a cylinder for a
/// person; sizes in [`crate::scene`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyKind {
    /// The predator robot.
    Predator,
    /// The prey robot.
    Prey,
    /// A walking person.
    Person,
}

/// One body's state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    /// What it is.
    pub kind: BodyKind,
    /// Pose in the world frame (centre of the footprint or the cylinder's axis).
    pub pose: Pose,
    /// Velocity in the body frame (a person walks along its yaw: `vx` only).
    pub velocity: Twist,
}

/// The state of every moving body at one sim time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Snapshot {
    /// Sim time, in µs.
    pub t_us: i64,
    /// The predator first, the prey second, then the people in order.
    pub bodies: Vec<BodyState>,
}

/// Odometry of the predator (a perfect one: the world frame is the odometry frame, no drift).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Sim time, in µs.
    pub t_us: i64,
    /// Pose in the world frame.
    pub pose: Pose,
    /// Velocity in the body frame.
    pub velocity: Twist,
}
