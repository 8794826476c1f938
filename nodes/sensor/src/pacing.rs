//! Replay pacing and batch bounds: when recorded data is due on the wall clock, and how a run of
//! events is cut into batches bounded in count and time span.

use std::time::{Duration, Instant};

use predator_messages::DvsEvent;

/// Maps recording time to wall time at a speed factor (1 = real time).
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    anchor: Option<(i64, Instant)>,
}

impl Pacer {
    /// A pacer at `speed` (> 0, finite) times real time.
    pub fn new(speed: f64) -> Self {
        debug_assert!(speed.is_finite() && speed > 0.0);
        Self {
            speed,
            anchor: None,
        }
    }

    /// When data stamped `t_us` is due. The first call anchors recording time `t_us` at `now`.
    pub fn due(&mut self, t_us: i64, now: Instant) -> Instant {
        let (t0, wall0) = *self.anchor.get_or_insert((t_us, now));
        let ahead_us = (t_us - t0).max(0) as f64 / self.speed;
        wall0 + Duration::from_secs_f64(ahead_us / 1e6)
    }

    /// Forgets the anchor: the next call to [`Self::due`] starts a new timeline (a loop, or time
    /// going backwards in the recording).
    pub fn reanchor(&mut self) {
        self.anchor = None;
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
        while n < rest.len().min(max_events) && rest[n].t_us - first.t_us < limits.max_span_us {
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
            p.due(1_000_000, now),
            now,
            "the first data anchors the timeline"
        );
        assert_eq!(p.due(3_000_000, now), now + Duration::from_secs(1));
        assert_eq!(p.due(500_000, now), now, "earlier data is due at once");
        p.reanchor();
        let later = now + Duration::from_secs(5);
        assert_eq!(p.due(0, later), later);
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
    }
}
