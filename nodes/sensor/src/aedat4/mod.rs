//! AEDAT 4.0 (iniVation DV) recordings: a streaming reader, sequential or on several threads.
//!
//! A file is a magic line, an IOHeader FlatBuffer that lists the streams, then packets of those
//! streams, each a FlatBuffer that may be compressed. [`Aedat4Reader`] decodes a file of any
//! size in memory bounded by its largest packet (at most [`Aedat4Options::max_packet_bytes`],
//! 64 MiB by default), never panics whatever the bytes, and hands out the same
//! [`Packet`](crate::packet::Packet) as the AEDAT 2.0 reader: DVS events in jAER coordinates,
//! APS frames, IMU samples, and triggers as special events.
//!
//! ```no_run
//! use predator_sensor::Packet;
//! use predator_sensor::aedat4::Aedat4Reader;
//!
//! let file = std::fs::File::open("recording.aedat4").unwrap();
//! let mut reader = Aedat4Reader::new(file).unwrap();
//! println!("{:?}, streams {:?}", reader.header().compression, reader.header().streams);
//! let mut packet = Packet::default();
//! while reader.next_packet(&mut packet).unwrap() {
//!     for event in &packet.events { /* x, y with the origin lower-left */ }
//! }
//! ```
//!
//! # The file, as dv-processing 2.0 writes it
//!
//! All integers are little-endian.
//!
//! | bytes | content |
//! |---|---|
//! | 14 | `#!AER-DAT4.0\r\n` |
//! | 4 + size | IOHeader: a size-prefixed FlatBuffer (`u32 size`, then `size` bytes), file identifier `IOHE` |
//! | 8 + n, repeated | packet: `i32 streamId, i32 n`, then n bytes of content |
//! | rest | from `dataTablePosition`: the file data table (`FTAB`, compressed as the packets; not read here) |
//!
//! The IOHeader's size is its FlatBuffer size prefix, so the alignment of its fields counts
//! from byte 14 of the file (an `i64` field sits 8-aligned from there, not from byte 18). Packet
//! content is also a size-prefixed FlatBuffer (`u32 size, u32 root offset, 4-byte file
//! identifier`), compressed as a whole when the IOHeader says so: LZ4 and LZ4_HIGH write one LZ4
//! frame per packet (64 KiB linked blocks, no checksums), ZSTD and ZSTD_HIGH one Zstandard frame
//! with its content size. The data table is written last and `dataTablePosition` patched into
//! the IOHeader; a file whose writer did not finish has `-1` there, and its packets go on to the
//! end of the file.
//!
//! # The FlatBuffer tables
//!
//! DV ships no schema files with dv-processing, so these layouts were read off files it writes
//! (dumping vtables and changing one field at a time; `tests/py/write_aedat4.py` writes such
//! files). Slot `i` is the field at vtable offset `4 + 2 i`; a field equal to its default is
//! usually left out, so every field is read with its default.
//!
//! | table (identifier) | slot: field |
//! |---|---|
//! | `IOHeader` (`IOHE`) | 0: `compression: i32` (0 NONE, 1 LZ4, 2 LZ4_HIGH, 3 ZSTD, 4 ZSTD_HIGH); 1: `dataTablePosition: i64 = -1`; 2: `infoNode: string` (XML) |
//! | `EventPacket` (`EVTS`) | 0: `elements: [Event]`, a vector of 16-byte structs `{i64 timestamp; i16 x; i16 y; bool polarity; 3 bytes padding}` |
//! | `Frame` (`FRME`, one per packet) | 0: `timestamp: i64`; 1: `timestampStartOfFrame: i64`; 2: `timestampEndOfFrame: i64`; 3: `timestampStartOfExposure: i64`; 4: `timestampEndOfExposure: i64`; 5: `format: i8`; 6: `sizeX: i16`; 7: `sizeY: i16`; 8: `positionX: i16`; 9: `positionY: i16`; 10: `pixels: [u8]`; 11: `exposure: i64`; 12: `source: i8` |
//! | `IMUPacket` (`IMUS`) | 0: `elements: [IMU]`, a vector of tables |
//! | `IMU` | 0: `timestamp: i64`; 1: `temperature: f32` (°C); 2..=4: `accelerometerX/Y/Z: f32` (g); 5..=7: `gyroscopeX/Y/Z: f32` (deg/s); 8..=10: `magnetometerX/Y/Z: f32` (µT) |
//! | `TriggerPacket` (`TRIG`) | 0: `elements: [Trigger]`, a vector of tables |
//! | `Trigger` | 0: `timestamp: i64`; 1: `type: i8` (0 timestamp reset, 1/2/3 external signal rising/falling/pulse, 4/5 generator rising/falling, 6/7 APS frame start/end, 8/9 APS exposure start/end) |
//!
//! `Frame.format` is an OpenCV type code: depth in bits 2..0 (0 = 8-bit unsigned, 2 = 16-bit
//! unsigned), channels - 1 above (0 grey, 16 BGR, 24 BGRA). `pixels` holds `sizeY` rows from
//! the top, each `sizeX` pixels of `channels` samples. dv-processing's `Frame(timestamp,
//! exposure, ...)` is stored with start of exposure = timestamp, end of exposure = timestamp +
//! exposure, and no start or end of frame.
//!
//! The IOHeader's `infoNode` is DV's configuration XML: `<dv version="2.0"><node
//! name="outInfo" path="/outInfo/">` holds a `<node name="ID">` per stream with `<attr
//! key="typeIdentifier">EVTS</attr>` (and `originalOutputName`, `compression`, ...) and an inner
//! `<node name="info">` with `sizeX`, `sizeY` (ints) and `source` (the camera name).
//!
//! # The rules this reader applies
//!
//! **Header.** The magic line must be exactly `#!AER-DAT4.0\r\n` (another `#!AER-DAT` version
//! is [`Aedat4Error::UnsupportedVersion`]). The IOHeader may not exceed
//! [`Aedat4Options::max_header_bytes`]; it is run through the `flatbuffers` verifier and must
//! carry the identifier `IOHE`. An event stream without a valid `sizeX`/`sizeY` is refused
//! (its y cannot be flipped).
//!
//! **Packets.** One [`Aedat4Reader::next_packet`] call reads one packet. A negative size, a
//! size above the limit, or a file that ends inside a packet (or, when the data table position
//! is set, before it) ends the reading with an error. The content is decompressed with at most
//! `max_packet_bytes` of output, verified as the FlatBuffer of its stream's kind, with that
//! kind's identifier; failures, and packets of streams the IOHeader does not list, are errors
//! after which the reader goes on with the next packet. Packets of other kinds of streams are
//! skipped and counted.
//!
//! **Events** keep their time (µs, 64 bits) and polarity; `x` stays, `y` becomes
//! `sizeY - 1 - y` (DV's origin is top-left, jAER's lower-left). An event outside the stream's
//! size is skipped and counted.
//!
//! **Frames** become [`predator_messages::ApsFrame`]s of `sizeX` x `sizeY`, rows flipped so that
//! row 0 is the bottom, `positionX/Y` ignored. Values are put on the 10-bit scale of the
//! AEDAT 2.0 frames: 8-bit samples `v << 2` (0..=1020), 16-bit samples `v >> 6`; colour pixels
//! become the mean of their three colour samples. Other formats, and frames of more than
//! [`predator_messages::APS_MAX_PIXELS`] pixels, are skipped and counted; a pixel vector that
//! does not match the size and format is an error. Times: exposure start and end as stored
//! (both the `timestamp` when both are 0); frame start and end as stored, or the exposure's
//! when both are 0; `stamp.origin_t_us` = frame end, the rest of the stamp 0.
//!
//! **IMU samples** take temperature, acceleration and angular rate as they are (DV stores the
//! units [`ImuSample`](crate::aedat2::ImuSample) uses); the magnetometer is dropped.
//!
//! **Triggers** become [`SpecialEvent`](crate::aedat2::SpecialEvent)s whose `address` is DV's
//! trigger type (0..=9 above), not a jAER address word.

pub(crate) mod decode;
mod error;
mod fb;
mod header;
mod parallel;
mod reader;

#[cfg(test)]
pub(crate) mod tests;
#[cfg(test)]
mod tests_errors;

pub use decode::{Aedat4Skips, Aedat4Stats, PacketInfo};
pub use error::Aedat4Error;
pub(crate) use header::parse_io_header;
pub use header::{Aedat4Header, Aedat4Stream, Compression, StreamKind};
pub use parallel::{ParallelOptions, ReadAt, MAX_AHEAD, MAX_WORKERS};
pub use reader::{Aedat4Options, Aedat4Reader, DEFAULT_MAX_HEADER_BYTES, DEFAULT_MAX_PACKET_BYTES};
