//! The oracle stage: perfect perception. It turns the ground truth on `truth/labels` into the
//! CNN outputs the truth implies (the class, with probability 1), so the extractor and the
//! controller can run, and be scored, before (or instead of) a trained network: the
//! controller's upper bound.
//!
//! [`truth`] holds the rule from a labelled target to one of the ten classes (L/C/R by the third
//! of the image that holds the box centre, S/M/XL by box-width thresholds), shared by the oracle,
//! `predator frames` and the dataset tools, so every tool labels the same way.
//!
//! ```
//! use predator_messages::{GroundTruth, CNN_OUTPUT_NONE};
//! use predator_oracle::{Oracle, OracleParams};
//!
//! let mut oracle = Oracle::new(&OracleParams::default()).unwrap();
//! let mut seen = GroundTruth { has_target: 1, x_px: 200.0, y_px: 90.0, ..Default::default() };
//! seen.width_px = 120.0;
//! let out = oracle.push(&seen)?.expect("the first truth always passes");
//! assert_eq!(out.probabilities[8], 1.0); // R:XL: right third, wide box
//! let mut none = GroundTruth::default();
//! none.stamp.origin_t_us = 20_000; // 20 ms later: past the 200 Hz rate limit
//! let out = oracle.push(&none)?.expect("due");
//! assert_eq!(out.probabilities[CNN_OUTPUT_NONE], 1.0);
//! # Ok::<(), predator_oracle::TruthError>(())
//! ```
#![warn(missing_docs)]

pub mod node;
pub mod truth;

use predator_messages::{CnnOutput, GroundTruth, Stamp, CNN_OUTPUTS};
use predator_runtime::{Bounds, ParamError, Relation, StageParams};
use serde::{Deserialize, Serialize};

use truth::{class_of, size_of_distance, SizeThresholds};

/// Parameters of the oracle stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OracleParams {
    /// Width of the camera image in pixels (the thirds that make L, C and R); `1..=4096`.
    /// Default 240 (DAVIS240).
    pub sensor_width_px: u16,
    /// When the truth has the prey's distance (the simulator's does), its size class comes
    /// from it: XL within `xl_within_m` of the camera, S beyond `small_beyond_m`, else M. A
    /// box's width depends on which way the prey faces (0.61 m from behind, 0.95 m across the
    /// diagonal), its distance does not. Default true; false, or a truth without a distance (a
    /// label file), uses the box width.
    pub size_by_distance: bool,
    /// XL within this distance from the camera, in m; `0.1..=100`. Default 0.9: 1.2 m centre
    /// to centre from a predator whose camera sits 0.3 m ahead of its centre, where the world
    /// counts a capture, and where the controller stops (a centred XL's distance, 1.11 m, is
    /// inside its 1.2 m goal).
    pub xl_within_m: f64,
    /// S beyond this distance from the camera, in m; above `xl_within_m`. Default 2.4.
    pub small_beyond_m: f64,
    /// A box narrower than this, in pixels, is small (S: far); `1..=4096`. Default 40: a Summit
    /// XL (0.61 to 0.73 m wide as seen) about 2.4 m away on the DAVIS240's 81 degree lens.
    pub small_below_px: f64,
    /// A box wider than this, in pixels, is extra large (XL: close); above `small_below_px`.
    /// Default 110: the prey (about 0.7 m across as seen) about 0.9 m from the camera, so
    /// 1.2 m centre to centre from the predator whose camera sits 0.3 m ahead of its centre:
    /// XL is where the world counts a capture, and where the controller (which stops at a
    /// centred XL, its distance 1.11 m being inside its 1.2 m goal) should stop.
    pub xl_above_px: f64,
    /// Most outputs per second of sensor time (truth that comes faster is thinned to this
    /// rate, as a CNN that runs at a fixed rate would); `1..=10000`. Default 200.
    pub max_rate_hz: f64,
}

impl Default for OracleParams {
    fn default() -> Self {
        Self {
            sensor_width_px: 240,
            size_by_distance: true,
            xl_within_m: 0.9,
            small_beyond_m: 2.4,
            small_below_px: 40.0,
            xl_above_px: 110.0,
            max_rate_hz: 200.0,
        }
    }
}

impl StageParams for OracleParams {
    fn validate(&self) -> Result<(), ParamError> {
        let pixels = Bounds::closed(1.0, 4096.0);
        ParamError::check("sensor_width_px", f64::from(self.sensor_width_px), pixels)?;
        ParamError::check("small_below_px", self.small_below_px, pixels)?;
        ParamError::check("xl_above_px", self.xl_above_px, pixels)?;
        ParamError::check_order(
            "xl_above_px",
            self.xl_above_px,
            Relation::Above,
            "small_below_px",
            self.small_below_px,
        )?;
        ParamError::check("xl_within_m", self.xl_within_m, Bounds::closed(0.1, 100.0))?;
        ParamError::check_order(
            "small_beyond_m",
            self.small_beyond_m,
            Relation::Above,
            "xl_within_m",
            self.xl_within_m,
        )?;
        ParamError::check(
            "max_rate_hz",
            self.max_rate_hz,
            Bounds::closed(1.0, 10_000.0),
        )
    }
}

/// A ground truth the oracle cannot read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TruthError {
    /// A target whose centre or width is not a finite number.
    #[error("ground truth {seq}: target at ({x_px}, {y_px}) width {width_px} is not finite")]
    NotFinite {
        /// The truth's sequence number.
        seq: u64,
        /// Its centre column.
        x_px: f32,
        /// Its centre row.
        y_px: f32,
        /// Its width.
        width_px: f32,
    },
}

/// The oracle: one CNN output per ground truth, at most `max_rate_hz` of sensor time.
#[derive(Debug, Clone)]
pub struct Oracle {
    sensor_width: u16,
    sizes: SizeThresholds,
    /// `(xl_within_m, small_beyond_m)` when sizes come from the distance.
    distances: Option<(f64, f64)>,
    period_us: i64,
    last_t_us: Option<i64>,
}

impl Oracle {
    /// An oracle with checked `params`.
    pub fn new(params: &OracleParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            sensor_width: params.sensor_width_px,
            sizes: SizeThresholds {
                small_below: params.small_below_px,
                xl_above: params.xl_above_px,
            },
            distances: params
                .size_by_distance
                .then_some((params.xl_within_m, params.small_beyond_m)),
            period_us: (1e6 / params.max_rate_hz).round() as i64,
            last_t_us: None,
        })
    }

    /// The class index (paper order, 9 = N) the truth implies.
    pub fn class(&self, truth: &GroundTruth) -> Result<usize, TruthError> {
        if truth.has_target == 0 {
            return Ok(class_of(None, self.sensor_width, self.sizes));
        }
        if !(truth.x_px.is_finite() && truth.y_px.is_finite() && truth.width_px.is_finite()) {
            return Err(TruthError::NotFinite {
                seq: truth.stamp.seq,
                x_px: truth.x_px,
                y_px: truth.y_px,
                width_px: truth.width_px,
            });
        }
        let target = (f64::from(truth.x_px), f64::from(truth.width_px));
        let class = class_of(Some(target), self.sensor_width, self.sizes);
        let distance = f64::from(truth.distance_m);
        Ok(match self.distances {
            Some((xl, small)) if distance.is_finite() => {
                class / 3 * 3 + size_of_distance(distance, xl, small)
            }
            _ => class,
        })
    }

    /// The output for `truth`: `Ok(None)` when it comes sooner than the rate allows (sensor
    /// time going backwards starts again). The stamp is left for the publisher to write.
    pub fn push(&mut self, truth: &GroundTruth) -> Result<Option<CnnOutput>, TruthError> {
        let class = self.class(truth)?;
        let t = truth.stamp.origin_t_us;
        if let Some(last) = self.last_t_us {
            if t >= last && t - last < self.period_us {
                return Ok(None);
            }
        }
        self.last_t_us = Some(t);
        let mut probabilities = [0.0; CNN_OUTPUTS];
        probabilities[class] = 1.0;
        Ok(Some(CnnOutput {
            stamp: Stamp::default(),
            input_seq: truth.stamp.seq,
            inference_us: 0,
            input_origin: predator_messages::INPUT_ORIGIN_DVS,
            reserved: [0; 3],
            probabilities,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use predator_messages::CNN_OUTPUT_NONE;

    fn truth(t_us: i64, target: Option<(f32, f32)>) -> GroundTruth {
        let mut g = GroundTruth {
            stamp: Stamp {
                origin_t_us: t_us,
                ..Stamp::default()
            },
            bearing_deg: f32::NAN,
            distance_m: f32::NAN,
            ..GroundTruth::default()
        };
        if let Some((x, w)) = target {
            g.has_target = 1;
            g.x_px = x;
            g.width_px = w;
        }
        g
    }

    #[test]
    fn each_class_comes_from_the_third_and_the_width() {
        let oracle = Oracle::new(&OracleParams::default()).unwrap();
        let cases = [
            ((10.0, 20.0), 0),   // L:S
            ((10.0, 50.0), 1),   // L:M
            ((10.0, 120.0), 2),  // L:XL
            ((120.0, 20.0), 3),  // C:S
            ((120.0, 60.0), 4),  // C:M
            ((120.0, 111.0), 5), // C:XL
            ((230.0, 39.0), 6),  // R:S
            ((230.0, 40.0), 7),  // R:M (40 is not below 40)
            ((230.0, 200.0), 8),
        ];
        for (target, class) in cases {
            assert_eq!(
                oracle.class(&truth(0, Some(target))),
                Ok(class),
                "{target:?}"
            );
        }
        assert_eq!(oracle.class(&truth(0, None)), Ok(CNN_OUTPUT_NONE));
    }

    #[test]
    fn a_known_distance_sets_the_size_whatever_the_width() {
        let oracle = Oracle::new(&OracleParams::default()).unwrap();
        let at = |x: f32, width: f32, distance: f32| {
            let mut g = truth(0, Some((x, width)));
            g.distance_m = distance;
            oracle.class(&g).unwrap()
        };
        assert_eq!(at(10.0, 200.0, 3.0), 0); // L:S although wide
        assert_eq!(at(120.0, 10.0, 1.5), 4); // C:M although narrow
        assert_eq!(at(230.0, 50.0, 0.9), 8); // R:XL at the threshold
        let by_width = Oracle::new(&OracleParams {
            size_by_distance: false,
            ..OracleParams::default()
        })
        .unwrap();
        let mut g = truth(0, Some((10.0, 200.0)));
        g.distance_m = 3.0;
        assert_eq!(by_width.class(&g).unwrap(), 2);
    }

    #[test]
    fn outputs_are_one_hot_and_thinned_to_the_rate_in_sensor_time() {
        let mut oracle = Oracle::new(&OracleParams {
            max_rate_hz: 100.0,
            ..OracleParams::default()
        })
        .unwrap();
        let out = oracle
            .push(&truth(0, Some((120.0, 60.0))))
            .unwrap()
            .unwrap();
        assert_eq!(out.probabilities.iter().sum::<f32>(), 1.0);
        assert_eq!(out.probabilities[4], 1.0);
        // 1 kHz truth at 100 Hz: every tenth passes.
        let passed = (1..=100)
            .filter(|k| oracle.push(&truth(k * 1000, None)).unwrap().is_some())
            .count();
        assert_eq!(passed, 10);
        // Time going backwards (a new recording) passes at once.
        assert!(oracle.push(&truth(5, None)).unwrap().is_some());
    }

    #[test]
    fn a_non_finite_target_is_refused_without_changing_the_rate_state() {
        let mut oracle = Oracle::new(&OracleParams::default()).unwrap();
        let mut bad = truth(0, Some((1.0, 1.0)));
        bad.x_px = f32::NAN;
        assert!(matches!(
            oracle.push(&bad),
            Err(TruthError::NotFinite { .. })
        ));
        assert!(oracle.push(&truth(0, None)).unwrap().is_some());
    }

    #[test]
    fn bad_parameters_are_named() {
        type Set = fn(&mut OracleParams);
        let table: [(Set, &str); 6] = [
            (|p| p.sensor_width_px = 0, "sensor_width_px"),
            (|p| p.small_below_px = f64::NAN, "small_below_px"),
            (|p| p.xl_above_px = 30.0, "xl_above_px"),
            (|p| p.max_rate_hz = 0.5, "max_rate_hz"),
            (|p| p.xl_within_m = 0.0, "xl_within_m"),
            (|p| p.small_beyond_m = 0.5, "small_beyond_m"),
        ];
        for (set, parameter) in table {
            let mut p = OracleParams::default();
            set(&mut p);
            assert_eq!(p.validate().unwrap_err().parameter(), parameter);
        }
        assert!(toml::from_str::<OracleParams>("max_rate = 3.0").is_err());
    }
}
