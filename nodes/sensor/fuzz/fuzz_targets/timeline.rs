//! Shared by the recording targets (included with `#[path]`): what a decoded recording's time
//! must never do to the tools that read it, whatever the file claims.
//!
//! - The rate summary and the jump detection of `predator recording info` stay within their
//!   fixed bounds (a blow-up shows as a crash under `-rss_limit_mb=512`).
//! - A replay paced by the timestamps never schedules a batch more than `max_gap_s / speed`
//!   plus one batch span after the one before it: a gap longer than that is skipped.

use std::time::{Duration, Instant};

use predator_sensor::pacing::{batches, BatchLimits, Pacer, DEFAULT_MAX_GAP_US};
use predator_sensor::timeline::{
    JumpDetector, RateProfile, DEFAULT_MAX_BINS, DEFAULT_MAX_LISTED_JUMPS,
};
use predator_sensor::Packet;

/// The replay's default batch bounds.
const LIMITS: BatchLimits = BatchLimits {
    max_events: 8192,
    max_span_us: 1_000,
};
/// A slow replay: the longest a gap within the limit may be waited out.
const SPEED: f64 = 0.5;

/// The rate summary, the jump detection and a replay's pacer, fed packet by packet.
pub struct Timeline {
    rate: RateProfile,
    jumps: JumpDetector,
    pacer: Pacer,
    /// A fake clock: each batch is published exactly when it is due.
    now: Instant,
    limit: Duration,
    events: u64,
}

impl Timeline {
    pub fn new() -> Self {
        let ahead_us = (DEFAULT_MAX_GAP_US + LIMITS.max_span_us) as f64 / SPEED;
        Self {
            rate: RateProfile::default(),
            jumps: JumpDetector::default(),
            pacer: Pacer::with_max_gap(SPEED, DEFAULT_MAX_GAP_US),
            now: Instant::now(),
            // 1 µs for the rounding of the float seconds.
            limit: Duration::from_secs_f64(ahead_us / 1e6) + Duration::from_micros(1),
            events: 0,
        }
    }

    /// The events of `packet`, which starts at byte `offset` of the file.
    pub fn push(&mut self, packet: &Packet, offset: u64) {
        for e in &packet.events {
            self.rate.push(e.t_us);
            self.jumps.push(e.t_us, offset);
        }
        self.events += packet.events.len() as u64;
        assert!(self.rate.counts().len() <= DEFAULT_MAX_BINS);
        assert!(self.jumps.listed().len() <= DEFAULT_MAX_LISTED_JUMPS);
        assert_eq!(self.rate.counts().iter().sum::<u64>(), self.events);
        for batch in batches(&packet.events, LIMITS) {
            let due = self.pacer.due(batch[0].t_us, self.now);
            assert!(due.at >= self.now, "due before the batch before it");
            assert!(
                due.at - self.now <= self.limit,
                "a batch due {:?} after the one before it",
                due.at - self.now
            );
            self.now = due.at;
        }
    }
}
