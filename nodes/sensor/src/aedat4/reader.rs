//! The streaming AEDAT 4.0 reader.

use std::io::{BufReader, Read};

use crate::packet::Packet;

use super::decode::{decode, Aedat4Stats, PacketInfo, RawPacket, Scratch};
use super::error::Aedat4Error;
use super::header::{parse_header, Aedat4Header};
use crate::io::{read_full, read_reusing};

/// Default of [`Aedat4Options::max_packet_bytes`]: 64 MiB.
pub const DEFAULT_MAX_PACKET_BYTES: usize = 64 * 1024 * 1024;
/// Default of [`Aedat4Options::max_header_bytes`]: 16 MiB.
pub const DEFAULT_MAX_HEADER_BYTES: u64 = 16 * 1024 * 1024;
/// Bytes the reader buffers from its input.
const BUFFER: usize = 64 * 1024;

/// Limits that bound the reader's memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Aedat4Options {
    /// Largest packet accepted, as stored and once decompressed; a larger one is an error
    /// ([`Aedat4Error::PacketTooLarge`]).
    pub max_packet_bytes: usize,
    /// Largest IOHeader accepted ([`Aedat4Error::HeaderTooLarge`]).
    pub max_header_bytes: u64,
}

impl Default for Aedat4Options {
    fn default() -> Self {
        Self {
            max_packet_bytes: DEFAULT_MAX_PACKET_BYTES,
            max_header_bytes: DEFAULT_MAX_HEADER_BYTES,
        }
    }
}

/// Reads an AEDAT 4.0 file packet by packet, in memory bounded by the largest packet.
///
/// The rules it applies are in the [module documentation](super). Wrap a file in nothing: the
/// reader buffers 64 KiB itself. [`Self::for_each_parallel`] decodes on several threads an input
/// that can be read at offsets ([`ReadAt`](super::ReadAt): a file, a cursor over bytes).
pub struct Aedat4Reader<R> {
    pub(crate) framing: Framing<R>,
    pub(crate) header: Aedat4Header,
    pub(crate) options: Aedat4Options,
    pub(crate) stats: Aedat4Stats,
    raw: RawPacket,
    scratch: Scratch,
    last: Option<PacketInfo>,
}

/// Cuts the body into packets: the input and where it is.
pub(crate) struct Framing<R> {
    input: BufReader<R>,
    pub(crate) place: Place,
}

/// Where the reading is in the body.
pub(crate) struct Place {
    /// Offset of the next packet header.
    offset: u64,
    next_index: u64,
    data_table: Option<u64>,
    limit: usize,
    finished: bool,
}

impl<R: Read> Aedat4Reader<R> {
    /// Reads the magic line and IOHeader of `reader` with the default limits.
    pub fn new(reader: R) -> Result<Self, Aedat4Error> {
        Self::with_options(reader, Aedat4Options::default())
    }

    /// Reads the magic line and IOHeader of `reader` with the limits of `options`.
    pub fn with_options(reader: R, options: Aedat4Options) -> Result<Self, Aedat4Error> {
        let mut input = BufReader::with_capacity(BUFFER, reader);
        let header = parse_header(&mut input, options.max_header_bytes)?;
        let stats = Aedat4Stats {
            bytes_read: header.body_offset,
            ..Aedat4Stats::default()
        };
        let framing = Framing {
            input,
            place: Place {
                offset: header.body_offset,
                next_index: 0,
                data_table: header.data_table_position,
                limit: options.max_packet_bytes,
                finished: false,
            },
        };
        Ok(Self {
            framing,
            header,
            options,
            stats,
            raw: RawPacket::default(),
            scratch: Scratch::default(),
            last: None,
        })
    }

    /// What the IOHeader says.
    pub fn header(&self) -> &Aedat4Header {
        &self.header
    }

    /// What has been decoded so far.
    pub fn stats(&self) -> &Aedat4Stats {
        &self.stats
    }

    /// Where the packet of the last [`Self::next_packet`] call was, and its stream.
    pub fn last_packet(&self) -> Option<PacketInfo> {
        self.last
    }

    /// Reads and decodes the next packet of the file into `out` (cleared first).
    ///
    /// One call, one packet of the file: events, one frame, IMU samples or triggers, as its
    /// stream carries; empty for a stream of another kind (counted in the stats). Returns
    /// `Ok(false)` at the end: the data table, or the end of an unfinished file. An error about
    /// a packet's content (decompression, FlatBuffer, unknown stream, decompressed size) leaves
    /// `out` empty and the reader at the next packet; after any other error (I/O, truncation, a
    /// packet header that cannot be right) every call returns `Ok(false)`.
    pub fn next_packet(&mut self, out: &mut Packet) -> Result<bool, Aedat4Error> {
        let mut raw = std::mem::take(&mut self.raw);
        let result = self
            .framing
            .next_raw(&mut raw, &mut self.stats)
            .and_then(|more| {
                if more {
                    self.last = Some(raw.info);
                    let limit = self.options.max_packet_bytes;
                    decode(
                        &self.header,
                        limit,
                        &raw,
                        &mut self.scratch,
                        out,
                        &mut self.stats,
                    )?;
                } else {
                    out.clear();
                }
                Ok(more)
            });
        self.raw = raw;
        if result.is_err() {
            out.clear();
        }
        result
    }
}

impl<R: Read> Framing<R> {
    /// Reads the next packet as stored; `Ok(false)` at the end.
    pub(crate) fn next_raw(
        &mut self,
        raw: &mut RawPacket,
        stats: &mut Aedat4Stats,
    ) -> Result<bool, Aedat4Error> {
        if self.place.finished {
            return Ok(false);
        }
        let result = self.read_raw(raw, stats);
        if !matches!(result, Ok(true)) {
            self.place.finished = true;
        }
        result
    }

    fn read_raw(
        &mut self,
        raw: &mut RawPacket,
        stats: &mut Aedat4Stats,
    ) -> Result<bool, Aedat4Error> {
        if self.place.at_data_table() {
            return Ok(false);
        }
        let offset = self.place.offset;
        let mut head = [0u8; 8];
        let got = read_full(&mut self.input, &mut head)
            .map_err(|source| Aedat4Error::Io { offset, source })?;
        let Some((stream_id, size)) = self.place.parse_head(head, got)? else {
            return Ok(false);
        };
        let got =
            read_reusing(&mut self.input, size as usize, &mut raw.bytes).map_err(|source| {
                Aedat4Error::Io {
                    offset: offset + 8,
                    source,
                }
            })? as u64;
        if got < u64::from(size) {
            return Err(self.place.truncated("packet", u64::from(size) + 8, got + 8));
        }
        raw.info = self.place.advance(stream_id, size, stats);
        Ok(true)
    }
}

impl<R> Framing<R> {
    /// The input, for reads at offsets, and the place, to move on.
    pub(crate) fn split(&mut self) -> (&R, &mut Place) {
        (self.input.get_ref(), &mut self.place)
    }

    /// Stops reading: every later call of [`Self::next_raw`] returns `Ok(false)`.
    pub(crate) fn finish(&mut self) {
        self.place.finish();
    }
}

impl Place {
    /// Stops reading: every later call of [`Framing::next_raw`] returns `Ok(false)`.
    pub(crate) fn finish(&mut self) {
        self.finished = true;
    }

    /// Whether reading has stopped (the end, an error, or [`Self::finish`]).
    pub(crate) fn is_finished(&self) -> bool {
        self.finished
    }

    /// Whether the next packet would start at or past the data table (the end of the packets).
    pub(crate) fn at_data_table(&self) -> bool {
        self.data_table.is_some_and(|table| self.offset >= table)
    }

    /// Offset of the next packet header.
    pub(crate) fn offset(&self) -> u64 {
        self.offset
    }

    /// The incomplete structure at the next packet's offset.
    pub(crate) fn truncated(&self, what: &'static str, needed: u64, available: u64) -> Aedat4Error {
        Aedat4Error::Truncated {
            offset: self.offset,
            packet: Some(self.next_index),
            what,
            needed,
            available,
        }
    }

    /// The stream and content size of the next packet from the `got` bytes of its header
    /// (`None` at the end of an unfinished file); a header that cannot be right is an error.
    pub(crate) fn parse_head(
        &self,
        head: [u8; 8],
        got: usize,
    ) -> Result<Option<(i32, u32)>, Aedat4Error> {
        let (offset, packet) = (self.offset, self.next_index);
        match (got, self.data_table) {
            (0, None) => return Ok(None),
            (0, Some(table)) => {
                return Err(self.truncated(
                    "the data table (the file ends before it)",
                    table - offset,
                    0,
                ))
            }
            (8, _) => {}
            _ => return Err(self.truncated("packet header", 8, got as u64)),
        }
        let [s0, s1, s2, s3, z0, z1, z2, z3] = head;
        let stream_id = i32::from_le_bytes([s0, s1, s2, s3]);
        let size = i32::from_le_bytes([z0, z1, z2, z3]);
        let Ok(size) = u32::try_from(size) else {
            return Err(Aedat4Error::NegativePacketSize {
                offset,
                packet,
                stream_id,
                size,
            });
        };
        if size as usize > self.limit {
            return Err(Aedat4Error::PacketTooLarge {
                offset,
                packet,
                stream_id,
                limit: self.limit as u64,
                decompressed: false,
            });
        }
        Ok(Some((stream_id, size)))
    }

    /// Moves past the next packet, `size` bytes of `stream_id`; where it was.
    pub(crate) fn advance(
        &mut self,
        stream_id: i32,
        size: u32,
        stats: &mut Aedat4Stats,
    ) -> PacketInfo {
        let info = PacketInfo {
            index: self.next_index,
            offset: self.offset,
            stream_id,
            size,
        };
        self.offset += 8 + u64::from(size);
        self.next_index += 1;
        stats.bytes_read = self.offset;
        stats.packets += 1;
        info
    }
}

impl<R> std::fmt::Debug for Aedat4Reader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Aedat4Reader")
            .field("header", &self.header)
            .field("stats", &self.stats)
            .field("finished", &self.framing.place.finished)
            .finish_non_exhaustive()
    }
}
