//! The DVS pixel array, as ESIM and v2e define it.
//!
//! Each pixel keeps the log intensity `L = ln(I + eps)` of the last render (after the optional
//! photoreceptor low-pass) and a reference level `L_ref`. Between two renders `L` is
//! interpolated linearly in time; every time `L - L_ref` reaches the pixel's ON threshold an ON
//! event is emitted at the interpolated time and `L_ref += C_on` (OFF: `L_ref - L >= C_off`,
//! `L_ref -= C_off`), repeatedly. A crossing inside the refractory period after a pixel's event
//! is delayed to the period's end and fires then if the level is still past the threshold.
//!
//! Noise: leak (the reference drifts down by `leak_hz` ON thresholds per second, so still pixels
//! emit slow ON events; the initial references are spread over one threshold so leaks are not
//! in step); shot noise (a Poisson process per pixel, rate rising in the dark, drawn as
//! per-pixel exponential budgets consumed at the pixel's rate, so there is no random draw per
//! pixel per render; a shot event has a random polarity and resets the pixel's reference to its
//! current level); hot pixels (Poisson ON events on a few seed-chosen pixels, independent of
//! the pixel's state and of the refractory period).
//!
//! The per-render work is one branch-free pass over all pixels (log, low-pass, leak, budget,
//! one activity flag), then a scalar pass over the flagged pixels only.

use crate::fastlog;
use crate::params::{CameraParams, HEIGHT, MIN_THRESHOLD, PIXELS};
use crate::rng::Rng;
use crate::Event;

/// Most events one pixel may emit in one render interval (a guard, far above any real case:
/// `ln` spans about 35 log units over `f32`, i.e. 3500 thresholds of 0.01).
const MAX_EVENTS_PER_INTERVAL: usize = 4096;
/// Intensity offset of the low-pass cut-off: `f_c = cutoff * (I + 0.1) / 1.1`.
const LOWPASS_DARK_OFFSET: f32 = 0.1;

/// The model values actually in use (after the `noise` switch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DvsConfig {
    /// Nominal ON threshold, log units.
    pub on_threshold: f32,
    /// Nominal OFF threshold, log units.
    pub off_threshold: f32,
    /// Mismatch sigma, log units.
    pub threshold_sigma: f32,
    /// Refractory period, µs.
    pub refractory_us: f64,
    /// Low-pass cut-off at intensity 1 in Hz, `None` when off.
    pub lowpass_cutoff_hz: Option<f32>,
    /// Shot-noise rate at intensity 1, Hz per pixel.
    pub shot_noise_hz: f32,
    /// Shot-noise dark knee.
    pub shot_noise_dark_knee: f32,
    /// Leak rate, Hz per pixel.
    pub leak_hz: f32,
    /// Hot pixels.
    pub hot_pixels: u32,
    /// Hot-pixel rate, Hz.
    pub hot_pixel_hz: f64,
    /// Log epsilon.
    pub log_eps: f32,
}

impl DvsConfig {
    /// The values `params` asks for, with everything noisy off when `params.noise` is false.
    pub fn from_params(p: &CameraParams) -> Self {
        let n = p.noise;
        Self {
            on_threshold: p.on_threshold as f32,
            off_threshold: p.off_threshold as f32,
            threshold_sigma: if n { p.threshold_sigma as f32 } else { 0.0 },
            refractory_us: if n { p.refractory_ms * 1000.0 } else { 0.0 },
            lowpass_cutoff_hz: (n && p.lowpass).then_some(p.lowpass_cutoff_hz as f32),
            shot_noise_hz: if n { p.shot_noise_hz as f32 } else { 0.0 },
            shot_noise_dark_knee: p.shot_noise_dark_knee as f32,
            leak_hz: if n { p.leak_hz as f32 } else { 0.0 },
            hot_pixels: if n { p.hot_pixels } else { 0 },
            hot_pixel_hz: if n { p.hot_pixel_hz } else { 0.0 },
            log_eps: p.log_eps as f32,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct HotPixel {
    index: usize,
    next_t_us: f64,
}

/// The pixel array's state.
#[derive(Debug, Clone)]
pub struct Dvs {
    cfg: DvsConfig,
    l_prev: Vec<f32>,
    l_new: Vec<f32>,
    l_ref: Vec<f32>,
    c_on: Vec<f32>,
    c_off: Vec<f32>,
    budget: Vec<f32>,
    t_ready_us: Vec<f64>,
    flags: Vec<u8>,
    active: Vec<u32>,
    sort_counts: Vec<u32>,
    sort_tmp: Vec<Event>,
    hot: Vec<HotPixel>,
    rng: Rng,
    t_prev_us: Option<i64>,
}

/// Per-interval constants of the flag pass.
#[derive(Clone, Copy)]
struct PassK {
    eps: f32,
    lowpass_k: f32,
    leak_k: f32,
    shot_k: f32,
    knee: f32,
}

impl PassK {
    /// Expected shot events of a pixel of intensity `i` in the interval.
    #[inline(always)]
    fn shot_mass(&self, i: f32) -> f32 {
        self.shot_k * (1.0 + self.knee) / (i.min(1.0) + self.knee)
    }
}

/// The per-pixel arrays of the flag pass.
struct Arrays<'a> {
    image: &'a [f32],
    l_prev: &'a [f32],
    l_new: &'a mut [f32],
    l_ref: &'a mut [f32],
    c_on: &'a [f32],
    c_off: &'a [f32],
    budget: &'a mut [f32],
    flags: &'a mut [u8],
}

/// Log intensity, low-pass, leak and shot budget of every pixel; flag 1 where an event may
/// happen in the interval. Branch-free per pixel, so it vectorises.
#[inline(always)]
fn flag_pass<const LP: bool, const LEAK: bool, const SHOT: bool>(k: PassK, a: &mut Arrays<'_>) {
    let n = a.image.len();
    let (image, l_prev, l_new, l_ref) = (
        a.image,
        &a.l_prev[..n],
        &mut a.l_new[..n],
        &mut a.l_ref[..n],
    );
    let (c_on, c_off, budget, flags) = (
        &a.c_on[..n],
        &a.c_off[..n],
        &mut a.budget[..n],
        &mut a.flags[..n],
    );
    for p in 0..n {
        let i = image[p];
        let raw = fastlog::ln(i + k.eps);
        let l0 = l_prev[p];
        let l = if LP {
            let x = k.lowpass_k * (i + LOWPASS_DARK_OFFSET);
            l0 + x / (1.0 + x) * (raw - l0)
        } else {
            raw
        };
        l_new[p] = l;
        let (on, off) = (c_on[p], c_off[p]);
        let r0 = l_ref[p];
        let r1 = if LEAK { r0 - k.leak_k * on } else { r0 };
        l_ref[p] = r1;
        let (da, db) = (l0 - r0, l - r1);
        let mut f = (db >= on) | (db <= -off) | (da >= on) | (da <= -off);
        if SHOT {
            let b = budget[p] - k.shot_mass(i);
            budget[p] = b;
            f |= b <= 0.0;
        }
        flags[p] = u8::from(f);
    }
}

/// [`flag_pass`] compiled for AVX2 (the same operations, so the same bits: no FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn flag_pass_avx2<const LP: bool, const LEAK: bool, const SHOT: bool>(
    k: PassK,
    a: &mut Arrays<'_>,
) {
    flag_pass::<LP, LEAK, SHOT>(k, a);
}

impl Dvs {
    /// A pixel array with mismatch and hot pixels drawn from `seed`.
    pub fn new(cfg: DvsConfig, seed: u64) -> Self {
        let mut rng = Rng::new(seed ^ 0xD5_0000_0000);
        let draw = |rng: &mut Rng, c: f32| {
            let c = f64::from(c) + f64::from(cfg.threshold_sigma) * rng.normal();
            c.max(MIN_THRESHOLD) as f32
        };
        let mut c_on = vec![cfg.on_threshold; PIXELS];
        let mut c_off = vec![cfg.off_threshold; PIXELS];
        if cfg.threshold_sigma > 0.0 {
            for p in 0..PIXELS {
                c_on[p] = draw(&mut rng, cfg.on_threshold);
                c_off[p] = draw(&mut rng, cfg.off_threshold);
            }
        }
        let mut hot = Vec::new();
        while hot.len() < (cfg.hot_pixels as usize).min(PIXELS) {
            let index = rng.below(PIXELS as u64) as usize;
            if hot.iter().all(|h: &HotPixel| h.index != index) {
                hot.push(HotPixel {
                    index,
                    next_t_us: 0.0,
                });
            }
        }
        Self {
            cfg,
            l_prev: vec![0.0; PIXELS],
            l_new: vec![0.0; PIXELS],
            l_ref: vec![0.0; PIXELS],
            c_on,
            c_off,
            budget: vec![f32::INFINITY; PIXELS],
            t_ready_us: vec![f64::NEG_INFINITY; PIXELS],
            flags: vec![0; PIXELS],
            active: Vec::new(),
            sort_counts: Vec::new(),
            sort_tmp: Vec::new(),
            hot,
            rng,
            t_prev_us: None,
        }
    }

    /// The model values in use.
    pub fn config(&self) -> &DvsConfig {
        &self.cfg
    }

    /// Per-pixel ON and OFF thresholds, column-major.
    pub fn thresholds(&self) -> (&[f32], &[f32]) {
        (&self.c_on, &self.c_off)
    }

    /// Hot pixel indices, column-major.
    pub fn hot_pixel_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.hot.iter().map(|h| h.index)
    }

    /// Takes the render `image` (linear intensity, column-major) at `t_us` and appends the
    /// events since the previous render, sorted by time (ties in pixel order), to `out`. The first call only sets the
    /// state. `t_us` must be later than the previous call's (the caller checks).
    ///
    /// # Panics
    /// If `image` is not [`PIXELS`] long.
    pub fn step(&mut self, image: &[f32], t_us: i64, out: &mut Vec<Event>) {
        assert_eq!(image.len(), PIXELS, "a DVS image is WIDTH x HEIGHT pixels");
        let Some(t0) = self.t_prev_us else {
            self.start(image, t_us);
            return;
        };
        self.t_prev_us = Some(t_us);
        let dt_s = (t_us - t0) as f32 * 1e-6;
        let k = PassK {
            eps: self.cfg.log_eps,
            lowpass_k: self.cfg.lowpass_cutoff_hz.map_or(0.0, |f| {
                std::f32::consts::TAU * f * dt_s / (1.0 + LOWPASS_DARK_OFFSET)
            }),
            leak_k: self.cfg.leak_hz * dt_s,
            shot_k: self.cfg.shot_noise_hz * dt_s,
            knee: self.cfg.shot_noise_dark_knee,
        };
        let lp = self.cfg.lowpass_cutoff_hz.is_some();
        let leak = self.cfg.leak_hz > 0.0;
        let shot = self.cfg.shot_noise_hz > 0.0;
        let start = out.len();
        let mut arrays = Arrays {
            image,
            l_prev: &self.l_prev,
            l_new: &mut self.l_new,
            l_ref: &mut self.l_ref,
            c_on: &self.c_on,
            c_off: &self.c_off,
            budget: &mut self.budget,
            flags: &mut self.flags,
        };
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        macro_rules! pass {
            ($lp:literal, $leak:literal, $shot:literal) => {{
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU has AVX2 (detected above), the only requirement of
                    // `flag_pass_avx2`.
                    unsafe { flag_pass_avx2::<$lp, $leak, $shot>(k, &mut arrays) };
                } else {
                    flag_pass::<$lp, $leak, $shot>(k, &mut arrays);
                }
                #[cfg(not(target_arch = "x86_64"))]
                {
                    let _ = avx2;
                    flag_pass::<$lp, $leak, $shot>(k, &mut arrays);
                }
            }};
        }
        match (lp, leak, shot) {
            (true, true, true) => pass!(true, true, true),
            (true, true, false) => pass!(true, true, false),
            (true, false, true) => pass!(true, false, true),
            (true, false, false) => pass!(true, false, false),
            (false, true, true) => pass!(false, true, true),
            (false, true, false) => pass!(false, true, false),
            (false, false, true) => pass!(false, false, true),
            (false, false, false) => pass!(false, false, false),
        }
        let (t0f, t1f) = (t0 as f64, t_us as f64);
        self.active.clear();
        for (chunk, bytes) in self.flags.chunks_exact(8).enumerate() {
            if bytes.iter().all(|&b| b == 0) {
                continue;
            }
            let flagged = bytes.iter().enumerate().filter(|(_, &b)| b != 0);
            self.active
                .extend(flagged.map(|(j, _)| (chunk * 8 + j) as u32));
        }
        for a in 0..self.active.len() {
            let p = self.active[a] as usize;
            self.pixel_events(p, k, image[p], (t0f, t1f), out);
        }
        self.hot_events(t1f, out);
        std::mem::swap(&mut self.l_prev, &mut self.l_new);
        self.sort_by_time(&mut out[start..], t0, t_us);
    }

    /// Sorts one interval's events by time, stably (ties stay in pixel order, column-major,
    /// hot pixels last): a counting sort over the interval's µs when it is short.
    fn sort_by_time(&mut self, events: &mut [Event], t0: i64, t1: i64) {
        let span = (t1 - t0 + 1) as usize;
        if events.len() < 64 || span > 1 << 20 {
            events.sort_by_key(|e| e.t_us);
            return;
        }
        self.sort_counts.clear();
        self.sort_counts.resize(span + 1, 0);
        for e in events.iter() {
            self.sort_counts[(e.t_us - t0) as usize + 1] += 1;
        }
        for i in 1..=span {
            self.sort_counts[i] += self.sort_counts[i - 1];
        }
        self.sort_tmp.clear();
        self.sort_tmp.extend_from_slice(events);
        for e in &self.sort_tmp {
            let slot = &mut self.sort_counts[(e.t_us - t0) as usize];
            events[*slot as usize] = *e;
            *slot += 1;
        }
    }

    fn start(&mut self, image: &[f32], t_us: i64) {
        self.t_prev_us = Some(t_us);
        for (p, &i) in image.iter().enumerate().take(PIXELS) {
            let l = fastlog::ln(i + self.cfg.log_eps);
            self.l_prev[p] = l;
            self.l_ref[p] = if self.cfg.leak_hz > 0.0 {
                l - self.rng.uniform() as f32 * self.c_on[p]
            } else {
                l
            };
            if self.cfg.shot_noise_hz > 0.0 {
                self.budget[p] = self.rng.exponential() as f32;
            }
        }
        let rate = self.cfg.hot_pixel_hz;
        for h in &mut self.hot {
            h.next_t_us = if rate > 0.0 {
                t_us as f64 + self.rng.exponential() * 1e6 / rate
            } else {
                f64::INFINITY
            };
        }
    }

    /// Every event of pixel `p` in `(t0, t1]` µs.
    fn pixel_events(
        &mut self,
        p: usize,
        k: PassK,
        i: f32,
        (t0, t1): (f64, f64),
        out: &mut Vec<Event>,
    ) {
        let (on_c, off_c) = (f64::from(self.c_on[p]), f64::from(self.c_off[p]));
        let r1 = self.l_ref[p];
        let r0 = if self.cfg.leak_hz > 0.0 {
            r1 + k.leak_k * self.c_on[p]
        } else {
            r1
        };
        let da = f64::from(self.l_prev[p] - r0);
        let db = f64::from(self.l_new[p] - r1);
        let span = t1 - t0;
        let slope = (db - da) / span;
        let refr = self.cfg.refractory_us;
        let (x, y) = ((p / HEIGHT) as u16, (p % HEIGHT) as u16);
        let emit = |out: &mut Vec<Event>, t: f64, on: bool| {
            out.push(Event {
                t_us: (t.round() as i64).clamp(t0 as i64, t1 as i64),
                x,
                y,
                on,
            });
        };
        let mut b1 = f64::from(self.budget[p]);
        let mass = if self.cfg.shot_noise_hz > 0.0 {
            f64::from(k.shot_mass(i))
        } else {
            0.0
        };
        let mut shot_t = if b1 <= 0.0 && mass > 0.0 {
            let b0 = b1 + mass;
            t0 + span * (b0 / mass).clamp(0.0, 1.0)
        } else {
            f64::INFINITY
        };
        let mut shift = 0.0f64;
        let mut cursor = t0;
        let mut t_ready = self.t_ready_us[p];
        for _ in 0..MAX_EVENTS_PER_INTERVAL {
            let ts = cursor.max(t_ready);
            let mut next = (f64::INFINITY, false);
            if ts <= t1 {
                let d = da + slope * (ts - t0) - shift;
                if d >= on_c {
                    next = (ts, true);
                } else if d <= -off_c {
                    next = (ts, false);
                } else if slope > 0.0 {
                    let t = ts + (on_c - d) / slope;
                    if t <= t1 {
                        next = (t, true);
                    }
                } else if slope < 0.0 {
                    let t = ts + (-off_c - d) / slope;
                    if t <= t1 {
                        next = (t, false);
                    }
                }
            }
            if shot_t <= t1 && shot_t <= next.0 {
                if shot_t >= t_ready {
                    let on = self.rng.coin();
                    emit(out, shot_t, on);
                    shift = da + slope * (shot_t - t0);
                    t_ready = shot_t + refr;
                }
                cursor = cursor.max(shot_t);
                let e = self.rng.exponential();
                b1 += e;
                shot_t = if b1 <= 0.0 {
                    shot_t + e * span / mass
                } else {
                    f64::INFINITY
                };
                continue;
            }
            if !next.0.is_finite() {
                break;
            }
            emit(out, next.0, next.1);
            shift += if next.1 { on_c } else { -off_c };
            t_ready = next.0 + refr;
            cursor = next.0;
        }
        self.l_ref[p] = (f64::from(r1) + shift) as f32;
        self.budget[p] = b1 as f32;
        self.t_ready_us[p] = t_ready;
    }

    fn hot_events(&mut self, t1: f64, out: &mut Vec<Event>) {
        let rate = self.cfg.hot_pixel_hz;
        for h in &mut self.hot {
            while h.next_t_us <= t1 {
                out.push(Event {
                    t_us: h.next_t_us.round() as i64,
                    x: (h.index / HEIGHT) as u16,
                    y: (h.index % HEIGHT) as u16,
                    on: true,
                });
                h.next_t_us += self.rng.exponential() * 1e6 / rate;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_avx2_flag_pass_gives_the_same_bits_as_the_baseline_one() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut rng = Rng::new(9);
            let n = 4099;
            let mut v = |scale: f64| -> Vec<f32> {
                (0..n).map(|_| (rng.uniform() * scale) as f32).collect()
            };
            let (image, l_prev, l_ref, c_on, c_off, budget) =
                (v(4.0), v(2.0), v(2.0), v(0.5), v(0.5), v(0.01));
            let k = PassK {
                eps: 1e-3,
                lowpass_k: 1.7,
                leak_k: 1e-4,
                shot_k: 2e-4,
                knee: 0.25,
            };
            let run = |avx2: bool| {
                let (mut l_new, mut l_ref, mut budget, mut flags) =
                    (vec![0.0; n], l_ref.clone(), budget.clone(), vec![0u8; n]);
                let mut a = Arrays {
                    image: &image,
                    l_prev: &l_prev,
                    l_new: &mut l_new,
                    l_ref: &mut l_ref,
                    c_on: &c_on,
                    c_off: &c_off,
                    budget: &mut budget,
                    flags: &mut flags,
                };
                if avx2 {
                    // SAFETY: AVX2 was detected above.
                    unsafe { flag_pass_avx2::<true, true, true>(k, &mut a) };
                } else {
                    flag_pass::<true, true, true>(k, &mut a);
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                (bits(&l_new), bits(&l_ref), bits(&budget), flags)
            };
            let (base, wide) = (run(false), run(true));
            assert_eq!(base, wide);
            assert!(base.3.contains(&1) && base.3.contains(&0));
        }
    }
}
