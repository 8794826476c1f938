//! What a recording's timestamps say over time, in memory bounded by a constant whatever time
//! span the file claims: the event rate ([`RateProfile`], a capped number of bins that merge as
//! the span grows) and the places where time jumps ([`JumpDetector`]: far ahead, or back).
//!
//! A recording controls its own timestamps: an AEDAT 3.1 packet's overflow field alone moves
//! time 2^62 µs ahead, and random words in an AEDAT 2.0 body wrap the clock at every other
//! record. Nothing here grows with the time span; [`summarize`] reads a whole [`Recording`]
//! through both.
//!
//! ```
//! use predator_sensor::timeline::RateProfile;
//! let mut rate = RateProfile::new(100_000, 4);
//! for t_us in [0, 50_000, 150_000, 950_000] {
//!     rate.push(t_us);
//! }
//! // 1 s does not fit 4 bins of 100 ms: the bins merged twice, to 400 ms each.
//! assert_eq!(rate.bin_us(), 400_000);
//! assert_eq!(rate.counts(), &[3, 0, 1]);
//! ```

use std::ops::ControlFlow;

use serde::Serialize;

use crate::recording::{Recording, RecordingError, Truncation};

/// Default width of a rate bin before any merge, in µs of recording time: 100 ms.
pub const DEFAULT_RATE_BIN_US: i64 = 100_000;
/// Default most bins of a [`RateProfile`].
pub const DEFAULT_MAX_BINS: usize = 4096;
/// Default smallest forward step between consecutive events reported as a jump, in µs: 1 s.
pub const DEFAULT_JUMP_US: i64 = 1_000_000;
/// Default most jumps a [`JumpDetector`] lists (all are counted).
pub const DEFAULT_MAX_LISTED_JUMPS: usize = 16;

/// Events per bin of recording time, with at most `max_bins` bins: when an event falls past the
/// last bin, adjacent bins merge in pairs (the width doubles) until it fits.
///
/// Bins start at the first event's time; an event before it (time going backwards) counts in
/// the first bin. Memory is `max_bins` counters and each event costs O(1) amortised: the width
/// doubles at most 64 times.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RateProfile {
    bin_us: i64,
    max_bins: usize,
    origin_us: Option<i64>,
    bins: Vec<u64>,
}

impl RateProfile {
    /// A profile of bins `bin_us` wide (at least 1 µs) at first, at most `max_bins` of them (at
    /// least 2).
    pub fn new(bin_us: i64, max_bins: usize) -> Self {
        Self {
            bin_us: bin_us.max(1),
            max_bins: max_bins.max(2),
            origin_us: None,
            bins: Vec::new(),
        }
    }

    /// Counts an event at `t_us`.
    pub fn push(&mut self, t_us: i64) {
        let origin = *self.origin_us.get_or_insert(t_us);
        // Saturating: the span of two i64 times need not fit an i64.
        let since = t_us.saturating_sub(origin).max(0);
        let mut bin = since / self.bin_us;
        while bin >= self.max_bins as i64 {
            self.merge();
            bin = since / self.bin_us;
        }
        // `bin < max_bins`, so it fits a usize.
        let bin = bin as usize;
        if bin >= self.bins.len() {
            self.bins.resize(bin + 1, 0);
        }
        self.bins[bin] += 1;
    }

    /// Merges adjacent bins in pairs: the width doubles.
    fn merge(&mut self) {
        let merged: Vec<u64> = self.bins.chunks(2).map(|pair| pair.iter().sum()).collect();
        self.bins = merged;
        // Past i64::MAX / 2 one bin spans every possible time from the origin.
        self.bin_us = self.bin_us.saturating_mul(2);
    }

    /// The width of each bin now, in µs.
    pub fn bin_us(&self) -> i64 {
        self.bin_us
    }

    /// Events per bin, from the first event's bin to the last non-empty one.
    pub fn counts(&self) -> &[u64] {
        &self.bins
    }

    /// Events per second in each bin.
    pub fn rates_hz(&self) -> Vec<f64> {
        let per_s = 1e6 / self.bin_us as f64;
        self.bins.iter().map(|&n| n as f64 * per_s).collect()
    }
}

impl Default for RateProfile {
    /// [`DEFAULT_RATE_BIN_US`] and [`DEFAULT_MAX_BINS`].
    fn default() -> Self {
        Self::new(DEFAULT_RATE_BIN_US, DEFAULT_MAX_BINS)
    }
}

/// One jump of a recording's time between two consecutive events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TimeJump {
    /// Byte offset in the file of the packet that holds the later event: in AEDAT 3.1 and 4.0
    /// the file's packet; in AEDAT 2.0 (whose [`Recording`] starts a packet wherever the time
    /// jumps) the record where it jumps.
    pub offset: u64,
    /// Time of the earlier event, µs.
    pub from_t_us: i64,
    /// Time of the later event, µs.
    pub to_t_us: i64,
    /// `to_t_us - from_t_us` (saturating), µs: negative when time went backwards.
    pub delta_us: i64,
}

/// Finds where a recording's time jumps: a forward step between consecutive events longer than
/// a threshold, or any step back. The first `max_listed` jumps are kept, all are counted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JumpDetector {
    threshold_us: i64,
    max_listed: usize,
    last_us: Option<i64>,
    listed: Vec<TimeJump>,
    forward: u64,
    backward: u64,
}

impl JumpDetector {
    /// Reports forward steps longer than `threshold_us` and every step back, listing the first
    /// `max_listed`.
    pub fn new(threshold_us: i64, max_listed: usize) -> Self {
        Self {
            threshold_us: threshold_us.max(0),
            max_listed,
            last_us: None,
            listed: Vec::new(),
            forward: 0,
            backward: 0,
        }
    }

    /// The next event is at `t_us`, in the packet at byte `offset`; the jump to it, if it is one.
    pub fn push(&mut self, t_us: i64, offset: u64) -> Option<TimeJump> {
        let last = self.last_us.replace(t_us)?;
        let delta_us = t_us.saturating_sub(last);
        if delta_us < 0 {
            self.backward += 1;
        } else if delta_us > self.threshold_us {
            self.forward += 1;
        } else {
            return None;
        }
        let jump = TimeJump {
            offset,
            from_t_us: last,
            to_t_us: t_us,
            delta_us,
        };
        if self.listed.len() < self.max_listed {
            self.listed.push(jump);
        }
        Some(jump)
    }

    /// The first jumps, in file order.
    pub fn listed(&self) -> &[TimeJump] {
        &self.listed
    }

    /// Forward jumps longer than the threshold.
    pub fn forward(&self) -> u64 {
        self.forward
    }

    /// Steps back in time.
    pub fn backward(&self) -> u64 {
        self.backward
    }
}

impl Default for JumpDetector {
    /// [`DEFAULT_JUMP_US`] and [`DEFAULT_MAX_LISTED_JUMPS`].
    fn default() -> Self {
        Self::new(DEFAULT_JUMP_US, DEFAULT_MAX_LISTED_JUMPS)
    }
}

/// The time jumps of a recording, as [`summarize`] reports them.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct JumpSummary {
    /// The smallest forward step counted, µs.
    pub threshold_us: i64,
    /// Forward steps longer than the threshold.
    pub forward: u64,
    /// Steps back.
    pub backward: u64,
    /// The first jumps of either kind, in file order (at most [`DEFAULT_MAX_LISTED_JUMPS`]).
    pub first: Vec<TimeJump>,
}

/// The DVS events of a whole recording over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Time of the first event, µs.
    pub first_t_us: Option<i64>,
    /// Time of the last event, µs.
    pub last_t_us: Option<i64>,
    /// ON events.
    pub on_events: u64,
    /// The event rate over time.
    pub rate: RateProfile,
    /// Where time jumps.
    pub jumps: JumpSummary,
    /// Where the file was cut inside a record, if it was.
    pub truncated: Option<Truncation>,
}

/// Reads the rest of `recording`, packet by packet, into a [`Summary`] with the default bins
/// and jump threshold; `progress` gets the bytes read after each packet. Memory is bounded by
/// the largest packet, time by the file's size.
pub fn summarize(
    recording: &mut Recording,
    mut progress: impl FnMut(u64),
) -> Result<Summary, RecordingError> {
    let (mut first, mut last, mut on) = (None, None, 0u64);
    let mut rate = RateProfile::default();
    let mut jumps = JumpDetector::default();
    let mut packet_start = recording.counts().bytes_read;
    recording.for_each_packet(|packet, bytes_read| {
        for e in &packet.events {
            first.get_or_insert(e.t_us);
            last = Some(e.t_us);
            on += u64::from(e.is_on());
            rate.push(e.t_us);
            jumps.push(e.t_us, packet_start);
        }
        packet_start = bytes_read;
        progress(bytes_read);
        ControlFlow::Continue(())
    })?;
    Ok(Summary {
        first_t_us: first,
        last_t_us: last,
        on_events: on,
        rate,
        jumps: JumpSummary {
            threshold_us: DEFAULT_JUMP_US,
            forward: jumps.forward(),
            backward: jumps.backward(),
            first: jumps.listed().to_vec(),
        },
        truncated: recording.truncated(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_profile_merges_bins_instead_of_growing_with_the_span() {
        let mut rate = RateProfile::new(100_000, 64);
        for i in 0..100 {
            rate.push(i * 10_000);
        }
        assert_eq!((rate.bin_us(), rate.counts().len()), (100_000, 10));
        assert!(rate.counts().iter().all(|&n| n == 10));
        assert!(rate.rates_hz().iter().all(|&r| (r - 100.0).abs() < 1e-9));
        // The span a file claims: 2^62 µs, and the extremes of i64.
        rate.push(1 << 62);
        rate.push(i64::MAX);
        rate.push(i64::MIN);
        assert!(rate.counts().len() <= 64, "{}", rate.counts().len());
        assert_eq!(rate.counts().iter().sum::<u64>(), 103, "no event is lost");
        assert_eq!(
            rate.counts()[0],
            101,
            "the first 1 s and the event before it"
        );
        let mut from_min = RateProfile::new(1, 2);
        from_min.push(i64::MIN);
        from_min.push(i64::MAX);
        assert_eq!(from_min.counts().iter().sum::<u64>(), 2);
        assert!(from_min.counts().len() <= 2);
    }

    #[test]
    fn jumps_are_found_forward_past_the_threshold_and_any_step_back() {
        let mut d = JumpDetector::new(1_000, 2);
        assert_eq!(d.push(0, 10), None);
        assert_eq!(d.push(1_000, 10), None, "at the threshold is no jump");
        let ahead = d.push(5_000, 20).unwrap();
        assert_eq!((ahead.offset, ahead.delta_us), (20, 4_000));
        let back = d.push(4_999, 30).unwrap();
        assert_eq!(
            (back.from_t_us, back.to_t_us, back.delta_us),
            (5_000, 4_999, -1)
        );
        assert!(d.push(i64::MAX, 40).is_some());
        assert_eq!(d.push(i64::MIN, 50).unwrap().delta_us, i64::MIN);
        assert_eq!((d.forward(), d.backward()), (2, 2));
        assert_eq!(
            d.listed().len(),
            2,
            "the list is capped, the counts are not"
        );
    }
}
