//! The predator's laser: beams cast analytically against walls, obstacles, people and the
//! prey's footprint (never the predator's own), with seeded Gaussian range noise.
//!
//! A beam whose (noisy) range is beyond `range_max_m` reads `f32::INFINITY` ("no return", ROS
//! REP 117); one nearer than `range_min_m` reads `f32::NEG_INFINITY` ("too close", REP 117).
//! Both lie outside `range_min..=range_max`, so a consumer that checks the range ignores them.
//! All beams of a scan are cast at one instant (the world state of the step that produced it),
//! so `time_increment_s` is 0.

use serde::{Deserialize, Serialize};

use crate::geom::{Pose, Shape, Vec2};
use crate::params::LaserParams;
use crate::rng::Rng;
use crate::scene::Caster;

/// One laser scan, as `sensor_msgs/LaserScan` carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    /// Sim time of the scan, in µs.
    pub t_us: i64,
    /// Pose of the laser in the world frame (the predator's pose moved by the mount offset).
    pub origin: Pose,
    /// Angle of the first beam from the heading, in rad (counter-clockwise positive):
    /// `-fov / 2` (-135 degrees by default).
    pub angle_min_rad: f32,
    /// Angle of the last beam, in rad (`+fov / 2`).
    pub angle_max_rad: f32,
    /// Angle between beams, in rad (0.25 degrees by default).
    pub angle_increment_rad: f32,
    /// Time between beams, in s: 0 (all beams cast at once).
    pub time_increment_s: f32,
    /// Time between scans, in s (`1 / laser.rate_hz`).
    pub scan_time_s: f32,
    /// Nearest valid range, in m.
    pub range_min_m: f32,
    /// Farthest valid range, in m.
    pub range_max_m: f32,
    /// Ranges in m, from `angle_min_rad` counter-clockwise; `INFINITY` / `NEG_INFINITY` as the
    /// module says.
    pub ranges_m: Vec<f32>,
}

impl Scan {
    /// The angle of beam `i` from the heading, in rad.
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        f64::from(self.angle_min_rad) + i as f64 * f64::from(self.angle_increment_rad)
    }
}

/// The laser's beam geometry and noise source.
#[derive(Debug, Clone)]
pub(crate) struct Laser {
    params: LaserParams,
    angle_min: f64,
    increment: f64,
    /// Each beam's direction in the laser frame (cos, sin of its angle).
    beams: Vec<Vec2>,
    noise: Vec<f64>,
    rng: Rng,
}

impl Laser {
    /// A laser with `params` (validated) and its own noise stream.
    pub(crate) fn new(params: &LaserParams, rng: Rng) -> Self {
        let fov = params.fov_deg.to_radians();
        let angle_min = -fov / 2.0;
        let increment = fov / (params.beams - 1) as f64;
        let beams = (0..params.beams)
            .map(|i| Vec2::from_angle(angle_min + i as f64 * increment))
            .collect();
        Self {
            params: params.clone(),
            angle_min,
            increment,
            beams,
            noise: Vec::with_capacity(params.beams + 1),
            rng,
        }
    }

    /// The laser's pose for a predator at `predator`.
    pub(crate) fn origin(&self, predator: Pose) -> Pose {
        let p = predator.to_world(Vec2::new(self.params.mount_x_m, self.params.mount_y_m));
        Pose::new(p.x, p.y, predator.yaw_rad)
    }

    /// A scan from `predator` at `t_us` against the scene and `targets` (people, prey).
    pub(crate) fn scan(
        &mut self,
        t_us: i64,
        predator: Pose,
        caster: &Caster,
        targets: &[Shape],
    ) -> Scan {
        let origin = self.origin(predator);
        let from = origin.position();
        let p = &self.params;
        let (min, max) = (p.range_min_m, p.range_max_m);
        self.noise.clear();
        if p.noise {
            // Both outputs of each Box-Muller pair, one per beam.
            while self.noise.len() < p.beams {
                let (a, b) = self.rng.gaussian_pair();
                self.noise
                    .extend([a * p.noise_sigma_m, b * p.noise_sigma_m]);
            }
        } else {
            self.noise.resize(p.beams, 0.0);
        }
        let (sin, cos) = origin.yaw_rad.sin_cos();
        let ranges_m = self
            .beams
            .iter()
            .zip(&self.noise)
            .map(|(b, noise)| {
                let dir = Vec2::new(cos * b.x - sin * b.y, sin * b.x + cos * b.y);
                let r = caster.ray(from, dir, targets) + noise;
                if r > max {
                    f32::INFINITY
                } else if r < min {
                    f32::NEG_INFINITY
                } else {
                    r as f32
                }
            })
            .collect();
        Scan {
            t_us,
            origin,
            angle_min_rad: self.angle_min as f32,
            angle_max_rad: (self.angle_min + (p.beams - 1) as f64 * self.increment) as f32,
            angle_increment_rad: self.increment as f32,
            time_increment_s: 0.0,
            scan_time_s: (1.0 / p.rate_hz) as f32,
            range_min_m: min as f32,
            range_max_m: max as f32,
            ranges_m,
        }
    }
}
