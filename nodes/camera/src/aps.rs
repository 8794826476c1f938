//! APS frames: a global-shutter exposure averaging the renders inside it, read out through a
//! 10-bit ADC with Gaussian read noise (reset minus signal: brighter is a larger value).

use std::collections::VecDeque;

use crate::params::{CameraParams, ADC_MAX, HEIGHT, PIXELS, WIDTH};
use crate::rng::Rng;

/// One APS frame in ADC counts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApsFrame {
    /// Start of the exposure, µs.
    pub exposure_start_us: i64,
    /// End of the exposure, µs.
    pub exposure_end_us: i64,
    /// Start of the readout, µs (the end of the exposure: a global shutter).
    pub readout_start_us: i64,
    /// End of the readout, µs: the frame's time.
    pub readout_end_us: i64,
    /// Width in pixels (240).
    pub width: u16,
    /// Height in pixels (180).
    pub height: u16,
    /// `width * height` values in ADC counts `0..=1023`, row-major, row 0 at the bottom (jAER).
    pub pixels: Vec<u16>,
}

/// The APS model values in use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApsConfig {
    /// Frame period, µs; `None` when off.
    pub period_us: Option<f64>,
    /// Exposure, µs.
    pub exposure_us: f64,
    /// Readout, µs.
    pub readout_us: f64,
    /// ADC counts per unit intensity per µs of exposure.
    pub counts_per_intensity_us: f64,
    /// Read noise sigma, counts (0 with `noise = false`).
    pub read_noise_counts: f64,
}

impl ApsConfig {
    /// The values `params` asks for.
    pub fn from_params(p: &CameraParams) -> Self {
        Self {
            period_us: (p.aps_hz > 0.0).then(|| 1e6 / p.aps_hz),
            exposure_us: p.aps_exposure_ms * 1000.0,
            readout_us: p.aps_readout_ms * 1000.0,
            counts_per_intensity_us: p.aps_counts_per_intensity_ms / 1000.0,
            read_noise_counts: if p.noise {
                p.aps_read_noise_counts
            } else {
                0.0
            },
        }
    }
}

/// The APS side of the sensor.
#[derive(Debug, Clone)]
pub struct Aps {
    cfg: ApsConfig,
    origin_us: Option<i64>,
    frame: u64,
    sum: Vec<f32>,
    samples: u32,
    done: VecDeque<ApsFrame>,
    rng: Rng,
}

/// Frames kept for the caller at most (older ones are dropped).
const MAX_PENDING: usize = 4;

impl Aps {
    /// An APS with read noise drawn from `seed`.
    pub fn new(cfg: ApsConfig, seed: u64) -> Self {
        Self {
            cfg,
            origin_us: None,
            frame: 0,
            sum: vec![0.0; PIXELS],
            samples: 0,
            done: VecDeque::new(),
            rng: Rng::new(seed ^ 0xA9_5000_0000),
        }
    }

    /// The model values in use.
    pub fn config(&self) -> &ApsConfig {
        &self.cfg
    }

    fn window(&self, period: f64, origin: i64, frame: u64) -> (f64, f64) {
        let start = origin as f64 + frame as f64 * period;
        (start, start + self.cfg.exposure_us)
    }

    /// Takes the render `image` (column-major) at `t_us`: frame `n`'s exposure starts at
    /// `first render + n / aps_hz`; it averages the renders in `[start, end]` (at least the
    /// first render at or after the start).
    pub fn render(&mut self, image: &[f32], t_us: i64) {
        let Some(period) = self.cfg.period_us else {
            return;
        };
        let origin = *self.origin_us.get_or_insert(t_us);
        let t = t_us as f64;
        loop {
            let (start, end) = self.window(period, origin, self.frame);
            if self.samples == 0 && t >= start + period {
                self.frame += 1; // no render in this one: skipped
                continue;
            }
            if t >= start {
                for (s, &i) in self.sum.iter_mut().zip(image) {
                    *s += i;
                }
                self.samples += 1;
            }
            if t >= end && self.samples > 0 {
                self.finish(start, end);
            }
            break;
        }
    }

    fn finish(&mut self, start: f64, end: f64) {
        let gain = (self.cfg.counts_per_intensity_us * self.cfg.exposure_us
            / f64::from(self.samples)) as f32;
        let mut pixels = vec![0u16; PIXELS];
        let sigma = self.cfg.read_noise_counts;
        let mut spare: Option<f64> = None;
        for x in 0..WIDTH {
            for y in 0..HEIGHT {
                let mut v = self.sum[x * HEIGHT + y] * gain;
                if sigma > 0.0 {
                    let z = spare.take().unwrap_or_else(|| {
                        let (a, b) = self.rng.normal_pair();
                        spare = Some(b);
                        a
                    });
                    v += (sigma * z) as f32;
                }
                pixels[y * WIDTH + x] = v.round().clamp(0.0, f32::from(ADC_MAX)) as u16;
            }
        }
        if self.done.len() == MAX_PENDING {
            self.done.pop_front();
        }
        self.done.push_back(ApsFrame {
            exposure_start_us: start.round() as i64,
            exposure_end_us: end.round() as i64,
            readout_start_us: end.round() as i64,
            readout_end_us: (end + self.cfg.readout_us).round() as i64,
            width: WIDTH as u16,
            height: HEIGHT as u16,
            pixels,
        });
        self.sum.fill(0.0);
        self.samples = 0;
        self.frame += 1;
    }

    /// True when a frame's readout has ended by `now_us`.
    pub fn due(&self, now_us: i64) -> bool {
        self.done
            .front()
            .is_some_and(|f| f.readout_end_us <= now_us)
    }

    /// The oldest frame whose readout has ended by `now_us`.
    pub fn take(&mut self, now_us: i64) -> Option<ApsFrame> {
        if self.due(now_us) {
            self.done.pop_front()
        } else {
            None
        }
    }
}
