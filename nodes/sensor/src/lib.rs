//! The sensor stage: the only producer of DVS event batches in the pipeline.
//!
//! Every other stage sees the camera only through the batches this stage publishes: slices of
//! [`predator_messages::DvsEvent`] in time order, in jAER coordinates (origin lower-left). For now
//! the sources are [`synthetic`], a deterministic scene of a prey robot moving across a DAVIS240
//! field of view (a function of its parameters and seed alone, never of the wall clock), and
//! [`replay`] of recordings in AEDAT 2.0 ([`aedat2`], jAER, as PRED18 ships them, with
//! TargetLabeler ground truth in [`labels`]), 3.1 ([`aedat3`]) and 4.0 ([`aedat4`]), opened by
//! [`recording::Recording`]; [`timeline`] summarises a recording's time (event rate, jumps) in
//! bounded memory. A live camera comes through DV network streams ([`dvnet`], [`live`]).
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
mod chain;
pub mod distances;
pub mod dvnet;
mod io;
pub mod labels;
pub mod live;
pub mod packet;
pub mod recording;
pub mod replay;
pub mod sim;
pub mod synthetic;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests_recordings;
pub mod timeline;

pub use chain::ErrorChain;
pub use live::{AddressError, DvTcpParams};
pub use packet::{ImuSample, Packet, SpecialEvent};
pub use replay::{Pacing, PathProblem, ReplayParams};
pub use sim::{SimCamera, SimParams};
pub use synthetic::{BatchInfo, SyntheticParams, SyntheticSource, TargetBox};

use predator_runtime::{Bounds, ParamError, StageParams};

/// The sources' range check: `value` in `min..=max` (NaN and infinities never are).
pub(crate) fn check_range(param: &str, value: f64, min: f64, max: f64) -> Result<(), ParamError> {
    ParamError::check(param, value, Bounds::closed(min, max))
}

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

impl StageParams for SensorParams {
    /// Resolves a replay's relative paths against `base` (the launch config's folder) and checks
    /// that its files exist; the resolved paths replace them.
    fn resolve(&mut self, base: &std::path::Path) -> Result<(), ParamError> {
        match &mut self.source {
            SourceParams::Aedat(params) => params.resolve(base),
            SourceParams::Synthetic(_) | SourceParams::DvTcp(_) | SourceParams::Sim(_) => Ok(()),
        }
    }

    /// Checks the parameters of the chosen source.
    fn validate(&self) -> Result<(), ParamError> {
        match &self.source {
            SourceParams::Synthetic(params) => params.validate(),
            SourceParams::Aedat(params) => params.validate(),
            SourceParams::DvTcp(params) => params.validate(),
            SourceParams::Sim(params) => params.validate(),
        }
    }
}

impl SensorParams {
    /// Resolves and checks the parameters (see [`StageParams`]).
    pub fn resolve(&mut self, base: &std::path::Path) -> Result<(), ParamError> {
        StageParams::resolve(self, base)?;
        StageParams::validate(self)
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
    /// The simulated DAVIS240 on the predator, rendering the world stage's `sim/world`
    /// ([`SimParams`]).
    Sim(SimParams),
}

impl Default for SourceParams {
    fn default() -> Self {
        Self::Synthetic(SyntheticParams::default())
    }
}

pub mod node;
pub mod pacing;
