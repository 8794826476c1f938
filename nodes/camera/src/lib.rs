//! The simulated DAVIS240: renders the predator's view of the arena and turns it into DVS
//! events, APS frames and ground truth, as ESIM and v2e model a DVS pixel.
//!
//! - [`Scene`]: plain data (arena, boxes, cylinders, people, the prey, the camera pose) that
//!   the caller fills from the world's state each render.
//! - [`CameraParams`]: the sensor's parameters (serde, documented defaults, `validate()`);
//!   `noise = false` gives an ideal ESIM pixel array.
//! - [`DavisSim::step`]: renders the scene at a time in µs (a column ray cast in the floor
//!   plane plus an analytic floor and ceiling, procedural textures keyed by the seed) and
//!   appends the DVS events since the previous render, sorted by time; it returns the
//!   [`GroundTruth`] of the render (the prey's box in jAER pixels, visibility, bearing,
//!   distance). APS frames come from [`DavisSim::take_aps_frame`].
//! - [`npy`]: a tiny `.npy` writer; [`RenderWriter`] writes `predator sim render`'s
//!   `intensity.npy`, `t_us.npy` and `params.json` (the lead adds `events.aedat`).
//!
//! Coordinates are jAER's: `x` is the column, 0 at the left, `y` the row, 0 at the bottom.
//!
//! Model choices (each documented where it lives):
//! - Pinhole, focal `120 / tan(fov / 2)`, principal point at the image centre. Vertically,
//!   the pixels at the ends of each surface's rows (a body's foot and top, the wall's foot and
//!   top, window and skirting edges) take the surface in proportion to their coverage, so a
//!   horizontal edge moving up or down changes a pixel gradually. Horizontally each column is
//!   sampled at its centre by default (a vertical edge changes a pixel when it crosses the
//!   centre); `subcolumns > 1` averages that many rays across each column.
//! - The DVS is ESIM's (linear interpolation of `ln(I + eps)` between renders, a crossing per
//!   threshold) with v2e's additions, see [`dvs`]. A crossing inside the refractory period is
//!   delayed to its end, not lost. The photoreceptor low-pass is on by default (300 Hz at
//!   intensity 1, rising with intensity).
//! - The ground truth's distance is horizontal, camera to the prey's footprint centre; the
//!   prey is visible when at least `truth_min_visible_fraction` (0.25) of its box's columns
//!   show it ([`truth`]).
//! - APS: global shutter, the mean of the renders inside the exposure, ADC counts
//!   `intensity x aps_counts_per_intensity_ms x exposure_ms` plus read noise ([`aps`]).
//!
//! ```
//! use predator_camera::{BodyPose, CameraParams, DavisSim, Scene};
//!
//! let params = CameraParams::default();
//! let mut sim = DavisSim::new(&params)?;
//! let mut scene = Scene::default(); // PRED18's room, the camera at (1, 3.35) looking along +x
//! scene.prey = Some(BodyPose { x: 4.0, y: 3.35, yaw: 0.5 });
//! let mut events = Vec::new();
//! for i in 0..20 {
//!     let t_us = i * sim.render_period_us();
//!     if let Some(prey) = scene.prey.as_mut() {
//!         prey.y = 3.35 - 0.001 * i as f64; // 1 m/s to the right
//!     }
//!     let truth = sim.step(&scene, t_us, &mut events)?;
//!     assert!(truth.visible && truth.bearing_deg.abs() < 1.0);
//! }
//! assert!(events.windows(2).all(|w| w[0].t_us <= w[1].t_us));
//! assert!(events.iter().any(|e| e.on) && events.iter().any(|e| !e.on));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod aps;
pub mod dvs;
pub mod fastlog;
pub mod npy;
pub mod params;
pub mod record;
pub mod render;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod texture;
pub mod truth;

pub use aps::ApsFrame;
pub use params::{CameraParams, ADC_MAX, HEIGHT, PIXELS, WIDTH};
pub use record::{RenderWriteError, RenderWriter};
pub use scene::{Arena, BodyDims, BodyPose, BoxObstacle, CameraPose, Cylinder, Scene};
pub use sim::{DavisSim, ModelParams, StepError};
pub use truth::{GroundTruth, PixelBox};

/// One DVS event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Event {
    /// Time, µs.
    pub t_us: i64,
    /// Column, 0 at the left (`< WIDTH`).
    pub x: u16,
    /// Row, 0 at the bottom (`< HEIGHT`).
    pub y: u16,
    /// ON (brighter) or OFF (darker).
    pub on: bool,
}
