//! The crate's integration tests: one binary.

mod build;
mod common;
mod eval;
mod format;
