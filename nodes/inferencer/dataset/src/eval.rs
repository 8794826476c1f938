//! `predator eval`: a model's 10-class accuracy (overall, DVS, APS), its normalised confusion
//! matrix, and the bearing the extractor would read from its outputs against the labelled one.
//!
//! The estimated bearing is the extractor's own: [`Analog::of`] (the paper's eq. 1-5, default
//! `r` and `kappa` of [`ExtractorParams`]) then [`bearing_deg`], `(90 - alpha) / 90 * 40.5`
//! degrees. The true bearing comes from the labelled target's centre column `x` through the
//! pinhole: `atan((x - W/2) / f)` with `f = (W/2) / tan(40.5 deg)` (120 / tan(40.5 deg) =
//! 140.5 px for the 240-pixel DAVIS240), positive to the right, as jAER's x grows to the right.
//! Both are taken for every sample with a target, whatever the model decided.

use std::path::Path;

use predator_extractor::{bearing_deg, Analog, ExtractorParams, HALF_FOV_DEG};
use predator_inferencer::{InferError, Inferencer, Model};
use predator_messages::CNN_OUTPUTS;
use serde::Serialize;

use crate::format::{Dataset, DatasetError, Sample, Split, ORIGIN_APS};
use crate::plot::{self, PlotError};

/// The horizontal field of view in degrees.
pub const FOV_DEG: f64 = 2.0 * HALF_FOV_DEG;

/// The pinhole focal length in pixels of a sensor `sensor_width` pixels wide with the 81 degree
/// field of view: `(sensor_width / 2) / tan(40.5 deg)`.
pub fn focal_px(sensor_width: u16) -> f64 {
    f64::from(sensor_width) / 2.0 / HALF_FOV_DEG.to_radians().tan()
}

/// The bearing in degrees (positive to the right) of a target centred at column `x_px`
/// (jAER pixels) on a sensor `sensor_width` pixels wide.
pub fn true_bearing_deg(x_px: f64, sensor_width: u16) -> f64 {
    ((x_px - f64::from(sensor_width) / 2.0) / focal_px(sensor_width))
        .atan()
        .to_degrees()
}

/// The bearing in degrees (positive to the right) the extractor reads from `probabilities`
/// with the paper's `r` and `kappa`.
pub fn estimated_bearing_deg(probabilities: &[f32; CNN_OUTPUTS], r: f64, kappa: f64) -> f64 {
    bearing_deg(Analog::of(probabilities, r, kappa).angle_deg)
}

/// The predicted class: the largest output (the first of equal ones; NaN never wins).
pub fn predicted_class(probabilities: &[f32; CNN_OUTPUTS]) -> usize {
    let mut best = 0;
    for (i, &p) in probabilities.iter().enumerate().skip(1) {
        if p > probabilities[best] || probabilities[best].is_nan() {
            best = i;
        }
    }
    best
}

/// One point of the bearing scatter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BearingPoint {
    /// The labelled target's bearing, degrees, positive to the right.
    pub true_deg: f64,
    /// The bearing read from the model's outputs, degrees.
    pub estimated_deg: f64,
    /// The input's origin (0 DVS, 1 APS).
    pub origin: u8,
}

/// The result of an evaluation. Fractions are `0..=1`; `None` (JSON `null`) where undefined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Inputs evaluated.
    pub inputs: u64,
    /// DVS inputs evaluated.
    pub inputs_dvs: u64,
    /// APS inputs evaluated.
    pub inputs_aps: u64,
    /// Share of inputs whose largest output is their class.
    pub accuracy: Option<f64>,
    /// The same over DVS inputs.
    pub accuracy_dvs: Option<f64>,
    /// The same over APS inputs.
    pub accuracy_aps: Option<f64>,
    /// `confusion[true][predicted]`: the share of inputs of class `true` predicted as
    /// `predicted`; each row sums to 1, or is all 0 when the class is absent.
    pub confusion: [[f64; CNN_OUTPUTS]; CNN_OUTPUTS],
    /// The counts behind `confusion`.
    pub confusion_counts: [[u64; CNN_OUTPUTS]; CNN_OUTPUTS],
    /// Inputs with a labelled target (those the bearing is measured on).
    pub bearing_inputs: u64,
    /// Mean absolute difference of estimated and true bearing, degrees.
    pub bearing_mae_deg: Option<f64>,
    /// `bearing_mae_deg` as a percentage of the 81 degree field of view.
    pub bearing_mae_pct_fov: Option<f64>,
    /// Pearson correlation of estimated and true bearing (`None` below 2 points or with no
    /// spread in either).
    pub bearing_correlation: Option<f64>,
    /// Every bearing point, for the scatter plot (not serialised).
    #[serde(skip)]
    pub bearings: Vec<BearingPoint>,
}

impl Evaluation {
    /// Writes the confusion matrix as a PNG: rows = true class, columns = predicted, darker =
    /// larger share, each cell with its percentage.
    pub fn write_confusion_png(&self, path: &Path) -> Result<(), PlotError> {
        plot::confusion_png(path, &self.confusion, &self.confusion_counts)
    }

    /// Writes the scatter of estimated against true bearing (the paper's Fig. 14) as a PNG:
    /// both axes -40.5..40.5 degrees, the diagonal in grey, DVS points blue, APS orange.
    pub fn write_bearing_scatter_png(&self, path: &Path) -> Result<(), PlotError> {
        plot::bearing_png(path, &self.bearings, HALF_FOV_DEG)
    }
}

/// Collects the metrics one input at a time; [`evaluate`] runs it over a model's outputs.
#[derive(Debug, Clone)]
pub struct Evaluator {
    sensor_width: u16,
    r: f64,
    kappa: f64,
    counts: [[u64; CNN_OUTPUTS]; CNN_OUTPUTS],
    /// (correct, total) for DVS and APS.
    dvs: (u64, u64),
    aps: (u64, u64),
    bearings: Vec<BearingPoint>,
}

impl Evaluator {
    /// An evaluator for a sensor `sensor_width` pixels wide, with the extractor's default `r`
    /// and `kappa`.
    pub fn new(sensor_width: u16) -> Self {
        let p = ExtractorParams::default();
        Self::with_analog(sensor_width, p.r, p.kappa)
    }

    /// An evaluator with the given `r` and `kappa` (1/m) of the analog reading.
    pub fn with_analog(sensor_width: u16, r: f64, kappa: f64) -> Self {
        Self {
            sensor_width,
            r,
            kappa,
            counts: [[0; CNN_OUTPUTS]; CNN_OUTPUTS],
            dvs: (0, 0),
            aps: (0, 0),
            bearings: Vec::new(),
        }
    }

    /// Counts one input: its label from `sample`, the model's `probabilities`. A sample whose
    /// class is 10 or more (never one a [`Dataset`] reads) is ignored.
    pub fn push(&mut self, sample: &Sample, probabilities: &[f32; CNN_OUTPUTS]) {
        let class = usize::from(sample.class);
        if class >= CNN_OUTPUTS {
            return;
        }
        let predicted = predicted_class(probabilities);
        self.counts[class][predicted] += 1;
        let tally = if sample.origin == ORIGIN_APS {
            &mut self.aps
        } else {
            &mut self.dvs
        };
        tally.0 += u64::from(predicted == class);
        tally.1 += 1;
        if sample.has_target() {
            self.bearings.push(BearingPoint {
                true_deg: true_bearing_deg(f64::from(sample.target_x_px), self.sensor_width),
                estimated_deg: estimated_bearing_deg(probabilities, self.r, self.kappa),
                origin: sample.origin,
            });
        }
    }

    /// The metrics of everything pushed.
    pub fn finish(self) -> Evaluation {
        let ratio = |(a, b): (u64, u64)| (b > 0).then(|| a as f64 / b as f64);
        let mut confusion = [[0.0; CNN_OUTPUTS]; CNN_OUTPUTS];
        for (row, counts) in confusion.iter_mut().zip(&self.counts) {
            let total: u64 = counts.iter().sum();
            if total > 0 {
                for (c, &n) in row.iter_mut().zip(counts) {
                    *c = n as f64 / total as f64;
                }
            }
        }
        let n = self.bearings.len();
        let mae = (n > 0).then(|| {
            self.bearings
                .iter()
                .map(|b| (b.estimated_deg - b.true_deg).abs())
                .sum::<f64>()
                / n as f64
        });
        Evaluation {
            inputs: self.dvs.1 + self.aps.1,
            inputs_dvs: self.dvs.1,
            inputs_aps: self.aps.1,
            accuracy: ratio((self.dvs.0 + self.aps.0, self.dvs.1 + self.aps.1)),
            accuracy_dvs: ratio(self.dvs),
            accuracy_aps: ratio(self.aps),
            confusion,
            confusion_counts: self.counts,
            bearing_inputs: n as u64,
            bearing_mae_deg: mae,
            bearing_mae_pct_fov: mae.map(|m| 100.0 * m / FOV_DEG),
            bearing_correlation: pearson(
                self.bearings.iter().map(|b| (b.true_deg, b.estimated_deg)),
            ),
            bearings: self.bearings,
        }
    }
}

/// Pearson's correlation of the pairs; `None` below 2 pairs or when either has no spread.
pub fn pearson(pairs: impl Iterator<Item = (f64, f64)> + Clone) -> Option<f64> {
    let n = pairs.clone().count();
    if n < 2 {
        return None;
    }
    let (sx, sy) = pairs
        .clone()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n as f64, sy / n as f64);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        let (dx, dy) = (x - mx, y - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    let r = sxy / (sxx * syy).sqrt();
    (sxx > 0.0 && syy > 0.0 && r.is_finite()).then_some(r.clamp(-1.0, 1.0))
}

/// Why an evaluation failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The model does not make 10 outputs.
    #[error("the model makes {outputs} outputs, evaluation needs {CNN_OUTPUTS}")]
    Outputs {
        /// Its output count.
        outputs: usize,
    },
    /// An input the model cannot take (its side differs from the model's).
    #[error("input {index}: {source}")]
    Infer {
        /// The input's position in the sequence (0-based).
        index: u64,
        /// Why.
        #[source]
        source: InferError,
    },
    /// Reading the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
}

/// Runs `model` (the fastest kernels of this CPU) over `samples` and measures it, for a sensor
/// `sensor_width` pixels wide, with the extractor's default `r` and `kappa`.
pub fn evaluate(
    model: &Model,
    samples: impl Iterator<Item = Sample>,
    sensor_width: u16,
) -> Result<Evaluation, EvalError> {
    evaluate_results(model, samples.map(Ok), sensor_width)
}

/// [`evaluate`] over one split of a dataset (its sensor width), stopping at the first bad
/// record.
pub fn evaluate_dataset(
    model: &Model,
    dataset: &Dataset,
    split: Split,
) -> Result<Evaluation, EvalError> {
    let samples = dataset.samples(split)?;
    evaluate_results(model, samples, dataset.meta().sensor_width)
}

fn evaluate_results(
    model: &Model,
    samples: impl Iterator<Item = Result<Sample, DatasetError>>,
    sensor_width: u16,
) -> Result<Evaluation, EvalError> {
    let mut inferencer = Inferencer::new(model);
    if inferencer.outputs() != CNN_OUTPUTS {
        return Err(EvalError::Outputs {
            outputs: inferencer.outputs(),
        });
    }
    let mut evaluator = Evaluator::new(sensor_width);
    let mut probabilities = [0.0f32; CNN_OUTPUTS];
    for (index, sample) in (0u64..).zip(samples) {
        let sample = sample?;
        inferencer
            .infer(&sample.values, &mut probabilities)
            .map_err(|source| EvalError::Infer { index, source })?;
        evaluator.push(&sample, &probabilities);
    }
    Ok(evaluator.finish())
}
