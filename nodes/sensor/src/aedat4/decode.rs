//! Decompression and decoding of one packet into a [`Packet`]; the same code serves the
//! sequential reader and the parallel workers.
//!
//! The rules are in the [module documentation](super).

use std::io::Read;

use predator_messages::{ApsFrame, DvsEvent, Stamp, APS_MAX_PIXELS};
use zstd::zstd_safe::DCtx;

use crate::packet::{ImuSample, Packet, SpecialEvent};

use super::error::Aedat4Error;
use super::fb::{self, EventPacket, Frame, ImuPacket, TriggerPacket, EVENT_SIZE};
use super::header::{Aedat4Header, Compression, StreamKind};

/// Largest Zstandard window accepted (2^27 = 128 MiB, above the packet limit): a corrupt
/// frame header cannot make the decoder allocate more.
const ZSTD_WINDOW_LOG_MAX: u32 = 27;
/// Frames kept for reuse per decoder.
const SPARE_FRAMES: usize = 2;

/// Where a packet is and what it belongs to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PacketInfo {
    /// Its number, counting from 0 in file order.
    pub index: u64,
    /// Byte offset of its 8-byte header (`i32 streamId, i32 size`).
    pub offset: u64,
    /// The stream it belongs to.
    pub stream_id: i32,
    /// Its size in the file, compressed, without the header.
    pub size: u32,
}

/// Items skipped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat4Skips {
    /// Events with `x` or `y` outside the stream's `sizeX` x `sizeY`.
    pub events_out_of_range: u64,
    /// Frames of more than [`APS_MAX_PIXELS`] pixels.
    pub frames_too_large: u64,
    /// Frames of a pixel format other than 8- or 16-bit with 1, 3 or 4 channels.
    pub frames_unsupported_format: u64,
    /// Packets of streams of kind [`StreamKind::Other`].
    pub packets_other_kind: u64,
}

/// What the reader has decoded so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat4Stats {
    /// Bytes consumed, header included.
    pub bytes_read: u64,
    /// Packets read (decoded, skipped or refused).
    pub packets: u64,
    /// Bytes of packet content after decompression.
    pub decompressed_bytes: u64,
    /// DVS events handed out.
    pub dvs_events: u64,
    /// APS frames handed out.
    pub frames: u64,
    /// IMU samples handed out.
    pub imu_samples: u64,
    /// Triggers handed out (as special events).
    pub triggers: u64,
    /// Packets whose content was refused with an error.
    pub invalid_packets: u64,
    /// Skipped items, by reason.
    pub skipped: Aedat4Skips,
}

impl Aedat4Stats {
    /// Items skipped or refused in total: invalid packets, out-of-range events, unusable
    /// frames (packets of other kinds are not counted: they are not errors).
    pub fn skipped_total(&self) -> u64 {
        let k = &self.skipped;
        self.invalid_packets
            + k.events_out_of_range
            + k.frames_too_large
            + k.frames_unsupported_format
    }

    /// Adds the item counts of `delta` (not `bytes_read` and `packets`, which the reader keeps).
    pub(crate) fn add_decoded(&mut self, delta: &Self) {
        self.decompressed_bytes += delta.decompressed_bytes;
        self.dvs_events += delta.dvs_events;
        self.frames += delta.frames;
        self.imu_samples += delta.imu_samples;
        self.triggers += delta.triggers;
        self.invalid_packets += delta.invalid_packets;
        let (s, d) = (&mut self.skipped, &delta.skipped);
        s.events_out_of_range += d.events_out_of_range;
        s.frames_too_large += d.frames_too_large;
        s.frames_unsupported_format += d.frames_unsupported_format;
        s.packets_other_kind += d.packets_other_kind;
    }
}

/// A packet as read from the file, not yet decompressed.
#[derive(Debug, Default)]
pub(crate) struct RawPacket {
    /// Where it is.
    pub info: PacketInfo,
    /// Its content as stored.
    pub bytes: Vec<u8>,
}

/// Buffers one decoder reuses from packet to packet.
#[derive(Default)]
pub(crate) struct Scratch {
    decompressed: Vec<u8>,
    spare_frames: Vec<Box<ApsFrame>>,
    /// The Zstandard context of the fast path, made on first use.
    zstd: Option<DCtx<'static>>,
}

/// Decodes `raw` into `out` (cleared first, its frames kept for reuse), adding to `stats`.
pub(crate) fn decode(
    header: &Aedat4Header,
    limit: usize,
    raw: &RawPacket,
    scratch: &mut Scratch,
    out: &mut Packet,
    stats: &mut Aedat4Stats,
) -> Result<(), Aedat4Error> {
    for frame in out.frames.drain(..) {
        if scratch.spare_frames.len() < SPARE_FRAMES {
            scratch.spare_frames.push(frame);
        }
    }
    // The events keep their length: the next event packet overwrites them in place rather than
    // zeroing them first (a packet of another kind clears them).
    let events = std::mem::take(&mut out.events);
    out.clear();
    out.events = events;
    let result = decode_into(header, limit, raw, scratch, out, stats);
    if result.is_err() {
        out.clear();
        stats.invalid_packets += 1;
    }
    result
}

/// [`decode`] without the clean-up after an error.
fn decode_into(
    header: &Aedat4Header,
    limit: usize,
    raw: &RawPacket,
    scratch: &mut Scratch,
    out: &mut Packet,
    stats: &mut Aedat4Stats,
) -> Result<(), Aedat4Error> {
    let PacketInfo {
        index: packet,
        offset,
        stream_id,
        ..
    } = raw.info;
    let Some(stream) = header.stream(stream_id) else {
        return Err(Aedat4Error::UnknownStream {
            offset,
            packet,
            stream_id,
        });
    };
    if stream.kind != StreamKind::Events {
        out.events.clear();
    }
    if stream.kind == StreamKind::Other {
        stats.skipped.packets_other_kind += 1;
        return Ok(());
    }
    let Scratch {
        decompressed,
        spare_frames,
        zstd,
    } = scratch;
    let bytes = decompress(header.compression, &raw.bytes, limit, decompressed, zstd).map_err(
        |failure| match failure {
            Failure::TooLarge => Aedat4Error::PacketTooLarge {
                offset,
                packet,
                stream_id,
                limit: limit as u64,
                decompressed: true,
            },
            Failure::Corrupt(reason) => Aedat4Error::Decompression {
                offset,
                packet,
                stream_id,
                compression: header.compression,
                reason,
            },
        },
    )?;
    stats.decompressed_bytes += bytes.len() as u64;
    let invalid = |reason: String| Aedat4Error::InvalidPacket {
        offset,
        packet,
        stream_id,
        type_id: stream.type_id.clone(),
        reason,
    };
    let not_fb =
        |error: fb::RootError| invalid(format!("not a {} FlatBuffer: {error}", stream.type_id));
    match stream.kind {
        StreamKind::Events => {
            let table = fb::root::<EventPacket>(bytes, b"EVTS").map_err(not_fb)?;
            let (width, height) = stream.size.unwrap_or((0, 0));
            decode_events(table.event_bytes(), width, height, out, stats);
        }
        StreamKind::Frames => {
            let table = fb::root::<Frame>(bytes, b"FRME").map_err(not_fb)?;
            decode_frame(&table, spare_frames, out, stats).map_err(invalid)?;
        }
        StreamKind::Imu => {
            let table = fb::root::<ImuPacket>(bytes, b"IMUS").map_err(not_fb)?;
            out.imu.extend(table.elements().map(|imu| ImuSample {
                t_us: imu.timestamp(),
                accel_g: [imu.accel_x(), imu.accel_y(), imu.accel_z()],
                gyro_dps: [imu.gyro_x(), imu.gyro_y(), imu.gyro_z()],
                temperature_c: imu.temperature(),
            }));
            stats.imu_samples += out.imu.len() as u64;
        }
        StreamKind::Triggers => {
            let table = fb::root::<TriggerPacket>(bytes, b"TRIG").map_err(not_fb)?;
            out.special
                .extend(table.elements().map(|trigger| SpecialEvent {
                    t_us: trigger.timestamp(),
                    address: u32::from(trigger.kind() as u8),
                }));
            stats.triggers += out.special.len() as u64;
        }
        StreamKind::Other => {}
    }
    Ok(())
}

/// Why a packet did not decompress.
enum Failure {
    /// It decompresses to more than the limit.
    TooLarge,
    /// The decompressor's message.
    Corrupt(String),
}

/// The content of `raw`, decompressed into `buf` unless it is stored as it is.
///
/// A fast path decodes what DV writes straight into `buf` with reused state; anything it does
/// not expect (another frame layout, a checksum, corrupt or oversized data) goes to the general
/// decoder, whose result and error are what this function returns.
fn decompress<'a>(
    compression: Compression,
    raw: &'a [u8],
    limit: usize,
    buf: &'a mut Vec<u8>,
    zstd: &mut Option<DCtx<'static>>,
) -> Result<&'a [u8], Failure> {
    let fast = match compression {
        Compression::None => return Ok(raw),
        Compression::Lz4 | Compression::Lz4High => lz4_fast(raw, limit, buf),
        Compression::Zstd | Compression::ZstdHigh => zstd_fast(raw, limit, buf, zstd),
    };
    match fast {
        Some(len) => Ok(&buf[..len]),
        None => decompress_general(compression, raw, limit, buf),
    }
}

/// The general decoders, streaming with fresh state: every frame layout the libraries know,
/// and their error messages.
fn decompress_general<'a>(
    compression: Compression,
    raw: &'a [u8],
    limit: usize,
    buf: &'a mut Vec<u8>,
) -> Result<&'a [u8], Failure> {
    buf.clear();
    let room = limit as u64 + 1;
    let corrupt = |error: &dyn std::fmt::Display| Failure::Corrupt(error.to_string());
    match compression {
        Compression::None => return Ok(raw),
        Compression::Lz4 | Compression::Lz4High => {
            lz4_flex::frame::FrameDecoder::new(raw)
                .take(room)
                .read_to_end(buf)
                .map_err(|e| corrupt(&e))?;
        }
        Compression::Zstd | Compression::ZstdHigh => {
            // The C library (the reference decoder, several times faster than a pure-Rust one).
            // One packet is one frame as DV writes it; further frames are read on. The window
            // bound caps the decoder's memory whatever a corrupt header claims.
            let mut decoder =
                zstd::stream::read::Decoder::with_buffer(raw).map_err(|e| corrupt(&e))?;
            decoder
                .window_log_max(ZSTD_WINDOW_LOG_MAX)
                .map_err(|e| corrupt(&e))?;
            decoder
                .take(room)
                .read_to_end(buf)
                .map_err(|e| corrupt(&e))?;
        }
    }
    if buf.len() > limit {
        return Err(Failure::TooLarge);
    }
    Ok(buf)
}

/// Magic number of an LZ4 frame.
const LZ4_MAGIC: u32 = 0x184D_2204;
/// How far back an LZ4 match reaches.
const LZ4_WINDOW: usize = 64 * 1024;

/// LZ4 frames without checksums or dictionary (what DV writes: one frame, linked 64 KiB
/// blocks) decoded block by block into `buf`, each block straight after the previous one so
/// that the last 64 KiB serve as its dictionary; the content's length, or `None` for anything
/// else, including more than `limit` bytes of content.
///
/// `buf` keeps its length (zeroed once) from packet to packet; the content is `buf[..len]`.
pub(crate) fn lz4_fast(mut src: &[u8], limit: usize, buf: &mut Vec<u8>) -> Option<usize> {
    let mut filled = 0;
    while !src.is_empty() {
        let [m0, m1, m2, m3, flg, bd, ref rest @ ..] = *src else {
            return None;
        };
        // FLG: version 01, block independence (bit 5) and content size (bit 3) either way; no
        // block or content checksum, reserved bit or dictionary ID. BD: a block size code 4..=7.
        if u32::from_le_bytes([m0, m1, m2, m3]) != LZ4_MAGIC
            || flg & 0b1101_0111 != 0b0100_0000
            || bd & 0b1000_1111 != 0
            || bd >> 4 < 4
        {
            return None;
        }
        let independent = flg & 0b0010_0000 != 0;
        let max_block = 1usize << (2 * (bd >> 4) + 8);
        let (content_size, rest) = if flg & 0b0000_1000 != 0 {
            let (size, rest) = rest.split_first_chunk::<8>()?;
            (Some(u64::from_le_bytes(*size)), rest)
        } else {
            (None, rest)
        };
        let descriptor = &src[4..src.len() - rest.len()];
        let (&checksum, mut rest) = rest.split_first()?;
        if (xxh32_short(descriptor) >> 8) as u8 != checksum {
            return None;
        }
        let start = filled;
        loop {
            let (word, after) = rest.split_first_chunk::<4>()?;
            let word = u32::from_le_bytes(*word);
            if word == 0 {
                rest = after;
                break;
            }
            let len = (word & 0x7FFF_FFFF) as usize;
            if len > max_block || len > after.len() {
                return None;
            }
            let (block, after) = after.split_at(len);
            rest = after;
            if buf.len() < filled + max_block {
                buf.resize(filled + max_block, 0);
            }
            let (before, room) = buf.split_at_mut(filled);
            let room = &mut room[..max_block];
            if word & 0x8000_0000 != 0 {
                room[..len].copy_from_slice(block);
                filled += len;
            } else {
                let dict = if independent {
                    &[][..]
                } else {
                    &before[start.max(filled.saturating_sub(LZ4_WINDOW))..]
                };
                filled += lz4_flex::block::decompress_into_with_dict(block, room, dict).ok()?;
            }
            if filled > limit {
                return None;
            }
        }
        if content_size.is_some_and(|size| size != (filled - start) as u64) {
            return None;
        }
        src = rest;
    }
    Some(filled)
}

/// XXH32 with seed 0 of fewer than 16 bytes (an LZ4 frame descriptor).
fn xxh32_short(data: &[u8]) -> u32 {
    const P1: u32 = 0x9E37_79B1;
    const P2: u32 = 0x85EB_CA77;
    const P3: u32 = 0xC2B2_AE3D;
    const P4: u32 = 0x27D4_EB2F;
    const P5: u32 = 0x1656_67B1;
    let mut h = P5.wrapping_add(data.len() as u32);
    let (words, tail) = data.as_chunks::<4>();
    for word in words {
        h = h.wrapping_add(u32::from_le_bytes(*word).wrapping_mul(P3));
        h = h.rotate_left(17).wrapping_mul(P4);
    }
    for &byte in tail {
        h = h.wrapping_add(u32::from(byte).wrapping_mul(P5));
        h = h.rotate_left(11).wrapping_mul(P1);
    }
    h ^= h >> 15;
    h = h.wrapping_mul(P2);
    h ^= h >> 13;
    h = h.wrapping_mul(P3);
    h ^ (h >> 16)
}

/// One Zstandard frame that states its content size (what DV writes) decoded in one call into
/// `buf` with a reused context; the content's length, or `None` for anything else: several
/// frames, no content size, more than `limit` bytes, a window above the streaming decoder's
/// bound, an error.
pub(crate) fn zstd_fast(
    src: &[u8],
    limit: usize,
    buf: &mut Vec<u8>,
    context: &mut Option<DCtx<'static>>,
) -> Option<usize> {
    // Frame header: magic, descriptor; a window descriptor unless single-segment.
    let [0x28, 0xB5, 0x2F, 0xFD, descriptor, window, ..] = *src else {
        return None;
    };
    let size = zstd::zstd_safe::get_frame_content_size(src).ok()??;
    let window = if descriptor & 0x20 != 0 {
        size // single segment: the window is the content
    } else {
        let base = 1u64 << (10 + (window >> 3));
        base + base / 8 * u64::from(window & 7)
    };
    if window > 1 << ZSTD_WINDOW_LOG_MAX
        || size > limit as u64
        || zstd::zstd_safe::find_frame_compressed_size(src).ok()? != src.len()
    {
        return None;
    }
    if context.is_none() {
        *context = DCtx::try_create();
    }
    let context = context.as_mut()?;
    buf.clear();
    buf.reserve(size as usize);
    let len = context.decompress(buf, src).ok()?;
    (len as u64 == size).then_some(len)
}

/// One DV event's time, `x`, `y` (as u16: a negative i16 is 0x8000 or more) and polarity.
#[inline(always)]
fn dv_event(event: &[u8; EVENT_SIZE]) -> (i64, u16, u16, bool) {
    let [t0, t1, t2, t3, t4, t5, t6, t7, x0, x1, y0, y1, polarity, ..] = *event;
    let t = i64::from_le_bytes([t0, t1, t2, t3, t4, t5, t6, t7]);
    (
        t,
        u16::from_le_bytes([x0, x1]),
        u16::from_le_bytes([y0, y1]),
        polarity != 0,
    )
}

/// Decodes DV events (16 bytes each) of a `width` x `height` stream into jAER coordinates.
///
/// One pass without branches converts every event, assuming all are inside the sensor; a
/// packet where one is not is converted again, skipping those.
fn decode_events(bytes: &[u8], width: u16, height: u16, out: &mut Packet, stats: &mut Aedat4Stats) {
    let (events, _) = bytes.as_chunks::<EVENT_SIZE>();
    // DV's coordinates are i16: a negative one is 0x8000 or more as a u16.
    let (w, h) = (width.min(0x8000), height.min(0x8000));
    let top = h.wrapping_sub(1);
    // Only growth is zeroed: what is left from the last packet is overwritten.
    out.events.resize(events.len(), DvsEvent::default());
    let mut outside = false;
    for (target, event) in out.events.iter_mut().zip(events) {
        let (t, x, y, on) = dv_event(event);
        outside |= (x >= w) | (y >= h);
        *target = DvsEvent::new(t, x, top.wrapping_sub(y), on);
    }
    if outside {
        out.events.clear();
        let mut skipped = 0;
        for event in events {
            let (t, x, y, on) = dv_event(event);
            if x >= w || y >= h {
                skipped += 1;
                continue;
            }
            out.events.push(DvsEvent::new(t, x, top - y, on));
        }
        stats.skipped.events_out_of_range += skipped;
    }
    stats.dvs_events += out.events.len() as u64;
}

/// Fills the first `w * h` pixels of `frame` from `pixels`: `h` rows of `w` pixels of
/// `pixel_bytes` bytes each, from the top (DV's and cAER's order), into jAER's rows from the
/// bottom. A pixel of one sample of `sample_bytes` is `sample(its bytes)`; one of 3 or 4 (RGB,
/// RGBA) is the mean of its first three samples.
pub(crate) fn fill_rows_from_top(
    frame: &mut ApsFrame,
    pixels: &[u8],
    w: usize,
    (pixel_bytes, sample_bytes): (usize, usize),
    sample: impl Fn(&[u8]) -> u16,
) {
    let h = pixels.len() / (w * pixel_bytes);
    for (row, source) in pixels.chunks_exact(w * pixel_bytes).enumerate() {
        let target = &mut frame.pixels[(h - 1 - row) * w..(h - row) * w];
        for (pixel, px) in target.iter_mut().zip(source.chunks_exact(pixel_bytes)) {
            *pixel = if pixel_bytes == sample_bytes {
                sample(px)
            } else {
                let sum: u32 = px
                    .chunks_exact(sample_bytes)
                    .take(3)
                    .map(|c| u32::from(sample(c)))
                    .sum();
                (sum / 3) as u16
            };
        }
    }
}

/// Sets everything of `frame` but its pixels: its size, its times (`[start of frame, end of
/// frame, start of exposure, end of exposure]`) and a stamp of origin the end of the frame, the
/// rest 0 (the AEDAT 3.1 and 4.0 readers' rule).
pub(crate) fn set_frame_info(frame: &mut ApsFrame, (width, height): (u16, u16), times: [i64; 4]) {
    let [sof, eof, soe, eoe] = times;
    frame.stamp = Stamp {
        origin_t_us: eof,
        ..Stamp::default()
    };
    frame.frame_start_t_us = sof;
    frame.frame_end_t_us = eof;
    frame.exposure_start_t_us = soe;
    frame.exposure_end_t_us = eoe;
    frame.width = width;
    frame.height = height;
    frame.reserved = 0;
}

/// Decodes one DV frame into an [`ApsFrame`] (rows flipped to jAER's bottom-up order, values
/// scaled to 10 bits), or counts it skipped; an inconsistent frame is an error.
fn decode_frame(
    frame: &Frame<'_>,
    spare: &mut Vec<Box<ApsFrame>>,
    out: &mut Packet,
    stats: &mut Aedat4Stats,
) -> Result<(), String> {
    let (size_x, size_y, format) = (frame.size_x(), frame.size_y(), frame.format());
    let (Ok(width), Ok(height)) = (u16::try_from(size_x), u16::try_from(size_y)) else {
        return Err(format!("frame size {size_x}x{size_y}"));
    };
    if width == 0 || height == 0 {
        return Err(format!("frame size {size_x}x{size_y}"));
    }
    // OpenCV type codes: depth in bits 2..0 (0 = 8U, 2 = 16U), channels - 1 above.
    let format_bits = format as u8;
    let depth_bytes = match format_bits & 7 {
        0 => 1,
        2 => 2,
        _ => 0,
    };
    let channels = usize::from(format_bits >> 3) + 1;
    if depth_bytes == 0 || !matches!(channels, 1 | 3 | 4) {
        stats.skipped.frames_unsupported_format += 1;
        return Ok(());
    }
    let (w, h) = (usize::from(width), usize::from(height));
    let pixels = frame.pixels();
    let pixel_bytes = depth_bytes * channels;
    // In u64: the product of two i16 sides and a pixel size may not fit a 32-bit usize.
    let area = u64::from(width) * u64::from(height);
    if pixels.len() as u64 != area * pixel_bytes as u64 {
        return Err(format!(
            "{} pixel bytes for a {w}x{h} frame of format {format} ({pixel_bytes} bytes per pixel)",
            pixels.len()
        ));
    }
    if area > APS_MAX_PIXELS as u64 {
        stats.skipped.frames_too_large += 1;
        return Ok(());
    }
    let mut aps = spare.pop().unwrap_or_default();
    // 8-bit samples up to 10 bits; 16-bit ones are 10-bit values shifted left by 6.
    fill_rows_from_top(
        &mut aps,
        pixels,
        w,
        (pixel_bytes, depth_bytes),
        |px| match depth_bytes {
            1 => u16::from(px[0]) << 2,
            _ => u16::from_le_bytes([px[0], px[1]]) >> 6,
        },
    );
    let (soe, eoe) = (frame.start_of_exposure(), frame.end_of_exposure());
    let (sof, eof) = (frame.start_of_frame(), frame.end_of_frame());
    let (soe, eoe) = if soe == 0 && eoe == 0 {
        (frame.timestamp(), frame.timestamp())
    } else {
        (soe, eoe)
    };
    let (sof, eof) = if sof == 0 && eof == 0 {
        (soe, eoe)
    } else {
        (sof, eof)
    };
    set_frame_info(&mut aps, (width, height), [sof, eof, soe, eoe]);
    out.frames.push(aps);
    stats.frames += 1;
    Ok(())
}
