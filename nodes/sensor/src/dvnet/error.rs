//! Why a DV network stream could not be read.

use std::net::SocketAddr;
use std::time::Duration;

use crate::aedat4::Aedat4Error;

/// Why a DV network stream could not be read. Every variant names the server's address.
///
/// [`Self::BadPacket`] concerns one packet, and the connection goes on; after any other error
/// the connection is given up ([`Self::is_fatal`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DvNetError {
    /// The TCP connection could not be made (refused, unreachable, timed out).
    #[error("cannot connect to the DV stream at {addr}")]
    Connect {
        /// The server.
        addr: SocketAddr,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The server closed the connection, or reading from it failed.
    #[error(
        "lost the DV stream at {addr} after {bytes_received} bytes and {packets} packets{}{}",
        .inside.map(|what| format!(", inside {what}")).unwrap_or_default(),
        if .source.is_some() { "" } else { " (closed by the server)" }
    )]
    ConnectionLost {
        /// The server.
        addr: SocketAddr,
        /// Bytes received on the connection, IOHeader included.
        bytes_received: u64,
        /// Complete packets received.
        packets: u64,
        /// What was cut short: `"the IOHeader"`, `"a packet header"`, `"a packet"`; `None` at
        /// a packet boundary.
        inside: Option<&'static str>,
        /// The read error; `None` when the server closed the connection.
        #[source]
        source: Option<std::io::Error>,
    },
    /// Nothing arrived for [`super::DvNetOptions::stall_timeout`].
    #[error("the DV stream at {addr} sent nothing for {silent:?} (after {bytes_received} bytes)")]
    Stalled {
        /// The server.
        addr: SocketAddr,
        /// How long it has been silent.
        silent: Duration,
        /// Bytes received on the connection.
        bytes_received: u64,
    },
    /// The IOHeader did not arrive complete within [`super::DvNetOptions::header_timeout`].
    #[error(
        "the DV stream at {addr} sent no complete IOHeader within {timeout:?} ({received} bytes)"
    )]
    HeaderTimeout {
        /// The server.
        addr: SocketAddr,
        /// The timeout.
        timeout: Duration,
        /// Bytes received by then.
        received: u64,
    },
    /// The IOHeader is not one (not a FlatBuffer `IOHE`, malformed XML, unknown compression,
    /// an event stream without its size, larger than the limit).
    #[error("bad IOHeader from the DV stream at {addr}")]
    BadHeader {
        /// The server.
        addr: SocketAddr,
        /// What the AEDAT 4.0 header parser says.
        #[source]
        source: Aedat4Error,
    },
    /// A packet whose content did not decode; the connection goes on with the next packet.
    #[error("bad packet {packet} from the DV stream at {addr}")]
    BadPacket {
        /// The server.
        addr: SocketAddr,
        /// Its number on the connection, counting from 0.
        packet: u64,
        /// What the AEDAT 4.0 packet decoder says.
        #[source]
        source: Aedat4Error,
    },
    /// A packet header whose size is negative or above the limit: the stream cannot be framed
    /// further.
    #[error(
        "packet {packet} (stream {stream_id}, byte {offset}) from the DV stream at {addr} claims \
         {size} bytes, outside 0..={limit}"
    )]
    OversizedPacket {
        /// The server.
        addr: SocketAddr,
        /// Its number on the connection, counting from 0.
        packet: u64,
        /// Byte offset of its header on the connection (the IOHeader's size field is at 0).
        offset: u64,
        /// Its stream id.
        stream_id: i32,
        /// Its size field.
        size: i32,
        /// The limit ([`super::DvNetOptions::max_packet_bytes`]).
        limit: usize,
    },
}

impl DvNetError {
    /// Whether the connection is given up after this error: true for all but
    /// [`Self::BadPacket`].
    pub fn is_fatal(&self) -> bool {
        !matches!(self, Self::BadPacket { .. })
    }

    /// The server the error is about.
    pub fn addr(&self) -> SocketAddr {
        match self {
            Self::Connect { addr, .. }
            | Self::ConnectionLost { addr, .. }
            | Self::Stalled { addr, .. }
            | Self::HeaderTimeout { addr, .. }
            | Self::BadHeader { addr, .. }
            | Self::BadPacket { addr, .. }
            | Self::OversizedPacket { addr, .. } => *addr,
        }
    }
}
