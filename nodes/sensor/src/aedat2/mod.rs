//! AEDAT 2.0 (jAER) recordings of DAVIS cameras: a streaming reader and a writer.
//!
//! An AEDAT 2.0 file is an ASCII header of `#` lines followed by a body of big-endian
//! `(i32 address, i32 timestamp)` records, 8 bytes each. The address word of a DAVIS240 or
//! DAVIS346 carries DVS events, APS (intensity) ADC reads and IMU samples; see [`address`] for
//! its layout. [`Aedat2Reader`] decodes a file of any size in constant memory: it reads 64 KiB
//! at a time, holds at most one APS frame in progress, and never panics, whatever the bytes.
//! [`Aedat2Writer`] writes files that jAER opens and that the reader reads back exactly.
//!
//! ```
//! use predator_messages::DvsEvent;
//! use predator_sensor::aedat2::{Aedat2Reader, Aedat2Writer};
//! use predator_sensor::Packet;
//!
//! let mut writer = Aedat2Writer::new(Vec::new()).unwrap();
//! writer.write_events(&[DvsEvent::new(10, 3, 4, true), DvsEvent::new(20, 5, 6, false)]).unwrap();
//! let bytes = writer.finish().unwrap();
//!
//! let mut reader = Aedat2Reader::new(&bytes[..]).unwrap();
//! assert_eq!((reader.header().width, reader.header().height), (240, 180));
//! let mut packet = Packet::default();
//! let mut events = Vec::new();
//! while reader.next_packet(4096, &mut packet).unwrap() {
//!     events.extend_from_slice(&packet.events);
//! }
//! assert_eq!(events, [DvsEvent::new(10, 3, 4, true), DvsEvent::new(20, 5, 6, false)]);
//! ```
//!
//! # The rules this reader applies where the format leaves room
//!
//! **Header.** The first line must be `#!AER-DAT2.x`. Lines end in CRLF, LF or a lone CR (as
//! Java's `readLine`, which jAER uses). The header ends after a line `#End Of ASCII Header`
//! (compared without case and surrounding blanks; jAER writes it since November 2016), or else
//! before the first line that does not start with `#`. Files without the end line have a quirk:
//! jAER's guard against a first event whose first byte is `#` tested the wrong bits, so a file
//! whose first DVS event has `y` in 140..=143 starts its body with 0x23. A `#` line (before the
//! end line, if any) therefore counts as header only if it is
//! - *clean*: no control byte (below 0x20 other than TAB, or 0x7F; bytes of 0x80 and above are
//!   allowed, as Java writes non-ASCII characters as one byte each) before its line end, within
//!   [`MAX_HEADER_LINE`] bytes, and not an empty line (`#` right before its line end) ended by a
//!   lone LF or CR that is followed by anything but another `#` line or the end of the file; or
//! - *dirty but confirmed*: it has control bytes (jAER writes a binary hardware serial number as
//!   it comes) and ends in CRLF, and what follows it is `#` lines of that kind and then a clean
//!   `#` line of at least 8 bytes of text, all within [`MAX_HEADER_LINE`] bytes.
//!
//! Otherwise it is the first record of the body. This rule is exact for DVS events (and IMU
//! words): their address word always has a zero lowest byte (bits 7..0 are unused), a control
//! byte, so a DVS event is never clean unless its second byte is itself LF or CR (`y` = 140 and
//! raw `x` in 160..=175 or 208..=223) and then its third byte can never be `#` (0x23 would need
//! the unused bits 9 and 8); and since every 8 consecutive bytes of DVS records hold such a
//! zero, no clean line of 8 bytes can confirm it. (Only APS or special records with no control
//! byte in 8 bytes right after a CRLF and a `#` could.) A header may not exceed
//! [`MAX_HEADER_BYTES`].
//!
//! **Chip.** From the first `# AEChip:` line: the class name's last part, without case,
//! starting with `DAVIS240` is a DAVIS240 (240x180), with `DAVIS346` a DAVIS346 (346x260). DVS128
//! files (another address layout) and every other chip are refused with an error naming them;
//! [`Aedat2Options::chip`] overrides the header.
//!
//! **Timestamps.** Every record's timestamp, whatever its kind, goes through one unwrapper:
//! a step from a timestamp `>= 0` to one `< 0` that is forward modulo 2^32 (less than 2^31 µs
//! ahead) is a wrap and adds 2^32 µs; any other step to a smaller timestamp is counted in
//! [`Aedat2Stats::backwards_timestamps`], and the record is kept with its own (earlier) time.
//!
//! **DVS events** (bit 31 = 0, bit 10 = 0) have jAER coordinates `x = width - 1 - raw_x`,
//! `y = raw_y`; one with `raw_x >= width` or `raw_y >= height` is skipped and counted. Words with
//! bit 31 = 0 and bit 10 = 1 are [`SpecialEvent`]s (external input), never DVS events.
//!
//! **APS frames** (bit 31 = 1, readout type in bits 11..10: 0 reset read, 1 signal read; type 2,
//! jAER's deprecated "C" read, is skipped and counted). A frame starts at the reset read of the
//! first pixel `(0, height - 1)` and ends at the signal read of the last pixel `(width - 1, 0)`.
//! Pixel value = `max(reset - signal, 0)`; a pixel without a reset read counts a reset of 0, one
//! without a signal read is 0. Times, as jAER (2017) defines them: frame start = that first
//! reset read; frame end = that last signal read; exposure end = the signal read of the first
//! pixel; exposure start = the reset read of the last pixel with a global shutter (the DAVIS240C
//! default, and the default here), or the frame start with a rolling shutter ([`ShutterMode`];
//! taken from the chip's `<entry key="DAVIS240C.APS.GlobalShutter" value="..."/>` preference
//! line when the header has one). Should a marker read be missing, exposure start falls back to
//! the frame start and exposure end to the frame end. A reset read of the first pixel during a
//! frame drops the frame in progress ([`Aedat2Stats::incomplete_frames`]); APS reads outside a
//! frame or out of range are skipped and counted. Frames are [`predator_messages::ApsFrame`]s,
//! row-major, row 0 at the bottom, `stamp.origin_t_us` = frame end, the rest of the stamp 0.
//!
//! **IMU samples** are 7 consecutive words with `(addr & 0x80000C00) == 0x80000C00` and kinds
//! 0..=6 in bits 30..28 (ax, ay, az, temperature, gx, gy, gz), with the timestamp of the first.
//! A sample interrupted by another word or by a kind out of order is dropped, its words counted.

pub mod address;
mod error;
mod frame;
mod header;
mod input;
mod lines;
mod reader;
mod writer;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_quirks;

pub use error::{Aedat2Error, Aedat2WriteError};
pub use header::{Aedat2Header, Chip, ShutterMode, MAX_HEADER_BYTES, MAX_HEADER_LINE};
pub use reader::{Aedat2Options, Aedat2Reader, Aedat2Stats, SkipCounts};
pub use writer::Aedat2Writer;
