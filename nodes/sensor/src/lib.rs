//! The sensor stage: the only producer of DVS event batches in the pipeline.
//!
//! Every other stage sees the camera only through the batches this stage publishes: slices of
//! [`predator_messages::DvsEvent`] in time order, in jAER coordinates (origin lower-left). For now
//! the sources are [`synthetic`], a deterministic scene of a prey robot moving across a DAVIS240
//! field of view (a function of its parameters and seed alone, never of the wall clock), and
//! [`replay`] of recordings in AEDAT 2.0 ([`aedat2`], jAER, as PRED18 ships them, with
//! TargetLabeler ground truth in [`labels`]), 3.1 ([`aedat3`]) and 4.0 ([`aedat4`]), opened by
//! [`recording::Recording`]. A live camera comes through DV network streams ([`dvnet`], [`live`]).
//!
//! A launch config chooses the source with a `source` key next to that source's own fields, each
//! of which has a default; a misspelt field is an error, not silently ignored:
//!
//! ```toml
//! [sensor]
//! source = "synthetic"
//! seed = 7
//! event_rate_hz = 500000.0
//! ```
#![warn(missing_docs)]

pub mod aedat2;
pub mod aedat3;
pub mod aedat4;
pub mod dvnet;
mod io;
pub mod labels;
pub mod live;
pub mod range;
pub mod recording;
pub mod replay;
pub mod synthetic;
#[cfg(test)]
mod test_support;

pub use live::{DvTcpError, DvTcpParams};
pub use replay::{Pacing, ReplayError, ReplayParams};
pub use synthetic::{BatchInfo, SyntheticError, SyntheticParams, SyntheticSource, TargetBox};

use serde::{Deserialize, Serialize};

/// The parameters of the sensor stage: which source, and its settings.
///
/// Serialized exactly as its [`SourceParams`] (a map with a `source` tag); the default is the
/// synthetic source with its defaults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SensorParams {
    /// The event source.
    pub source: SourceParams,
}

impl SensorParams {
    /// Checks the parameters of the chosen source; relative file paths are resolved against
    /// `base` (the launch config's folder) and replaced by the resolved ones.
    pub fn resolve(&mut self, base: &std::path::Path) -> Result<(), SensorError> {
        match &mut self.source {
            SourceParams::Synthetic(params) => Ok(params.validate()?),
            SourceParams::Aedat(params) => Ok(params.resolve(base)?),
            SourceParams::DvTcp(params) => Ok(params.validate()?),
        }
    }
}

/// The event source and its parameters, tagged by `source` (`"synthetic"`).
///
/// Each variant's fields are `deny_unknown_fields`, so a typo in a config is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case")]
pub enum SourceParams {
    /// The deterministic synthetic scene ([`SyntheticSource`]).
    Synthetic(SyntheticParams),
    /// A replayed recording, AEDAT 2.0, 3.1 or 4.0 ([`ReplayParams`]).
    Aedat(ReplayParams),
    /// A live camera through DV network streams ([`DvTcpParams`]).
    DvTcp(DvTcpParams),
}

impl Default for SourceParams {
    fn default() -> Self {
        Self::Synthetic(SyntheticParams::default())
    }
}

/// Why the sensor stage's parameters were refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SensorError {
    /// The synthetic source's parameters are out of range.
    #[error(transparent)]
    Synthetic(#[from] SyntheticError),
    /// The replay's parameters are out of range, or its recording is missing.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The live source's parameters are out of range.
    #[error(transparent)]
    DvTcp(#[from] DvTcpError),
}

impl SensorError {
    /// The parameter at fault, as spelled in a config.
    pub fn parameter(&self) -> &'static str {
        match self {
            Self::Synthetic(e) => e.parameter(),
            Self::Replay(e) => e.parameter(),
            Self::DvTcp(e) => e.parameter(),
        }
    }
}
pub mod node;
pub mod pacing;
