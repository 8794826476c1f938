//! Checkpoints: after each epoch, three files beside the output `W.safetensors`:
//!
//! - `W.ckpt-E.safetensors`: the weights after epoch `E` (1-based), a predator-inferencer
//!   weights file like the final one ([`predator_inferencer::Model::load`] reads it);
//! - `W.ckpt-E.adam.bin`: Adam's state (moments and step count per tensor; burn's binary
//!   record, full precision);
//! - `W.ckpt-E.json`: [`CheckpointMeta`] (epochs and steps done, the parameters, the history).
//!
//! `--resume W.ckpt-E.safetensors` finds the other two by name.

use crate::params::TrainParams;
use crate::progress::EpochReport;
use predator_inferencer::{LoadError, ModelError, SaveError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` of a checkpoint's JSON.
pub const CHECKPOINT_FORMAT: &str = "predator-train-checkpoint-1";

/// What a checkpoint's JSON holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// Epochs done.
    pub epochs_done: usize,
    /// Optimiser steps done (the position in the learning-rate schedule).
    pub steps_done: u64,
    /// The parameters of the run.
    pub params: TrainParams,
    /// One report per epoch done.
    pub history: Vec<EpochReport>,
}

/// The three files of one checkpoint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckpointPaths {
    /// The weights (`….safetensors`).
    pub weights: PathBuf,
    /// Adam's state (`….adam.bin`).
    pub optimizer: PathBuf,
    /// The metadata (`….json`).
    pub meta: PathBuf,
}

impl CheckpointPaths {
    /// The checkpoint of epoch `epoch` (1-based) of a run whose output is `out`
    /// (`W.safetensors` gives `W.ckpt-E.*`).
    pub fn for_epoch(out: &Path, epoch: usize) -> Self {
        let stem = out
            .to_string_lossy()
            .trim_end_matches(".safetensors")
            .to_owned();
        Self::from_stem(&format!("{stem}.ckpt-{epoch}"))
    }

    /// The checkpoint whose weights file is `weights` (`….safetensors`).
    pub fn from_weights(weights: &Path) -> Self {
        let stem = weights
            .to_string_lossy()
            .trim_end_matches(".safetensors")
            .to_owned();
        Self::from_stem(&stem)
    }

    fn from_stem(stem: &str) -> Self {
        Self {
            weights: PathBuf::from(format!("{stem}.safetensors")),
            optimizer: PathBuf::from(format!("{stem}.adam.bin")),
            meta: PathBuf::from(format!("{stem}.json")),
        }
    }
}

/// Why a checkpoint cannot be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// A file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The metadata is not a checkpoint's JSON.
    #[error("{path}: not a checkpoint's JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
    /// The metadata has another format.
    #[error("{path}: format {found:?}, expected {CHECKPOINT_FORMAT:?}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The format found.
        found: String,
    },
    /// The weights cannot be turned into a model.
    #[error("checkpoint weights: {0}")]
    Model(#[from] ModelError),
    /// The weights cannot be written.
    #[error(transparent)]
    Save(#[from] SaveError),
    /// The weights cannot be read.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The optimiser state cannot be encoded or decoded.
    #[error("{path}: optimiser state: {source}")]
    Optimizer {
        /// The file.
        path: PathBuf,
        /// burn's error.
        source: burn::record::RecorderError,
    },
}

/// Writes `bytes` to `path`.
pub(crate) fn write(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    std::fs::write(path, bytes).map_err(|source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Reads `path`.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Writes a checkpoint's metadata.
pub(crate) fn write_meta(path: &Path, meta: &CheckpointMeta) -> Result<(), CheckpointError> {
    let text = serde_json::to_string_pretty(meta).map_err(|source| CheckpointError::Json {
        path: path.to_owned(),
        source,
    })?;
    write(path, text.as_bytes())
}

/// Reads a checkpoint's metadata, checking its format.
pub(crate) fn read_meta(path: &Path) -> Result<CheckpointMeta, CheckpointError> {
    let bytes = read(path)?;
    let meta: CheckpointMeta =
        serde_json::from_slice(&bytes).map_err(|source| CheckpointError::Json {
            path: path.to_owned(),
            source,
        })?;
    if meta.format != CHECKPOINT_FORMAT {
        return Err(CheckpointError::Format {
            path: path.to_owned(),
            found: meta.format,
        });
    }
    Ok(meta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_names_sit_beside_the_output() {
        let p = CheckpointPaths::for_epoch(Path::new("models/w.safetensors"), 3);
        assert_eq!(p.weights, PathBuf::from("models/w.ckpt-3.safetensors"));
        assert_eq!(p.optimizer, PathBuf::from("models/w.ckpt-3.adam.bin"));
        assert_eq!(p.meta, PathBuf::from("models/w.ckpt-3.json"));
        assert_eq!(CheckpointPaths::from_weights(&p.weights), p);
    }
}
