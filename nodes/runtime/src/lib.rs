//! The node runtime every predator stage is built on.
//!
//! A stage is a loop: sleep on its inputs' events in an iceoryx2 `WaitSet` (never busy-poll),
//! drain what arrived, compute, publish (newest wins, nothing blocks on a slow reader), notify.
//! The runtime owns everything around that loop, the same way in every stage:
//!
//! - [`Instance`]: the launch instance a process belongs to; every instance is its own iceoryx2
//!   domain (file prefix) with its own service names, so two instances never see each other.
//! - [`StageNode`]: the iceoryx2 node of one stage with its counters ([`Counters`]), the periodic
//!   [`predator_messages::NodeStats`] publication, dead-node cleanup on a timer, and
//!   [`StageNode::run`], the wait loop, which returns on SIGINT/SIGTERM so `Drop` frees the shared
//!   memory.
//! - [`Output`], [`EventOutput`], [`Input`], [`EventInput`]: typed ports that set and check the
//!   [`predator_messages::Stamp`] of every message (sequence, origin time, latency).
//! - [`logging::init`]: `tracing` set up the same way everywhere.
//!
//! - [`StageParams`] and [`ParamError`]: the one contract of a stage's parameters (deserialise,
//!   resolve paths, validate) and the one kind of error a parameter check gives;
//!   [`StageNode::from_launcher`] reads the whole launcher contract (instance, node, params).
//!
//! Ports are opened with a typed [`predator_messages::topic::Topic`] constant, which carries the
//! topic's name, payload type and QoS, so a stage never spells any of them. A wake names the input
//! it is for ([`Wake::has_data`]), so reordering inputs cannot misroute them, and a drain's
//! callback returns `Result`, so a stage's error leaves the loop with its type and cause.
//!
//! The ports are generic over the iceoryx2 service type; the tests run them on `ipc`, each in
//! an instance of its own (its own iceoryx2 file prefix), as production does.
//!
//! A new stage is its parameters, its algorithm and this loop:
//!
//! ```no_run
//! use predator_messages::{topic, CnnInput};
//! use predator_runtime::{Flow, ParamError, StageNode, StageParams};
//! use iceoryx2::prelude::ipc;
//! use std::time::Duration;
//!
//! #[derive(serde::Serialize, serde::Deserialize, Default)]
//! #[serde(deny_unknown_fields, default)]
//! struct RelayParams { gain: f64 }
//!
//! impl StageParams for RelayParams {
//!     fn validate(&self) -> Result<(), ParamError> {
//!         ParamError::check("gain", self.gain, predator_runtime::Bounds::closed(0.0, 10.0))
//!     }
//! }
//!
//! # fn main() -> Result<(), predator_runtime::RuntimeError> {
//! let (node, params) = StageNode::<ipc::Service>::from_launcher::<RelayParams>("relay")?;
//! let input = node.input(topic::CNN_INPUT, Some(Duration::from_millis(200)))?;
//! let output = node.output(topic::CNN_OUTPUT)?;
//! node.run(&[&input], None, |wake| {
//!     if wake.has_data(&input) {
//!         input.drain(16, |sample| {
//!             output.publish(&sample.stamp, |out| out.input_seq = sample.stamp.seq)?;
//!             Ok(())
//!         })?;
//!     }
//!     Ok(Flow::Continue)
//! })?;
//! # let _ = params.gain;
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod clock;
mod error;
mod instance;
pub mod logging;
mod params;
mod payload;
mod ports;
pub mod services;
pub mod signals;
mod stage;
pub mod stats;

pub use error::RuntimeError;
pub use instance::{validate_instance_name, validate_node_name, Instance, NameError};
pub use params::{
    resolve_file, Bounds, CheckedParamsError, FileProblem, ParamError, Relation, StageParams,
};
pub use payload::Payload;
pub use ports::{EventInput, EventOutput, Input, Output, PortId, Wakeable};
pub use services::{with_qos, EventTopic, TopicServices};
pub use stage::{open_stats, parse_params, Flow, StageNode, Stop, Wake};
pub use stats::{Counters, LatencyHistogram, LatencyPercentiles};
