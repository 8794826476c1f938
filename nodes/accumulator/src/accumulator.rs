//! The stage logic: DVS events through the filter into histograms, cut into frames; APS frames
//! into CNN inputs.

use predator_messages::{
    ApsFrame, CnnInput, DvsEvent, CNN_MAX_SIDE, INPUT_ORIGIN_APS, INPUT_ORIGIN_DVS,
};

use crate::aps::{self, ApsError};
use crate::filter::BackgroundActivityFilter;
use crate::histogram::DvsHistogram;
use crate::params::{AccumulatorParams, FrameMode};
use predator_runtime::ParamError;

/// Why an accumulator cannot be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SetupError {
    /// A parameter is refused.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The sensor size (from the data's header) has a zero side.
    #[error("sensor size {width}x{height}: both must be at least 1")]
    SensorSize {
        /// Sensor width in pixels.
        width: u16,
        /// Sensor height in pixels.
        height: u16,
    },
}

/// One completed DVS frame, lent to the callback of [`Accumulator::push_events`].
#[derive(Debug, Clone, Copy)]
pub struct DvsFrame<'a> {
    values: &'a [f32],
    first_t_us: i64,
    last_t_us: i64,
    event_count: u32,
    filtered_events: u32,
    side: u16,
}

impl<'a> DvsFrame<'a> {
    /// The `side * side` normalised values in `0..=1`, row-major, row 0 at the top.
    pub fn values(&self) -> &'a [f32] {
        self.values
    }

    /// Time of the first accumulated event in µs.
    pub fn first_t_us(&self) -> i64 {
        self.first_t_us
    }

    /// Time of the last accumulated event in µs.
    pub fn last_t_us(&self) -> i64 {
        self.last_t_us
    }

    /// Events accumulated (`events_per_frame + 1` in [`FrameMode::Events`], except for a frame
    /// that [`Accumulator::flush`] cut short).
    pub fn event_count(&self) -> u32 {
        self.event_count
    }

    /// Events rejected while this frame was accumulated: removed by the background-activity
    /// filter, or outside the sensor.
    pub fn filtered_events(&self) -> u32 {
        self.filtered_events
    }

    /// Side of the square image in pixels.
    pub fn side(&self) -> u16 {
        self.side
    }

    /// Fills every field of `out` except `stamp`: times, counts, `side`, `origin`
    /// ([`INPUT_ORIGIN_DVS`]), `reserved` (zeroed) and `values` (the image, then zeros).
    pub fn write_to(&self, out: &mut CnnInput) {
        out.first_t_us = self.first_t_us;
        out.last_t_us = self.last_t_us;
        out.event_count = self.event_count;
        out.filtered_events = self.filtered_events;
        out.side = self.side;
        out.origin = INPUT_ORIGIN_DVS;
        out.reserved = [0; 5];
        let (image, rest) = out.values.split_at_mut(self.values.len());
        image.copy_from_slice(self.values);
        rest.fill(0.0);
    }
}

/// The accumulator: turns DVS event batches into normalised histogram frames and APS frames
/// into CNN inputs.
///
/// Timestamps are expected in order within a batch (the message contract). When a batch starts
/// earlier than the previous one ended (a recording looped, a camera restarted), the filter's
/// map is reset, since its stamps would lie in the future; the frame in progress is kept.
#[derive(Debug, Clone)]
pub struct Accumulator {
    params: AccumulatorParams,
    filter: BackgroundActivityFilter,
    hist: DvsHistogram,
    values: Box<[f32]>,
    /// Events per frame in [`FrameMode::Events`]: `events_per_frame + 1`.
    frame_events: u32,
    period_us: i64,
    min_interval_us: i64,
    /// The frame in progress: time of its first and last event, events rejected.
    first_t_us: i64,
    last_t_us: i64,
    filtered: u32,
    /// The time window in progress in [`FrameMode::Time`]; `NO_WINDOW` when none.
    window_start_us: i64,
    window_end_us: i64,
    last_emitted_t_us: Option<i64>,
    last_event_t_us: Option<i64>,
    frames_emitted: u64,
    frames_dropped: u64,
    events_passed: u64,
    events_filtered: u64,
    time_jumps: u64,
    /// DVS events per batch over the APS gate's window: (time of the batch's last event, count).
    rate_window: std::collections::VecDeque<(i64, u32)>,
    rate_window_events: u64,
    aps_dropped: u64,
}

/// `(window_start_us, window_end_us)` when no window is open: every event opens one.
const NO_WINDOW: (i64, i64) = (i64::MAX, i64::MIN);

impl Accumulator {
    /// An accumulator for a `width` x `height` sensor.
    pub fn new(params: &AccumulatorParams, width: u16, height: u16) -> Result<Self, SetupError> {
        params.validate()?;
        if width == 0 || height == 0 {
            return Err(SetupError::SensorSize { width, height });
        }
        let side = usize::from(params.side);
        debug_assert!(side <= CNN_MAX_SIDE);
        Ok(Self {
            params: params.clone(),
            filter: BackgroundActivityFilter::new(
                width,
                height,
                params.filter_dt_us(),
                params.filter_subsample_shift,
                params.filter_let_first_event_through,
            ),
            hist: DvsHistogram::new(width, height, params.side, params.color_scale),
            values: vec![0.0; side * side].into_boxed_slice(),
            frame_events: params.events_per_frame + 1,
            period_us: params.frame_period_us(),
            min_interval_us: params.min_frame_interval_us(),
            first_t_us: 0,
            last_t_us: 0,
            filtered: 0,
            window_start_us: NO_WINDOW.0,
            window_end_us: NO_WINDOW.1,
            last_emitted_t_us: None,
            last_event_t_us: None,
            frames_emitted: 0,
            frames_dropped: 0,
            events_passed: 0,
            events_filtered: 0,
            time_jumps: 0,
            rate_window: std::collections::VecDeque::new(),
            rate_window_events: 0,
            aps_dropped: 0,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &AccumulatorParams {
        &self.params
    }

    /// Sensor width in pixels.
    pub fn width(&self) -> u16 {
        self.hist.width()
    }

    /// Sensor height in pixels.
    pub fn height(&self) -> u16 {
        self.hist.height()
    }

    /// Side of the CNN input in pixels.
    pub fn side(&self) -> u16 {
        self.params.side
    }

    /// The background-activity filter (its state, for inspection).
    pub fn filter(&self) -> &BackgroundActivityFilter {
        &self.filter
    }

    /// The histogram of the frame in progress.
    pub fn histogram(&self) -> &DvsHistogram {
        &self.hist
    }

    /// Events accumulated into the frame in progress.
    pub fn pending_events(&self) -> u32 {
        self.hist.event_count()
    }

    /// DVS frames handed to a callback so far.
    pub fn frames_emitted(&self) -> u64 {
        self.frames_emitted
    }

    /// DVS frames completed but not emitted because of `min_frame_interval_ms`.
    pub fn frames_dropped_by_rate_limit(&self) -> u64 {
        self.frames_dropped
    }

    /// Events accumulated so far (in emitted, dropped and pending frames).
    pub fn events_passed(&self) -> u64 {
        self.events_passed
    }

    /// Events rejected so far (by the filter, or outside the sensor).
    pub fn events_filtered(&self) -> u64 {
        self.events_filtered
    }

    /// Batches that started earlier than the previous one ended (each reset the filter).
    pub fn time_jumps(&self) -> u64 {
        self.time_jumps
    }

    /// Forgets all state except the counters: the filter map, the frame in progress (dropped,
    /// not emitted), the time window and the rate limiter's reference.
    pub fn reset(&mut self) {
        self.filter.reset();
        self.hist.clear();
        self.filtered = 0;
        (self.window_start_us, self.window_end_us) = NO_WINDOW;
        self.last_emitted_t_us = None;
        self.last_event_t_us = None;
    }

    /// Filters (when enabled) and accumulates `events`, calling `on_frame` for each frame they
    /// complete, in order (none, one or several per call).
    ///
    /// [`FrameMode::Events`]: the event that makes the count exceed `events_per_frame`
    /// completes the frame, which so holds `events_per_frame + 1` events.
    /// [`FrameMode::Time`]: windows of `frame_period_ms` on a grid that starts at the first
    /// event; an event at or after the end of the window completes the frame (if it holds any
    /// event) and belongs to the next window, which is the grid window that contains it (empty
    /// windows are skipped). An event earlier than the window starts a new grid at its time.
    /// With `dvs_enabled = false` the events only count towards the event rate.
    pub fn push_events(&mut self, events: &[DvsEvent], mut on_frame: impl FnMut(&DvsFrame<'_>)) {
        let (Some(first), Some(last)) = (events.first(), events.last()) else {
            return;
        };
        if self.last_event_t_us.is_some_and(|t| first.t_us < t) {
            self.filter.reset();
            self.time_jumps += 1;
        }
        self.last_event_t_us = Some(last.t_us);
        self.note_rate(last.t_us, events.len());
        if !self.params.dvs_enabled {
            return;
        }
        let rejected = match (self.params.filter_enabled, self.params.mode) {
            (true, FrameMode::Events) => self.run::<true, false>(events, &mut on_frame),
            (false, FrameMode::Events) => self.run::<false, false>(events, &mut on_frame),
            (true, FrameMode::Time) => self.run::<true, true>(events, &mut on_frame),
            (false, FrameMode::Time) => self.run::<false, true>(events, &mut on_frame),
        };
        self.events_filtered += rejected;
        self.events_passed += events.len() as u64 - rejected;
    }

    /// The hot loop, one copy per (filter, mode) so that neither is tested per event; returns
    /// the events rejected.
    ///
    /// The filter's verdict is not branched on (it is close to random for noisy input): a
    /// rejected event adds 0 to its bin, and the frame's bookkeeping uses selects.
    #[inline(always)]
    fn run<const FILTER: bool, const TIME: bool>(
        &mut self,
        events: &[DvsEvent],
        on_frame: &mut impl FnMut(&DvsFrame<'_>),
    ) -> u64 {
        let mut rejected = 0u64;
        for e in events {
            if TIME && (e.t_us >= self.window_end_us || e.t_us < self.window_start_us) {
                self.next_window(e.t_us, on_frame);
            }
            let Some(k) = self.hist.bin_index(e.x, e.y) else {
                // Outside the sensor (rare): rejected, and the filter must not see it.
                self.filtered = self.filtered.saturating_add(1);
                rejected += 1;
                continue;
            };
            let pass = !FILTER || self.filter.accept(e);
            let was_empty = self.hist.event_count() == 0;
            self.hist.add_weighted(k, e.is_on(), pass);
            if was_empty & pass {
                self.first_t_us = e.t_us;
            }
            self.last_t_us = if pass { e.t_us } else { self.last_t_us };
            self.filtered = self.filtered.saturating_add(u32::from(!pass));
            rejected += u64::from(!pass);
            if !TIME && self.hist.event_count() == self.frame_events {
                self.complete(on_frame);
            }
        }
        rejected
    }

    /// Closes the time window in progress (emitting its frame when it holds events) and opens
    /// the one for an event at `t_us`.
    #[cold]
    fn next_window(&mut self, t_us: i64, on_frame: &mut impl FnMut(&DvsFrame<'_>)) {
        if self.hist.event_count() > 0 {
            self.complete(on_frame);
        } else {
            self.filtered = 0;
        }
        if self.window_start_us != NO_WINDOW.0 && t_us >= self.window_start_us {
            // Later than the window: the grid window that holds t_us.
            let period = i128::from(self.period_us);
            let k = (i128::from(t_us) - i128::from(self.window_start_us)) / period;
            // start <= start + k * period <= t_us: fits an i64.
            self.window_start_us = (i128::from(self.window_start_us) + k * period) as i64;
        } else {
            // No window yet, or time went backwards: a new grid.
            self.window_start_us = t_us;
        }
        self.window_end_us = self.window_start_us.saturating_add(self.period_us);
    }

    /// Emits the frame in progress (subject to the rate limit) and starts the next one.
    fn complete(&mut self, on_frame: &mut impl FnMut(&DvsFrame<'_>)) {
        let emit = match self.last_emitted_t_us {
            Some(prev) if self.min_interval_us > 0 => {
                // A frame earlier than the previous one (time went backwards) is emitted.
                let gap = i128::from(self.last_t_us) - i128::from(prev);
                gap < 0 || gap >= i128::from(self.min_interval_us)
            }
            _ => true,
        };
        if emit {
            self.hist
                .normalize_into(self.params.normalization, &mut self.values);
            on_frame(&DvsFrame {
                values: &self.values,
                first_t_us: self.first_t_us,
                last_t_us: self.last_t_us,
                event_count: self.hist.event_count(),
                filtered_events: self.filtered,
                side: self.params.side,
            });
            self.frames_emitted += 1;
            self.last_emitted_t_us = Some(self.last_t_us);
        } else {
            self.frames_dropped += 1;
        }
        self.hist.clear();
        self.filtered = 0;
    }

    /// Emits the frame in progress now, however few events it holds (none: nothing happens);
    /// for the end of a stream. The rate limit applies.
    pub fn flush(&mut self, mut on_frame: impl FnMut(&DvsFrame<'_>)) {
        if self.hist.event_count() > 0 {
            self.complete(&mut on_frame);
        }
    }

    fn rate_window_us(&self) -> i64 {
        (self.params.aps_rate_window_ms * 1000.0).round() as i64
    }

    /// Remembers `n` DVS events ending at `t_us` for the APS gate, forgetting what left the
    /// window.
    fn note_rate(&mut self, t_us: i64, n: usize) {
        let n = n.min(u32::MAX as usize) as u32;
        self.rate_window.push_back((t_us, n));
        self.rate_window_events += u64::from(n);
        let oldest = t_us.saturating_sub(self.rate_window_us());
        while let Some(&(t, k)) = self.rate_window.front() {
            // Also forget "future" entries: time went backwards (a new recording, a loop).
            if t >= oldest && t <= t_us {
                break;
            }
            self.rate_window.pop_front();
            self.rate_window_events -= u64::from(k);
        }
    }

    /// DVS events per second of sensor time over the last `aps_rate_window_ms` before the newest
    /// event (raw input, before the filter).
    pub fn dvs_event_rate_hz(&self) -> f64 {
        self.rate_window_events as f64 / (self.rate_window_us() as f64 / 1e6)
    }

    /// Whether an APS frame should become a CNN input now: APS on, and the DVS event rate at or
    /// above `aps_min_event_rate_hz`. A refused frame is counted in [`Self::aps_dropped`].
    pub fn aps_wanted(&mut self) -> bool {
        let wanted = self.params.aps_enabled
            && self.dvs_event_rate_hz() >= self.params.aps_min_event_rate_hz;
        if !wanted {
            self.aps_dropped += 1;
        }
        wanted
    }

    /// APS frames refused by [`Self::aps_wanted`].
    pub fn aps_dropped(&self) -> u64 {
        self.aps_dropped
    }

    /// Turns an APS frame into a CNN input: fills every field of `out` except `stamp`
    /// (`origin` [`INPUT_ORIGIN_APS`], times = exposure start and end, no events, `values` the
    /// image then zeros). On an error `out` is left as it was. The APS gate is the caller's: ask
    /// [`Self::aps_wanted`] first.
    pub fn push_aps(&mut self, frame: &ApsFrame, out: &mut CnnInput) -> Result<(), ApsError> {
        let n = self.values.len();
        let (image, rest) = out.values.split_at_mut(n);
        aps::subsample_normalized(frame, self.params.side, image)?;
        rest.fill(0.0);
        out.first_t_us = frame.exposure_start_t_us;
        out.last_t_us = frame.exposure_end_t_us;
        out.event_count = 0;
        out.filtered_events = 0;
        out.side = self.params.side;
        out.origin = INPUT_ORIGIN_APS;
        out.reserved = [0; 5];
        Ok(())
    }
}

#[cfg(test)]
mod tests;
