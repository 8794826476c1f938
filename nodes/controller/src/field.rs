//! The potential field: what one laser scan says about the obstacles around the robot.
//!
//! The idea is Khatib's artificial potential field (O. Khatib, "Real-time obstacle avoidance for
//! manipulators and mobile robots", IJRR 1986): every obstacle point within an influence
//! distance `r0` pushes the robot away with a force that grows without bound as the distance
//! `r` shrinks, the gradient of `U = k/2 (1/r - 1/r0)^2`, of magnitude `k (1/r - 1/r0) / r^2`.
//! Our modification treats each laser return as such a point, and weights it with the angle its
//! beam covers (`|angle_increment|`), so the sum approximates an integral over the scan and does
//! not grow with the laser's resolution.
//!
//! Two radii cut the space around the robot into zones (see [`Zone`]): inside the hard safety
//! radius the robot must only turn away; between it and the soft radius it slows down.
//!
//! Robot frame (ROS REP 103): x forward, y left, angles counter-clockwise positive.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use predator_runtime::{Bounds, ParamError, Relation};

/// Largest radius parameter in metres (far beyond any laser the robot carries).
pub const MAX_RADIUS_M: f64 = 100.0;

/// Largest `repulsion_gain`.
pub const MAX_REPULSION_GAIN: f64 = 1e6;

/// A return closer than this (in metres) counts as this close for the force, so the force stays
/// finite; a laser never reports such a range as valid anyway.
pub const MIN_FORCE_RANGE_M: f64 = 1e-3;

/// The total force counts as zero (for [`Repulsion::escape_heading_rad`]) when its magnitude is
/// at most this fraction of the sum of the magnitudes of its parts: the parts cancel out.
const CANCELLING: f64 = 1e-6;

/// Parameters of the potential field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FieldParams {
    /// Radius of the hard safety zone in metres: a valid return at or within it puts the robot
    /// in [`Zone::Hard`] (FSM state Avoid); `(0, 100]`. Default 0.7.
    pub safety_radius_m: f64,
    /// Radius of the soft zone in metres: a nearest return at or within it (and outside the
    /// hard zone) is [`Zone::Soft`], where speeds are scaled down; `(0, 100]`, greater than
    /// `safety_radius_m`. Default 1.5.
    pub soft_radius_m: f64,
    /// Influence distance `r0` of the repulsive force in metres: returns at or beyond it push
    /// nothing; `(0, 100]`, at least `soft_radius_m`. Default 2.0.
    pub influence_radius_m: f64,
    /// Gain `k` of the repulsive force, in m³ per radian of scan, so that the force is in 1/m
    /// (a return at distance `r` within `r0` that covers `dθ` radians pushes with
    /// `k (1/r - 1/r0) / r² dθ`); `(0, 1e6]`. Default 1.0.
    pub repulsion_gain: f64,
    /// [`Repulsion::speed_scale`] at the edge of the hard zone; it rises linearly to 1 at the
    /// soft radius. `[0, 1]`. Default 0.2, so that the robot never stalls in the soft zone
    /// (the hard zone stops it anyway).
    pub min_speed_scale: f64,
}

impl Default for FieldParams {
    fn default() -> Self {
        Self {
            safety_radius_m: 0.7,
            soft_radius_m: 1.5,
            influence_radius_m: 2.0,
            repulsion_gain: 1.0,
            min_speed_scale: 0.2,
        }
    }
}

impl FieldParams {
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        let radius = Bounds::positive(MAX_RADIUS_M);
        ParamError::check("safety_radius_m", self.safety_radius_m, radius)?;
        ParamError::check("soft_radius_m", self.soft_radius_m, radius)?;
        ParamError::check_order(
            "soft_radius_m",
            self.soft_radius_m,
            Relation::Above,
            "safety_radius_m",
            self.safety_radius_m,
        )?;
        ParamError::check("influence_radius_m", self.influence_radius_m, radius)?;
        ParamError::check_order(
            "influence_radius_m",
            self.influence_radius_m,
            Relation::AtLeast,
            "soft_radius_m",
            self.soft_radius_m,
        )?;
        ParamError::check(
            "repulsion_gain",
            self.repulsion_gain,
            Bounds::positive(MAX_REPULSION_GAIN),
        )?;
        ParamError::check(
            "min_speed_scale",
            self.min_speed_scale,
            Bounds::closed(0.0, 1.0),
        )?;
        Ok(())
    }
}

/// A `sensor_msgs/LaserScan`, borrowed: return `i` lies at angle
/// `angle_min_rad + i * angle_increment_rad` in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanView<'a> {
    /// Angle of the first return in radians, robot frame.
    pub angle_min_rad: f32,
    /// Angle between two returns in radians (negative for a clockwise scan).
    pub angle_increment_rad: f32,
    /// Smallest valid range in metres; returns below it are ignored.
    pub range_min_m: f32,
    /// Largest valid range in metres; returns above it are ignored.
    pub range_max_m: f32,
    /// The ranges in metres.
    pub ranges_m: &'a [f32],
}

/// Where the nearest obstacle puts the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zone {
    /// Nothing within the soft radius.
    Clear,
    /// The nearest return lies between the hard and the soft radius: slow down.
    Soft,
    /// A return lies within the hard safety radius: only turn away.
    Hard,
}

/// The field computed from one scan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repulsion {
    /// Sum of the repulsive forces in the robot frame, in 1/m (see
    /// [`FieldParams::repulsion_gain`]); zero when nothing lies within the influence radius.
    pub force: Vector2<f64>,
    /// Nearest valid return in metres ([`f32::INFINITY`] if none).
    pub nearest_m: f32,
    /// Nearest valid return in front of the robot (angle within ±90°, exclusive), in metres
    /// ([`f32::INFINITY`] if none; [`Repulsion::nearest_m`] when the scan's angles are not
    /// finite). An extension of the controller's API: it tells whether creeping forward out of
    /// the hard zone is safe.
    pub nearest_ahead_m: f32,
    /// The zone of [`Repulsion::nearest_m`].
    pub zone: Zone,
    /// Factor in `0..=1` for the speeds: 1 when [`Zone::Clear`], 0 when [`Zone::Hard`], and in
    /// the soft zone linear in the nearest distance, from
    /// [`FieldParams::min_speed_scale`] at the hard radius to 1 at the soft radius. (Linear in
    /// distance rather than in `|force|`, because the summed force depends on how much of the
    /// scan an obstacle covers, and the slowdown should not.)
    pub speed_scale: f64,
    /// Direction of least repulsion in radians, robot frame, in `-pi..=pi`: the direction of
    /// the total force. When there is no force, straight ahead (0); when the forces cancel out
    /// (the total is at most 1e-6 of the sum of their magnitudes, as in a ring or a symmetric
    /// corridor), the direction of the farthest valid return.
    pub escape_heading_rad: f64,
}

impl Repulsion {
    /// The field of a scan without any valid return.
    pub const CLEAR: Self = Self {
        force: Vector2::new(0.0, 0.0),
        nearest_m: f32::INFINITY,
        nearest_ahead_m: f32::INFINITY,
        zone: Zone::Clear,
        speed_scale: 1.0,
        escape_heading_rad: 0.0,
    };
}

/// The laser returns that are the prey itself while it is approached: a sector around its
/// bearing. They neither repel nor count for the zones, unless nearer than `standoff_m`, so the
/// robot can close on its target without taking it for an obstacle, and still never rams it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreySector {
    /// Direction of the prey in radians, robot frame (counter-clockwise positive, as the scan).
    pub centre_rad: f64,
    /// Half the sector's width in radians.
    pub half_width_rad: f64,
    /// Returns in the sector nearer than this, in metres, count as usual.
    pub standoff_m: f64,
}

impl PreySector {
    fn masks(&self, angle_rad: f64, range_m: f64) -> bool {
        range_m > self.standoff_m
            && wrap_angle(angle_rad - self.centre_rad).abs() <= self.half_width_rad
    }
}

/// [`repulsion`] with the returns of `prey`'s sector left out (see [`PreySector`]); a scan
/// whose angles are not finite masks nothing.
pub fn repulsion_without_prey(
    params: &FieldParams,
    scan: &ScanView,
    prey: Option<&PreySector>,
) -> Repulsion {
    field_of(params, scan, prey)
}

/// The repulsive field of one scan. `params` must have passed [`FieldParams::validate`].
///
/// A return is valid when it is finite, positive and within `range_min_m..=range_max_m` (a
/// non-finite `range_min_m` counts as 0, a NaN `range_max_m` as no upper limit); the others are
/// ignored, so an empty or all-invalid scan is [`Zone::Clear`]. When the scan's angles are not
/// finite the distances still give the zone, but there is no force.
pub fn repulsion(params: &FieldParams, scan: &ScanView) -> Repulsion {
    field_of(params, scan, None)
}

fn field_of(params: &FieldParams, scan: &ScanView, prey: Option<&PreySector>) -> Repulsion {
    let range_min = if scan.range_min_m.is_finite() {
        f64::from(scan.range_min_m).max(0.0)
    } else {
        0.0
    };
    let range_max = if scan.range_max_m.is_nan() {
        f64::INFINITY
    } else {
        f64::from(scan.range_max_m)
    };
    let angle_min = f64::from(scan.angle_min_rad);
    let increment = f64::from(scan.angle_increment_rad);
    let geometry = angle_min.is_finite() && increment.is_finite();
    let weight = increment.abs();
    let r0 = params.influence_radius_m;

    let mut force = Vector2::zeros();
    let mut nearest = f64::INFINITY;
    let mut nearest_ahead = f64::INFINITY;
    let mut farthest: Option<(f64, f64)> = None;
    let mut total_magnitude = 0.0;
    for (i, &raw) in scan.ranges_m.iter().enumerate() {
        let r = f64::from(raw);
        // `contains` is false for NaN; infinities fall outside a finite range_max, and an
        // infinite range_max still needs `is_finite`.
        if !(r.is_finite() && r > 0.0 && (range_min..=range_max).contains(&r)) {
            continue;
        }
        let angle = angle_min + i as f64 * increment;
        if geometry && prey.is_some_and(|p| p.masks(angle, r)) {
            continue;
        }
        nearest = nearest.min(r);
        if !geometry {
            continue;
        }
        let (sin, cos) = angle.sin_cos();
        if cos > 0.0 {
            nearest_ahead = nearest_ahead.min(r);
        }
        if farthest.is_none_or(|(far, _)| r > far) {
            farthest = Some((r, angle));
        }
        if r < r0 {
            let rf = r.max(MIN_FORCE_RANGE_M);
            let magnitude = params.repulsion_gain * (1.0 / rf - 1.0 / r0) / (rf * rf) * weight;
            // Away from the return: the return lies at (cos, sin) * r.
            force -= Vector2::new(cos, sin) * magnitude;
            total_magnitude += magnitude;
        }
    }
    if !geometry {
        nearest_ahead = nearest;
    }

    let zone = if nearest <= params.safety_radius_m {
        Zone::Hard
    } else if nearest <= params.soft_radius_m {
        Zone::Soft
    } else {
        Zone::Clear
    };
    let speed_scale = match zone {
        Zone::Clear => 1.0,
        Zone::Hard => 0.0,
        Zone::Soft => {
            let t = (nearest - params.safety_radius_m)
                / (params.soft_radius_m - params.safety_radius_m);
            let s = params.min_speed_scale + (1.0 - params.min_speed_scale) * t;
            s.clamp(0.0, 1.0)
        }
    };
    let escape_heading_rad = if total_magnitude == 0.0 {
        0.0
    } else if force.norm() > CANCELLING * total_magnitude {
        force.y.atan2(force.x)
    } else {
        farthest.map_or(0.0, |(_, angle)| wrap_angle(angle))
    };
    Repulsion {
        force,
        nearest_m: nearest as f32,
        nearest_ahead_m: nearest_ahead as f32,
        zone,
        speed_scale,
        escape_heading_rad,
    }
}

/// `angle` wrapped into `-pi..=pi`.
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if (-PI..=PI).contains(&angle) {
        return angle;
    }
    let wrapped = (angle + PI).rem_euclid(TAU) - PI;
    // rem_euclid may round up to TAU; keep the result in range.
    wrapped.clamp(-PI, PI)
}

#[cfg(test)]
mod tests;
