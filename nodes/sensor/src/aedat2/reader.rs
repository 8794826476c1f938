//! The streaming AEDAT 2.0 reader.

use std::io::Read;

use predator_messages::DvsEvent;

use super::address::{self, APS_FLAG, IMU_WORDS, POLARITY_BIT, READOUT_SHIFT, SPECIAL_BIT};
use super::error::Aedat2Error;
use super::frame::{ApsOutcome, FrameAssembler};
use super::header::{parse_header, Aedat2Header, Chip, ShutterMode};
use super::input::Input;
use crate::packet::{ImuSample, Packet, SpecialEvent};

/// Most records one [`Aedat2Reader::next_packet`] call decodes, so that a body of skipped words
/// cannot keep a call busy for long.
const MAX_RECORDS_PER_CALL: usize = 1 << 20;

/// Settings that override what the header says.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat2Options {
    /// Decode for this chip whatever the `# AEChip:` line says (or when there is none).
    pub chip: Option<Chip>,
    /// The shutter mode for the exposure times of frames; `None` takes it from the header's
    /// `APS.GlobalShutter` preference, or [`ShutterMode::Global`] when there is none.
    pub shutter: Option<ShutterMode>,
    /// End a packet before a record whose time is more than this many µs after the record
    /// before it, or before it: a packet then starts at the record where the time jumps, so
    /// its byte offset says where the jump is. `None` (the default): packets ignore time.
    pub split_at_jump_us: Option<i64>,
}

/// Words skipped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SkipCounts {
    /// DVS events with `raw_x >= width` or `y >= height`.
    pub dvs_out_of_range: u64,
    /// APS reads with `x >= width` or `y >= height`.
    pub aps_out_of_range: u64,
    /// APS reads with readout type 2 (jAER's deprecated "C" read).
    pub aps_bad_readout: u64,
    /// APS reads while no frame was in progress.
    pub aps_outside_frame: u64,
    /// IMU words that did not end up in a complete sample (kind out of order, kind 7, or part of
    /// a sample that another word interrupted or the file cut).
    pub imu_words: u64,
}

impl SkipCounts {
    /// All skipped words.
    pub fn total(&self) -> u64 {
        self.dvs_out_of_range
            + self.aps_out_of_range
            + self.aps_bad_readout
            + self.aps_outside_frame
            + self.imu_words
    }
}

/// What the reader has decoded so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Aedat2Stats {
    /// Bytes consumed, header included.
    pub bytes_read: u64,
    /// 8-byte records decoded.
    pub records: u64,
    /// DVS events handed out.
    pub dvs_events: u64,
    /// APS frames handed out.
    pub frames: u64,
    /// Frames dropped because a new frame started, or the file ended, before their last read.
    pub incomplete_frames: u64,
    /// IMU samples handed out.
    pub imu_samples: u64,
    /// Special (external input) events handed out.
    pub special_events: u64,
    /// Skipped words, by reason.
    pub skipped: SkipCounts,
    /// Timestamp wraps unwrapped (each adds 2^32 µs).
    pub timestamp_wraps: u64,
    /// Steps back in time that were not a wrap; those records are kept with their own time.
    pub backwards_timestamps: u64,
}

/// Unwraps the signed 32-bit timestamps of the records to 64 bits.
#[derive(Debug, Default)]
struct Clock {
    previous: Option<i32>,
    offset: i64,
}

impl Clock {
    /// Whether a record stamped `ts` would be more than `limit_us` after the record before it
    /// once unwrapped, or before it (without taking it).
    fn jumps(&self, ts: i32, limit_us: Option<i64>) -> bool {
        let (Some(limit), Some(previous)) = (limit_us, self.previous) else {
            return false;
        };
        let wraps = previous >= 0 && ts < 0 && ts.wrapping_sub(previous) >= 0;
        let step = i64::from(ts) - i64::from(previous) + if wraps { 1 << 32 } else { 0 };
        step < 0 || step > limit
    }

    fn unwrap(&mut self, ts: i32, stats: &mut Aedat2Stats) -> i64 {
        if let Some(previous) = self.previous {
            if previous >= 0 && ts < 0 && ts.wrapping_sub(previous) >= 0 {
                self.offset = self.offset.saturating_add(1 << 32);
                stats.timestamp_wraps += 1;
            } else if ts < previous {
                stats.backwards_timestamps += 1;
            }
        }
        self.previous = Some(ts);
        self.offset.saturating_add(i64::from(ts))
    }
}

/// An IMU sample in progress.
#[derive(Debug)]
struct PartialImu {
    t_us: i64,
    next_kind: u8,
    raw: [i16; IMU_WORDS],
}

/// Reads an AEDAT 2.0 stream of a DAVIS240 or DAVIS346, packet by packet, in constant memory.
///
/// The rules it applies are in the [module documentation](super). Wrap a file in nothing: the
/// reader buffers 64 KiB itself.
pub struct Aedat2Reader<R> {
    input: Input<R>,
    header: Aedat2Header,
    stats: Aedat2Stats,
    clock: Clock,
    frames: FrameAssembler,
    imu: Option<PartialImu>,
    /// [`Aedat2Options::split_at_jump_us`].
    split_at_jump_us: Option<i64>,
    /// An error found after the packet it ended was handed out.
    pending: Option<Aedat2Error>,
    finished: bool,
}

impl<R: Read> Aedat2Reader<R> {
    /// Parses the header of `reader` with default options.
    pub fn new(reader: R) -> Result<Self, Aedat2Error> {
        Self::with_options(reader, Aedat2Options::default())
    }

    /// Parses the header of `reader`, `options` overriding what it says.
    pub fn with_options(reader: R, options: Aedat2Options) -> Result<Self, Aedat2Error> {
        let mut input = Input::new(reader);
        let header = parse_header(&mut input, options.chip)?;
        let shutter = options.shutter.or(header.shutter).unwrap_or_default();
        let frames = FrameAssembler::new(header.width, header.height, shutter);
        let stats = Aedat2Stats {
            bytes_read: input.offset(),
            ..Aedat2Stats::default()
        };
        Ok(Self {
            input,
            header,
            stats,
            clock: Clock::default(),
            frames,
            imu: None,
            split_at_jump_us: options.split_at_jump_us,
            pending: None,
            finished: false,
        })
    }

    /// What the header says.
    pub fn header(&self) -> &Aedat2Header {
        &self.header
    }

    /// What has been decoded so far.
    pub fn stats(&self) -> &Aedat2Stats {
        &self.stats
    }

    /// Decodes the next stretch of the body into `out` (cleared first).
    ///
    /// Stops when `out` holds `max_events` items (DVS events, IMU samples and special events
    /// together; at least 1), right after an APS frame completes (so a packet has at most one
    /// frame), after 2^20 records, before a record whose time jumps (with
    /// [`Aedat2Options::split_at_jump_us`]; never before the first record of a call), or at
    /// the end of the file. Returns `Ok(false)` only at the
    /// end, with `out` empty; a packet may be empty while more follows (a stretch of skipped
    /// words). A truncated last record is an error returned after the packet before it; after
    /// that error, or the end, every call returns `Ok(false)`. An I/O error may be retried.
    pub fn next_packet(
        &mut self,
        max_events: usize,
        out: &mut Packet,
    ) -> Result<bool, Aedat2Error> {
        for frame in out.frames.drain(..) {
            self.frames.recycle(frame);
        }
        out.clear();
        if let Some(error) = self.pending.take() {
            return Err(error);
        }
        if self.finished {
            return Ok(false);
        }
        let max_items = max_events.max(1);
        let mut records = 0;
        while records < MAX_RECORDS_PER_CALL {
            let have = self.input.fill(8).map_err(|source| Aedat2Error::Io {
                offset: self.input.offset(),
                source,
            })?;
            // Fast path: the run of plain DVS events the buffer holds, decoded in one tight loop
            // (the common case by far); anything else goes through `decode` one record at a time.
            if self.imu.is_none() {
                let room = (max_items - out.items()).min(MAX_RECORDS_PER_CALL - records);
                let used = self.fast_dvs(room, records, out);
                if used > 0 {
                    records += used;
                    self.stats.bytes_read = self.input.offset();
                    if out.items() >= max_items {
                        break;
                    }
                    continue;
                }
            }
            if records > 0 && self.next_record_jumps() {
                break;
            }
            records += 1;
            let Some(record) = self.input.take_record() else {
                self.finish();
                if have > 0 {
                    let error = Aedat2Error::TruncatedBody {
                        offset: self.input.offset(),
                        len: have,
                    };
                    if out.is_empty() {
                        return Err(error);
                    }
                    self.pending = Some(error);
                }
                return Ok(!out.is_empty());
            };
            self.stats.bytes_read = self.input.offset();
            self.stats.records += 1;
            let [a0, a1, a2, a3, t0, t1, t2, t3] = record;
            let addr = u32::from_be_bytes([a0, a1, a2, a3]);
            let t = self
                .clock
                .unwrap(i32::from_be_bytes([t0, t1, t2, t3]), &mut self.stats);
            let frame_done = self.decode(addr, t, out);
            if frame_done || out.items() >= max_items {
                break;
            }
        }
        Ok(true)
    }

    /// Whether the next buffered record's time jumps ([`Aedat2Options::split_at_jump_us`]).
    fn next_record_jumps(&self) -> bool {
        let Some(record) = self.input.available().get(..8) else {
            return false;
        };
        let ts = i32::from_be_bytes([record[4], record[5], record[6], record[7]]);
        self.clock.jumps(ts, self.split_at_jump_us)
    }

    /// Decodes up to `room` consecutive plain DVS event records (no APS, IMU or special word)
    /// from the buffered input into `out`; returns how many records it consumed. It stops
    /// before a record whose time jumps, unless that is the first record of the call (none of
    /// the `before` records consumed so far).
    fn fast_dvs(&mut self, room: usize, before: usize, out: &mut Packet) -> usize {
        let (width, height) = (self.header.width, self.header.height);
        let available = self.input.available();
        let records = (available.len() / 8).min(room);
        let mut used = 0;
        for record in available[..records * 8].chunks_exact(8) {
            let addr = u32::from_be_bytes([record[0], record[1], record[2], record[3]]);
            if addr & (APS_FLAG | SPECIAL_BIT) != 0 {
                break;
            }
            let ts = i32::from_be_bytes([record[4], record[5], record[6], record[7]]);
            if used + before > 0 && self.clock.jumps(ts, self.split_at_jump_us) {
                break;
            }
            let t = self.clock.unwrap(ts, &mut self.stats);
            push_dvs(addr, t, (width, height), &mut self.stats, out);
            used += 1;
        }
        self.stats.records += used as u64;
        self.input.consume(used * 8);
        used
    }

    /// Ends the body: drops what is in progress.
    fn finish(&mut self) {
        self.finished = true;
        if self.frames.abandon() {
            self.stats.incomplete_frames += 1;
        }
        self.drop_partial_imu();
    }

    /// Counts the words of an unfinished IMU sample as skipped.
    fn drop_partial_imu(&mut self) {
        if let Some(partial) = self.imu.take() {
            self.stats.skipped.imu_words += u64::from(partial.next_kind);
        }
    }

    /// Decodes one record into `out`; true when it completed a frame.
    fn decode(&mut self, addr: u32, t: i64, out: &mut Packet) -> bool {
        if address::is_imu(addr) {
            self.decode_imu(addr, t, out);
            return false;
        }
        self.drop_partial_imu();
        let (width, height) = (self.header.width, self.header.height);
        let (raw_x, raw_y) = (address::raw_x(addr), address::raw_y(addr));
        if addr & APS_FLAG != 0 {
            let readout = (addr >> READOUT_SHIFT) & 0b11;
            if readout > address::READOUT_SIGNAL {
                self.stats.skipped.aps_bad_readout += 1;
                return false;
            }
            if raw_x >= width || raw_y >= height {
                self.stats.skipped.aps_out_of_range += 1;
                return false;
            }
            let adc = (addr & address::ADC_BITS) as u16;
            let reset = readout == address::READOUT_RESET;
            match self.frames.read(raw_x, raw_y, reset, adc, t) {
                ApsOutcome::Used => {}
                ApsOutcome::DroppedIncomplete => self.stats.incomplete_frames += 1,
                ApsOutcome::OutsideFrame => self.stats.skipped.aps_outside_frame += 1,
                ApsOutcome::Completed => {
                    if let Some(frame) = self.frames.take_completed() {
                        out.frames.push(frame);
                        self.stats.frames += 1;
                        return true;
                    }
                }
            }
        } else if addr & SPECIAL_BIT != 0 {
            out.special.push(SpecialEvent {
                t_us: t,
                address: addr,
            });
            self.stats.special_events += 1;
        } else {
            push_dvs(addr, t, (width, height), &mut self.stats, out);
        }
        false
    }

    /// Decodes one IMU word.
    fn decode_imu(&mut self, addr: u32, t: i64, out: &mut Packet) {
        let kind = address::imu_kind(addr);
        let value = address::imu_value(addr);
        let expected = self.imu.as_ref().map_or(0, |partial| partial.next_kind);
        if kind != expected {
            self.drop_partial_imu();
            if kind != 0 {
                self.stats.skipped.imu_words += 1;
                return;
            }
        }
        let partial = self.imu.get_or_insert(PartialImu {
            t_us: t,
            next_kind: 0,
            raw: [0; IMU_WORDS],
        });
        partial.raw[usize::from(kind)] = value;
        partial.next_kind = kind + 1;
        if usize::from(partial.next_kind) == IMU_WORDS {
            out.imu.push(ImuSample::from_raw(partial.t_us, partial.raw));
            self.stats.imu_samples += 1;
            self.imu = None;
        }
    }
}

/// Decodes the DVS event word `addr` at time `t` into `out` (x mirrored: jAER stores it from the
/// right), or counts it skipped when it lies outside the `width` x `height` sensor.
#[inline(always)]
fn push_dvs(
    addr: u32,
    t: i64,
    (width, height): (u16, u16),
    stats: &mut Aedat2Stats,
    out: &mut Packet,
) {
    let (raw_x, raw_y) = (address::raw_x(addr), address::raw_y(addr));
    if raw_x >= width || raw_y >= height {
        stats.skipped.dvs_out_of_range += 1;
    } else {
        out.events.push(DvsEvent::new(
            t,
            width - 1 - raw_x,
            raw_y,
            addr & POLARITY_BIT != 0,
        ));
        stats.dvs_events += 1;
    }
}

impl<R> std::fmt::Debug for Aedat2Reader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Aedat2Reader")
            .field("header", &self.header)
            .field("stats", &self.stats)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}
