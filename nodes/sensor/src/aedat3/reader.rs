//! The streaming AEDAT 3.1 reader: packet headers, and the events of each packet type.

use std::io::{BufReader, Read};

use predator_messages::{ApsFrame, DvsEvent, APS_MAX_PIXELS};

use crate::aedat4::decode::{fill_rows_from_top, set_frame_info};
use crate::io::{read_full, read_reusing};
use crate::packet::{ImuSample, Packet, SpecialEvent};

use super::error::Aedat3Error;
use super::header::{parse_header, Aedat3Header};

/// Default of [`Aedat3Options::max_packet_bytes`]: 64 MiB.
pub const DEFAULT_MAX_PACKET_BYTES: u64 = 64 * 1024 * 1024;
/// Size of a packet header.
pub const PACKET_HEADER_BYTES: usize = 28;
/// Event type of special events.
pub const SPECIAL_EVENT: i16 = 0;
/// Event type of polarity (DVS) events.
pub const POLARITY_EVENT: i16 = 1;
/// Event type of frames.
pub const FRAME_EVENT: i16 = 2;
/// Event type of 6-axis IMU samples.
pub const IMU6_EVENT: i16 = 3;
/// Bytes of a frame event before its pixels.
const FRAME_HEADER_BYTES: usize = 36;
/// Most frames one packet may hold: each decoded frame is a full [`ApsFrame`] (about 180 kB)
/// however small in the file, so without a bound a packet of tiny frames could claim
/// thousands of times its size in memory. cAER writes one frame per packet.
pub const MAX_FRAMES_PER_PACKET: usize = 16;
/// Bytes the reader buffers from its input.
const BUFFER: usize = 64 * 1024;

/// Settings that override the header and bound the memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Aedat3Options {
    /// The sensor `(width, height)` whatever the `#Source` lines say (or when none is known).
    pub size: Option<(u16, u16)>,
    /// Largest packet accepted (`eventCapacity * eventSize`); larger is an error.
    pub max_packet_bytes: u64,
}

impl Default for Aedat3Options {
    fn default() -> Self {
        Self {
            size: None,
            max_packet_bytes: DEFAULT_MAX_PACKET_BYTES,
        }
    }
}

/// Items skipped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat3Skips {
    /// Events whose valid bit is clear.
    pub invalid_events: u64,
    /// Polarity events outside the sensor.
    pub events_out_of_range: u64,
    /// Frames of more than [`APS_MAX_PIXELS`] pixels, or of no pixels.
    pub frames_bad_size: u64,
    /// Frames of 2 channels or more than 4.
    pub frames_unsupported_channels: u64,
    /// Packets of other event types (IMU9, samples, spikes, ...).
    pub packets_other_type: u64,
}

/// What the reader has decoded so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat3Stats {
    /// Bytes consumed, header included.
    pub bytes_read: u64,
    /// Packets read.
    pub packets: u64,
    /// Packets refused with [`Aedat3Error::InvalidPacket`].
    pub invalid_packets: u64,
    /// DVS events handed out.
    pub dvs_events: u64,
    /// APS frames handed out.
    pub frames: u64,
    /// IMU samples handed out.
    pub imu_samples: u64,
    /// Special events handed out.
    pub special_events: u64,
    /// Skipped items, by reason.
    pub skipped: Aedat3Skips,
}

impl Aedat3Stats {
    /// Items skipped or refused in total: invalid packets, invalid and out-of-range events,
    /// unusable frames (packets of other types are not counted: they are not errors).
    pub fn skipped_total(&self) -> u64 {
        let k = &self.skipped;
        self.invalid_packets
            + k.invalid_events
            + k.events_out_of_range
            + k.frames_bad_size
            + k.frames_unsupported_channels
    }
}

/// The header fields of one packet.
#[derive(Debug, Clone, Copy)]
struct PacketHeader {
    event_type: i16,
    event_size: usize,
    overflow: i32,
    number: usize,
}

/// Reads an AEDAT 3.1 file packet by packet, in memory bounded by the largest packet.
///
/// The rules it applies are in the [module documentation](super). Wrap a file in nothing: the
/// reader buffers 64 KiB itself.
pub struct Aedat3Reader<R> {
    input: BufReader<R>,
    header: Aedat3Header,
    options: Aedat3Options,
    stats: Aedat3Stats,
    offset: u64,
    next_index: u64,
    buf: Vec<u8>,
    /// Frames handed back through `out`, to fill again (two at most).
    spare: Vec<Box<ApsFrame>>,
    finished: bool,
}

/// The 64-bit time of a timestamp: cAER's `(tsOverflow << 31) | ts`.
fn time(overflow: i32, ts: i32) -> i64 {
    (i64::from(overflow) << 31) | i64::from(ts & 0x7FFF_FFFF)
}

/// The little-endian `u32` at `at` of `bytes` (0 past its end).
fn u32_at(bytes: &[u8], at: usize) -> u32 {
    bytes
        .get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u32::from_le_bytes)
}

fn i32_at(bytes: &[u8], at: usize) -> i32 {
    u32_at(bytes, at) as i32
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(bytes, at))
}

impl<R: Read> Aedat3Reader<R> {
    /// Parses the header of `reader` with default options.
    pub fn new(reader: R) -> Result<Self, Aedat3Error> {
        Self::with_options(reader, Aedat3Options::default())
    }

    /// Parses the header of `reader`, `options` overriding what it says.
    pub fn with_options(reader: R, options: Aedat3Options) -> Result<Self, Aedat3Error> {
        let mut input = BufReader::with_capacity(BUFFER, reader);
        let size = options.size.filter(|&(w, h)| w > 0 && h > 0);
        let header = parse_header(&mut input, size)?;
        let offset = header.body_offset;
        Ok(Self {
            input,
            header,
            options,
            stats: Aedat3Stats {
                bytes_read: offset,
                ..Aedat3Stats::default()
            },
            offset,
            next_index: 0,
            buf: Vec::new(),
            spare: Vec::new(),
            finished: false,
        })
    }

    /// What the header says.
    pub fn header(&self) -> &Aedat3Header {
        &self.header
    }

    /// What has been decoded so far.
    pub fn stats(&self) -> &Aedat3Stats {
        &self.stats
    }

    /// Reads and decodes the next packet of the file into `out` (cleared first).
    ///
    /// One call, one packet: its events, frames, IMU samples or special events; empty for
    /// other event types (counted). Returns `Ok(false)` at the end of the file. After
    /// [`Aedat3Error::InvalidPacket`] the reader goes on with the next packet; after any other
    /// error every call returns `Ok(false)`.
    pub fn next_packet(&mut self, out: &mut Packet) -> Result<bool, Aedat3Error> {
        for frame in out.frames.drain(..) {
            if self.spare.len() < 2 {
                self.spare.push(frame);
            }
        }
        out.clear();
        if self.finished {
            return Ok(false);
        }
        let (offset, packet) = (self.offset, self.next_index);
        let result = self.read_packet(offset, packet);
        let header = match result {
            Ok(Some(header)) => header,
            Ok(None) => {
                self.finished = true;
                return Ok(false);
            }
            Err(error) => {
                self.finished = true;
                return Err(error);
            }
        };
        let invalid = |reason: String| Aedat3Error::InvalidPacket {
            offset,
            packet,
            event_type: header.event_type,
            reason,
        };
        let wrong_size = |expected: &str| {
            invalid(format!(
                "event size {} for type {}, which needs {expected}",
                header.event_size, header.event_type
            ))
        };
        let events = self
            .buf
            .chunks_exact(header.event_size.max(1))
            .take(header.number);
        let (width, height) = (self.header.width, self.header.height);
        let (stats, spare) = (&mut self.stats, &mut self.spare);
        let result = match header.event_type {
            POLARITY_EVENT if header.event_size != 8 => Err(wrong_size("8")),
            SPECIAL_EVENT if header.event_size != 8 => Err(wrong_size("8")),
            IMU6_EVENT if header.event_size != 36 => Err(wrong_size("36")),
            FRAME_EVENT if header.event_size < FRAME_HEADER_BYTES => Err(wrong_size("36 or more")),
            FRAME_EVENT if header.number > MAX_FRAMES_PER_PACKET => Err(invalid(format!(
                "{} frames in one packet; at most {MAX_FRAMES_PER_PACKET} are decoded (each is a \
                 whole APS frame in memory)",
                header.number
            ))),
            POLARITY_EVENT => {
                for event in events {
                    let data = u32_at(event, 0);
                    let (x, y) = ((data >> 17) as u16, ((data >> 2) & 0x7FFF) as u16);
                    if data & 1 == 0 {
                        stats.skipped.invalid_events += 1;
                    } else if x >= width || y >= height {
                        stats.skipped.events_out_of_range += 1;
                    } else {
                        let t = time(header.overflow, i32_at(event, 4));
                        out.events
                            .push(DvsEvent::new(t, x, height - 1 - y, data & 2 != 0));
                    }
                }
                stats.dvs_events += out.events.len() as u64;
                Ok(())
            }
            SPECIAL_EVENT => {
                for event in events {
                    let data = u32_at(event, 0);
                    if data & 1 == 0 {
                        stats.skipped.invalid_events += 1;
                        continue;
                    }
                    let t_us = time(header.overflow, i32_at(event, 4));
                    out.special.push(SpecialEvent {
                        t_us,
                        address: data,
                    });
                }
                stats.special_events += out.special.len() as u64;
                Ok(())
            }
            IMU6_EVENT => {
                for event in events {
                    if u32_at(event, 0) & 1 == 0 {
                        stats.skipped.invalid_events += 1;
                        continue;
                    }
                    let f = |i: usize| f32_at(event, 8 + 4 * i);
                    out.imu.push(ImuSample {
                        t_us: time(header.overflow, i32_at(event, 4)),
                        accel_g: [f(0), f(1), f(2)],
                        gyro_dps: [f(3), f(4), f(5)],
                        temperature_c: f(6),
                    });
                }
                stats.imu_samples += out.imu.len() as u64;
                Ok(())
            }
            FRAME_EVENT => events
                .map(|event| decode_frame(event, header.overflow, spare, out, stats))
                .find_map(Result::err)
                .map_or(Ok(()), |reason| Err(invalid(reason))),
            _ => {
                stats.skipped.packets_other_type += 1;
                Ok(())
            }
        };
        if let Err(error) = result {
            out.clear();
            self.stats.invalid_packets += 1;
            return Err(error);
        }
        Ok(true)
    }

    /// Reads the next packet header and its events into `self.buf`; `None` at the end.
    fn read_packet(
        &mut self,
        offset: u64,
        packet: u64,
    ) -> Result<Option<PacketHeader>, Aedat3Error> {
        let io = |offset| move |source| Aedat3Error::Io { offset, source };
        let mut head = [0u8; PACKET_HEADER_BYTES];
        let got = read_full(&mut self.input, &mut head).map_err(io(offset))?;
        let truncated = |what, needed, available| Aedat3Error::Truncated {
            offset,
            packet: Some(packet),
            what,
            needed,
            available,
        };
        match got {
            0 => return Ok(None),
            PACKET_HEADER_BYTES => {}
            _ => {
                return Err(truncated(
                    "packet header",
                    PACKET_HEADER_BYTES as u64,
                    got as u64,
                ))
            }
        }
        let event_type = i16::from_le_bytes([head[0], head[1]]);
        let [size, _ts_offset, overflow, capacity, number, _valid] =
            [4, 8, 12, 16, 20, 24].map(|at| i32_at(&head, at));
        let bad = |reason: String| Aedat3Error::InvalidPacketHeader {
            offset,
            packet,
            reason,
        };
        let (Ok(event_size), Ok(capacity), Ok(number)) = (
            u32::try_from(size),
            u32::try_from(capacity),
            u32::try_from(number),
        ) else {
            return Err(bad(format!(
                "eventSize {size}, eventCapacity {capacity}, eventNumber {number}: none may be \
                 negative"
            )));
        };
        if number > capacity {
            return Err(bad(format!(
                "eventNumber {number} exceeds eventCapacity {capacity}"
            )));
        }
        let bytes = u64::from(event_size) * u64::from(capacity);
        let limit = self.options.max_packet_bytes;
        if bytes > limit {
            return Err(Aedat3Error::PacketTooLarge {
                offset,
                packet,
                event_type,
                size: bytes,
                limit,
            });
        }
        let body = offset + PACKET_HEADER_BYTES as u64;
        let want = usize::try_from(bytes).unwrap_or(usize::MAX);
        let got = read_reusing(&mut self.input, want, &mut self.buf).map_err(io(body))? as u64;
        if got < bytes {
            let header = PACKET_HEADER_BYTES as u64;
            return Err(truncated("packet", bytes + header, got + header));
        }
        self.offset = body + bytes;
        self.next_index += 1;
        self.stats.bytes_read = self.offset;
        self.stats.packets += 1;
        Ok(Some(PacketHeader {
            event_type,
            event_size: event_size as usize,
            overflow,
            number: number as usize,
        }))
    }
}

/// Decodes one frame event into `out`, or counts it skipped; an error when its pixels do not
/// fit the event.
fn decode_frame(
    event: &[u8],
    overflow: i32,
    spare: &mut Vec<Box<ApsFrame>>,
    out: &mut Packet,
    stats: &mut Aedat3Stats,
) -> Result<(), String> {
    let info = u32_at(event, 0);
    if info & 1 == 0 {
        stats.skipped.invalid_events += 1;
        return Ok(());
    }
    let channels = ((info >> 1) & 7) as usize;
    let [sof, eof, soe, eoe] = [4, 8, 12, 16].map(|at| time(overflow, i32_at(event, at)));
    let (length_x, length_y) = (i32_at(event, 20), i32_at(event, 24));
    let (Ok(width), Ok(height)) = (u16::try_from(length_x), u16::try_from(length_y)) else {
        stats.skipped.frames_bad_size += 1;
        return Ok(());
    };
    let (w, h) = (usize::from(width), usize::from(height));
    // In u64: the product of two u16 sides may not fit a 32-bit usize.
    let area = u64::from(width) * u64::from(height);
    if area == 0 || area > APS_MAX_PIXELS as u64 {
        stats.skipped.frames_bad_size += 1;
        return Ok(());
    }
    if !matches!(channels, 1 | 3 | 4) {
        stats.skipped.frames_unsupported_channels += 1;
        return Ok(());
    }
    let pixel_bytes = 2 * channels;
    let Some(pixels) = event.get(FRAME_HEADER_BYTES..FRAME_HEADER_BYTES + w * h * pixel_bytes)
    else {
        return Err(format!(
            "a {w}x{h} frame of {channels} channels does not fit its {}-byte event",
            event.len()
        ));
    };
    let mut frame = spare.pop().unwrap_or_default();
    // Samples are 10-bit ADC values shifted left by 6.
    fill_rows_from_top(&mut frame, pixels, w, (pixel_bytes, 2), |px| {
        u16::from_le_bytes([px[0], px[1]]) >> 6
    });
    set_frame_info(&mut frame, (width, height), [sof, eof, soe, eoe]);
    out.frames.push(frame);
    stats.frames += 1;
    Ok(())
}

impl<R> std::fmt::Debug for Aedat3Reader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Aedat3Reader")
            .field("header", &self.header)
            .field("stats", &self.stats)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}
