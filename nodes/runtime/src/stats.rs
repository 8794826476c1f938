//! Per-node counters: samples in and out, drops, stale inputs, latency from origin.

use std::cell::{Cell, RefCell};

use predator_messages::{NodeStats, Stamp};

/// Latencies kept for the percentile (the newest ones).
pub const LATENCY_WINDOW: usize = 1024;

/// A ring of the newest latencies, in µs.
#[derive(Debug, Clone)]
pub struct LatencyWindow {
    ring: Vec<f32>,
    next: usize,
    last: f32,
}

impl Default for LatencyWindow {
    fn default() -> Self {
        Self {
            ring: Vec::with_capacity(LATENCY_WINDOW),
            next: 0,
            last: 0.0,
        }
    }
}

impl LatencyWindow {
    /// Adds one latency.
    pub fn record(&mut self, us: f32) {
        self.last = us;
        if self.ring.len() < LATENCY_WINDOW {
            self.ring.push(us);
        } else {
            self.ring[self.next] = us;
        }
        self.next = (self.next + 1) % LATENCY_WINDOW;
    }

    /// The newest latency (0 when none).
    pub fn last(&self) -> f32 {
        self.last
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }

    /// The `q` quantile (0..=1) of the window, nearest rank; 0 when empty.
    pub fn quantile(&self, q: f64) -> f32 {
        if self.ring.is_empty() {
            return 0.0;
        }
        let mut sorted = self.ring.clone();
        let rank = ((q.clamp(0.0, 1.0) * sorted.len() as f64).ceil() as usize).max(1) - 1;
        let (_, v, _) = sorted.select_nth_unstable_by(rank, f32::total_cmp);
        *v
    }
}

/// Detects gaps in a publisher's sequence numbers.
#[derive(Debug, Clone, Copy, Default)]
pub struct SeqTracker {
    last: Option<u64>,
}

impl SeqTracker {
    /// Takes the next `seq` seen and returns how many samples were skipped before it. A `seq` that
    /// does not go forward means the publisher restarted: no gap, tracking starts again.
    pub fn observe(&mut self, seq: u64) -> u64 {
        let gap = match self.last {
            Some(last) if seq > last => seq - last - 1,
            _ => 0,
        };
        self.last = Some(seq);
        gap
    }
}

/// The counters of one node. Ports and the stage loop share them (ports are `!Send`, so a
/// `Cell` is all the synchronisation needed).
#[derive(Debug, Default)]
pub struct Counters {
    samples_in: Cell<u64>,
    samples_out: Cell<u64>,
    dropped: Cell<u64>,
    stale: Cell<u64>,
    rejected: Cell<u64>,
    newest_origin: Cell<Stamp>,
    out_latency: RefCell<LatencyWindow>,
    in_latency: RefCell<LatencyWindow>,
    rates: Cell<(u64, u64, u64)>,
}

impl Counters {
    /// An input sample arrived, with `gap` samples lost before it.
    pub fn received(&self, stamp: &Stamp, gap: u64) {
        self.samples_in.set(self.samples_in.get() + 1);
        self.dropped.set(self.dropped.get() + gap);
        self.newest_origin.set(*stamp);
        self.in_latency
            .borrow_mut()
            .record(crate::clock::micros_since(stamp.origin_host_ns) as f32);
    }

    /// An output sample was published; `origin_host_ns` is the origin it carries.
    pub fn published(&self, origin_host_ns: u64) {
        self.samples_out.set(self.samples_out.get() + 1);
        self.out_latency
            .borrow_mut()
            .record(crate::clock::micros_since(origin_host_ns) as f32);
    }

    /// The stage discarded `n` input samples on purpose (rate limit, backlog).
    pub fn discarded(&self, n: u64) {
        self.dropped.set(self.dropped.get() + n);
    }

    /// An input went past its deadline.
    pub fn went_stale(&self) {
        self.stale.set(self.stale.get() + 1);
    }

    /// An input sample was malformed and skipped.
    pub fn rejected(&self) {
        self.rejected.set(self.rejected.get() + 1);
    }

    /// Samples received so far.
    pub fn samples_in(&self) -> u64 {
        self.samples_in.get()
    }

    /// Samples published so far.
    pub fn samples_out(&self) -> u64 {
        self.samples_out.get()
    }

    /// Fills the counter fields of `stats` (not `stamp`, `node`, `pid`). Rates are over the time
    /// since the previous call, measured by `now_ns`.
    pub fn fill(&self, stats: &mut NodeStats, now_ns: u64) {
        let (t0, in0, out0) = self.rates.get();
        let (inn, out) = (self.samples_in.get(), self.samples_out.get());
        let dt = now_ns.saturating_sub(t0) as f64 / 1e9;
        if t0 != 0 && dt > 0.0 {
            stats.in_rate_hz = ((inn - in0) as f64 / dt) as f32;
            stats.out_rate_hz = ((out - out0) as f64 / dt) as f32;
        }
        self.rates.set((now_ns, inn, out));
        stats.samples_in = inn;
        stats.samples_out = out;
        stats.dropped = self.dropped.get();
        stats.stale = self.stale.get();
        stats.rejected = self.rejected.get();
        // A node that publishes reports latency at its output; a sink at its input.
        let (out_lat, in_lat) = (self.out_latency.borrow(), self.in_latency.borrow());
        let window = if out_lat.is_empty() {
            &in_lat
        } else {
            &out_lat
        };
        stats.last_latency_us = window.last();
        stats.p99_latency_us = window.quantile(0.99);
        stats.stamp.origin_t_us = self.newest_origin.get().origin_t_us;
        stats.stamp.origin_host_ns = self.newest_origin.get().origin_host_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seq_gaps_are_counted_and_restarts_are_not() {
        let mut t = SeqTracker::default();
        assert_eq!(t.observe(5), 0);
        assert_eq!(t.observe(6), 0);
        assert_eq!(t.observe(9), 2);
        assert_eq!(t.observe(0), 0, "publisher restarted");
        assert_eq!(t.observe(1), 0);
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let mut w = LatencyWindow::default();
        assert_eq!(w.quantile(0.99), 0.0);
        for v in 1..=100 {
            w.record(v as f32);
        }
        assert_eq!(w.quantile(0.99), 99.0);
        assert_eq!(w.quantile(0.5), 50.0);
        assert_eq!(w.last(), 100.0);
        for _ in 0..LATENCY_WINDOW {
            w.record(7.0);
        }
        assert_eq!(w.quantile(0.99), 7.0, "old values leave the window");
    }

    #[test]
    fn rates_come_from_the_interval_between_fills() {
        let c = Counters::default();
        let mut s = NodeStats::default();
        c.fill(&mut s, 1_000_000_000);
        for _ in 0..10 {
            c.received(&Stamp::default(), 0);
        }
        c.received(&Stamp::default(), 3);
        c.fill(&mut s, 3_000_000_000);
        assert_eq!(s.samples_in, 11);
        assert_eq!(s.dropped, 3);
        assert!((s.in_rate_hz - 5.5).abs() < 1e-4, "{}", s.in_rate_hz);
    }
}
