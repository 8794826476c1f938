//! CNN datasets for predator: made from recordings by the accumulator's own code and labelled
//! from TargetLabeler files, their file format, and the evaluation of a model on them.
//!
//! - [`format`](mod@format) (re-exported here): the dataset on disk, `dataset.json` beside `train.bin` and
//!   `test.bin` ([`DatasetWriter`], [`Dataset`], [`Sample`], [`DatasetMeta`]).
//! - [`build`]: [`build_dataset`] runs [`predator_accumulator::Accumulator`] over AEDAT 2.0,
//!   3.1 and 4.0 recordings, labels each input (side from thirds of the width, size from mean
//!   -+ one standard deviation of the labelled widths, N without target), splits each recording
//!   by time (first 80% train) and augments the train split (mirror, exposure shifts).
//!   [`build::collect_samples`] makes the same labelled inputs in memory, to evaluate a model on
//!   recordings without writing a dataset.
//! - [`eval`]: [`evaluate`] gives overall, DVS and APS accuracy, the normalised confusion
//!   matrix, and the extractor's bearing against the labelled one ([`Evaluation`], with its two
//!   PNG plots).
//!
//! ```
//! use predator_dataset::{evaluate, Sample};
//! use predator_inferencer::{Arch, Model};
//!
//! let model = Model::random(&Arch::pred18(36), 3)?;
//! let sample = |class: u8, x: f32| Sample {
//!     class, origin: 0, augmented: 0, recording: 0, t_us: 0,
//!     target_x_px: x, target_width_px: if x.is_nan() { f32::NAN } else { 30.0 },
//!     values: vec![0.5; 36 * 36],
//! };
//! let samples = vec![sample(4, 120.0), sample(9, f32::NAN)];
//! let evaluation = evaluate(&model, samples.into_iter(), 240)?;
//! assert_eq!(evaluation.inputs, 2);
//! assert_eq!(evaluation.bearing_inputs, 1); // only the one with a target
//! let json = serde_json::to_value(&evaluation)?;
//! assert!(json["confusion"].as_array().unwrap().len() == 10);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod build;
pub mod eval;
pub mod format;
mod plot;

pub use build::{
    build_dataset, collect_samples, BuildError, BuildOptions, Collected, Progress, Sizes,
};
pub use eval::{evaluate, evaluate_dataset, EvalError, Evaluation, Evaluator};
pub use format::*;
pub use plot::PlotError;
