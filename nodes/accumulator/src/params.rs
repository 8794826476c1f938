//! The accumulator's parameters and their validation.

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
            aps_enabled: true,
            aps_min_event_rate_hz: 0.0,
            aps_rate_window_ms: 100.0,
        }
    }
}

/// A parameter out of its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// `events_per_frame` out of `min..=max`.
    #[error("events_per_frame = {value} is out of range {min}..={max}")]
    EventsPerFrame {
        /// The value given.
        value: u32,
        /// Smallest allowed value.
        min: u32,
        /// Largest allowed value.
        max: u32,
    },
    /// `side` not one of `allowed`.
    #[error("side = {value} is not one of {allowed:?}")]
    Side {
        /// The value given.
        value: u16,
        /// The allowed values.
        allowed: &'static [u16],
    },
    /// `color_scale` out of `min..=max`.
    #[error("color_scale = {value} is out of range {min}..={max}")]
    ColorScale {
        /// The value given.
        value: u32,
        /// Smallest allowed value.
        min: u32,
        /// Largest allowed value.
        max: u32,
    },
    /// `frame_period_ms` not finite or out of `min_ms..=max_ms`.
    #[error("frame_period_ms = {value_ms} is not a number in {min_ms}..={max_ms}")]
    FramePeriod {
        /// The value given, in ms.
        value_ms: f64,
        /// Smallest allowed value, in ms.
        min_ms: f64,
        /// Largest allowed value, in ms.
        max_ms: f64,
    },
    /// `filter_dt_ms` not finite or out of `min_ms..=max_ms`.
    #[error("filter_dt_ms = {value_ms} is not a number in {min_ms}..={max_ms}")]
    FilterDt {
        /// The value given, in ms.
        value_ms: f64,
        /// Smallest allowed value, in ms.
        min_ms: f64,
        /// Largest allowed value, in ms.
        max_ms: f64,
    },
    /// `filter_subsample_shift` above `max`.
    #[error("filter_subsample_shift = {value} is out of range 0..={max}")]
    FilterSubsampleShift {
        /// The value given, in bits.
        value: u8,
        /// Largest allowed value, in bits.
        max: u8,
    },
    /// `min_frame_interval_ms` not finite or out of `min_ms..=max_ms`.
    #[error("min_frame_interval_ms = {value_ms} is not a number in {min_ms}..={max_ms}")]
    MinFrameInterval {
        /// The value given, in ms.
        value_ms: f64,
        /// Smallest allowed value, in ms.
        min_ms: f64,
        /// Largest allowed value, in ms.
        max_ms: f64,
    },
    /// `aps_min_event_rate_hz` not finite or negative.
    #[error("aps_min_event_rate_hz = {value_hz} must be a finite number of events per second, at least 0")]
    ApsMinEventRate {
        /// The value given, in Hz.
        value_hz: f64,
    },
    /// `aps_rate_window_ms` not finite or out of `min_ms..=max_ms`.
    #[error("aps_rate_window_ms = {value_ms} is not a number in {min_ms}..={max_ms}")]
    ApsRateWindow {
        /// The value given, in ms.
        value_ms: f64,
        /// Smallest allowed value, in ms.
        min_ms: f64,
        /// Largest allowed value, in ms.
        max_ms: f64,
    },
    /// The sensor size given to the accumulator has a zero side.
    #[error("sensor size {width}x{height}: both must be at least 1")]
    SensorSize {
        /// Sensor width in pixels.
        width: u16,
        /// Sensor height in pixels.
        height: u16,
    },
}

impl ParamsError {
    /// The name of the parameter at fault, as it is spelled in a configuration file
    /// (`"sensor_size"` for [`ParamsError::SensorSize`]).
    pub fn parameter(&self) -> &'static str {
        match self {
            Self::EventsPerFrame { .. } => "events_per_frame",
            Self::Side { .. } => "side",
            Self::ColorScale { .. } => "color_scale",
            Self::FramePeriod { .. } => "frame_period_ms",
            Self::FilterDt { .. } => "filter_dt_ms",
            Self::FilterSubsampleShift { .. } => "filter_subsample_shift",
            Self::MinFrameInterval { .. } => "min_frame_interval_ms",
            Self::ApsMinEventRate { .. } => "aps_min_event_rate_hz",
            Self::ApsRateWindow { .. } => "aps_rate_window_ms",
            Self::SensorSize { .. } => "sensor_size",
        }
    }
}

/// `ms` in whole µs, rounded to nearest; only for values [`AccumulatorParams::validate`] accepted.
pub(crate) fn ms_to_us(ms: f64) -> i64 {
    (ms * 1000.0).round() as i64
}

fn time_in_range(value: f64, min: f64) -> bool {
    // `contains` is false for NaN.
    (min..=MAX_TIME_MS).contains(&value)
}

impl AccumulatorParams {
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if !(1..=MAX_EVENTS_PER_FRAME).contains(&self.events_per_frame) {
            return Err(ParamsError::EventsPerFrame {
                value: self.events_per_frame,
                min: 1,
                max: MAX_EVENTS_PER_FRAME,
            });
        }
        if !ALLOWED_SIDES.contains(&self.side) {
            return Err(ParamsError::Side {
                value: self.side,
                allowed: &ALLOWED_SIDES,
            });
        }
        if !(1..=MAX_COLOR_SCALE).contains(&self.color_scale) {
            return Err(ParamsError::ColorScale {
                value: self.color_scale,
                min: 1,
                max: MAX_COLOR_SCALE,
            });
        }
        if !time_in_range(self.frame_period_ms, MIN_TIME_MS) {
            return Err(ParamsError::FramePeriod {
                value_ms: self.frame_period_ms,
                min_ms: MIN_TIME_MS,
                max_ms: MAX_TIME_MS,
            });
        }
        if !time_in_range(self.filter_dt_ms, MIN_TIME_MS) {
            return Err(ParamsError::FilterDt {
                value_ms: self.filter_dt_ms,
                min_ms: MIN_TIME_MS,
                max_ms: MAX_TIME_MS,
            });
        }
        if self.filter_subsample_shift > MAX_SUBSAMPLE_SHIFT {
            return Err(ParamsError::FilterSubsampleShift {
                value: self.filter_subsample_shift,
                max: MAX_SUBSAMPLE_SHIFT,
            });
        }
        if !time_in_range(self.min_frame_interval_ms, 0.0) {
            return Err(ParamsError::MinFrameInterval {
                value_ms: self.min_frame_interval_ms,
                min_ms: 0.0,
                max_ms: MAX_TIME_MS,
            });
        }
        if !(self.aps_min_event_rate_hz.is_finite() && self.aps_min_event_rate_hz >= 0.0) {
            return Err(ParamsError::ApsMinEventRate {
                value_hz: self.aps_min_event_rate_hz,
            });
        }
        if !time_in_range(self.aps_rate_window_ms, MIN_TIME_MS) {
            return Err(ParamsError::ApsRateWindow {
                value_ms: self.aps_rate_window_ms,
                min_ms: MIN_TIME_MS,
                max_ms: MAX_TIME_MS,
            });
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
        assert_eq!(p.validate(), Ok(()));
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
            assert_eq!(p.validate(), Ok(()), "side {side}");
        }
    }

    fn err(p: AccumulatorParams) -> ParamsError {
        p.validate().expect_err("must be rejected")
    }

    #[test]
    fn each_bad_parameter_has_its_own_error() {
        let d = AccumulatorParams::default;
        let e = err(AccumulatorParams {
            events_per_frame: 0,
            ..d()
        });
        assert_eq!(
            e,
            ParamsError::EventsPerFrame {
                value: 0,
                min: 1,
                max: u32::MAX - 1
            }
        );
        assert_eq!(e.parameter(), "events_per_frame");
        assert!(matches!(
            err(AccumulatorParams {
                events_per_frame: u32::MAX,
                ..d()
            }),
            ParamsError::EventsPerFrame { .. }
        ));
        let e = err(AccumulatorParams { side: 35, ..d() });
        assert_eq!(
            e,
            ParamsError::Side {
                value: 35,
                allowed: &[36, 54, 72]
            }
        );
        assert_eq!(e.parameter(), "side");
        assert!(e.to_string().contains("side = 35"), "{e}");
        assert_eq!(
            err(AccumulatorParams {
                color_scale: 0,
                ..d()
            })
            .parameter(),
            "color_scale"
        );
        assert_eq!(
            err(AccumulatorParams {
                color_scale: u32::MAX,
                ..d()
            })
            .parameter(),
            "color_scale"
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 0.0001] {
            let e = err(AccumulatorParams {
                frame_period_ms: bad,
                ..d()
            });
            assert!(matches!(e, ParamsError::FramePeriod { .. }), "{bad}: {e}");
            let e = err(AccumulatorParams {
                filter_dt_ms: bad,
                ..d()
            });
            assert!(matches!(e, ParamsError::FilterDt { .. }), "{bad}: {e}");
            assert_eq!(e.parameter(), "filter_dt_ms");
        }
        for bad in [-0.5, f64::NAN, f64::INFINITY] {
            let e = err(AccumulatorParams {
                min_frame_interval_ms: bad,
                ..d()
            });
            assert!(matches!(e, ParamsError::MinFrameInterval { .. }), "{bad}");
        }
        let e = err(AccumulatorParams {
            filter_subsample_shift: 5,
            ..d()
        });
        assert_eq!(e, ParamsError::FilterSubsampleShift { value: 5, max: 4 });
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
