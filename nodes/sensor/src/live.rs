//! Parameters of `source = "dv_tcp"`: a live camera through DV network streams (AEDAT 4 packets
//! over TCP, as DV software and dv-processing's `NetworkWriter` serve them).

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

use crate::check_range;
use predator_runtime::ParamError;

/// Parameters of the live DV network source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DvTcpParams {
    /// `host:port` of the event stream's server. Required.
    pub events: String,
    /// `host:port` of the frame stream's server (DV serves one stream per port); none for an
    /// event-only camera. Default: none.
    pub frames: Option<String>,
    /// Longest wait for a connection, in ms. Default 200.
    pub connect_timeout_ms: u64,
    /// Wait before the first reconnection attempt, in ms; doubles up to `reconnect_max_ms`.
    /// Default 100.
    pub reconnect_initial_ms: u64,
    /// Longest wait between reconnection attempts, in ms. Default 2000.
    pub reconnect_max_ms: u64,
    /// Most events in one published batch. Default 8192 (the message's limit).
    pub max_events_per_batch: usize,
    /// Longest time span of one batch, in ms of camera time. Default 1.0.
    pub max_batch_span_ms: f64,
}

impl Default for DvTcpParams {
    fn default() -> Self {
        Self {
            events: String::new(),
            frames: None,
            connect_timeout_ms: 200,
            reconnect_initial_ms: 100,
            reconnect_max_ms: 2000,
            max_events_per_batch: predator_messages::MAX_EVENTS_PER_BATCH,
            max_batch_span_ms: 1.0,
        }
    }
}

fn address(param: &str, value: &str) -> Result<SocketAddr, ParamError> {
    value
        .parse()
        .map_err(|e| ParamError::unusable(param, format!("{value:?}"), AddressError(e)))
}

/// An address that is not `host:port` with a numeric IP.
#[derive(Debug, thiserror::Error)]
#[error("not an address like 127.0.0.1:7777")]
pub struct AddressError(#[source] std::net::AddrParseError);

impl DvTcpParams {
    /// The checked addresses: events, and frames if any.
    pub fn addresses(&self) -> Result<(SocketAddr, Option<SocketAddr>), ParamError> {
        let events = address("events", &self.events)?;
        let frames = self
            .frames
            .as_deref()
            .map(|f| address("frames", f))
            .transpose()?;
        Ok((events, frames))
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.addresses()?;
        check_range(
            "connect_timeout_ms",
            self.connect_timeout_ms as f64,
            1.0,
            10_000.0,
        )?;
        check_range(
            "reconnect_initial_ms",
            self.reconnect_initial_ms as f64,
            1.0,
            60_000.0,
        )?;
        check_range(
            "reconnect_max_ms",
            self.reconnect_max_ms as f64,
            self.reconnect_initial_ms as f64,
            600_000.0,
        )?;
        check_range(
            "max_events_per_batch",
            self.max_events_per_batch as f64,
            1.0,
            predator_messages::MAX_EVENTS_PER_BATCH as f64,
        )?;
        check_range("max_batch_span_ms", self.max_batch_span_ms, 0.001, 1000.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_and_numbers_are_checked() {
        let mut p = DvTcpParams::default();
        assert_eq!(p.validate().unwrap_err().parameter(), "events");
        p.events = "127.0.0.1:7777".into();
        p.validate().unwrap();
        p.frames = Some("camera:7778".into());
        assert_eq!(p.validate().unwrap_err().parameter(), "frames");
        p.frames = Some("127.0.0.1:7778".into());
        p.reconnect_max_ms = 10;
        assert_eq!(p.validate().unwrap_err().parameter(), "reconnect_max_ms");
    }
}
