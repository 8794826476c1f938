//! Mecanum base kinematics: a body-frame `Twist` command, clipped to the caps, reached within
//! the acceleration limits, integrated into a world-frame pose.

use serde::{Deserialize, Serialize};

use crate::geom::{Pose, Vec2};
use crate::params::BodyParams;

/// A velocity in the body frame (ROS REP 103: x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Forward speed in m/s.
    pub vx_mps: f64,
    /// Leftward speed in m/s (a mecanum base drives sideways).
    pub vy_mps: f64,
    /// Yaw rate in rad/s, counter-clockwise.
    pub wz_radps: f64,
}

impl Twist {
    /// The twist `(vx_mps, vy_mps, wz_radps)`.
    pub const fn new(vx_mps: f64, vy_mps: f64, wz_radps: f64) -> Self {
        Self {
            vx_mps,
            vy_mps,
            wz_radps,
        }
    }

    /// Zero velocity.
    pub const ZERO: Self = Self::new(0.0, 0.0, 0.0);

    /// The planar speed `hypot(vx, vy)` in m/s.
    pub fn speed_mps(&self) -> f64 {
        self.vx_mps.hypot(self.vy_mps)
    }

    /// The command the base would follow: non-finite components read as 0, the planar speed
    /// scaled down to `max_speed_mps` (direction kept), `|wz|` clipped to its cap.
    pub fn capped(&self, limits: &BodyParams) -> Self {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (mut vx, mut vy) = (finite(self.vx_mps), finite(self.vy_mps));
        let speed = vx.hypot(vy);
        if speed > limits.max_speed_mps {
            let k = limits.max_speed_mps / speed;
            vx *= k;
            vy *= k;
        }
        let cap = limits.max_angular_speed_radps;
        Self::new(vx, vy, finite(self.wz_radps).clamp(-cap, cap))
    }
}

/// The velocity one step of `dt_s` later: from `current` towards `target.capped(limits)`, the
/// planar velocity vector changing by at most `max_linear_accel_mps2 * dt_s` (in length) and
/// `wz` by at most `max_angular_accel_radps2 * dt_s`.
pub fn accelerate(current: Twist, target: Twist, limits: &BodyParams, dt_s: f64) -> Twist {
    let target = target.capped(limits);
    let (dx, dy) = (
        target.vx_mps - current.vx_mps,
        target.vy_mps - current.vy_mps,
    );
    let dv = dx.hypot(dy);
    let max_dv = limits.max_linear_accel_mps2 * dt_s;
    let (vx, vy) = if dv > max_dv {
        let k = max_dv / dv;
        (current.vx_mps + dx * k, current.vy_mps + dy * k)
    } else {
        (target.vx_mps, target.vy_mps)
    };
    let max_dw = limits.max_angular_accel_radps2 * dt_s;
    let dw = (target.wz_radps - current.wz_radps).clamp(-max_dw, max_dw);
    Twist::new(vx, vy, current.wz_radps + dw)
}

/// The pose after moving at the body-frame `velocity` for `dt_s` from `pose`: the planar
/// velocity rotated into the world frame at the step's mid yaw (second order in `dt_s`).
pub fn integrate(pose: Pose, velocity: Twist, dt_s: f64) -> Pose {
    let mid_yaw = pose.yaw_rad + 0.5 * velocity.wz_radps * dt_s;
    let v = Vec2::new(velocity.vx_mps, velocity.vy_mps).rotate(mid_yaw);
    Pose::new(
        pose.x_m + v.x * dt_s,
        pose.y_m + v.y * dt_s,
        pose.yaw_rad + velocity.wz_radps * dt_s,
    )
}
