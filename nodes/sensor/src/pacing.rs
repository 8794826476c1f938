//! Replay pacing and batch bounds: when recorded data is due on the wall clock, and how a run of
//! events is cut into batches bounded in count and time span.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use predator_messages::DvsEvent;

/// Maps recording time to wall time at a speed factor (1 = real time), skipping the gaps a
/// recording's time makes.
///
/// A step forward of more than `max_gap_us` between consecutive timestamps (a camera paused, a
/// corrupt or hostile timestamp hours ahead), and any step back, is not waited out: the pacer
/// re-anchors, so the data after it is due when the data before it was, and [`Pacer::due`]
/// reports the skip once. No due time is ever more than `max_gap_us / speed` after the one
/// before it.
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    max_gap_us: i64,
    anchor: Option<(i64, Instant)>,
    /// The latest timestamp asked about, and when it was due.
    last: Option<(i64, Instant)>,
}

/// A gap in recording time the pacer skipped instead of waiting it out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Skip {
    /// The timestamp before the gap, µs.
    pub from_t_us: i64,
    /// The timestamp after it, µs (below `from_t_us` when time went backwards).
    pub to_t_us: i64,
}

impl Skip {
    /// `to_t_us - from_t_us` (saturating), µs.
    pub fn delta_us(&self) -> i64 {
        self.to_t_us.saturating_sub(self.from_t_us)
    }
}

/// When data is due, and the gap skipped to get there, if one was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Due {
    /// When the data is due on the wall clock.
    pub at: Instant,
    /// The gap before the data, skipped (reported once: asking again about the same time
    /// reports none).
    pub skipped: Option<Skip>,
}

/// Default of the longest gap a [`Pacer`] waits out: 2 s of recording time, in µs.
pub const DEFAULT_MAX_GAP_US: i64 = 2_000_000;

impl Pacer {
    /// A pacer at `speed` (> 0, finite) times real time that skips gaps longer than
    /// [`DEFAULT_MAX_GAP_US`].
    pub fn new(speed: f64) -> Self {
        Self::with_max_gap(speed, DEFAULT_MAX_GAP_US)
    }

    /// A pacer at `speed` (> 0, finite) times real time that skips gaps longer than
    /// `max_gap_us` µs of recording time.
    pub fn with_max_gap(speed: f64, max_gap_us: i64) -> Self {
        debug_assert!(speed.is_finite() && speed > 0.0);
        Self {
            speed,
            max_gap_us: max_gap_us.max(0),
            anchor: None,
            last: None,
        }
    }

    /// When data stamped `t_us` is due. The first call anchors recording time `t_us` at `now`;
    /// a gap longer than the limit since the previous call's time (or a step back) re-anchors
    /// `t_us` at the previous data's due time, and is reported in [`Due::skipped`].
    pub fn due(&mut self, t_us: i64, now: Instant) -> Due {
        let mut skipped = None;
        if let Some((last_us, last_due)) = self.last {
            let step = t_us.saturating_sub(last_us);
            if step < 0 || step > self.max_gap_us {
                skipped = Some(Skip {
                    from_t_us: last_us,
                    to_t_us: t_us,
                });
                self.anchor = Some((t_us, last_due));
            }
        }
        let (t0, wall0) = *self.anchor.get_or_insert((t_us, now));
        // Not negative: a step back re-anchors. Bounded: each step is at most the gap limit.
        let ahead_s = t_us.saturating_sub(t0).max(0) as f64 / self.speed / 1e6;
        let at = Duration::try_from_secs_f64(ahead_s)
            .ok()
            .and_then(|d| wall0.checked_add(d))
            .unwrap_or(wall0);
        self.last = Some((t_us, at));
        Due { at, skipped }
    }

    /// Forgets the anchor: the next call to [`Self::due`] starts a new timeline at its `now` (a
    /// loop of the recording).
    pub fn reanchor(&mut self) {
        self.anchor = None;
        self.last = None;
    }
}

/// Flow control for a replay paced by the pipeline: the next batch may go when every reader that
/// gives credit (a stage publishing how far it has got) is at most `window` batches behind.
///
/// Readers are keyed by process id. One that gave no credit for `stale_after` is forgotten (it
/// died, or was restarted under a new pid), so a dead stage cannot hold the replay forever. With
/// no credit-giving reader known, one batch goes every `stale_after`: enough to be seen by a
/// (re)starting stage, which then gives credit, and no flood for readers that never do (probes).
#[derive(Debug, Clone)]
pub struct CreditGate {
    window: u64,
    stale_after: Duration,
    readers: HashMap<u32, (u64, Instant)>,
    last_sent: Option<Instant>,
}

impl CreditGate {
    /// A gate letting `window` (at least 1) batches be in flight past the slowest reader.
    pub fn new(window: u64, stale_after: Duration) -> Self {
        Self {
            window: window.max(1),
            stale_after,
            readers: HashMap::new(),
            last_sent: None,
        }
    }

    /// Reader `pid` has consumed batch `seq` (credits may arrive out of order).
    pub fn credit(&mut self, pid: u32, seq: u64, now: Instant) {
        let entry = self.readers.entry(pid).or_insert((seq, now));
        entry.0 = entry.0.max(seq);
        entry.1 = now;
    }

    /// Whether batch `next_seq` may be published now.
    pub fn allows(&mut self, next_seq: u64, now: Instant) -> bool {
        let stale_after = self.stale_after;
        self.readers
            .retain(|_, (_, at)| now.saturating_duration_since(*at) < stale_after);
        match self.readers.values().map(|(seq, _)| *seq).min() {
            // `seq` consumed, so `seq + 1 ..= seq + window` may be in flight.
            Some(slowest) => next_seq <= slowest.saturating_add(self.window),
            None => self
                .last_sent
                .is_none_or(|t| now.saturating_duration_since(t) >= stale_after),
        }
    }

    /// A batch was published at `now`.
    pub fn sent(&mut self, now: Instant) {
        self.last_sent = Some(now);
    }

    /// Readers giving credit now.
    pub fn readers(&self) -> usize {
        self.readers.len()
    }
}

/// Bounds of one event batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchLimits {
    /// Most events in a batch.
    pub max_events: usize,
    /// Longest time span (last minus first event) of a batch, in µs.
    pub max_span_us: i64,
}

/// Cuts `events` (time-ordered) into consecutive batches that respect `limits`; each batch has at
/// least one event.
pub fn batches(events: &[DvsEvent], limits: BatchLimits) -> impl Iterator<Item = &[DvsEvent]> {
    let max_events = limits.max_events.max(1);
    let mut rest = events;
    std::iter::from_fn(move || {
        let first = rest.first()?;
        let mut n = 1;
        // Saturating: a recording's timestamps may be anything, i64::MIN and i64::MAX included.
        while n < rest.len().min(max_events)
            && rest[n].t_us.saturating_sub(first.t_us) < limits.max_span_us
        {
            n += 1;
        }
        let (batch, tail) = rest.split_at(n);
        rest = tail;
        Some(batch)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_is_due_at_its_recording_time_scaled_by_speed() {
        let now = Instant::now();
        let mut p = Pacer::new(2.0);
        assert_eq!(
            p.due(1_000_000, now).at,
            now,
            "the first data anchors the timeline"
        );
        let second = now + Duration::from_secs(1);
        assert_eq!(
            p.due(3_000_000, now),
            Due {
                at: second,
                skipped: None
            }
        );
        p.reanchor();
        let later = now + Duration::from_secs(5);
        assert_eq!(p.due(0, later).at, later);
    }

    #[test]
    fn a_gap_longer_than_the_limit_or_a_step_back_is_skipped_once_not_slept() {
        let now = Instant::now();
        let s = Duration::from_secs;
        let mut p = Pacer::with_max_gap(1.0, 2_000_000);
        assert_eq!(p.due(0, now).at, now);
        // 2 s is within the limit: waited.
        assert_eq!(
            p.due(2_000_000, now),
            Due {
                at: now + s(2),
                skipped: None
            }
        );
        // Hours ahead (an AEDAT 3.1 overflow jump): due when the data before it was.
        let far = 2_000_000 + (1 << 40);
        let gap = Skip {
            from_t_us: 2_000_000,
            to_t_us: far,
        };
        assert_eq!(
            p.due(far, now),
            Due {
                at: now + s(2),
                skipped: Some(gap)
            }
        );
        assert_eq!(gap.delta_us(), 1 << 40);
        assert_eq!(
            p.due(far, now + s(1)),
            Due {
                at: now + s(2),
                skipped: None
            },
            "asked again (the data is held), the gap is not reported twice"
        );
        assert_eq!(p.due(far + 1_000_000, now).at, now + s(3), "paced after it");
        // Back in time: re-anchored at the previous due time, not due at once for ever after.
        let back = p.due(0, now);
        assert_eq!(back.at, now + s(3));
        assert_eq!(back.skipped.map(|k| k.delta_us()), Some(-far - 1_000_000));
        assert_eq!(p.due(1_000_000, now).at, now + s(4));
        // The extremes of i64 neither panic nor go past the limit.
        let mut p = Pacer::with_max_gap(0.001, 2_000_000);
        let mut previous = p.due(i64::MIN, now).at;
        for t in [i64::MIN + 2_000_000, i64::MAX, 0, i64::MAX - 1, i64::MAX] {
            let at = p.due(t, now).at;
            assert!(at <= previous + s(2000), "{t}");
            previous = at;
        }
    }

    #[test]
    fn the_gate_keeps_the_slowest_credit_giver_within_the_window() {
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let mut g = CreditGate::new(2, Duration::from_secs(1));
        // Nobody gives credit yet: one batch, then one per second.
        assert!(g.allows(0, t0));
        g.sent(t0);
        assert!(!g.allows(1, ms(10)));
        assert!(g.allows(1, ms(1000)));
        g.sent(ms(1000));
        // Two readers: the slower one sets the pace.
        g.credit(10, 1, ms(1001));
        g.credit(20, 0, ms(1001));
        assert_eq!(g.readers(), 2);
        assert!(
            g.allows(2, ms(1002)),
            "0 consumed: 1 and 2 may be in flight"
        );
        assert!(!g.allows(3, ms(1002)));
        g.credit(20, 1, ms(1003));
        assert!(g.allows(3, ms(1003)));
        // A credit arriving late does not move a reader back.
        g.credit(20, 0, ms(1004));
        assert!(g.allows(3, ms(1004)));
        // Reader 20 dies: after a second without its credit, reader 10 alone sets the pace.
        g.credit(10, 5, ms(1500));
        assert!(!g.allows(6, ms(1500)));
        assert!(g.allows(6, ms(2004)));
        assert!(g.allows(7, ms(2004)));
        assert!(!g.allows(8, ms(2004)));
    }

    #[test]
    fn batches_respect_count_and_span_and_lose_nothing() {
        let events: Vec<DvsEvent> = (0..100)
            .map(|i| DvsEvent::new(i * 100, 0, 0, true))
            .collect();
        let limits = BatchLimits {
            max_events: 7,
            max_span_us: 1_000,
        };
        let cut: Vec<&[DvsEvent]> = batches(&events, limits).collect();
        assert!(cut.iter().all(|b| !b.is_empty() && b.len() <= 7));
        assert!(cut.iter().all(|b| b[b.len() - 1].t_us - b[0].t_us < 1_000));
        assert_eq!(cut.iter().map(|b| b.len()).sum::<usize>(), 100);
        let by_span: Vec<usize> = batches(
            &events,
            BatchLimits {
                max_events: 1000,
                max_span_us: 1_000,
            },
        )
        .map(<[DvsEvent]>::len)
        .collect();
        assert_eq!(by_span, vec![10; 10]);
        assert_eq!(batches(&[], limits).count(), 0);
        // The extremes of a hostile file's time: no overflow, and the jumps cut batches.
        let extremes: Vec<DvsEvent> = [i64::MIN, i64::MAX, i64::MIN, i64::MIN + 1]
            .map(|t| DvsEvent::new(t, 0, 0, true))
            .to_vec();
        let cut: Vec<usize> = batches(&extremes, limits).map(<[DvsEvent]>::len).collect();
        assert_eq!(
            cut,
            vec![1, 3],
            "back in time stays in a batch, as it always did"
        );
    }
}
