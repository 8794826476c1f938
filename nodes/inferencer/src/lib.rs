//! The inferencer stage's library: PRED18's CNN and its family (conv-ReLU-pool-FC) on
//! hand-written SIMD kernels, weights in safetensors.
//!
//! - [`Arch`]: the architecture, read from the weights file, never hard-coded (input side 36,
//!   54 or 72; any conv blocks of conv, ReLU, 2x2 max pool with Caffe's ceil rounding; any FC
//!   layers; softmax).
//! - [`Model`]: the architecture with checked weights; [`Model::load`] / [`Model::save`]
//!   (safetensors, errors [`LoadError`] naming the file and the tensor), [`Model::random`],
//!   [`Model::info`].
//! - [`reference::forward`]: plain loops in `f64`, the yardstick.
//! - [`Inferencer`]: the weights laid out at load time for the kernels of one [`Isa`]
//!   (AVX-512F, AVX2+FMA or portable, detected at run time), every buffer owned, no allocation
//!   per frame. Conv, ReLU and the 2x2 max pool are fused, vectorised over output positions:
//!   each channel's input is stored as zero-padded phase planes (rows and columns modulo 2 or
//!   4), so every tap of `LANES` windows is one plain vector load (no gathers, no shuffles);
//!   see `kernels/plan.rs`. Blocks with a 3x3 or 5x5 kernel and one or at least 4 input
//!   channels (both of PRED18's) run Winograd's F(4x4, kxk): a 4x4 output tile is 2x2 pool
//!   windows, and a 5x5 tile costs 64 multiply-adds per channel pair instead of 400
//!   (`kernels/winograd.rs`); others run a direct kernel whose four accumulators per channel
//!   are a pool window. Fully connected layers run input-major and skip the zero inputs that
//!   ReLU and pooling leave (half of FC1's on recorded inputs). Agreement with
//!   [`reference::forward`] is tested on every path present at 1e-5 absolute on each
//!   probability.
//! - [`export_onnx`]: the model as ONNX (opset 13) for other tools.
//! - [`import_jaer_xml`]: jAER's network XML as PRED18 shipped it.
//!
//! ```
//! use predator_inferencer::{Arch, Inferencer, Model};
//!
//! let model = Model::random(&Arch::pred18(36), 7)?;
//! let mut inferencer = Inferencer::new(&model);
//! let frame = vec![0.5f32; 36 * 36];
//! let mut probabilities = [0.0f32; 10];
//! inferencer.infer(&frame, &mut probabilities)?;
//! assert!((probabilities.iter().sum::<f32>() - 1.0).abs() < 1e-5);
//!
//! let reference = predator_inferencer::reference::forward(&model, &frame)?;
//! for (fast, slow) in probabilities.iter().zip(&reference) {
//!     assert!((fast - slow).abs() < 1e-5);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod arch;
pub mod inferencer;
pub mod jaer;
mod kernels;
pub mod model;
pub mod node;
pub mod onnx;
pub mod reference;
pub mod safetensors;
pub mod stage;

pub use arch::{Arch, ArchError, ConvSpec, FcSpec, INPUT_SIDES};
pub use inferencer::{Inferencer, Isa, IsaError};
pub use jaer::{import_jaer_xml, JaerError};
pub use model::{Layer, Model, ModelError, ModelInfo, SplitMix64};
pub use onnx::{export_onnx, OnnxError};
pub use reference::InferError;
pub use safetensors::{read_arch, LoadError, SaveError};
pub use stage::{InferencerParams, IsaChoice, Stage, StageError};
