//! Training of the inferencer's CNN on predator datasets, on the CPU with burn.
//!
//! The network is built in burn from a [`predator_inferencer::Arch`] ([`Net`]: conv 5x5 with
//! zero padding, ReLU, 2x2 max pool with Caffe's ceil rounding, ..., FC, ReLU, FC, softmax),
//! its tensors in Caffe's layout, so [`Net::from_model`] and [`Net::to_model`] copy weights
//! to and from a [`predator_inferencer::Model`] and a trained net saves as the weights file
//! the inferencer stage loads. burn's ndarray backend runs it; each conv is an im2col gather
//! and one GEMM ([`net::conv_gemm`]), since burn 0.20's ndarray `conv2d` and its gradients
//! are direct loops, 4-5x slower here in training.
//!
//! - [`Trainer`]: seeded He-uniform start ([`he_uniform`]), Adam, cosine learning rate,
//!   inverse-frequency class weights in the loss ([`TrainParams`] documents the choices),
//!   test accuracy after every epoch, a checkpoint after every epoch
//!   ([`checkpoint`]), [`Trainer::resume`].
//! - [`Images`]: the inputs in memory; [`load_split`] reads a predator-dataset split.
//! - [`StderrBar`]: the progress bar of the `predator-train` binary.
//!
//! Deterministic: the initial weights and every epoch's order come from the seed through
//! [`predator_inferencer::SplitMix64`], and burn's CPU kernels give the same sums in the same
//! order, so the same seed and data give the same weights, resumed or not.
//!
//! ```
//! use predator_inferencer::Arch;
//! use predator_train::{Images, Silent, TrainParams, Trainer};
//!
//! // Two classes: a bright left half (0) or right half (2) of a 36x36 input.
//! let mut data = Images::new(36);
//! for n in 0..32 {
//!     let class = if n % 2 == 0 { 0 } else { 2 };
//!     let values: Vec<f32> = (0..36 * 36)
//!         .map(|i| if (i % 36 < 18) == (class == 0) { 1.0 } else { 0.0 })
//!         .collect();
//!     data.push(&values, class, 0);
//! }
//! let params = TrainParams { epochs: 2, batch: 8, ..TrainParams::default() };
//! let mut trainer = Trainer::new(&Arch::pred18(36), params)?;
//! let summary = trainer.run(&data, Some(&data), None, &mut Silent)?;
//! assert_eq!(summary.epochs, 2);
//! let model = trainer.model()?; // a predator_inferencer::Model, ready to save
//! assert_eq!(model.arch(), &Arch::pred18(36));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
mod data;
mod dataset;
mod init;
pub mod net;
mod params;
mod progress;
mod train;

pub use checkpoint::{CheckpointError, CheckpointMeta, CheckpointPaths};
pub use data::{balanced_weights, epoch_order, side_targets, Images, CLASSES};
pub use dataset::load_split;
pub use init::he_uniform;
pub use net::{InferBackend, Net, TrainBackend};
pub use params::{ParamsError, TrainParams};
pub use progress::{EpochReport, Progress, Silent, StderrBar, StepReport};
pub use train::{evaluate, Evaluation, TrainError, TrainSummary, Trainer};
