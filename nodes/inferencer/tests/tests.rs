//! The integration tests of the inferencer library.

mod agreement;
mod common;
mod jaer;
mod onnx;
mod weights;
