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
//! The ports are generic over the iceoryx2 service type, so the unit tests run the same code on
//! the process-local service that production runs on `ipc`.
//!
//! ```no_run
//! use predator_messages::{topic, CnnInput};
//! use predator_runtime::{Instance, StageNode, Wake, Flow};
//! use iceoryx2::prelude::ipc;
//! use std::time::Duration;
//!
//! # fn main() -> Result<(), predator_runtime::RuntimeError> {
//! let node = StageNode::<ipc::Service>::new(Instance::new("demo", None)?, "relay")?;
//! let input = node.input::<CnnInput>(topic::CNN_INPUT, Some(Duration::from_millis(200)))?;
//! let output = node.output::<CnnInput>("cnn/relayed")?;
//! node.run(&[&input], None, |wake| {
//!     if let Wake::Input(_) = wake {
//!         input.drain(16, |sample| {
//!             let _ = output.publish(&sample.stamp, |out| *out = *sample);
//!         })?;
//!     }
//!     Ok(Flow::Continue)
//! })?;
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod clock;
mod error;
mod instance;
pub mod logging;
mod payload;
mod ports;
mod stage;
pub mod stats;

pub use error::RuntimeError;
pub use instance::{validate_instance_name, validate_node_name, Instance, NameError};
pub use payload::Payload;
pub use ports::{EventInput, EventOutput, Input, Output, Wakeable};
pub use stage::{open_stats, with_qos, Flow, StageNode, Stop, Wake};
pub use stats::Counters;
