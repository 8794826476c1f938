//! The extractor's parameters and their validation.

use predator_runtime::{Bounds, ParamError, StageParams};
use serde::{Deserialize, Serialize};

/// Smallest `r` and `kappa`: below it the analog values leave any useful scale (and `kappa`
/// could push the distance past `f32`).
pub const MIN_SCALE: f64 = 1e-6;

/// Largest `r` and `kappa`.
pub const MAX_SCALE: f64 = 1e6;

/// Largest time parameter in ms (one day), as the other stages.
pub const MAX_TIME_MS: f64 = 86_400_000.0;

/// Smallest `filter_reset_gap_ms`: one microsecond, the sensor's timestamp tick.
pub const MIN_GAP_MS: f64 = 0.001;

/// Smallest quantisation step, in degrees for the angle and metres for the distance (so that
/// `value / step` stays far from `f64` overflow).
pub const MIN_STEP: f64 = 1e-6;

/// Largest `angle_step_deg`: the whole `0..=180` range in one step.
pub const MAX_ANGLE_STEP_DEG: f64 = 180.0;

/// Largest `distance_step_m`.
pub const MAX_DISTANCE_STEP_M: f64 = 1e6;

/// Parameters of the position extractor stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExtractorParams {
    /// The paper's `r`, divisor of the "no prey" output in `dY = mean(C:*) - o(N) / r`
    /// (dimensionless); `1e-6..=1e6`. Default 3.0: `o(N) / 3` has the scale of a mean of three
    /// outputs, so `dY = (sum(C:*) - o(N)) / 3` weighs the centre classes together against N
    /// one for one.
    pub r: f64,
    /// The paper's `kappa`, in 1/m: `|p| = (s(S) + s(M)/2 + s(XL)/3) / kappa`, with `s` the
    /// mean of one size over L, C, R; `1e-6..=1e6`. Default 0.1, which puts a certain small prey
    /// (one S output at 1, so `s(S) = 1/3`) at 3.33 m, a certain medium one at 1.67 m and a
    /// certain extra-large one at 1.11 m: the paper's `1/size` shape scaled to the few metres
    /// of the arena, where the small class is the prey far away.
    pub kappa: f64,
    /// Read the distance from the size outputs alone: `|p|` divided by their share,
    /// `(s(S) + s(M)/2 + s(XL)/3) / (kappa * (s(S) + s(M) + s(XL)) * 3)`, so the probability the
    /// CNN gives "no prey" does not pull the prey nearer. The paper's `|p|` shrinks with o(N): a
    /// CNN that says C:XL 0.6 and N 0.4 puts the prey at 0.67 m, nearer than any certain class,
    /// and a controller stops there for a goal it has not reached. Equal to `|p|` when o(N) = 0
    /// and the outputs sum to 1. Default false (the paper's `|p|`).
    pub distance_given_prey: bool,
    /// Step of the leaky decision states (jAER `VisualiseSteeringConvNet`), dimensionless, in
    /// `(0, 1]`; 1 turns the filter off (every state is 0 or 1 after one output, so the filtered
    /// decision is the argmax). Default 0.5. Any step above 0.5 is no filtering either (after an
    /// update the argmax's state is at least the step, every other state at most `1 - step`);
    /// that includes the 0.585 of a saved jAER setting. At 0.5 a winner whose state is full (1,
    /// as after any output that it won) gives way only to two outputs of another class in a row
    /// (the tie after the first keeps it): a one-output debounce, the least filtering there is.
    pub leaky_step: f64,
    /// Refuse a final decision that goes from centre to "no prey" or back: the prey leaves and
    /// enters the field of view through a side. Default true.
    pub constrain_center_none: bool,
    /// Refuse a final decision that jumps from left to right or back without the centre.
    /// Default true.
    pub constrain_left_right: bool,
    /// After "no prey", accept only the side (L or R) that was the final decision just before
    /// it: the prey comes back where it left. Default true.
    pub constrain_resume_side: bool,
    /// Refuse a size jump between small and extra large without medium (the paper's addition);
    /// the side still changes. Default true.
    pub constrain_small_xl: bool,
    /// Accept a final decision that the constraints have refused for this long in a row, in
    /// ms of sensor time: they ride out a glitch of the CNN, but must not deny for ever what it
    /// keeps saying (a prey that left through the centre would otherwise stay "centre" while
    /// the CNN says "none"); `0..=86_400_000`, 0 = never (the original's behaviour).
    /// Default 1000.0.
    pub constraint_timeout_ms: f64,
    /// Time constant of the first-order low-pass filter on the angle, in ms of sensor time;
    /// `0..=86_400_000`, 0 = off. Default 100.0: a few CNN outputs at the tens of outputs per
    /// second of 5k-event frames, for at most about a tenth of a second of lag in the steering.
    pub angle_tau_ms: f64,
    /// Time constant of the low-pass filter on the distance, in ms of sensor time;
    /// `0..=86_400_000`, 0 = off. Default 100.0 (as the angle).
    pub distance_tau_ms: f64,
    /// A gap between two filter updates longer than this, in ms of sensor time, re-initialises
    /// both low-pass filters with the new sample (an old state says nothing about a prey seen
    /// again after a long absence); `0.001..=86_400_000`, rounded to whole µs. Default 1000.0.
    pub filter_reset_gap_ms: f64,
    /// Quantise the published angle and distance (`angle_step_deg`, `distance_step_m`).
    /// Default false.
    pub quantize: bool,
    /// Angle quantisation step in degrees, on a grid through 90 (straight ahead stays
    /// representable), clamped to `0..=180`; `1e-6..=180`. Default 20.0.
    pub angle_step_deg: f64,
    /// Distance quantisation step in metres, on a grid through 0; `1e-6..=1e6`. Default 1.0.
    pub distance_step_m: f64,
    /// Publish only when the final side, the final size, the published angle or the published
    /// distance (or whether there is one) changed, and at least every `keepalive_ms`.
    /// Default false (publish every output).
    pub publish_on_change_only: bool,
    /// With `publish_on_change_only`, publish at least this often, in ms of host time, even
    /// when nothing changed: the controller takes silence for dead perception;
    /// `0..=86_400_000`, rounded to whole ns, 0 = every output. Default 50.0.
    pub keepalive_ms: f64,
}

impl Default for ExtractorParams {
    fn default() -> Self {
        Self {
            r: 3.0,
            kappa: 0.1,
            distance_given_prey: false,
            leaky_step: 0.5,
            constrain_center_none: true,
            constrain_left_right: true,
            constrain_resume_side: true,
            constrain_small_xl: true,
            constraint_timeout_ms: 1000.0,
            angle_tau_ms: 100.0,
            distance_tau_ms: 100.0,
            filter_reset_gap_ms: 1000.0,
            quantize: false,
            angle_step_deg: 20.0,
            distance_step_m: 1.0,
            publish_on_change_only: false,
            keepalive_ms: 50.0,
        }
    }
}

impl ExtractorParams {
    /// The defaults with the leaky filter, every constraint and both low-pass filters off: each
    /// CNN output read on its own.
    pub fn unfiltered() -> Self {
        Self {
            leaky_step: 1.0,
            constrain_center_none: false,
            constrain_left_right: false,
            constrain_resume_side: false,
            constrain_small_xl: false,
            angle_tau_ms: 0.0,
            distance_tau_ms: 0.0,
            ..Self::default()
        }
    }
    /// Checks every parameter; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        let scale = Bounds::closed(MIN_SCALE, MAX_SCALE);
        let time = Bounds::closed(0.0, MAX_TIME_MS);
        let checks = [
            ("r", self.r, scale),
            ("kappa", self.kappa, scale),
            ("leaky_step", self.leaky_step, Bounds::positive(1.0)),
            ("angle_tau_ms", self.angle_tau_ms, time),
            ("distance_tau_ms", self.distance_tau_ms, time),
            (
                "filter_reset_gap_ms",
                self.filter_reset_gap_ms,
                Bounds::closed(MIN_GAP_MS, MAX_TIME_MS),
            ),
            (
                "angle_step_deg",
                self.angle_step_deg,
                Bounds::closed(MIN_STEP, MAX_ANGLE_STEP_DEG),
            ),
            (
                "distance_step_m",
                self.distance_step_m,
                Bounds::closed(MIN_STEP, MAX_DISTANCE_STEP_M),
            ),
            ("keepalive_ms", self.keepalive_ms, time),
            ("constraint_timeout_ms", self.constraint_timeout_ms, time),
        ];
        for (parameter, value, bounds) in checks {
            ParamError::check(parameter, value, bounds)?;
        }
        Ok(())
    }

    /// `angle_tau_ms` in µs (not rounded: it only scales an exponent).
    pub fn angle_tau_us(&self) -> f64 {
        self.angle_tau_ms * 1000.0
    }

    /// `distance_tau_ms` in µs (not rounded).
    pub fn distance_tau_us(&self) -> f64 {
        self.distance_tau_ms * 1000.0
    }

    /// `filter_reset_gap_ms` in whole µs, rounded to nearest; only for validated values.
    pub fn filter_reset_gap_us(&self) -> i64 {
        (self.filter_reset_gap_ms * 1000.0).round() as i64
    }

    /// `constraint_timeout_ms` in whole µs (`None` for 0: never); only for validated values.
    pub fn constraint_timeout_us(&self) -> Option<i64> {
        (self.constraint_timeout_ms > 0.0)
            .then(|| (self.constraint_timeout_ms * 1e3).round() as i64)
    }

    /// `keepalive_ms` in whole ns, rounded to nearest; only for validated values.
    pub fn keepalive_ns(&self) -> u64 {
        (self.keepalive_ms * 1e6).round() as u64
    }
}

impl StageParams for ExtractorParams {
    fn validate(&self) -> Result<(), ParamError> {
        ExtractorParams::validate(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_ones_and_valid() {
        let p = ExtractorParams::default();
        assert_eq!(p.r, 3.0);
        assert_eq!(p.kappa, 0.1);
        assert!(!p.distance_given_prey);
        assert_eq!(p.leaky_step, 0.5);
        assert!(p.constrain_center_none);
        assert!(p.constrain_left_right);
        assert!(p.constrain_resume_side);
        assert!(p.constrain_small_xl);
        assert_eq!(p.angle_tau_ms, 100.0);
        assert_eq!(p.distance_tau_ms, 100.0);
        assert_eq!(p.filter_reset_gap_ms, 1000.0);
        assert!(!p.quantize);
        assert_eq!(p.angle_step_deg, 20.0);
        assert_eq!(p.distance_step_m, 1.0);
        assert!(!p.publish_on_change_only);
        assert_eq!(p.keepalive_ms, 50.0);
        p.validate().unwrap();
        assert_eq!(p.angle_tau_us(), 100_000.0);
        assert_eq!(p.distance_tau_us(), 100_000.0);
        assert_eq!(p.filter_reset_gap_us(), 1_000_000);
        assert_eq!(p.keepalive_ns(), 50_000_000);
    }

    #[test]
    fn each_bad_parameter_is_named_with_its_value_and_range() {
        let d = ExtractorParams::default;
        type Set = fn(&mut ExtractorParams, f64);
        let table: [(&str, Set, &[f64], &str); 9] = [
            (
                "r",
                |p, v| p.r = v,
                &[f64::NAN, f64::INFINITY, -1.0, 0.0, 2e6],
                "[0.000001, 1000000]",
            ),
            (
                "kappa",
                |p, v| p.kappa = v,
                &[f64::NAN, -1.0, 0.0, 2e6],
                "[0.000001, 1000000]",
            ),
            (
                "leaky_step",
                |p, v| p.leaky_step = v,
                &[0.0, -0.1, 1.0001, f64::NAN],
                "(0, 1]",
            ),
            (
                "angle_tau_ms",
                |p, v| p.angle_tau_ms = v,
                &[-0.001, f64::NAN, f64::INFINITY, 1e9],
                "[0, 86400000]",
            ),
            (
                "distance_tau_ms",
                |p, v| p.distance_tau_ms = v,
                &[-0.001, f64::NAN, 1e9],
                "[0, 86400000]",
            ),
            (
                "filter_reset_gap_ms",
                |p, v| p.filter_reset_gap_ms = v,
                &[0.0, -1.0, f64::NAN, 1e9],
                "[0.001, 86400000]",
            ),
            (
                "angle_step_deg",
                |p, v| p.angle_step_deg = v,
                &[0.0, 180.5, f64::NAN],
                "[0.000001, 180]",
            ),
            (
                "distance_step_m",
                |p, v| p.distance_step_m = v,
                &[0.0, 1e-9, 2e6, f64::NAN],
                "[0.000001, 1000000]",
            ),
            (
                "keepalive_ms",
                |p, v| p.keepalive_ms = v,
                &[-1.0, f64::NAN, 1e9],
                "[0, 86400000]",
            ),
        ];
        for (parameter, set, bad_values, range) in table {
            for &bad in bad_values {
                let mut p = d();
                set(&mut p, bad);
                let e = p.validate().expect_err(parameter);
                assert_eq!(e.parameter(), parameter, "{bad}: {e}");
                let text = e.to_string();
                assert!(text.starts_with(&format!("{parameter} = {bad} ")), "{text}");
                assert!(text.ends_with(range), "{text}");
            }
        }
    }

    #[test]
    fn the_bounds_themselves_are_accepted() {
        let d = ExtractorParams::default;
        for p in [
            ExtractorParams {
                leaky_step: 1.0,
                ..d()
            },
            ExtractorParams {
                r: 1e-6,
                kappa: 1e6,
                ..d()
            },
            ExtractorParams {
                angle_tau_ms: 0.0,
                distance_tau_ms: 0.0,
                keepalive_ms: 0.0,
                ..d()
            },
            ExtractorParams {
                filter_reset_gap_ms: 0.001,
                ..d()
            },
            ExtractorParams {
                angle_step_deg: 180.0,
                distance_step_m: 1e-6,
                ..d()
            },
        ] {
            p.validate().unwrap_or_else(|e| panic!("{p:?}: {e}"));
        }
    }

    #[test]
    fn serde_defaults_missing_fields_and_rejects_unknown_fields() {
        let p: ExtractorParams =
            toml::from_str("kappa = 0.2\nconstrain_small_xl = false\nquantize = true\n")
                .expect("valid toml");
        assert_eq!(
            p,
            ExtractorParams {
                kappa: 0.2,
                constrain_small_xl: false,
                quantize: true,
                ..Default::default()
            }
        );
        let empty: ExtractorParams = toml::from_str("").expect("empty is all defaults");
        assert_eq!(empty, ExtractorParams::default());
        assert!(toml::from_str::<ExtractorParams>("kapa = 0.1").is_err());
        let text = toml::to_string(&p).expect("serialises");
        assert_eq!(toml::from_str::<ExtractorParams>(&text), Ok(p));
    }
}
