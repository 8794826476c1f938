//! Why an AEDAT 4.0 file could not be read.

use super::header::Compression;

/// Why an AEDAT 4.0 file could not be read. Every variant carries the byte offset in the file
/// where the problem is ([`Aedat4Error::offset`]); those about a packet also its number
/// ([`Aedat4Error::packet`], counting from 0 in file order).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Aedat4Error {
    /// Reading failed.
    #[error("I/O error at byte {offset} of the AEDAT 4.0 file")]
    Io {
        /// Offset of the first byte not yet read.
        offset: u64,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with `#!AER-DAT`.
    #[error(
        "not an AEDAT 4.0 file: it starts with \"{}\" instead of \"#!AER-DAT4.0\"",
        .first_bytes.escape_ascii()
    )]
    NotAedat4 {
        /// Always 0.
        offset: u64,
        /// The first bytes of the file (at most 16; empty for an empty file).
        first_bytes: Vec<u8>,
    },
    /// An AEDAT file of another version (2.0 and 3.1 have their own readers).
    #[error("AEDAT version {version:?} is not 4.0 (byte {offset})")]
    UnsupportedVersion {
        /// Always 0.
        offset: u64,
        /// The version text after `#!AER-DAT`, up to the line end.
        version: String,
    },
    /// The file ends before the structure at `offset` is complete.
    #[error(
        "truncated AEDAT 4.0 file: {what} at byte {offset} needs {needed} bytes, {available} \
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
    /// The IOHeader is larger than the reader accepts.
    #[error(
        "the AEDAT 4.0 IOHeader at byte {offset} claims {size} bytes, more than the limit of \
         {limit}"
    )]
    HeaderTooLarge {
        /// Offset of the IOHeader.
        offset: u64,
        /// Its size.
        size: u64,
        /// The limit ([`super::Aedat4Options::max_header_bytes`]).
        limit: u64,
    },
    /// The IOHeader is not a valid FlatBuffer, or its stream XML is malformed.
    #[error("invalid AEDAT 4.0 IOHeader at byte {offset}: {reason}")]
    InvalidHeader {
        /// Offset of the IOHeader.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// The IOHeader names a compression this reader does not know.
    #[error("unknown AEDAT 4.0 compression {value} in the IOHeader at byte {offset}")]
    UnknownCompression {
        /// Offset of the IOHeader.
        offset: u64,
        /// The value of its compression field.
        value: i32,
    },
    /// An event stream whose description has no usable `sizeX`/`sizeY`, so its y cannot be
    /// turned to jAER's origin.
    #[error("event stream {stream_id} in the IOHeader at byte {offset} has no valid sizeX/sizeY")]
    MissingStreamSize {
        /// Offset of the IOHeader.
        offset: u64,
        /// The stream.
        stream_id: i32,
    },
    /// A packet header with a negative size.
    #[error("packet {packet} at byte {offset} (stream {stream_id}) has a negative size {size}")]
    NegativePacketSize {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its stream id.
        stream_id: i32,
        /// The size field.
        size: i32,
    },
    /// A packet, or what it decompresses to, larger than the limit.
    #[error(
        "packet {packet} at byte {offset} (stream {stream_id}) is larger than the limit of \
         {limit} bytes{}",
        if *.decompressed { " once decompressed" } else { "" }
    )]
    PacketTooLarge {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its stream id.
        stream_id: i32,
        /// The limit ([`super::Aedat4Options::max_packet_bytes`]).
        limit: u64,
        /// False: its size field is over the limit; true: its decompressed content is.
        decompressed: bool,
    },
    /// A packet of a stream the IOHeader does not list.
    #[error(
        "packet {packet} at byte {offset} belongs to stream {stream_id}, which the IOHeader \
         does not list"
    )]
    UnknownStream {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its stream id.
        stream_id: i32,
    },
    /// A packet that does not decompress.
    #[error(
        "packet {packet} at byte {offset} (stream {stream_id}) does not decompress as \
         {compression:?}: {reason}"
    )]
    Decompression {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its stream id.
        stream_id: i32,
        /// The file's compression.
        compression: Compression,
        /// The decompressor's message.
        reason: String,
    },
    /// A packet whose content is not a valid FlatBuffer of its stream's type, or whose values
    /// contradict each other (a frame with fewer pixels than its size).
    #[error(
        "packet {packet} at byte {offset} (stream {stream_id}, {type_id}) is invalid: {reason}"
    )]
    InvalidPacket {
        /// Offset of the packet header.
        offset: u64,
        /// The packet.
        packet: u64,
        /// Its stream id.
        stream_id: i32,
        /// The stream's type identifier (`EVTS`, `FRME`, `IMUS`, `TRIG`).
        type_id: String,
        /// What is wrong.
        reason: String,
    },
}

impl Aedat4Error {
    /// The byte offset in the file the error refers to.
    pub fn offset(&self) -> u64 {
        match self {
            Self::Io { offset, .. }
            | Self::NotAedat4 { offset, .. }
            | Self::UnsupportedVersion { offset, .. }
            | Self::Truncated { offset, .. }
            | Self::HeaderTooLarge { offset, .. }
            | Self::InvalidHeader { offset, .. }
            | Self::UnknownCompression { offset, .. }
            | Self::MissingStreamSize { offset, .. }
            | Self::NegativePacketSize { offset, .. }
            | Self::PacketTooLarge { offset, .. }
            | Self::UnknownStream { offset, .. }
            | Self::Decompression { offset, .. }
            | Self::InvalidPacket { offset, .. } => *offset,
        }
    }

    /// The number of the packet the error is about (0 for the first after the IOHeader), if it
    /// is about one.
    pub fn packet(&self) -> Option<u64> {
        match self {
            Self::Truncated { packet, .. } => *packet,
            Self::NegativePacketSize { packet, .. }
            | Self::PacketTooLarge { packet, .. }
            | Self::UnknownStream { packet, .. }
            | Self::Decompression { packet, .. }
            | Self::InvalidPacket { packet, .. } => Some(*packet),
            _ => None,
        }
    }
}
