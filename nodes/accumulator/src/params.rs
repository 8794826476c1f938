//! The accumulator's parameters and their validation.

use predator_runtime::{Bounds, ParamError, StageParams};
use serde::{Deserialize, Serialize};

/// The CNN input sides the accumulator makes.
pub const ALLOWED_SIDES: [u16; 3] = [36, 54, 72];

/// Largest `filter_subsample_shift` (jAER `BackgroundActivityFilter.setSubsampleBy` clamps to
/// `0..=4`).
pub const MAX_SUBSAMPLE_SHIFT: u8 = 4;

/// Smallest time parameter in ms: one microsecond, the sensor's timestamp tick.
pub const MIN_TIME_MS: f64 = 0.001;

/// Largest time parameter in ms (one day), so that every conversion to µs stays exact.
pub const MAX_TIME_MS: f64 = 86_400_000.0;

/// Largest `color_scale`: a bin count is an `i32`.
pub const MAX_COLOR_SCALE: u32 = i32::MAX as u32;

/// Largest `events_per_frame`: a frame holds `events_per_frame + 1` events, counted in a `u32`.
pub const MAX_EVENTS_PER_FRAME: u32 = u32::MAX - 1;

/// How a DVS histogram is normalised to `0..=1`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalization {
    /// jAER `DvsSubsamplerToFrame.normalizeFrame` (Nov 2016 on, the code PRED18 ran): sigma is
    /// the standard deviation of the non-zero bin counts (floor 0.1/255); a zero bin becomes
    /// exactly 127/255, any other `clip((count + 3 sigma) / (6 sigma), 0, 1)`.
    #[default]
    SigmaNonzero,
    /// The Feb..Oct 2016 variant: `p = clip(0.5 + count / (2 color_scale), 0, 1)` for every
    /// bin, sigma the standard deviation of `p` over all bins (floor 0.1/255), then
    /// `clip((p - 127/255 + 3 sigma) / (6 sigma), 0, 1)`. (jAER did not clip this last step;
    /// we do, so every value stays in `0..=1`.)
    LinearAllBins,
}

/// When a DVS frame is complete.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameMode {
    /// A frame every `events_per_frame` events: as jAER, the frame is complete when the count
    /// *exceeds* `events_per_frame`, so it holds `events_per_frame + 1` events.
    #[default]
    Events,
    /// A frame every `frame_period_ms` of sensor time, cut by event timestamps.
    Time,
}

/// Parameters of the accumulator stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccumulatorParams {
    /// Events per DVS frame in [`FrameMode::Events`] (a frame holds this many plus one), in
    /// events; `1..=u32::MAX - 1`. Default 5000 (the paper).
    pub events_per_frame: u32,
    /// Side of the square CNN input in pixels: 36, 54 or 72. Default 36 (the paper).
    pub side: u16,
    /// Clip limit of a signed bin count, in events (jAER `dvsColorScale`); at least 1.
    /// Default 200.
    pub color_scale: u32,
    /// Normalisation of the DVS histogram. Default [`Normalization::SigmaNonzero`].
    pub normalization: Normalization,
    /// When a DVS frame is complete. Default [`FrameMode::Events`].
    pub mode: FrameMode,
    /// Frame period in ms of sensor time in [`FrameMode::Time`]; at least 0.001 (1 µs), rounded
    /// to whole µs. Default 33.0.
    pub frame_period_ms: f64,
    /// Run the background-activity filter before accumulating. Default true.
    pub filter_enabled: bool,
    /// Correlation time of the background-activity filter in ms; at least 0.001 (1 µs), rounded
    /// to whole µs. Default 10.0 (the paper; jAER's own default is 30 ms).
    pub filter_dt_ms: f64,
    /// Right shift of x and y (in bits) before the filter's timestamp map; `0..=4` as jAER.
    /// Default 0.
    pub filter_subsample_shift: u8,
    /// Let an event through when its own filter cell has never been stamped since the last
    /// reset (jAER `letFirstEventThrough`; in the jAER code of March 2017 this applies to the
    /// first event of *each* cell, as its tooltip says: "if false, first event from each pixel
    /// is blocked"). Default true, jAER's default.
    pub filter_let_first_event_through: bool,
    /// Rate limit in ms of sensor time: a DVS frame whose last event is less than this after
    /// the last event of the previous *emitted* frame is dropped (counted, not emitted);
    /// finite and at least 0. Default 0.0 (no limit).
    pub min_frame_interval_ms: f64,
    /// Turn DVS events into CNN inputs (histograms). Default true; false with `aps_enabled`
    /// makes a conventional camera of the DAVIS: only its APS frames reach the CNN (the event
    /// rate is still measured for `aps_min_event_rate_hz`).
    pub dvs_enabled: bool,
    /// Turn APS frames into CNN inputs too. Default true.
    pub aps_enabled: bool,
    /// Drop APS frames while the DVS event rate is below this, in events per second of sensor
    /// time (the paper's power saving: when nothing moves there is nothing to compute);
    /// finite and at least 0. Default 0.0 (never drop).
    pub aps_min_event_rate_hz: f64,
    /// Window over which that DVS event rate is measured, in ms of sensor time; at least 0.001.
    /// Default 100.0.
    pub aps_rate_window_ms: f64,
}

impl Default for AccumulatorParams {
    fn default() -> Self {
        Self {
            events_per_frame: 5000,
            side: 36,
            color_scale: 200,
            normalization: Normalization::SigmaNonzero,
            mode: FrameMode::Events,
            frame_period_ms: 33.0,
            filter_enabled: true,
            filter_dt_ms: 10.0,
            filter_subsample_shift: 0,
            filter_let_first_event_through: true,
            min_frame_interval_ms: 0.0,
            dvs_enabled: true,
            aps_enabled: true,
            aps_min_event_rate_hz: 0.0,
            aps_rate_window_ms: 100.0,
        }
    }
}

/// `ms` in whole µs, rounded to nearest; only for values [`AccumulatorParams::validate`] accepted.
pub(crate) fn ms_to_us(ms: f64) -> i64 {
    (ms * 1000.0).round() as i64
}

impl AccumulatorParams {
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        ParamError::check(
            "events_per_frame",
            f64::from(self.events_per_frame),
            Bounds::closed(1.0, f64::from(MAX_EVENTS_PER_FRAME)),
        )?;
        ParamError::check_one_of("side", self.side, &ALLOWED_SIDES)?;
        let time = Bounds::closed(MIN_TIME_MS, MAX_TIME_MS);
        let checks = [
            (
                "color_scale",
                f64::from(self.color_scale),
                Bounds::closed(1.0, f64::from(MAX_COLOR_SCALE)),
            ),
            ("frame_period_ms", self.frame_period_ms, time),
            ("filter_dt_ms", self.filter_dt_ms, time),
            (
                "filter_subsample_shift",
                f64::from(self.filter_subsample_shift),
                Bounds::closed(0.0, f64::from(MAX_SUBSAMPLE_SHIFT)),
            ),
            (
                "min_frame_interval_ms",
                self.min_frame_interval_ms,
                Bounds::closed(0.0, MAX_TIME_MS),
            ),
            (
                "aps_min_event_rate_hz",
                self.aps_min_event_rate_hz,
                Bounds::at_least(0.0),
            ),
            ("aps_rate_window_ms", self.aps_rate_window_ms, time),
        ];
        for (parameter, value, bounds) in checks {
            ParamError::check(parameter, value, bounds)?;
        }
        Ok(())
    }

    /// `frame_period_ms` in whole µs.
    pub fn frame_period_us(&self) -> i64 {
        ms_to_us(self.frame_period_ms)
    }

    /// `filter_dt_ms` in whole µs.
    pub fn filter_dt_us(&self) -> i64 {
        ms_to_us(self.filter_dt_ms)
    }

    /// `min_frame_interval_ms` in whole µs.
    pub fn min_frame_interval_us(&self) -> i64 {
        ms_to_us(self.min_frame_interval_ms)
    }
}

impl StageParams for AccumulatorParams {
    fn validate(&self) -> Result<(), ParamError> {
        AccumulatorParams::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_ones_and_valid() {
        let p = AccumulatorParams::default();
        assert_eq!(p.events_per_frame, 5000);
        assert_eq!(p.side, 36);
        assert_eq!(p.color_scale, 200);
        assert_eq!(p.normalization, Normalization::SigmaNonzero);
        assert_eq!(p.mode, FrameMode::Events);
        assert_eq!(p.frame_period_ms, 33.0);
        assert!(p.filter_enabled);
        assert_eq!(p.filter_dt_ms, 10.0);
        assert_eq!(p.filter_subsample_shift, 0);
        assert!(p.filter_let_first_event_through);
        assert_eq!(p.min_frame_interval_ms, 0.0);
        p.validate().unwrap();
        assert_eq!(p.filter_dt_us(), 10_000);
        assert_eq!(p.frame_period_us(), 33_000);
        assert_eq!(p.min_frame_interval_us(), 0);
    }

    #[test]
    fn every_allowed_side_validates() {
        for side in ALLOWED_SIDES {
            let p = AccumulatorParams {
                side,
                ..Default::default()
            };
            p.validate().unwrap_or_else(|e| panic!("side {side}: {e}"));
        }
    }

    #[test]
    fn each_bad_parameter_is_named_with_its_value_and_what_is_allowed() {
        type Set = fn(&mut AccumulatorParams);
        let table: [(&str, Set, &str); 16] = [
            (
                "events_per_frame",
                |p| p.events_per_frame = 0,
                "events_per_frame = 0 is not a number in [1, 4294967294]",
            ),
            (
                "events_per_frame",
                |p| p.events_per_frame = u32::MAX,
                "events_per_frame = 4294967295 is not a number in [1, 4294967294]",
            ),
            (
                "side",
                |p| p.side = 35,
                "side = 35 is not one of 36, 54, 72",
            ),
            (
                "color_scale",
                |p| p.color_scale = 0,
                "color_scale = 0 is not a number in [1, 2147483647]",
            ),
            (
                "color_scale",
                |p| p.color_scale = u32::MAX,
                "color_scale = 4294967295 is not a number in [1, 2147483647]",
            ),
            (
                "frame_period_ms",
                |p| p.frame_period_ms = 0.0,
                "frame_period_ms = 0 is not a number in [0.001, 86400000]",
            ),
            (
                "frame_period_ms",
                |p| p.frame_period_ms = f64::NAN,
                "frame_period_ms = NaN is not a number in [0.001, 86400000]",
            ),
            (
                "filter_dt_ms",
                |p| p.filter_dt_ms = 0.0001,
                "filter_dt_ms = 0.0001 is not a number in [0.001, 86400000]",
            ),
            (
                "filter_dt_ms",
                |p| p.filter_dt_ms = f64::INFINITY,
                "filter_dt_ms = inf is not a number in [0.001, 86400000]",
            ),
            (
                "filter_subsample_shift",
                |p| p.filter_subsample_shift = 5,
                "filter_subsample_shift = 5 is not a number in [0, 4]",
            ),
            (
                "min_frame_interval_ms",
                |p| p.min_frame_interval_ms = -0.5,
                "min_frame_interval_ms = -0.5 is not a number in [0, 86400000]",
            ),
            (
                "min_frame_interval_ms",
                |p| p.min_frame_interval_ms = f64::NAN,
                "min_frame_interval_ms = NaN is not a number in [0, 86400000]",
            ),
            (
                "aps_min_event_rate_hz",
                |p| p.aps_min_event_rate_hz = -1.0,
                "aps_min_event_rate_hz = -1 is not a number in [0, finite)",
            ),
            (
                "aps_min_event_rate_hz",
                |p| p.aps_min_event_rate_hz = f64::INFINITY,
                "aps_min_event_rate_hz = inf is not a number in [0, finite)",
            ),
            (
                "aps_rate_window_ms",
                |p| p.aps_rate_window_ms = 0.0,
                "aps_rate_window_ms = 0 is not a number in [0.001, 86400000]",
            ),
            (
                "aps_rate_window_ms",
                |p| p.aps_rate_window_ms = 1e9,
                "aps_rate_window_ms = 1000000000 is not a number in [0.001, 86400000]",
            ),
        ];
        for (parameter, set, text) in table {
            let mut p = AccumulatorParams::default();
            set(&mut p);
            let e = p.validate().expect_err(text);
            assert_eq!((e.parameter(), e.to_string().as_str()), (parameter, text));
        }
    }

    #[test]
    fn serde_uses_snake_case_defaults_missing_fields_and_rejects_unknown_fields() {
        let p: AccumulatorParams = toml::from_str(
            "side = 54\nnormalization = \"linear_all_bins\"\nmode = \"time\"\n\
             filter_dt_ms = 2.5\n",
        )
        .expect("valid toml");
        assert_eq!(
            p,
            AccumulatorParams {
                side: 54,
                normalization: Normalization::LinearAllBins,
                mode: FrameMode::Time,
                filter_dt_ms: 2.5,
                ..Default::default()
            }
        );
        let empty: AccumulatorParams = toml::from_str("").expect("empty is all defaults");
        assert_eq!(empty, AccumulatorParams::default());
        assert!(toml::from_str::<AccumulatorParams>("sides = 36").is_err());
        assert!(toml::from_str::<AccumulatorParams>("mode = \"Events\"").is_err());
        let text = toml::to_string(&p).expect("serialises");
        assert!(
            text.contains("normalization = \"linear_all_bins\""),
            "{text}"
        );
        assert!(text.contains("mode = \"time\""), "{text}");
        assert_eq!(toml::from_str::<AccumulatorParams>(&text), Ok(p));
    }
}
