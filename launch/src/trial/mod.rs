//! Trials on the record: an MCAP file of what every stage said, that generic tools (Foxglove, the
//! `mcap` CLI, the `mcap` Python readers) decode without knowing predator.
//!
//! - [`json`]: any described payload as a JSON Schema and JSON messages, from its layout.
//! - [`image`]: CNN inputs and APS frames as ROS 2 `sensor_msgs/msg/Image` in CDR.
//! - [`writer`]: the file: channels, the launch config, drops per channel, chunks closed on
//!   time so that a killed recorder leaves a readable file.
//! - [`launcher`]: node restarts and config changes as channels.
//! - [`summary`]: what `predator record` says at its end.
//! - [`replay`]: which channels a replay republishes, and when.
//! - [`info`]: what a trial holds, for `predator recording info`.
//!
//! `predator record` ([`crate::command::record`]) and `predator replay`
//! ([`crate::command::replay`]) are the glue to iceoryx2.

pub mod image;
pub mod info;
pub mod json;
pub mod launcher;
pub mod replay;
pub mod summary;
pub mod writer;
