//! Live input from a DV network stream: AEDAT 4.0 packets over TCP, as iniVation's DV software
//! and dv-processing's `dv.io.NetworkWriter` serve them (how a live DAVIS is reached without a
//! USB driver), with reconnection when the server goes away.
//!
//! [`DvNetClient`] is one connection: it connects, reads the stream's IOHeader, then hands out
//! the same [`Packet`](crate::packet::Packet) as the AEDAT readers (DVS events in jAER
//! coordinates, y flipped; APS frames; IMU samples; triggers), decoded by the AEDAT 4.0 reader's
//! own packet decoder ([`crate::aedat4`] has the rules). Reads block for at most the timeout the
//! caller gives, so the caller's loop stays responsive; a packet that arrives in pieces across
//! calls is put together. [`Reconnecting`] wraps it: it connects again, with a backoff, whenever
//! the connection is lost, reads the new IOHeader, and reports each change of state as a
//! [`Status`].
//!
//! ```no_run
//! use std::time::Duration;
//! use predator_sensor::Packet;
//! use predator_sensor::dvnet::{Backoff, DvNetOptions, Reconnecting, Status};
//!
//! let addr = "127.0.0.1:7777".parse().unwrap();
//! let mut source = Reconnecting::new(addr, DvNetOptions::default(), Backoff::default());
//! let mut packet = Packet::default();
//! loop {
//!     match source.next_packet(&mut packet, Duration::from_millis(50)) {
//!         Ok(Status::Packet) => { /* publish packet.events */ }
//!         Ok(Status::Idle) => { /* check for a stop request */ }
//!         Ok(Status::Connected { connects }) => println!("connected ({connects})"),
//!         Ok(Status::Disconnected { error, retry_in, .. }) => println!("{error}; retry in {retry_in:?}"),
//!         Ok(_) => {}
//!         Err(bad_packet) => println!("skipped: {bad_packet}"),
//!     }
//! }
//! ```
//!
//! # The wire format
//!
//! Determined by capturing what dv-processing 2.0.4's `NetworkWriter` sends (a Python socket
//! client on loopback; `tests/py/serve_dv_stream.py` serves such streams). DV's TCP server
//! output module speaks the same protocol. All integers are little-endian.
//!
//! | bytes | content |
//! |---|---|
//! | 4 + size | IOHeader: `u32 size`, then `size` bytes of FlatBuffer (identifier `IOHE`), as in a file but **with no `#!AER-DAT4.0` line before it**; `dataTablePosition` is -1 |
//! | 8 + n, repeated | packet: `i32 streamId, i32 n`, then n bytes of content, exactly as in a file |
//!
//! - The server writes the IOHeader as soon as it accepts a connection, before any packet. The
//!   client never sends anything; the server only reads to notice that a client went away.
//! - One server serves one stream (`NetworkWriter` takes one `dv.io.Stream`); the IOHeader's
//!   XML lists it with `typeIdentifier` (`EVTS`, `FRME`, `IMUS`, `TRIG`), `sizeX`/`sizeY` and
//!   `source`, and the packets carry the stream id of that definition (whatever it is, not
//!   always 0). A DAVIS's events and frames are two servers on two ports.
//! - Compression is the stream's (`Stream.setCompression`, NONE by default), written into the
//!   IOHeader's `compression` and applied per packet as in files: one LZ4 frame or one
//!   Zstandard frame per packet.
//! - A packet is sent to the clients connected when it is written: a client that connects
//!   later gets the IOHeader and only the packets written after that. Empty event stores are
//!   not sent, and nothing at all is sent while there is nothing to send (no keep-alive): a
//!   silent stream is not a dead one ([`DvNetOptions::stall_timeout`] is off by default).
//! - A server that stops closes its connections (FIN). A connection that the kernel accepted
//!   while the server was shutting down is reset before the IOHeader; [`Reconnecting`] counts
//!   that as a failed attempt.
//!
//! # The rules this client applies
//!
//! The IOHeader goes through the same checks as a file's ([`crate::aedat4`]); it must arrive
//! complete within [`DvNetOptions::header_timeout`]. A packet size that is negative or above
//! [`DvNetOptions::max_packet_bytes`] is [`DvNetError::OversizedPacket`]: the stream cannot be
//! framed further, so the connection is given up. A packet whose content does not decode
//! (decompression, FlatBuffer, a stream the IOHeader does not list) is
//! [`DvNetError::BadPacket`]; the connection goes on with the next packet. Byte offsets in the
//! errors count from the first byte received on the connection.

mod client;
mod error;
mod reconnect;

#[cfg(test)]
mod tests;

use std::time::Duration;

pub use client::DvNetClient;
pub use error::DvNetError;
pub use reconnect::{Backoff, ReconnectStats, Reconnecting, Status};

use crate::aedat4::{DEFAULT_MAX_HEADER_BYTES, DEFAULT_MAX_PACKET_BYTES};

/// Timeouts and limits of a connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DvNetOptions {
    /// Longest wait for the TCP connection to be made (1 s).
    pub connect_timeout: Duration,
    /// Longest wait for the complete IOHeader after connecting (2 s).
    pub header_timeout: Duration,
    /// When set, a connection on which nothing arrives for this long counts as lost
    /// ([`DvNetError::Stalled`]); off by default, as DV sends nothing while there is nothing
    /// to send.
    pub stall_timeout: Option<Duration>,
    /// Largest packet accepted, as sent and once decompressed (64 MiB).
    pub max_packet_bytes: usize,
    /// Largest IOHeader accepted (16 MiB).
    pub max_header_bytes: u64,
}

impl Default for DvNetOptions {
    fn default() -> Self {
        Self {
            connect_timeout: Duration::from_secs(1),
            header_timeout: Duration::from_secs(2),
            stall_timeout: None,
            max_packet_bytes: DEFAULT_MAX_PACKET_BYTES,
            max_header_bytes: DEFAULT_MAX_HEADER_BYTES,
        }
    }
}
