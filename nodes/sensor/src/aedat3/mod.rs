//! AEDAT 3.1 (cAER, libcaer) recordings of DAVIS cameras: a streaming reader.
//!
//! An AEDAT 3.1 file is an ASCII header of `#` lines ending at `#!END-HEADER\r\n`, then
//! little-endian packets: a 28-byte header and `eventCapacity * eventSize` bytes of events of one
//! type. [`Aedat3Reader`] decodes a file of any size in memory bounded by its largest packet
//! ([`Aedat3Options::max_packet_bytes`], 64 MiB by default) and by [`MAX_FRAMES_PER_PACKET`]
//! decoded frames (a packet of more is refused), never panics whatever the bytes,
//! and hands out the same [`Packet`](crate::packet::Packet) as the AEDAT 2.0 reader.
//!
//! ```no_run
//! use predator_sensor::Packet;
//! use predator_sensor::aedat3::Aedat3Reader;
//!
//! let file = std::fs::File::open("recording.aedat").unwrap();
//! let mut reader = Aedat3Reader::new(file).unwrap();
//! let mut packet = Packet::default();
//! while reader.next_packet(&mut packet).unwrap() {
//!     for event in &packet.events { /* x, y with the origin lower-left */ }
//! }
//! ```
//!
//! # The layout
//!
//! **Header.** `#!AER-DAT3.1\r\n`, then lines such as `#Format: RAW\r\n`, `#Source 1:
//! DAVIS240C\r\n`, `#Start-Time: ...\r\n`, and `#!END-HEADER\r\n`.
//!
//! **Packet header** (28 bytes): `i16 eventType, i16 eventSource, i32 eventSize, i32
//! eventTSOffset, i32 eventTSOverflow, i32 eventCapacity, i32 eventNumber, i32 eventValid`.
//! Every timestamp is a 31-bit `i32`; its 64-bit time is `(eventTSOverflow << 31) | ts`.
//!
//! | type | size | event |
//! |---|---|---|
//! | 0 special | 8 | `u32 data` (bit 0 valid, bits 1..=7 type, 8..=31 data), `i32 ts` |
//! | 1 polarity | 8 | `u32 data` (bit 0 valid, bit 1 polarity ON, bits 2..=16 y, 17..=31 x), `i32 ts` |
//! | 2 frame | 36 + pixels | `u32 info` (bit 0 valid, bits 1..=3 channels, 4..=7 colour filter, 8..=14 ROI), `i32` start of frame, end of frame, start of exposure, end of exposure, `i32 lengthX, lengthY, positionX, positionY`, then `u16` pixels, rows from the top, 10-bit values `<< 6` |
//! | 3 IMU6 | 36 | `u32 info` (bit 0 valid), `i32 ts`, `f32` accel x, y, z (g), gyro x, y, z (deg/s), temperature (°C) |
//!
//! # The rules this reader applies
//!
//! **Header.** The first line must be `#!AER-DAT3.x`; `#Format:` must be `RAW` when present
//! (cAER's `SerializedTS` and `PNGFrames` variants are refused); every line before
//! `#!END-HEADER` must start with `#`; the header may not exceed [`MAX_HEADER_BYTES`]. The
//! sensor size is [`Aedat3Options::size`], else that of the first `#Source` camera whose name
//! [`camera_size`] knows (DAVIS240, DAVIS346, DAVIS640, DAVIS208, DAVIS128, DVS128); without
//! either the file is refused. All sources' packets are decoded with that size.
//!
//! **Packets.** One [`Aedat3Reader::next_packet`] call reads one packet and decodes its first
//! `eventNumber` events, skipping (and counting) those whose valid bit is clear. A negative
//! field, `eventNumber > eventCapacity`, a packet over the limit, or a file that ends inside a
//! packet ends the reading with an error; an event size that does not fit the type is an error
//! after which the reader goes on. Other event types (IMU9, samples, spikes, ...) are skipped
//! and counted.
//!
//! **Polarity events** become DVS events in jAER coordinates: `x` stays, `y` becomes
//! `height - 1 - y` (cAER's origin is top-left); events outside the sensor are skipped and
//! counted.
//!
//! **Frames** become [`predator_messages::ApsFrame`]s of `lengthX` x `lengthY` (the position is
//! ignored), rows flipped so that row 0 is the bottom, each sample `>> 6` back to the 10-bit ADC
//! count of AEDAT 2.0 frames, colour pixels the mean of their three colour samples; their four
//! times as stored, `stamp.origin_t_us` = frame end. Frames of no pixels or more than
//! [`predator_messages::APS_MAX_PIXELS`], and of 2 or more than 4 channels, are skipped and
//! counted; pixels that do not fit the event are an error.
//!
//! **IMU6 samples** are in the units of [`ImuSample`](crate::aedat2::ImuSample) already.
//!
//! **Special events** become [`SpecialEvent`](crate::aedat2::SpecialEvent)s whose `address` is
//! cAER's `data` word as it is (type in bits 1..=7), not a jAER address word.

mod error;
mod header;
mod reader;

#[cfg(test)]
pub(crate) mod tests;
#[cfg(test)]
mod tests_fuzz;

pub use error::Aedat3Error;
pub use header::{camera_size, Aedat3Header, MAX_HEADER_BYTES};
pub use reader::{
    Aedat3Options, Aedat3Reader, Aedat3Skips, Aedat3Stats, DEFAULT_MAX_PACKET_BYTES, FRAME_EVENT,
    IMU6_EVENT, MAX_FRAMES_PER_PACKET, PACKET_HEADER_BYTES, POLARITY_EVENT, SPECIAL_EVENT,
};
