//! Per-node counters: samples in and out, drops, stale inputs, latency from origin.

use std::cell::{Cell, RefCell};

use predator_messages::{NodeStats, Stamp};

/// Linear sub-buckets per octave of a [`LatencyHistogram`]: a percentile is within
/// `1 / LATENCY_SUB_BUCKETS` (6.25%) of the true value, or within 1 µs below 16 µs.
pub const LATENCY_SUB_BUCKETS: usize = 16;
/// Octaves above the linear range (16 µs .. 2^30 µs, about 18 minutes); longer latencies
/// share the last bucket.
const LATENCY_OCTAVES: usize = 26;
/// Buckets of a [`LatencyHistogram`]: 16 of 1 µs, 16 per octave above, one for the rest.
const LATENCY_BUCKETS: usize = LATENCY_SUB_BUCKETS * (1 + LATENCY_OCTAVES) + 1;
/// log2 of [`LATENCY_SUB_BUCKETS`].
const SUB_BITS: u32 = LATENCY_SUB_BUCKETS.trailing_zeros();

/// The latencies of one interval, in µs, in a fixed log-linear histogram (as HdrHistogram
/// does): recording is a few integer operations, never an allocation, and the percentiles come
/// from the counts. The exact smallest and largest values bound every percentile, so one
/// latency alone is reported exactly.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    counts: [u32; LATENCY_BUCKETS],
    total: u32,
    min: f32,
    max: f32,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            counts: [0; LATENCY_BUCKETS],
            total: 0,
            min: f32::INFINITY,
            max: f32::NEG_INFINITY,
        }
    }
}

/// The percentiles of one interval, in µs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LatencyPercentiles {
    /// Latencies recorded.
    pub samples: u32,
    /// Median.
    pub p50: f32,
    /// 90th percentile.
    pub p90: f32,
    /// 99th percentile.
    pub p99: f32,
}

impl LatencyHistogram {
    /// The bucket of `us` (µs, truncated to whole µs; negative and NaN count as 0).
    fn bucket(us: f32) -> usize {
        // `as` saturates: NaN and negatives are 0, huge values u64::MAX.
        let v = us as u64;
        if v < LATENCY_SUB_BUCKETS as u64 {
            return v as usize;
        }
        let octave = 63 - v.leading_zeros(); // >= SUB_BITS
        let shift = octave - SUB_BITS;
        let sub = ((v >> shift) as usize) & (LATENCY_SUB_BUCKETS - 1);
        let index = LATENCY_SUB_BUCKETS * (1 + shift as usize) + sub;
        index.min(LATENCY_BUCKETS - 1)
    }

    /// The upper edge of `bucket` in µs (values in it are below it).
    fn upper_edge(bucket: usize) -> f32 {
        if bucket < LATENCY_SUB_BUCKETS {
            return (bucket + 1) as f32;
        }
        if bucket == LATENCY_BUCKETS - 1 {
            return f32::INFINITY;
        }
        let shift = (bucket / LATENCY_SUB_BUCKETS - 1) as i32;
        let sub = (bucket % LATENCY_SUB_BUCKETS) as f32;
        (LATENCY_SUB_BUCKETS as f32 + sub + 1.0) * 2f32.powi(shift)
    }

    /// Adds one latency in µs.
    pub fn record(&mut self, us: f32) {
        let us = if us.is_nan() { 0.0 } else { us.max(0.0) };
        self.counts[Self::bucket(us)] += 1;
        self.total = self.total.saturating_add(1);
        self.min = self.min.min(us);
        self.max = self.max.max(us);
    }

    /// Latencies recorded since the last [`Self::reset`].
    pub fn len(&self) -> u32 {
        self.total
    }

    /// True when nothing was recorded since the last [`Self::reset`].
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The `q` quantile (0..=1) by nearest rank: the upper edge of the bucket that holds that
    /// rank, within the smallest and largest value recorded; 0 when empty.
    pub fn quantile(&self, q: f64) -> f32 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * f64::from(self.total)).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (bucket, &n) in self.counts.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return Self::upper_edge(bucket).clamp(self.min, self.max);
            }
        }
        self.max
    }

    /// p50, p90 and p99 of what was recorded.
    pub fn percentiles(&self) -> LatencyPercentiles {
        LatencyPercentiles {
            samples: self.total,
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
        }
    }

    /// Forgets every latency: the next interval starts.
    pub fn reset(&mut self) {
        *self = Self::default();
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
    /// Whether an output latency was ever recorded: then the node reports its outputs'.
    timed_output: Cell<bool>,
    last_out_us: Cell<f32>,
    last_in_us: Cell<f32>,
    out_latency: RefCell<LatencyHistogram>,
    in_latency: RefCell<LatencyHistogram>,
    rates: Cell<(u64, u64, u64)>,
}

impl Counters {
    /// An input sample arrived, with `gap` samples lost before it.
    pub fn received(&self, stamp: &Stamp, gap: u64) {
        self.samples_in.set(self.samples_in.get() + 1);
        self.dropped.set(self.dropped.get() + gap);
        self.newest_origin.set(*stamp);
        let us = crate::clock::micros_since(stamp.origin_host_ns) as f32;
        self.last_in_us.set(us);
        self.in_latency.borrow_mut().record(us);
    }

    /// An output sample was published; `origin_host_ns` is the origin it carries, and its
    /// latency is taken now.
    pub fn published(&self, origin_host_ns: u64) {
        self.published_untimed();
        self.output_latency(origin_host_ns, crate::clock::now_host_ns());
    }

    /// An output sample was published whose latency the stage does not count: a repeat of an
    /// older decision (a keep-alive), or one whose latency it records itself with
    /// [`Self::output_latency`].
    pub fn published_untimed(&self) {
        self.samples_out.set(self.samples_out.get() + 1);
    }

    /// The stage's output computed from data the sensor published at `origin_host_ns` left it
    /// at `at_host_ns` (the controller: when the Twist was written to DDS).
    pub fn output_latency(&self, origin_host_ns: u64, at_host_ns: u64) {
        let us = at_host_ns.saturating_sub(origin_host_ns) as f32 / 1000.0;
        self.timed_output.set(true);
        self.last_out_us.set(us);
        self.out_latency.borrow_mut().record(us);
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

    /// Fills the counter fields of `stats` (not `stamp`, `node`, `pid`). Rates and latency
    /// percentiles are over the time since the previous call, measured by `now_ns`; the call
    /// starts the next interval.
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
        // A node whose outputs carry latency reports it there; a sink at its input.
        let (mut out_lat, mut in_lat) =
            (self.out_latency.borrow_mut(), self.in_latency.borrow_mut());
        let (window, last) = if self.timed_output.get() {
            (&*out_lat, self.last_out_us.get())
        } else {
            (&*in_lat, self.last_in_us.get())
        };
        let p = window.percentiles();
        stats.last_latency_us = last;
        stats.p50_latency_us = p.p50;
        stats.p90_latency_us = p.p90;
        stats.p99_latency_us = p.p99;
        stats.latency_samples = p.samples;
        out_lat.reset();
        in_lat.reset();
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
    fn an_empty_interval_has_no_percentiles() {
        let h = LatencyHistogram::default();
        assert!(h.is_empty());
        assert_eq!(h.percentiles(), LatencyPercentiles::default());
    }

    #[test]
    fn one_latency_alone_is_reported_exactly() {
        let mut h = LatencyHistogram::default();
        h.record(1234.5);
        let p = h.percentiles();
        assert_eq!(
            (p.samples, p.p50, p.p90, p.p99),
            (1, 1234.5, 1234.5, 1234.5)
        );
    }

    #[test]
    fn small_latencies_are_resolved_to_the_microsecond() {
        let mut h = LatencyHistogram::default();
        for v in 1..=100 {
            h.record(v as f32 / 10.0); // 0.1 .. 10.0 µs
        }
        // Nearest rank: the 50th of 100 is 5.0 µs, in the bucket [5, 6).
        assert_eq!(h.quantile(0.5), 6.0);
        assert_eq!(h.quantile(0.9), 10.0, "the 90th (9.0) is in [9, 10)");
        assert_eq!(h.quantile(0.99), 10.0, "within the largest value");
        assert_eq!(h.quantile(0.0), 1.0, "the first (0.1) is in [0, 1)");
    }

    #[test]
    fn percentiles_are_within_one_sub_bucket_of_the_true_value() {
        // 1..=100_000 µs: the true p50, p90, p99 by nearest rank are 50_000, 90_000, 99_000.
        let mut h = LatencyHistogram::default();
        for v in 1..=100_000u32 {
            h.record(v as f32);
        }
        let p = h.percentiles();
        assert_eq!(p.samples, 100_000);
        for (got, truth) in [(p.p50, 50_000.0), (p.p90, 90_000.0), (p.p99, 99_000.0)] {
            assert!(got >= truth, "{got} below {truth}");
            assert!(
                got <= truth * (1.0 + 1.0 / LATENCY_SUB_BUCKETS as f32),
                "{got} too far above {truth}"
            );
        }
        assert!(p.p50 <= p.p90 && p.p90 <= p.p99);
    }

    #[test]
    fn out_of_range_latencies_are_counted_never_lost() {
        let mut h = LatencyHistogram::default();
        h.record(f32::NAN);
        h.record(-5.0);
        h.record(1e12); // about 11 days
        h.record(f32::INFINITY);
        assert_eq!(h.len(), 4);
        assert_eq!(h.quantile(0.5), 1.0, "NaN and negatives count as 0");
        assert_eq!(h.quantile(1.0), f32::INFINITY, "the largest, as recorded");
    }

    #[test]
    fn each_bucket_edge_is_above_its_values_and_at_most_one_sub_bucket_away() {
        for v in (0..40).map(|e| 1.5f32.powi(e)) {
            let edge = LatencyHistogram::upper_edge(LatencyHistogram::bucket(v));
            assert!(edge > v.floor(), "{v}: {edge}");
            assert!(
                edge <= (v.floor() + 1.0).max(v * (1.0 + 1.0 / LATENCY_SUB_BUCKETS as f32)),
                "{v}: {edge}"
            );
        }
    }

    #[test]
    fn a_node_reports_the_latency_of_its_last_interval_only() {
        let c = Counters::default();
        let mut s = NodeStats::default();
        for us in [100, 200, 300] {
            c.output_latency(1_000, 1_000 + us * 1000);
        }
        c.fill(&mut s, 1_000_000_000);
        assert_eq!(s.latency_samples, 3);
        let within = 200.0 * (1.0 + 1.0 / LATENCY_SUB_BUCKETS as f32);
        assert!(
            (200.0..=within).contains(&s.p50_latency_us),
            "{}",
            s.p50_latency_us
        );
        assert_eq!((s.p99_latency_us, s.last_latency_us), (300.0, 300.0));
        c.fill(&mut s, 2_000_000_000);
        assert_eq!(s.latency_samples, 0, "a quiet interval has no percentiles");
        assert_eq!(s.p50_latency_us, 0.0);
        assert_eq!(s.last_latency_us, 300.0, "the newest stays");
    }

    #[test]
    fn a_sink_reports_its_input_latency_and_a_publisher_its_output_latency() {
        let c = Counters::default();
        let mut s = NodeStats::default();
        c.received(&Stamp::default(), 0); // origin 0: a huge latency at the input
        c.fill(&mut s, 1);
        assert_eq!(s.latency_samples, 1, "a sink: its input");
        assert!(s.p50_latency_us > 1e6);
        c.received(&Stamp::default(), 0);
        c.published_untimed();
        c.output_latency(0, 5_000);
        c.fill(&mut s, 2);
        assert_eq!(
            (s.latency_samples, s.p50_latency_us),
            (1, 5.0),
            "its output"
        );
        c.received(&Stamp::default(), 0);
        c.fill(&mut s, 3);
        assert_eq!(s.latency_samples, 0, "once timed, always its output");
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
