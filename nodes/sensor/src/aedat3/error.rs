//! Why an AEDAT 3.1 file could not be read.

/// Why an AEDAT 3.1 file could not be read. Every variant carries the byte offset in the file
/// where the problem is ([`Aedat3Error::offset`]); those about a packet also its number
/// ([`Aedat3Error::packet`], counting from 0 in file order).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Aedat3Error {
    /// Reading failed.
    #[error("I/O error at byte {offset} of the AEDAT 3.1 file")]
    Io {
        /// Offset of the first byte not yet read.
        offset: u64,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with `#!AER-DAT`.
    #[error(
        "not an AEDAT 3.1 file: it starts with \"{}\" instead of \"#!AER-DAT3.1\"",
        .first_bytes.escape_ascii()
    )]
    NotAedat3 {
        /// Always 0.
        offset: u64,
        /// The first bytes of the file (at most 16; empty for an empty file).
        first_bytes: Vec<u8>,
    },
    /// An AEDAT file of another version (2.0 and 4.0 have their own readers).
    #[error("AEDAT version {version:?} is not 3.x (byte {offset})")]
    UnsupportedVersion {
        /// Always 0.
        offset: u64,
        /// The version text after `#!AER-DAT`.
        version: String,
    },
    /// The header goes on past the limit without `#!END-HEADER`.
    #[error("the AEDAT 3.1 header is longer than {limit} bytes (still going at byte {offset})")]
    HeaderTooLong {
        /// Offset of the line that crossed the limit.
        offset: u64,
        /// The limit in bytes ([`super::MAX_HEADER_BYTES`]).
        limit: u64,
    },
    /// A header line that does not start with `#`.
    #[error("the AEDAT 3.1 header line at byte {offset} does not start with '#'")]
    InvalidHeaderLine {
        /// Offset of the line.
        offset: u64,
    },
    /// A `#Format:` other than `RAW` (cAER's `SerializedTS` and `PNGFrames` options).
    #[error(
        "unsupported AEDAT 3.1 format {format:?} in the header line at byte {offset} (only RAW)"
    )]
    UnsupportedFormat {
        /// Offset of the line.
        offset: u64,
        /// The format text.
        format: String,
    },
    /// No `#Source` line names a camera of known size, and none was given.
    #[error(
        "no \"#Source\" line of the header (which ends at byte {offset}) names a camera of known \
         size; set the size explicitly"
    )]
    MissingSize {
        /// Offset of the first packet.
        offset: u64,
    },
    /// The file ends inside the header or a packet.
    #[error(
        "truncated AEDAT 3.1 file: {what} at byte {offset} needs {needed} bytes, {available} \
         are there"
    )]
    Truncated {
        /// Offset of the incomplete structure.
        offset: u64,
        /// The packet it belongs to, if it is one.
        packet: Option<u64>,
        /// What is incomplete.
        what: &'static str,
        /// Bytes it needs.
        needed: u64,
        /// Bytes there are.
        available: u64,
    },
    /// A packet header whose numbers cannot be right (negative, or more events than room).
    #[error("packet {packet} at byte {offset} has an invalid header: {reason}")]
    InvalidPacketHeader {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// What is wrong.
        reason: String,
    },
    /// A packet larger than the limit.
    #[error(
        "packet {packet} at byte {offset} (type {event_type}) has {size} bytes of events, more \
         than the limit of {limit}"
    )]
    PacketTooLarge {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its event type.
        event_type: i16,
        /// `eventCapacity * eventSize`.
        size: u64,
        /// The limit ([`super::Aedat3Options::max_packet_bytes`]).
        limit: u64,
    },
    /// A packet whose events do not fit its type (a wrong event size, a frame larger than its
    /// event); the reader goes on with the next packet.
    #[error("packet {packet} at byte {offset} (type {event_type}) is invalid: {reason}")]
    InvalidPacket {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its event type.
        event_type: i16,
        /// What is wrong.
        reason: String,
    },
}

impl Aedat3Error {
    /// The byte offset in the file the error refers to.
    pub fn offset(&self) -> u64 {
        match self {
            Self::Io { offset, .. }
            | Self::NotAedat3 { offset, .. }
            | Self::UnsupportedVersion { offset, .. }
            | Self::HeaderTooLong { offset, .. }
            | Self::InvalidHeaderLine { offset }
            | Self::UnsupportedFormat { offset, .. }
            | Self::MissingSize { offset }
            | Self::Truncated { offset, .. }
            | Self::InvalidPacketHeader { offset, .. }
            | Self::PacketTooLarge { offset, .. }
            | Self::InvalidPacket { offset, .. } => *offset,
        }
    }

    /// The number of the packet the error is about (0 for the first after the header), if it
    /// is about one.
    pub fn packet(&self) -> Option<u64> {
        match self {
            Self::Truncated { packet, .. } => *packet,
            Self::InvalidPacketHeader { packet, .. }
            | Self::PacketTooLarge { packet, .. }
            | Self::InvalidPacket { packet, .. } => Some(*packet),
            _ => None,
        }
    }
}
