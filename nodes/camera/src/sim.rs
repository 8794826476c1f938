//! [`DavisSim`]: the renderer, the DVS pixel array, the APS and the ground truth together.

use serde::Serialize;

use crate::aps::{Aps, ApsConfig, ApsFrame};
use crate::dvs::{Dvs, DvsConfig};
use crate::params::{CameraParams, HEIGHT, PIXELS, WIDTH};
use crate::render::Renderer;
use crate::scene::Scene;
use crate::truth::{ground_truth, GroundTruth};
use crate::Event;
use predator_runtime::ParamError;

/// Why a [`DavisSim::step`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// Render times must increase.
    #[error("render time {t_us} µs is not after the previous render at {previous_us} µs")]
    TimeNotIncreasing {
        /// The time given, µs.
        t_us: i64,
        /// The previous render's time, µs.
        previous_us: i64,
    },
}

/// Every model value in use (after the `noise` switch), for `params.json`: enough for an
/// independent reimplementation of the event model from the rendered intensities.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelParams {
    /// Pixels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Principal point `(x, y)`, jAER pixels (continuous: pixel `i` spans `[i, i + 1)`).
    pub principal_point_px: (f64, f64),
    /// Rays per pixel column, averaged (1: each pixel samples its centre).
    pub subcolumns: u32,
    /// The log: `"ln(I + log_eps)"`, computed in `f32` (absolute error below 1e-6).
    pub log_function: &'static str,
    /// Log epsilon.
    pub log_eps: f64,
    /// How `L` goes between renders.
    pub interpolation: &'static str,
    /// Expected render rate, Hz.
    pub render_hz: f64,
    /// Nominal ON threshold, log units.
    pub on_threshold: f64,
    /// Nominal OFF threshold, log units.
    pub off_threshold: f64,
    /// Threshold mismatch sigma, log units (0: every pixel has the nominal thresholds).
    pub threshold_sigma: f64,
    /// Refractory period, µs.
    pub refractory_us: f64,
    /// Low-pass cut-off at intensity 1, Hz (`None`: off).
    pub lowpass_cutoff_hz: Option<f64>,
    /// The low-pass law.
    pub lowpass_law: &'static str,
    /// Shot-noise rate at intensity 1, Hz per pixel.
    pub shot_noise_hz: f64,
    /// Shot-noise dark knee.
    pub shot_noise_dark_knee: f64,
    /// Leak rate, Hz per pixel.
    pub leak_hz: f64,
    /// Hot pixels `(x, y)` in jAER pixels.
    pub hot_pixels: Vec<(u16, u16)>,
    /// Hot-pixel rate, Hz.
    pub hot_pixel_hz: f64,
    /// Illumination level.
    pub illumination: f64,
    /// Flicker amplitude.
    pub flicker_amplitude: f64,
    /// Flicker frequency, Hz.
    pub flicker_hz: f64,
    /// APS rate, Hz (0: off).
    pub aps_hz: f64,
    /// APS exposure, µs.
    pub aps_exposure_us: f64,
    /// APS readout, µs.
    pub aps_readout_us: f64,
    /// APS counts per unit intensity per µs.
    pub aps_counts_per_intensity_us: f64,
    /// APS read noise, counts.
    pub aps_read_noise_counts: f64,
    /// Seed.
    pub seed: u64,
    /// The `noise` switch.
    pub noise: bool,
}

/// The simulated DAVIS240.
#[derive(Debug, Clone)]
pub struct DavisSim {
    params: CameraParams,
    focal: f64,
    renderer: Renderer,
    dvs: Dvs,
    aps: Aps,
    last_t_us: Option<i64>,
    truth: Option<GroundTruth>,
    row_major: Vec<f32>,
    row_major_fresh: bool,
}

impl DavisSim {
    /// A camera with `params` (validated here).
    pub fn new(params: &CameraParams) -> Result<Self, ParamError> {
        params.validate()?;
        let focal = params.focal_px();
        Ok(Self {
            params: params.clone(),
            focal,
            renderer: Renderer::with_subcolumns(focal, params.seed, params.subcolumns as usize),
            dvs: Dvs::new(DvsConfig::from_params(params), params.seed),
            aps: Aps::new(ApsConfig::from_params(params), params.seed),
            last_t_us: None,
            truth: None,
            row_major: vec![0.0; PIXELS],
            row_major_fresh: false,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// Render period for `render_hz`, µs (rounded).
    pub fn render_period_us(&self) -> i64 {
        (1e6 / self.params.render_hz).round().max(1.0) as i64
    }

    /// The lamp factor at `t_us`: illumination times the flicker.
    fn lamp(&self, t_us: i64) -> f32 {
        let p = &self.params;
        let phase = std::f64::consts::TAU * p.flicker_hz * (t_us as f64 * 1e-6);
        (p.illumination * (1.0 + p.flicker_amplitude * phase.cos())) as f32
    }

    /// Renders `scene` at `t_us` and appends the DVS events since the previous render (sorted
    /// by time, in `(previous, t_us]`) to `events`; returns the ground truth of this render.
    /// The first call only starts the pixels (no events).
    pub fn step(
        &mut self,
        scene: &Scene,
        t_us: i64,
        events: &mut Vec<Event>,
    ) -> Result<GroundTruth, StepError> {
        if let Some(previous_us) = self.last_t_us {
            if t_us <= previous_us {
                return Err(StepError::TimeNotIncreasing { t_us, previous_us });
            }
        }
        self.last_t_us = Some(t_us);
        let lamp = self.lamp(t_us);
        self.renderer
            .render(scene, lamp, self.params.illumination as f32);
        self.row_major_fresh = false;
        self.dvs.step(&self.renderer.image, t_us, events);
        self.aps.render(&self.renderer.image, t_us);
        let truth = ground_truth(
            scene,
            self.focal,
            (&self.renderer.ids, self.renderer.subcolumns()),
            self.params.truth_min_visible_fraction,
            t_us,
        );
        self.truth = Some(truth);
        Ok(truth)
    }

    /// The last render's time, µs.
    pub fn last_render_us(&self) -> Option<i64> {
        self.last_t_us
    }

    /// The ground truth of the last render.
    pub fn last_truth(&self) -> Option<&GroundTruth> {
        self.truth.as_ref()
    }

    /// True when an APS frame's readout has ended by the last render.
    pub fn aps_due(&self) -> bool {
        self.last_t_us.is_some_and(|t| self.aps.due(t))
    }

    /// The oldest APS frame whose readout has ended by the last render.
    pub fn take_aps_frame(&mut self) -> Option<ApsFrame> {
        let t = self.last_t_us?;
        self.aps.take(t)
    }

    /// The last render's linear intensity, `HEIGHT x WIDTH` row-major, row 0 at the bottom
    /// (jAER), as `intensity.npy` wants it (the copy is made once per render, on demand).
    pub fn last_intensity(&mut self) -> &[f32] {
        if !self.row_major_fresh {
            self.renderer.row_major(&mut self.row_major);
            self.row_major_fresh = true;
        }
        &self.row_major
    }

    /// Per-pixel ON and OFF thresholds (after mismatch), row-major, row 0 at the bottom.
    pub fn thresholds(&self) -> (Vec<f32>, Vec<f32>) {
        let (on, off) = self.dvs.thresholds();
        let mut row_on = vec![0.0; PIXELS];
        let mut row_off = vec![0.0; PIXELS];
        for x in 0..WIDTH {
            for y in 0..HEIGHT {
                row_on[y * WIDTH + x] = on[x * HEIGHT + y];
                row_off[y * WIDTH + x] = off[x * HEIGHT + y];
            }
        }
        (row_on, row_off)
    }

    /// Every model value in use.
    pub fn model_params(&self) -> ModelParams {
        let d = self.dvs.config();
        let a = self.aps.config();
        let p = &self.params;
        ModelParams {
            width: WIDTH,
            height: HEIGHT,
            focal_px: self.focal,
            principal_point_px: (WIDTH as f64 / 2.0, HEIGHT as f64 / 2.0),
            subcolumns: p.subcolumns,
            log_function: "ln(I + log_eps)",
            log_eps: f64::from(d.log_eps),
            interpolation: "linear in time between renders; an event at each crossing's interpolated time, rounded to the nearest µs; L_ref starts at the first render's L (minus a uniform fraction of C_on per pixel when leak_hz > 0)",
            render_hz: p.render_hz,
            on_threshold: f64::from(d.on_threshold),
            off_threshold: f64::from(d.off_threshold),
            threshold_sigma: f64::from(d.threshold_sigma),
            refractory_us: d.refractory_us,
            lowpass_cutoff_hz: d.lowpass_cutoff_hz.map(f64::from),
            lowpass_law:
                "L += a (ln(I + eps) - L), a = x / (1 + x), x = 2 pi cutoff dt (I + 0.1) / 1.1",
            shot_noise_hz: f64::from(d.shot_noise_hz),
            shot_noise_dark_knee: f64::from(d.shot_noise_dark_knee),
            leak_hz: f64::from(d.leak_hz),
            hot_pixels: self
                .dvs
                .hot_pixel_indices()
                .map(|i| ((i / HEIGHT) as u16, (i % HEIGHT) as u16))
                .collect(),
            hot_pixel_hz: d.hot_pixel_hz,
            illumination: p.illumination,
            flicker_amplitude: p.flicker_amplitude,
            flicker_hz: p.flicker_hz,
            aps_hz: p.aps_hz,
            aps_exposure_us: a.exposure_us,
            aps_readout_us: a.readout_us,
            aps_counts_per_intensity_us: a.counts_per_intensity_us,
            aps_read_noise_counts: a.read_noise_counts,
            seed: p.seed,
            noise: p.noise,
        }
    }

    /// [`DavisSim::model_params`] as pretty JSON.
    pub fn model_params_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(&self.model_params())
    }
}
