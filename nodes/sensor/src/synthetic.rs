//! A deterministic synthetic DVS event source: a dark rectangular prey robot bouncing across the
//! field of view on a bright background, plus uniform background-activity noise.
//!
//! Everything is a function of the parameters and the seed, never of the wall clock: the source
//! walks through *sensor time* one batch period after another, so two sources built from the same
//! [`SyntheticParams`] produce identical batches however fast or slowly they are polled. Pacing the
//! output to real time is the caller's business (see [`BatchInfo::period_end_us`]).
//!
//! # The scene
//!
//! - The prey is a `prey_width_px` x `prey_height_px` rectangle whose centre moves in a straight
//!   line at `prey_speed_px_s` and bounces off the borders, so the whole rectangle always stays
//!   inside the field of view. Its direction (20..70 degrees off an axis, in a seed-chosen quadrant)
//!   and its start position come from the seed. [`SyntheticSource::target_at`] gives its exact
//!   ground-truth box at any sensor time.
//! - Signal events lie on the edges of the rectangle, in a band about 1.5 px wide. The edges that
//!   face the direction of motion (the *leading* edges, where the dark robot covers the bright
//!   background) fire [`POLARITY_OFF`](predator_messages::POLARITY_OFF) events, the *trailing*
//!   edges (background uncovered) fire [`POLARITY_ON`](predator_messages::POLARITY_ON) events, in
//!   equal numbers. The vertical and horizontal edges share the events in proportion to the
//!   contrast they sweep (`|vx| * height` against `|vy| * width`); a prey standing still flickers
//!   on its whole outline with random polarity.
//! - Each event is background-activity noise with probability `noise_fraction`: uniform over the
//!   whole pixel array, random polarity.
//!
//! # Counts and timestamps
//!
//! Period `k` covers sensor time `[k * P, (k + 1) * P)` µs, `P` the batch period rounded to whole
//! µs (the last period ends early at `duration_s`). The cumulative event count up to the end `b`
//! of a period is `floor(rate * b + J)`, `J` a fresh deterministic jitter in `[-a, a]` with
//! `a = min(sqrt(e), e) / 2`, `e = rate * P` (the mean count per period); `J = 0` at the end of
//! the stream. So counts vary from period to period (a Poisson-like spread, somewhat narrower),
//! are never negative, and the total never drifts more than `a + 1` events from `rate * t`.
//!
//! The `n` events of a period get stratified timestamps, `start + floor((i + u_i) * span / n)`
//! for `i` in `0..n` and `u_i` uniform in `[0, 1)`: spread over the whole period and already
//! sorted, without a sort.
//!
//! # The batch cap
//!
//! A period with more than `max_events_per_batch` events is delivered as `parts =
//! ceil(n / max_events_per_batch)` consecutive batches: part `j` carries events `n * j / parts`
//! up to (not including) `n * (j + 1) / parts` of that period, so no event is dropped and the parts
//! are as even as possible. The events are generated one after another from a single random
//! stream, so the concatenated event stream does not depend on the cap at all.

use predator_messages::{DvsEvent, BATCH_END_OF_STREAM};
use serde::{Deserialize, Serialize};

use crate::check_range;
use predator_runtime::{Bounds, ParamError};

/// Largest mean event rate [`SyntheticParams::event_rate_hz`] accepts, in events/s.
pub const MAX_EVENT_RATE_HZ: f64 = 50.0e6;
/// Shortest batch period accepted, in ms.
pub const MIN_BATCH_PERIOD_MS: f64 = 0.05;
/// Longest batch period accepted, in ms.
pub const MAX_BATCH_PERIOD_MS: f64 = 1000.0;
/// Largest sensor side accepted, in pixels.
pub const MAX_SIDE_PX: u16 = 1024;
/// Fastest prey accepted, in px/s.
pub const MAX_PREY_SPEED_PX_S: f64 = 100_000.0;
/// Longest stream accepted, in s of sensor time (about 31 years).
pub const MAX_DURATION_S: f64 = 1.0e9;
/// Largest batch cap accepted ([`SyntheticParams::max_events_per_batch`]), in events.
pub const MAX_EVENTS_PER_BATCH: usize = 1 << 24;

/// Parameters of the [`SyntheticSource`]; every field has a default, so a config only names the
/// ones it changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SyntheticParams {
    /// Seed of every random choice (prey start and direction, counts, events). Default 1.
    pub seed: u64,
    /// Mean total event rate, signal and noise together, in events per second of sensor time.
    /// `0 < rate <= 50e6`. Default 300 000.
    pub event_rate_hz: f64,
    /// Share of the events that are background-activity noise, placed uniformly over the pixel
    /// array, `0..=1`. Default 0.05.
    pub noise_fraction: f64,
    /// Sensor time one batch covers, in ms, `0.05..=1000`, rounded to whole µs. Default 1.0.
    pub batch_period_ms: f64,
    /// Speed of the prey's centre in px/s, `0..=100 000` (0: it stands still). Default 60.
    pub prey_speed_px_s: f64,
    /// Width of the prey rectangle in px, `1..=width`. Default 30.
    pub prey_width_px: u16,
    /// Height of the prey rectangle in px, `1..=height`. Default 20.
    pub prey_height_px: u16,
    /// Sensor width in px, `1..=1024` (events have `x < width`). Default 240 (DAVIS240).
    pub width: u16,
    /// Sensor height in px, `1..=1024` (events have `y < height`). Default 180 (DAVIS240).
    pub height: u16,
    /// Sensor time after which the stream ends, in s; 0 means endless. Default 0.
    pub duration_s: f64,
    /// Most events in one batch, `1..=16 777 216`; a period with more is split into several
    /// batches, none dropped (see the [module docs](self)). Default 8192.
    pub max_events_per_batch: usize,
}

impl Default for SyntheticParams {
    fn default() -> Self {
        Self {
            seed: 1,
            event_rate_hz: 300_000.0,
            noise_fraction: 0.05,
            batch_period_ms: 1.0,
            prey_speed_px_s: 60.0,
            prey_width_px: 30,
            prey_height_px: 20,
            width: predator_messages::DAVIS240_WIDTH,
            height: predator_messages::DAVIS240_HEIGHT,
            duration_s: 0.0,
            max_events_per_batch: 8192,
        }
    }
}

impl SyntheticParams {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), ParamError> {
        ParamError::check(
            "event_rate_hz",
            self.event_rate_hz,
            Bounds::positive(MAX_EVENT_RATE_HZ),
        )?;
        check_range("noise_fraction", self.noise_fraction, 0.0, 1.0)?;
        check_range(
            "batch_period_ms",
            self.batch_period_ms,
            MIN_BATCH_PERIOD_MS,
            MAX_BATCH_PERIOD_MS,
        )?;
        check_range(
            "prey_speed_px_s",
            self.prey_speed_px_s,
            0.0,
            MAX_PREY_SPEED_PX_S,
        )?;
        let max_side = f64::from(MAX_SIDE_PX);
        check_range("width", f64::from(self.width), 1.0, max_side)?;
        check_range("height", f64::from(self.height), 1.0, max_side)?;
        check_range(
            "prey_width_px",
            f64::from(self.prey_width_px),
            1.0,
            f64::from(self.width),
        )?;
        check_range(
            "prey_height_px",
            f64::from(self.prey_height_px),
            1.0,
            f64::from(self.height),
        )?;
        check_range("duration_s", self.duration_s, 0.0, MAX_DURATION_S)?;
        check_range(
            "max_events_per_batch",
            self.max_events_per_batch as f64,
            1.0,
            MAX_EVENTS_PER_BATCH as f64,
        )?;
        Ok(())
    }
}

/// What [`SyntheticSource::next_batch`] produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchInfo {
    /// Time of the first event in µs; for an empty batch `period_end_us - 1`, the last µs the
    /// batch covers (as [`last_t_us`](Self::last_t_us)).
    pub first_t_us: i64,
    /// Time of the last event in µs; for an empty batch `period_end_us - 1`. Never less than the
    /// previous batch's.
    pub last_t_us: i64,
    /// Number of events in the batch.
    pub count: usize,
    /// Start of the batch period this batch belongs to, in µs of sensor time (inclusive).
    pub period_start_us: i64,
    /// End of that batch period in µs (exclusive): all events of the period, in all its parts,
    /// are before it. A real-time player publishes the last part once the sensor clock reaches it.
    pub period_end_us: i64,
    /// Which part of the period this batch is, `0..parts`.
    pub part: u32,
    /// How many batches the period was split into to respect the batch cap (1 unless it was).
    pub parts: u32,
    /// This is the last batch: the duration is over and the next call returns `None`.
    pub end_of_stream: bool,
}

impl BatchInfo {
    /// The `BATCH_*` flags of the [`EventBatchHeader`](predator_messages::EventBatchHeader) for
    /// this batch.
    pub fn header_flags(&self) -> u32 {
        if self.end_of_stream {
            BATCH_END_OF_STREAM
        } else {
            0
        }
    }
}

/// The prey's ground-truth box at one sensor time, in jAER pixel coordinates (origin lower-left;
/// pixel `(i, j)` covers `[i, i + 1) x [j, j + 1)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetBox {
    /// Sensor time the box is for, in µs.
    pub t_us: i64,
    /// Centre x in px.
    pub x: f32,
    /// Centre y in px (up is positive).
    pub y: f32,
    /// Width in px.
    pub width: f32,
    /// Height in px.
    pub height: f32,
    /// Velocity along x in px/s.
    pub vx_px_s: f32,
    /// Velocity along y in px/s (up is positive).
    pub vy_px_s: f32,
}

impl TargetBox {
    /// Whether the point `(x, y)` (px) lies within the box grown by `margin` px on every side.
    pub fn contains(&self, x: f32, y: f32, margin: f32) -> bool {
        (x - self.x).abs() <= self.width / 2.0 + margin
            && (y - self.y).abs() <= self.height / 2.0 + margin
    }
}

/// SplitMix64: tiny, fast, and good enough for a synthetic scene.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    #[inline(always)]
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Uniform in `0..n` from 24 random bits (multiply-shift).
#[inline(always)]
fn scale24(bits24: u64, n: u64) -> u16 {
    ((bits24 * n) >> 24) as u16
}

/// `p` as a fraction of 2^32, for comparing against 32 random bits (`1.0` gives 2^32: always).
fn threshold32(p: f64) -> u64 {
    (p.clamp(0.0, 1.0) * 4_294_967_296.0).round() as u64
}

/// One axis of the bouncing motion: the centre moves from `start` at `v` px/s and reflects off
/// `lo` and `lo + len`.
#[derive(Debug, Clone, Copy)]
struct Axis {
    lo: f64,
    len: f64,
    /// `start - lo`.
    offset: f64,
    v: f64,
    inv_round_trip: f64,
}

impl Axis {
    fn new(lo: f64, len: f64, start_fraction: f64, v: f64) -> Self {
        let len = len.max(0.0);
        Self {
            lo,
            len,
            offset: start_fraction * len,
            v,
            inv_round_trip: if len > 0.0 { 0.5 / len } else { 0.0 },
        }
    }

    /// Position and velocity at `t_s`.
    #[inline(always)]
    fn at(&self, t_s: f64) -> (f64, f64) {
        if self.len <= 0.0 {
            return (self.lo, 0.0);
        }
        let s = self.offset + self.v * t_s;
        let round_trip = 2.0 * self.len;
        let m = s - (s * self.inv_round_trip).floor() * round_trip;
        if m <= self.len {
            (self.lo + m.max(0.0), self.v)
        } else {
            (self.lo + (round_trip - m).max(0.0), -self.v)
        }
    }
}

/// The batch period being delivered (kept between calls while parts of it are left).
#[derive(Debug, Clone, Copy)]
struct Period {
    start_us: i64,
    end_us: i64,
    /// Events in the whole period.
    n: u64,
    parts: u32,
    /// Next part to deliver.
    part: u32,
    is_last: bool,
}

/// The deterministic synthetic event source; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct SyntheticSource {
    params: SyntheticParams,
    period_us: i64,
    /// End of the stream in µs, `None` when endless.
    end_us: Option<i64>,
    rate_per_us: f64,
    jitter: f64,
    noise_threshold: u64,
    vertical_edge_threshold: u64,
    half_w: f64,
    half_h: f64,
    ax: Axis,
    ay: Axis,
    count_rng: SplitMix64,
    event_rng: SplitMix64,
    /// Index of the next period to start.
    next_period: u64,
    /// Events produced up to the end of the last started period.
    cumulative: u64,
    current: Option<Period>,
    last_t_us: i64,
    done: bool,
}

impl SyntheticSource {
    /// A source at sensor time 0, or the first parameter that is out of range.
    pub fn new(params: SyntheticParams) -> Result<Self, ParamError> {
        params.validate()?;
        let mut seeder = SplitMix64(params.seed);
        let mut scene = SplitMix64(seeder.next_u64());
        let count_rng = SplitMix64(seeder.next_u64());
        let event_rng = SplitMix64(seeder.next_u64());

        let period_us = ((params.batch_period_ms * 1000.0).round() as i64).max(1);
        let end_us =
            (params.duration_s > 0.0).then(|| ((params.duration_s * 1e6).round() as i64).max(1));
        let rate_per_us = params.event_rate_hz * 1e-6;
        let mean_per_period = rate_per_us * period_us as f64;
        let jitter = 0.5 * mean_per_period.sqrt().min(mean_per_period);

        let (w, h) = (f64::from(params.width), f64::from(params.height));
        let (pw, ph) = (
            f64::from(params.prey_width_px),
            f64::from(params.prey_height_px),
        );
        let angle = (20.0 + 50.0 * scene.unit()).to_radians();
        let quadrant = scene.next_u64();
        let sx = if quadrant & 1 == 0 { 1.0 } else { -1.0 };
        let sy = if quadrant & 2 == 0 { 1.0 } else { -1.0 };
        let vx = sx * params.prey_speed_px_s * angle.cos();
        let vy = sy * params.prey_speed_px_s * angle.sin();
        let ax = Axis::new(pw / 2.0, w - pw, scene.unit(), vx);
        let ay = Axis::new(ph / 2.0, h - ph, scene.unit(), vy);

        // Edge shares: the contrast each pair of edges sweeps per second.
        let (mut wv, mut wh) = (ax_speed(&ax) * ph, ax_speed(&ay) * pw);
        if wv + wh <= 0.0 {
            (wv, wh) = (ph, pw);
        }

        tracing::debug!(
            seed = params.seed,
            rate_hz = params.event_rate_hz,
            period_us,
            ?end_us,
            "synthetic source created"
        );
        Ok(Self {
            period_us,
            end_us,
            rate_per_us,
            jitter,
            noise_threshold: threshold32(params.noise_fraction),
            vertical_edge_threshold: threshold32(wv / (wv + wh)),
            half_w: pw / 2.0,
            half_h: ph / 2.0,
            ax,
            ay,
            count_rng,
            event_rng,
            next_period: 0,
            cumulative: 0,
            current: None,
            last_t_us: 0,
            done: false,
            params,
        })
    }

    /// The parameters the source was built from.
    pub fn params(&self) -> &SyntheticParams {
        &self.params
    }

    /// Sensor width in px.
    pub fn width(&self) -> u16 {
        self.params.width
    }

    /// Sensor height in px.
    pub fn height(&self) -> u16 {
        self.params.height
    }

    /// The batch period in µs of sensor time.
    pub fn period_us(&self) -> i64 {
        self.period_us
    }

    /// The most events any batch can hold: the batch cap, or less when the rate cannot reach it.
    /// A buffer of this capacity never reallocates.
    pub fn events_per_batch_max(&self) -> usize {
        let mean = self.rate_per_us * self.period_us as f64;
        let bound = (mean + 2.0 * self.jitter).ceil() + 1.0;
        let cap = self.params.max_events_per_batch;
        if bound >= cap as f64 {
            cap
        } else {
            bound as usize
        }
    }

    /// Whether the stream has ended (`next_batch` returns `None`).
    pub fn is_finished(&self) -> bool {
        self.done
    }

    /// The prey's ground-truth box now: at the last event (or empty batch) delivered so far, at
    /// time 0 before the first batch.
    pub fn target(&self) -> TargetBox {
        self.target_at(self.last_t_us)
    }

    /// The prey's ground-truth box at any sensor time `t_us`.
    pub fn target_at(&self, t_us: i64) -> TargetBox {
        let t_s = t_us as f64 * 1e-6;
        let (x, vx) = self.ax.at(t_s);
        let (y, vy) = self.ay.at(t_s);
        TargetBox {
            t_us,
            x: x as f32,
            y: y as f32,
            width: f32::from(self.params.prey_width_px),
            height: f32::from(self.params.prey_height_px),
            vx_px_s: vx as f32,
            vy_px_s: vy as f32,
        }
    }

    /// Clears `out` and fills it with the next batch, in time order, and says what it holds; or
    /// `None` (and `out` empty) once the stream is over. See the [module docs](self) for how
    /// periods, counts and the batch cap work.
    pub fn next_batch(&mut self, out: &mut Vec<DvsEvent>) -> Option<BatchInfo> {
        out.clear();
        if self.done {
            return None;
        }
        let mut period = match self.current {
            Some(p) => p,
            None => self.start_period(),
        };
        let part = period.part;
        let parts = u64::from(period.parts);
        let from = period.n * u64::from(part) / parts;
        let to = period.n * (u64::from(part) + 1) / parts;
        self.generate(&period, from, to, out);

        period.part += 1;
        let last_part = period.part == period.parts;
        self.current = (!last_part).then_some(period);
        let end_of_stream = last_part && period.is_last;
        self.done = end_of_stream;

        let (first_t_us, last_t_us) = match (out.first(), out.last()) {
            (Some(first), Some(last)) => (first.t_us, last.t_us),
            _ => (period.end_us - 1, period.end_us - 1),
        };
        self.last_t_us = last_t_us;
        Some(BatchInfo {
            first_t_us,
            last_t_us,
            count: out.len(),
            period_start_us: period.start_us,
            period_end_us: period.end_us,
            part,
            parts: period.parts,
            end_of_stream,
        })
    }

    fn start_period(&mut self) -> Period {
        let k = self.next_period;
        self.next_period += 1;
        let start_us = k as i64 * self.period_us;
        let mut end_us = start_us + self.period_us;
        let mut is_last = false;
        if let Some(stream_end) = self.end_us {
            if end_us >= stream_end {
                end_us = stream_end;
                is_last = true;
            }
        }
        // Always draw the jitter, so the count stream does not depend on where the end falls.
        let u = self.count_rng.unit();
        let jitter = if is_last {
            0.0
        } else {
            self.jitter * (2.0 * u - 1.0)
        };
        let target = (self.rate_per_us * end_us as f64 + jitter).floor().max(0.0) as u64;
        let cumulative = target.max(self.cumulative);
        let n = cumulative - self.cumulative;
        self.cumulative = cumulative;
        let cap = self.params.max_events_per_batch as u64;
        let parts = n.div_ceil(cap).max(1);
        Period {
            start_us,
            end_us,
            n,
            parts: u32::try_from(parts).unwrap_or(u32::MAX),
            part: 0,
            is_last,
        }
    }

    /// Appends events `from..to` of the `period.n` events of `period` to `out`.
    fn generate(&mut self, period: &Period, from: u64, to: u64, out: &mut Vec<DvsEvent>) {
        out.reserve((to - from) as usize);
        let span = (period.end_us - period.start_us) as f64;
        let step = span / period.n.max(1) as f64;
        let last_offset = period.end_us - period.start_us - 1;
        let (w, h) = (u64::from(self.params.width), u64::from(self.params.height));
        let (w_max, h_max) = (
            f64::from(self.params.width) - 1.0,
            f64::from(self.params.height) - 1.0,
        );
        let (ph, pw) = (2.0 * self.half_h, 2.0 * self.half_w);
        let rng = &mut self.event_rng;
        for i in from..to {
            let r0 = rng.next_u64();
            let u = (r0 & 0xFFFF_FFFF) as f64 * (1.0 / 4_294_967_296.0);
            let offset = (((i as f64 + u) * step) as i64).min(last_offset);
            let t_us = period.start_us + offset;
            let r1 = rng.next_u64();
            let event = if (r0 >> 32) < self.noise_threshold {
                let x = scale24(r1 >> 40, w);
                let y = scale24((r1 >> 16) & 0xFF_FFFF, h);
                DvsEvent::new(t_us, x, y, r1 & 1 == 1)
            } else {
                let t_s = t_us as f64 * 1e-6;
                let (cx, vx) = self.ax.at(t_s);
                let (cy, vy) = self.ay.at(t_s);
                let leading = r1 & 1 == 1;
                let band = ((r1 >> 1) & 3) as f64 * 0.5 - 0.75;
                let along = ((r1 >> 8) & 0xFF_FFFF) as f64 * (1.0 / 16_777_216.0);
                let (ex, ey, sweep) = if (r1 >> 32) < self.vertical_edge_threshold {
                    let side = if vx < 0.0 { -1.0 } else { 1.0 };
                    let side = if leading { side } else { -side };
                    (
                        cx + side * self.half_w + band,
                        cy - self.half_h + along * ph,
                        vx,
                    )
                } else {
                    let side = if vy < 0.0 { -1.0 } else { 1.0 };
                    let side = if leading { side } else { -side };
                    (
                        cx - self.half_w + along * pw,
                        cy + side * self.half_h + band,
                        vy,
                    )
                };
                // Leading edge: the dark robot covers the background, OFF. A standing prey
                // (sweep 0) flickers with random polarity.
                let on = if sweep == 0.0 {
                    (r1 >> 3) & 1 == 1
                } else {
                    !leading
                };
                let x = ex.clamp(0.0, w_max) as u16;
                let y = ey.clamp(0.0, h_max) as u16;
                DvsEvent::new(t_us, x, y, on)
            };
            out.push(event);
        }
    }
}

fn ax_speed(axis: &Axis) -> f64 {
    if axis.len > 0.0 {
        axis.v.abs()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SensorParams, SourceParams};

    fn params() -> SyntheticParams {
        SyntheticParams::default()
    }

    /// Every event and info of the stream until `until_us` of sensor time (or its end).
    fn collect(source: &mut SyntheticSource, until_us: i64) -> (Vec<DvsEvent>, Vec<BatchInfo>) {
        let (mut events, mut infos, mut buf) = (Vec::new(), Vec::new(), Vec::new());
        while let Some(info) = source.next_batch(&mut buf) {
            assert_eq!(info.count, buf.len());
            events.extend_from_slice(&buf);
            infos.push(info);
            if info.period_end_us >= until_us && info.part + 1 == info.parts {
                break;
            }
        }
        (events, infos)
    }

    fn run(p: SyntheticParams, until_us: i64) -> (Vec<DvsEvent>, Vec<BatchInfo>) {
        collect(&mut SyntheticSource::new(p).unwrap(), until_us)
    }

    #[test]
    fn defaults_are_documented_and_valid() {
        let p = params();
        assert_eq!(p.seed, 1);
        assert_eq!(p.event_rate_hz, 300_000.0);
        assert_eq!(p.noise_fraction, 0.05);
        assert_eq!(p.batch_period_ms, 1.0);
        assert_eq!(p.prey_speed_px_s, 60.0);
        assert_eq!((p.width, p.height), (240, 180));
        assert_eq!(p.duration_s, 0.0);
        assert_eq!(p.max_events_per_batch, 8192);
        p.validate().unwrap();
        let s = SyntheticSource::new(p).unwrap();
        assert_eq!(s.period_us(), 1000);
        assert_eq!((s.width(), s.height()), (240, 180));
    }

    #[test]
    fn same_seed_same_batches_other_seed_different() {
        let (a, ai) = run(params(), 50_000);
        let (b, bi) = run(params(), 50_000);
        assert!(a.len() > 10_000);
        assert_eq!(a, b);
        assert_eq!(ai, bi);
        let (c, _) = run(
            SyntheticParams {
                seed: 2,
                ..params()
            },
            50_000,
        );
        assert_ne!(a, c);
        // Not merely shifted: positions differ for most events.
        let same = a
            .iter()
            .zip(&c)
            .filter(|(x, y)| (x.x, x.y) == (y.x, y.y))
            .count();
        assert!(same < a.len() / 10, "{same} of {} equal", a.len());
    }

    #[test]
    fn events_are_time_ordered_within_their_period_and_in_range() {
        for p in [
            params(),
            SyntheticParams {
                width: 17,
                height: 9,
                prey_width_px: 17,
                prey_height_px: 3,
                noise_fraction: 0.5,
                event_rate_hz: 2.0e6,
                batch_period_ms: 0.0625, // rounds to 63 µs
                ..params()
            },
            SyntheticParams {
                prey_speed_px_s: 5000.0,
                batch_period_ms: 37.3,
                ..params()
            },
        ] {
            let (w, h) = (p.width, p.height);
            let mut source = SyntheticSource::new(p).unwrap();
            let mut buf = Vec::new();
            let mut prev_t = i64::MIN;
            let (mut prev_end, mut periods) = (0, 0);
            while periods < 200 {
                let info = source.next_batch(&mut buf).unwrap();
                periods += usize::from(info.part + 1 == info.parts);
                assert!(info.period_start_us >= prev_end || info.part > 0);
                assert!(info.period_end_us > info.period_start_us);
                assert!(info.first_t_us <= info.last_t_us);
                assert!(info.first_t_us >= prev_t, "batches out of order");
                if let (Some(f), Some(l)) = (buf.first(), buf.last()) {
                    assert_eq!((f.t_us, l.t_us), (info.first_t_us, info.last_t_us));
                }
                for e in &buf {
                    assert!(e.t_us >= prev_t, "{} after {prev_t}", e.t_us);
                    assert!((info.period_start_us..info.period_end_us).contains(&e.t_us));
                    assert!(e.x < w && e.y < h, "({}, {}) outside {w}x{h}", e.x, e.y);
                    assert!(e.polarity <= 1 && e.reserved == [0; 3]);
                    prev_t = e.t_us;
                }
                prev_t = prev_t.max(info.last_t_us);
                prev_end = info.period_end_us;
            }
            assert_eq!(source.period_us() * 200, prev_end);
        }
    }

    #[test]
    fn events_spread_over_the_whole_period() {
        let p = SyntheticParams {
            batch_period_ms: 10.0,
            ..params()
        };
        let mut source = SyntheticSource::new(p).unwrap();
        let mut buf = Vec::new();
        let info = source.next_batch(&mut buf).unwrap();
        assert_eq!((info.period_start_us, info.period_end_us), (0, 10_000));
        assert!(info.first_t_us < 100 && info.last_t_us > 9_900, "{info:?}");
        let first_half = buf.iter().filter(|e| e.t_us < 5_000).count();
        assert!(
            first_half.abs_diff(buf.len() / 2) <= 2,
            "{first_half} of {}",
            buf.len()
        );
    }

    #[test]
    fn mean_rate_is_the_parameter() {
        for (rate, period_ms) in [
            (300_000.0, 1.0),
            (1_000.0, 1.0),
            (12_345.0, 0.05),
            (5.0e6, 3.3),
            (20.0, 1000.0),
        ] {
            let p = SyntheticParams {
                event_rate_hz: rate,
                batch_period_ms: period_ms,
                duration_s: 1.0,
                ..params()
            };
            let (events, infos) = run(p, i64::MAX);
            assert!(infos.last().unwrap().end_of_stream);
            let n = events.len() as f64;
            // The spec allows 5 %; the construction keeps the total within the jitter.
            assert!(
                (n - rate).abs() <= 0.01 * rate,
                "rate {rate}: {n} events in 1 s"
            );
        }
    }

    #[test]
    fn counts_per_batch_vary_but_stay_near_the_mean() {
        let (_, infos) = run(params(), 1_000_000);
        let counts: Vec<usize> = infos.iter().map(|i| i.count).collect();
        let (min, max) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
        assert!(max > min, "no jitter at all");
        assert!(
            *min >= 300 - 2 * 9 - 1 && *max <= 300 + 2 * 9 + 1,
            "{min}..{max}"
        );
        let distinct: std::collections::BTreeSet<_> = counts.iter().collect();
        assert!(distinct.len() > 10);
    }

    /// Events outside the prey box (grown by 2 px) are noise; the rest of the noise fell on it.
    fn noise_share(p: SyntheticParams, until_us: i64) -> (f64, f64) {
        let source = SyntheticSource::new(p.clone()).unwrap();
        let (events, _) = run(p.clone(), until_us);
        let outside = events
            .iter()
            .filter(|e| {
                let b = source.target_at(e.t_us);
                !b.contains(f32::from(e.x) + 0.5, f32::from(e.y) + 0.5, 2.0)
            })
            .count();
        let field = f64::from(p.width) * f64::from(p.height);
        let grown =
            (f64::from(p.prey_width_px) + 4.0) * (f64::from(p.prey_height_px) + 4.0) / field;
        (outside as f64 / events.len() as f64, 1.0 - grown)
    }

    #[test]
    fn noise_fraction_is_roughly_right() {
        for fraction in [0.0, 0.05, 0.3, 1.0] {
            let p = SyntheticParams {
                noise_fraction: fraction,
                ..params()
            };
            let (measured, visible) = noise_share(p, 200_000);
            let expected = fraction * visible;
            assert!(
                (measured - expected).abs() <= 0.01 + 0.05 * expected,
                "noise {fraction}: {measured} outside the prey, expected {expected}"
            );
        }
    }

    #[test]
    fn signal_lies_on_the_edges_with_leading_edges_off() {
        let p = SyntheticParams {
            noise_fraction: 0.0,
            ..params()
        };
        let source = SyntheticSource::new(p.clone()).unwrap();
        let (events, _) = run(p, 100_000);
        let (mut leading_off, mut leading, mut trailing_on, mut trailing) = (0, 0, 0, 0);
        let mut quarters = [0usize; 4];
        for e in &events {
            let b = source.target_at(e.t_us);
            let (x, y) = (f32::from(e.x) + 0.5, f32::from(e.y) + 0.5);
            let (dx, dy) = (x - b.x, y - b.y);
            let (hw, hh) = (b.width / 2.0, b.height / 2.0);
            let near_v = (dx.abs() - hw).abs() <= 1.5 && dy.abs() <= hh + 1.5;
            let near_h = (dy.abs() - hh).abs() <= 1.5 && dx.abs() <= hw + 1.5;
            assert!(near_v || near_h, "({x}, {y}) off the edges of {b:?}");
            // Clearly on a vertical edge (away from the corners).
            if near_v && dy.abs() < hh - 2.0 {
                // Spread along the whole edge: quarters of its middle part.
                let q = ((dy + hh - 2.0) / (hh - 2.0) * 2.0).clamp(0.0, 3.0) as usize;
                quarters[q] += 1;
                if dx.signum() == b.vx_px_s.signum() {
                    leading += 1;
                    leading_off += usize::from(!e.is_on());
                } else {
                    trailing += 1;
                    trailing_on += usize::from(e.is_on());
                }
            }
        }
        assert!(leading > 1000 && trailing > 1000, "{leading} {trailing}");
        let edge_total: usize = quarters.iter().sum();
        for q in quarters {
            assert!(q.abs_diff(edge_total / 4) < edge_total / 20, "{quarters:?}");
        }
        assert_eq!(leading_off, leading, "leading edge events must be OFF");
        assert_eq!(trailing_on, trailing, "trailing edge events must be ON");
    }

    #[test]
    fn standing_prey_flickers_with_both_polarities() {
        let p = SyntheticParams {
            noise_fraction: 0.0,
            prey_speed_px_s: 0.0,
            ..params()
        };
        let mut source = SyntheticSource::new(p).unwrap();
        let start = source.target();
        let (events, _) = collect(&mut source, 20_000);
        assert_eq!(source.target().x, start.x);
        assert_eq!(source.target().y, start.y);
        let on = events.iter().filter(|e| e.is_on()).count();
        assert!(on.abs_diff(events.len() / 2) < events.len() / 20);
        // Each side flickers both ways.
        let right_on = events
            .iter()
            .filter(|e| f32::from(e.x) > start.x + 5.0 && e.is_on())
            .count();
        assert!(right_on > 100);
    }

    #[test]
    fn target_moves_bounces_and_stays_in_the_field() {
        for seed in 0..8 {
            let p = SyntheticParams {
                seed,
                prey_speed_px_s: 300.0,
                ..params()
            };
            let source = SyntheticSource::new(p).unwrap();
            let mut prev = source.target_at(0);
            let (mut flips_x, mut flips_y, mut travelled) = (0, 0, 0.0);
            for k in 1..=20_000 {
                let b = source.target_at(k * 1000);
                assert_eq!((b.width, b.height), (30.0, 20.0));
                assert!(b.x - 15.0 >= -1e-3 && b.x + 15.0 <= 240.0 + 1e-3, "{b:?}");
                assert!(b.y - 10.0 >= -1e-3 && b.y + 10.0 <= 180.0 + 1e-3, "{b:?}");
                let speed = b.vx_px_s.hypot(b.vy_px_s);
                assert!((speed - 300.0).abs() < 1e-2, "{speed}");
                let step = (b.x - prev.x).hypot(b.y - prev.y);
                assert!(step <= 0.3 + 1e-3, "jump of {step} px in 1 ms");
                travelled += step;
                flips_x += usize::from(b.vx_px_s.signum() != prev.vx_px_s.signum());
                flips_y += usize::from(b.vy_px_s.signum() != prev.vy_px_s.signum());
                prev = b;
            }
            assert!(travelled > 0.9 * 300.0 * 20.0, "{travelled}");
            assert!(flips_x >= 3 && flips_y >= 3, "{flips_x} {flips_y}");
        }
    }

    #[test]
    fn target_follows_the_stream() {
        let mut source = SyntheticSource::new(params()).unwrap();
        let at_start = source.target();
        assert_eq!(at_start.t_us, 0);
        let mut buf = Vec::new();
        let mut info = source.next_batch(&mut buf).unwrap();
        for _ in 0..499 {
            info = source.next_batch(&mut buf).unwrap();
        }
        let now = source.target();
        assert_eq!(now.t_us, info.last_t_us);
        assert_eq!(now, source.target_at(info.last_t_us));
        let moved = (now.x - at_start.x).hypot(now.y - at_start.y);
        assert!(moved > 10.0, "moved {moved} px in 0.5 s");
    }

    #[test]
    fn duration_ends_the_stream() {
        let p = SyntheticParams {
            duration_s: 0.0105,
            ..params()
        };
        let mut source = SyntheticSource::new(p).unwrap();
        let mut buf = Vec::new();
        let mut infos = Vec::new();
        let mut total = 0;
        while let Some(info) = source.next_batch(&mut buf) {
            assert!(buf.iter().all(|e| e.t_us < 10_500));
            total += buf.len();
            infos.push(info);
            assert!(infos.len() < 100, "no end");
        }
        assert_eq!(infos.len(), 11);
        assert!(infos[..10]
            .iter()
            .all(|i| !i.end_of_stream && i.header_flags() == 0));
        let last = infos[10];
        assert!(last.end_of_stream);
        assert_eq!(last.header_flags(), BATCH_END_OF_STREAM);
        assert_eq!((last.period_start_us, last.period_end_us), (10_000, 10_500));
        assert!(last.count.abs_diff(150) <= 20, "{last:?}");
        assert_eq!(total, (300_000.0f64 * 0.0105).floor() as usize);
        assert!(source.is_finished());
        buf.push(DvsEvent::default());
        assert_eq!(source.next_batch(&mut buf), None);
        assert!(buf.is_empty());
        assert_eq!(source.next_batch(&mut buf), None);
    }

    #[test]
    fn endless_by_default() {
        let mut source = SyntheticSource::new(SyntheticParams {
            batch_period_ms: 1000.0,
            event_rate_hz: 10.0,
            ..params()
        })
        .unwrap();
        let mut buf = Vec::new();
        for _ in 0..5000 {
            let info = source.next_batch(&mut buf).unwrap();
            assert!(!info.end_of_stream);
        }
        assert!(!source.is_finished());
    }

    #[test]
    fn batch_cap_splits_periods_and_loses_nothing() {
        let base = SyntheticParams {
            event_rate_hz: 20.0e6,
            duration_s: 0.02,
            max_events_per_batch: MAX_EVENTS_PER_BATCH,
            ..params()
        };
        let (all, whole) = run(base.clone(), i64::MAX);
        assert!(whole.iter().all(|i| i.parts == 1));
        assert_eq!(all.len(), 400_000);
        for cap in [8192, 1000, 7, 1] {
            let p = SyntheticParams {
                max_events_per_batch: cap,
                ..base.clone()
            };
            let source = SyntheticSource::new(p.clone()).unwrap();
            assert_eq!(source.events_per_batch_max(), cap);
            let (events, infos) = run(p, i64::MAX);
            assert_eq!(events, all, "cap {cap} changed the stream");
            assert!(infos.iter().all(|i| i.count <= cap));
            assert!(infos.iter().filter(|i| i.end_of_stream).count() == 1);
            assert!(infos.last().unwrap().end_of_stream);
            let first_period: Vec<_> = infos
                .iter()
                .take_while(|i| i.period_start_us == 0)
                .collect();
            let parts = first_period[0].parts as usize;
            assert_eq!(first_period.len(), parts);
            let sizes: Vec<usize> = first_period.iter().map(|i| i.count).collect();
            let period_total: usize = sizes.iter().sum();
            assert!(period_total.abs_diff(20_000) < 200, "{period_total}");
            assert_eq!(parts, period_total.div_ceil(cap), "cap {cap}");
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "uneven parts {lo}..{hi}");
            for (j, info) in first_period.iter().enumerate() {
                assert_eq!(info.part as usize, j);
                assert_eq!(info.period_end_us, 1000);
            }
        }
    }

    #[test]
    fn events_per_batch_max_bounds_every_batch() {
        for (rate, period) in [
            (300_000.0, 1.0),
            (1_000.0, 1.0),
            (3.0e6, 2.5),
            (50.0e6, 1.0),
        ] {
            let p = SyntheticParams {
                event_rate_hz: rate,
                batch_period_ms: period,
                ..params()
            };
            let mut source = SyntheticSource::new(p).unwrap();
            let bound = source.events_per_batch_max();
            assert!(bound <= 8192);
            let mut buf = Vec::with_capacity(bound);
            let mut largest = 0;
            for _ in 0..2000 {
                source.next_batch(&mut buf).unwrap();
                largest = largest.max(buf.len());
                assert!(buf.len() <= bound, "{} > {bound}", buf.len());
            }
            // A tight bound, not just the cap.
            let mean = rate * period * 1e-3;
            if mean < 8192.0 {
                assert!(
                    bound as f64 <= mean + 2.0 * mean.sqrt() + 2.0,
                    "{bound} for {mean}"
                );
                assert!(largest as f64 > mean, "{largest} for {mean}");
            }
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let bad = |p: SyntheticParams| {
            let e = p.clone().validate().unwrap_err();
            // (NaN values make the errors unequal; compare their text.)
            assert_eq!(
                SyntheticSource::new(p).unwrap_err().to_string(),
                e.to_string()
            );
            e
        };
        let cases: Vec<(SyntheticParams, &str)> = vec![
            (
                SyntheticParams {
                    event_rate_hz: 0.0,
                    ..params()
                },
                "event_rate_hz",
            ),
            (
                SyntheticParams {
                    event_rate_hz: -5.0,
                    ..params()
                },
                "event_rate_hz",
            ),
            (
                SyntheticParams {
                    event_rate_hz: f64::NAN,
                    ..params()
                },
                "event_rate_hz",
            ),
            (
                SyntheticParams {
                    event_rate_hz: f64::INFINITY,
                    ..params()
                },
                "event_rate_hz",
            ),
            (
                SyntheticParams {
                    event_rate_hz: 50.1e6,
                    ..params()
                },
                "event_rate_hz",
            ),
            (
                SyntheticParams {
                    noise_fraction: -0.01,
                    ..params()
                },
                "noise_fraction",
            ),
            (
                SyntheticParams {
                    noise_fraction: 1.01,
                    ..params()
                },
                "noise_fraction",
            ),
            (
                SyntheticParams {
                    noise_fraction: f64::NAN,
                    ..params()
                },
                "noise_fraction",
            ),
            (
                SyntheticParams {
                    batch_period_ms: 0.04,
                    ..params()
                },
                "batch_period_ms",
            ),
            (
                SyntheticParams {
                    batch_period_ms: 1000.5,
                    ..params()
                },
                "batch_period_ms",
            ),
            (
                SyntheticParams {
                    prey_speed_px_s: -1.0,
                    ..params()
                },
                "prey_speed_px_s",
            ),
            (
                SyntheticParams {
                    width: 0,
                    ..params()
                },
                "width",
            ),
            (
                SyntheticParams {
                    height: 1025,
                    ..params()
                },
                "height",
            ),
            (
                SyntheticParams {
                    prey_width_px: 0,
                    ..params()
                },
                "prey_width_px",
            ),
            (
                SyntheticParams {
                    prey_height_px: 181,
                    ..params()
                },
                "prey_height_px",
            ),
            (
                SyntheticParams {
                    duration_s: -1.0,
                    ..params()
                },
                "duration_s",
            ),
            (
                SyntheticParams {
                    duration_s: f64::NAN,
                    ..params()
                },
                "duration_s",
            ),
            (
                SyntheticParams {
                    max_events_per_batch: 0,
                    ..params()
                },
                "max_events_per_batch",
            ),
        ];
        for (p, name) in cases {
            let e = bad(p);
            assert_eq!(e.parameter(), name, "{e}");
            assert!(e.to_string().contains(name), "{e}");
        }
        for (p, text) in [
            (
                SyntheticParams {
                    event_rate_hz: 0.0,
                    ..params()
                },
                "event_rate_hz = 0 is not a number in (0, ",
            ),
            (
                SyntheticParams {
                    noise_fraction: f64::NAN,
                    ..params()
                },
                "noise_fraction = NaN is not a number in [0, 1]",
            ),
            (
                SyntheticParams {
                    batch_period_ms: 0.04,
                    ..params()
                },
                "batch_period_ms = 0.04 is not a number in [0.05, ",
            ),
        ] {
            let e = bad(p).to_string();
            assert!(e.starts_with(text), "{e}");
        }
        // The edges of the ranges are accepted.
        for p in [
            SyntheticParams {
                event_rate_hz: MAX_EVENT_RATE_HZ,
                ..params()
            },
            SyntheticParams {
                noise_fraction: 0.0,
                ..params()
            },
            SyntheticParams {
                noise_fraction: 1.0,
                ..params()
            },
            SyntheticParams {
                batch_period_ms: MIN_BATCH_PERIOD_MS,
                ..params()
            },
            SyntheticParams {
                batch_period_ms: MAX_BATCH_PERIOD_MS,
                ..params()
            },
            SyntheticParams {
                width: 1,
                height: 1,
                prey_width_px: 1,
                prey_height_px: 1,
                ..params()
            },
            SyntheticParams {
                width: 1024,
                height: 1024,
                ..params()
            },
            SyntheticParams {
                max_events_per_batch: 1,
                ..params()
            },
        ] {
            SyntheticSource::new(p).unwrap();
        }
    }

    #[test]
    fn one_pixel_sensor_works() {
        let p = SyntheticParams {
            width: 1,
            height: 1,
            prey_width_px: 1,
            prey_height_px: 1,
            ..params()
        };
        let (events, _) = run(p, 10_000);
        assert!(events.len() > 2900);
        assert!(events.iter().all(|e| (e.x, e.y) == (0, 0)));
    }

    #[test]
    fn sensor_params_read_from_toml() {
        let parsed: SensorParams = toml::from_str(
            "source = \"synthetic\"\nseed = 7\nevent_rate_hz = 1000\nnoise_fraction = 0.5\n",
        )
        .unwrap();
        let SourceParams::Synthetic(p) = &parsed.source else {
            panic!("not synthetic: {parsed:?}")
        };
        assert_eq!(
            *p,
            SyntheticParams {
                seed: 7,
                event_rate_hz: 1000.0,
                noise_fraction: 0.5,
                ..params()
            }
        );
        let mut parsed = parsed;
        parsed.resolve(std::path::Path::new(".")).unwrap();

        let defaults: SensorParams = toml::from_str("source = \"synthetic\"").unwrap();
        assert_eq!(defaults, SensorParams::default());

        let text = toml::to_string(&parsed).unwrap();
        assert!(text.contains("source = \"synthetic\""), "{text}");
        assert_eq!(toml::from_str::<SensorParams>(&text).unwrap(), parsed);

        // A table inside a launch config.
        #[derive(Deserialize)]
        struct Launch {
            sensor: SensorParams,
        }
        let launch: Launch =
            toml::from_str("[sensor]\nsource = \"synthetic\"\nduration_s = 2.5\n").unwrap();
        let SourceParams::Synthetic(p) = launch.sensor.source else {
            panic!("not synthetic")
        };
        assert_eq!(p.duration_s, 2.5);
    }

    #[test]
    fn sensor_params_refuse_typos_and_unknown_sources() {
        for text in [
            "source = \"synthetic\"\nsead = 7\n",
            "source = \"synthetic\"\nevent_rate = 1000.0\n",
            "source = \"dv-tcp\"\n",
            "source = \"aedat\"\nspeeed = 2.0\n",
            "seed = 7\n",
            "source = \"synthetic\"\nseed = -1\n",
            "source = \"synthetic\"\nwidth = 70000\n",
        ] {
            assert!(
                toml::from_str::<SensorParams>(text).is_err(),
                "accepted {text:?}"
            );
        }
        let err = toml::from_str::<SensorParams>("source = \"synthetic\"\nsead = 7\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("sead"), "{err}");
        let mut bad: SensorParams =
            toml::from_str("source = \"synthetic\"\nnoise_fraction = 2.0\n").unwrap();
        let e = bad.resolve(std::path::Path::new(".")).unwrap_err();
        assert_eq!(e.parameter(), "noise_fraction");
    }
}
