//! Ground truth per render: where the prey is in the image, whether the camera sees it, and its
//! true bearing and distance.

use serde::Serialize;

use crate::params::{HEIGHT, WIDTH};
use crate::render::ID_PREY;
use crate::scene::Scene;

/// Smallest forward depth a box corner is projected at, in metres (edges are clipped there).
const NEAR_M: f64 = 0.05;

/// A box in jAER pixel coordinates: continuous, `x` from 0 (left edge of column 0) to 240,
/// `y` from 0 (bottom edge of row 0) to 180.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PixelBox {
    /// Left edge, pixels.
    pub x_min: f32,
    /// Right edge, pixels.
    pub x_max: f32,
    /// Bottom edge, pixels.
    pub y_min: f32,
    /// Top edge, pixels.
    pub y_max: f32,
}

impl PixelBox {
    /// Centre `(x, y)`, pixels.
    pub fn centre(&self) -> (f32, f32) {
        (
            (self.x_min + self.x_max) / 2.0,
            (self.y_min + self.y_max) / 2.0,
        )
    }
    /// Width, pixels.
    pub fn width(&self) -> f32 {
        self.x_max - self.x_min
    }
    /// Height, pixels.
    pub fn height(&self) -> f32 {
        self.y_max - self.y_min
    }
}

/// The truth at one render.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundTruth {
    /// The render's time, µs.
    pub t_us: i64,
    /// The scene has a prey.
    pub has_prey: bool,
    /// The projection of the prey's 3D body (its 8 corners, edges clipped at the near plane),
    /// clipped to the image; `None` when it falls outside the image (or there is no prey).
    pub bbox: Option<PixelBox>,
    /// Fraction of the box's columns in which at least one pixel (of any sub-column) shows
    /// the prey (0 when hidden behind an obstacle or a person, or off-screen).
    pub visible_fraction: f32,
    /// The prey is visible: it has a box and `visible_fraction >=
    /// truth_min_visible_fraction` with at least one column showing it.
    pub visible: bool,
    /// Bearing of the prey's footprint centre from the optical axis, degrees, positive to the
    /// right (NaN without a prey).
    pub bearing_deg: f64,
    /// Horizontal distance from the camera to the prey's footprint centre, metres (NaN
    /// without a prey).
    pub distance_m: f64,
}

/// Camera-frame coordinates `(right, up, forward)` in metres of world point `p`.
fn to_camera(scene: &Scene, p: (f64, f64, f64)) -> (f64, f64, f64) {
    let c = &scene.camera;
    let (s, co) = c.yaw.sin_cos();
    let (rx, ry) = (p.0 - c.x, p.1 - c.y);
    (rx * s - ry * co, p.2 - c.height, rx * co + ry * s)
}

/// The jAER pixel coordinates of camera-frame point `q` (forward depth > 0).
fn project(focal: f64, q: (f64, f64, f64)) -> (f64, f64) {
    (
        WIDTH as f64 / 2.0 + focal * q.0 / q.2,
        HEIGHT as f64 / 2.0 + focal * q.1 / q.2,
    )
}

/// The prey's box in the image, before the visibility check.
pub fn prey_box(scene: &Scene, focal: f64) -> Option<PixelBox> {
    let p = scene.prey?;
    let d = scene.prey_dims;
    let (s, c) = p.yaw.sin_cos();
    let mut corners = [(0.0, 0.0, 0.0); 8];
    for (i, corner) in corners.iter_mut().enumerate() {
        let lx = if i & 1 == 0 { -0.5 } else { 0.5 } * d.length;
        let ly = if i & 2 == 0 { -0.5 } else { 0.5 } * d.width;
        let z = if i & 4 == 0 { 0.0 } else { d.height };
        let world = (p.x + lx * c - ly * s, p.y + lx * s + ly * c, z);
        *corner = to_camera(scene, world);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut add = |q: (f64, f64, f64)| {
        let (u, v) = project(focal, q);
        x0 = x0.min(u);
        x1 = x1.max(u);
        y0 = y0.min(v);
        y1 = y1.max(v);
    };
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a | bit;
            if b == a {
                continue;
            }
            let (qa, qb) = (corners[a], corners[b]);
            match (qa.2 >= NEAR_M, qb.2 >= NEAR_M) {
                (true, true) => {
                    add(qa);
                    add(qb);
                }
                (false, false) => {}
                (front_a, _) => {
                    let f = (NEAR_M - qa.2) / (qb.2 - qa.2);
                    let cut = (qa.0 + f * (qb.0 - qa.0), qa.1 + f * (qb.1 - qa.1), NEAR_M);
                    add(cut);
                    add(if front_a { qa } else { qb });
                }
            }
        }
    }
    let bx = PixelBox {
        x_min: x0.max(0.0) as f32,
        x_max: x1.min(WIDTH as f64) as f32,
        y_min: y0.max(0.0) as f32,
        y_max: y1.min(HEIGHT as f64) as f32,
    };
    (bx.x_max > bx.x_min && bx.y_max > bx.y_min).then_some(bx)
}

/// The truth of `scene` at `t_us`, given the render's per-pixel surface classes `ids`
/// (column-major, `subcolumns` per pixel column, as [`crate::render::Renderer::ids`]).
pub fn ground_truth(
    scene: &Scene,
    focal: f64,
    (ids, subcolumns): (&[u8], usize),
    min_fraction: f64,
    t_us: i64,
) -> GroundTruth {
    let Some(p) = scene.prey else {
        return GroundTruth {
            t_us,
            has_prey: false,
            bbox: None,
            visible_fraction: 0.0,
            visible: false,
            bearing_deg: f64::NAN,
            distance_m: f64::NAN,
        };
    };
    let q = to_camera(scene, (p.x, p.y, scene.camera.height));
    let bearing_deg = q.0.atan2(q.2).to_degrees();
    let distance_m = q.0.hypot(q.2);
    let bbox = prey_box(scene, focal);
    let (mut fraction, mut seen) = (0.0f32, 0usize);
    if let Some(b) = bbox {
        let x0 = (b.x_min.floor().max(0.0) as usize).min(WIDTH);
        let x1 = (b.x_max.ceil().max(0.0) as usize).min(WIDTH);
        seen = (x0..x1)
            .filter(|&x| {
                ids[x * subcolumns * HEIGHT..(x + 1) * subcolumns * HEIGHT].contains(&ID_PREY)
            })
            .count();
        fraction = seen as f32 / (x1 - x0).max(1) as f32;
    }
    GroundTruth {
        t_us,
        has_prey: true,
        bbox,
        visible_fraction: fraction,
        visible: bbox.is_some() && seen > 0 && f64::from(fraction) >= min_fraction,
        bearing_deg,
        distance_m,
    }
}
