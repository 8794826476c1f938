//! The signed DVS event histogram the CNN sees, as jAER's `DvsSubsamplerToFrame`.
//!
//! An event at `(x, y)` of a `width` x `height` sensor falls into bin column
//! `bx = x * side / width` and bin row `by = y * side / height` (integer division per axis: a
//! stretch, no crop; for the DAVIS240 and DAVIS346 sizes this is the same bin as jAER's float
//! `floor(x / width * side)`). ON adds 1, OFF subtracts 1, and the count is clipped to
//! `-color_scale..=color_scale` (jAER clipped negative counts to `+color_scale`, a bug not
//! copied here).
//!
//! Bins are stored, and values written, upright: row 0 is the top of the scene, so the bin
//! `(bx, by)` has index `(side - 1 - by) * side + bx`.

use predator_messages::{DvsEvent, CNN_MAX_SIDE};

use crate::params::Normalization;

/// The value of a bin without events in [`Normalization::SigmaNonzero`]: 127/255, the PNG grey
/// jAER's training images used.
pub const ZERO_COUNT_VALUE: f32 = 127.0 / 255.0;

/// The smallest sigma of both normalisations (jAER: `0.1f / 255`).
pub const SIGMA_FLOOR: f64 = 0.1 / 255.0;

/// The 127/255 grey as `f64`.
const GREY: f64 = 127.0 / 255.0;

/// A `side` x `side` histogram of signed event counts.
#[derive(Debug, Clone)]
pub struct DvsHistogram {
    side: usize,
    color_scale: i32,
    /// Bin column of each sensor column; its length is the sensor width.
    col_of_x: Box<[u16]>,
    /// Index of the first bin of the (upright) bin row of each sensor row; its length is the
    /// sensor height.
    row_offset_of_y: Box<[u32]>,
    /// `side * side` counts, upright.
    counts: Box<[i32]>,
    /// Events added since the last clear.
    events: u32,
}

impl DvsHistogram {
    /// An empty histogram for a `width` x `height` sensor with `side` x `side` bins.
    ///
    /// # Panics
    /// When `width`, `height`, `side` or `color_scale` is 0, when `side` exceeds
    /// [`CNN_MAX_SIDE`] or when `color_scale` exceeds `i32::MAX`.
    pub fn new(width: u16, height: u16, side: u16, color_scale: u32) -> Self {
        assert!(
            width > 0 && height > 0,
            "sensor size {width}x{height} has a zero side"
        );
        assert!(
            side > 0 && usize::from(side) <= CNN_MAX_SIDE,
            "side {side} is out of range 1..={CNN_MAX_SIDE}"
        );
        let color_scale = i32::try_from(color_scale)
            .ok()
            .filter(|c| *c > 0)
            .unwrap_or_else(|| panic!("color_scale {color_scale} is out of range 1..=i32::MAX"));
        let s = usize::from(side);
        let col_of_x = (0..usize::from(width))
            .map(|x| (x * s / usize::from(width)) as u16)
            .collect();
        let row_offset_of_y = (0..usize::from(height))
            .map(|y| ((s - 1 - y * s / usize::from(height)) * s) as u32)
            .collect();
        Self {
            side: s,
            color_scale,
            col_of_x,
            row_offset_of_y,
            counts: vec![0; s * s].into_boxed_slice(),
            events: 0,
        }
    }

    /// Side of the histogram in bins.
    pub fn side(&self) -> u16 {
        self.side as u16
    }

    /// Sensor width in pixels.
    pub fn width(&self) -> u16 {
        self.col_of_x.len() as u16
    }

    /// Sensor height in pixels.
    pub fn height(&self) -> u16 {
        self.row_offset_of_y.len() as u16
    }

    /// The clip limit of a count.
    pub fn color_scale(&self) -> u32 {
        self.color_scale as u32
    }

    /// Events added since the last clear (those outside the sensor not included).
    pub fn event_count(&self) -> u32 {
        self.events
    }

    /// The `side * side` signed counts, upright, row-major.
    pub fn counts(&self) -> &[i32] {
        &self.counts
    }

    /// Upright index of the bin of pixel `(x, y)`, or `None` outside the sensor.
    #[inline(always)]
    pub fn bin_index(&self, x: u16, y: u16) -> Option<usize> {
        let col = *self.col_of_x.get(usize::from(x))?;
        let row = *self.row_offset_of_y.get(usize::from(y))?;
        Some(row as usize + usize::from(col))
    }

    /// Adds one event; false (and nothing added) when it is outside the sensor.
    #[inline(always)]
    pub fn add(&mut self, e: &DvsEvent) -> bool {
        match self.bin_index(e.x, e.y) {
            Some(k) => {
                let delta = if e.is_on() { 1 } else { -1 };
                let c = &mut self.counts[k];
                *c = (*c + delta).clamp(-self.color_scale, self.color_scale);
                self.events += 1;
                true
            }
            None => false,
        }
    }

    /// Adds the event at upright bin `k` (from [`Self::bin_index`]) when `weight`, and only
    /// touches the bin otherwise: a branch-free [`Self::add`] for the accumulator's hot loop.
    #[inline(always)]
    pub(crate) fn add_weighted(&mut self, k: usize, on: bool, weight: bool) {
        let delta = (2 * i32::from(on) - 1) * i32::from(weight);
        let c = &mut self.counts[k];
        // `max`/`min`, not `clamp`: `clamp` checks its bounds on every call.
        *c = (*c + delta).max(-self.color_scale).min(self.color_scale);
        self.events += u32::from(weight);
    }

    /// Adds every event of `events`; returns how many were inside the sensor.
    pub fn add_all(&mut self, events: &[DvsEvent]) -> usize {
        events.iter().filter(|e| self.add(e)).count()
    }

    /// Empties every bin.
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.events = 0;
    }

    /// Writes the normalised `side * side` values, upright, into `out`; each is in `0..=1`.
    ///
    /// # Panics
    /// When `out.len() != side * side`.
    pub fn normalize_into(&self, normalization: Normalization, out: &mut [f32]) {
        assert_eq!(
            out.len(),
            self.counts.len(),
            "output length must be side * side"
        );
        match normalization {
            Normalization::SigmaNonzero => self.sigma_nonzero(out),
            Normalization::LinearAllBins => self.linear_all_bins(out),
        }
    }

    fn sigma_nonzero(&self, out: &mut [f32]) {
        // Integer sums are exact: |count| < 2^31 and at most 72^2 bins.
        let (mut n, mut sum, mut sum2) = (0i64, 0i64, 0i128);
        for &c in self.counts.iter() {
            let c = i64::from(c);
            n += i64::from(c != 0);
            sum += c;
            sum2 += i128::from(c * c);
        }
        if n == 0 {
            out.fill(ZERO_COUNT_VALUE);
            return;
        }
        // Population variance of the non-zero counts: (n sum2 - sum^2) / n^2.
        let var = (n as i128 * sum2 - i128::from(sum) * i128::from(sum)) as f64 / (n * n) as f64;
        let sigma = var.sqrt().max(SIGMA_FLOOR);
        let scale = 1.0 / (6.0 * sigma);
        let offset = 3.0 * sigma * scale; // 0.5, but computed like the rest
        for (o, &c) in out.iter_mut().zip(self.counts.iter()) {
            *o = if c == 0 {
                ZERO_COUNT_VALUE
            } else {
                (f64::from(c) * scale + offset).clamp(0.0, 1.0) as f32
            };
        }
    }

    fn linear_all_bins(&self, out: &mut [f32]) {
        let half_recip = 0.5 / f64::from(self.color_scale);
        let p = |c: i32| (0.5 + f64::from(c) * half_recip).clamp(0.0, 1.0);
        let n = self.counts.len() as f64;
        let mean = self.counts.iter().map(|&c| p(c)).sum::<f64>() / n;
        let var = self
            .counts
            .iter()
            .map(|&c| (p(c) - mean).powi(2))
            .sum::<f64>()
            / n;
        let sigma = var.sqrt().max(SIGMA_FLOOR);
        let scale = 1.0 / (6.0 * sigma);
        for (o, &c) in out.iter_mut().zip(self.counts.iter()) {
            *o = ((p(c) - GREY + 3.0 * sigma) * scale).clamp(0.0, 1.0) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn on(x: u16, y: u16) -> DvsEvent {
        DvsEvent::new(0, x, y, true)
    }

    fn off(x: u16, y: u16) -> DvsEvent {
        DvsEvent::new(0, x, y, false)
    }

    fn values(h: &DvsHistogram, n: Normalization) -> Vec<f32> {
        let mut out = vec![f32::NAN; h.counts().len()];
        h.normalize_into(n, &mut out);
        out
    }

    fn close(a: f32, b: f64) -> bool {
        (f64::from(a) - b).abs() < 1e-6
    }

    #[test]
    fn empty_input_is_all_grey() {
        let h = DvsHistogram::new(240, 180, 36, 200);
        assert!(values(&h, Normalization::SigmaNonzero)
            .iter()
            .all(|v| *v == ZERO_COUNT_VALUE));
        // All bins p = 0.5, sigma at its floor 0.1/255:
        // (0.5 - 127/255 + 0.3/255) / (0.6/255) = 0.8 / 0.6 = 4/3, clipped to 1.
        assert!(values(&h, Normalization::LinearAllBins)
            .iter()
            .all(|v| *v == 1.0));
    }

    #[test]
    fn one_event_lands_in_its_upright_bin_with_the_sigma_floor() {
        let mut h = DvsHistogram::new(240, 180, 36, 200);
        // x 100 -> 100*36/240 = 15; y 7 -> 7*36/180 = 1 -> row 34 from the top.
        assert!(h.add(&on(100, 7)));
        let k = 34 * 36 + 15;
        assert_eq!(h.bin_index(100, 7), Some(k));
        assert_eq!(h.counts()[k], 1);
        assert_eq!(h.counts().iter().filter(|c| **c != 0).count(), 1);
        // One non-zero bin: sigma = 0 -> floor 0.1/255; (1 + 0.3/255) / (0.6/255) > 1 -> 1.
        let v = values(&h, Normalization::SigmaNonzero);
        assert_eq!(v[k], 1.0);
        assert!(v
            .iter()
            .enumerate()
            .all(|(i, v)| i == k || *v == ZERO_COUNT_VALUE));
        let mut h = DvsHistogram::new(240, 180, 36, 200);
        h.add(&off(100, 7));
        assert_eq!(values(&h, Normalization::SigmaNonzero)[k], 0.0);
    }

    #[test]
    fn corners_map_to_the_upright_corners() {
        let h = DvsHistogram::new(240, 180, 36, 200);
        assert_eq!(h.bin_index(0, 0), Some(35 * 36), "bottom-left -> last row");
        assert_eq!(h.bin_index(239, 179), Some(35), "top-right -> first row");
        assert_eq!(
            h.bin_index(6, 4),
            Some(35 * 36),
            "6*36/240 = 0, 4*36/180 = 0"
        );
        assert_eq!(h.bin_index(7, 5), Some(34 * 36 + 1));
        assert_eq!(h.bin_index(240, 0), None);
        assert_eq!(h.bin_index(0, 180), None);
        let h = DvsHistogram::new(240, 180, 72, 200);
        assert_eq!(h.bin_index(239, 179), Some(71));
        assert_eq!(h.bin_index(10, 5), Some(69 * 72 + 3));
    }

    #[test]
    fn counts_clip_at_plus_and_minus_color_scale() {
        let mut h = DvsHistogram::new(240, 180, 36, 200);
        for _ in 0..250 {
            h.add(&on(0, 0));
            h.add(&off(239, 179));
        }
        assert_eq!(h.counts()[h.bin_index(0, 0).unwrap()], 200);
        assert_eq!(h.counts()[h.bin_index(239, 179).unwrap()], -200);
        assert_eq!(h.event_count(), 500);
        // Clipped counts come back from the limit at once.
        h.add(&off(0, 0));
        assert_eq!(h.counts()[h.bin_index(0, 0).unwrap()], 199);
    }

    #[test]
    fn out_of_range_events_are_not_added() {
        let mut h = DvsHistogram::new(240, 180, 36, 200);
        assert!(!h.add(&on(240, 0)));
        assert!(!h.add(&on(0, u16::MAX)));
        assert_eq!(h.event_count(), 0);
        assert!(h.counts().iter().all(|c| *c == 0));
        assert_eq!(h.add_all(&[on(1, 1), on(999, 1)]), 1);
    }

    /// A 4x4 sensor, 2x2 bins, color_scale 2: counts (upright) [2, 0; 0, -1].
    fn small_case() -> DvsHistogram {
        let mut h = DvsHistogram::new(4, 4, 2, 2);
        // Top-left bin: x 0..2, y 2..4. Three ON events, clipped to 2.
        for e in [on(0, 3), on(1, 2), on(1, 3)] {
            h.add(&e);
        }
        // Bottom-right bin: x 2..4, y 0..2. ON then two OFF: -1.
        for e in [on(3, 0), off(2, 1), off(3, 1)] {
            h.add(&e);
        }
        assert_eq!(h.counts(), &[2, 0, 0, -1]);
        h
    }

    #[test]
    fn sigma_nonzero_on_a_hand_computed_case() {
        // Non-zero counts 2 and -1: mean 0.5, sigma 1.5; (c + 4.5) / 9.
        let v = values(&small_case(), Normalization::SigmaNonzero);
        assert!(close(v[0], 6.5 / 9.0), "{v:?}");
        assert_eq!(v[1], ZERO_COUNT_VALUE);
        assert_eq!(v[2], ZERO_COUNT_VALUE);
        assert!(close(v[3], 3.5 / 9.0), "{v:?}");
    }

    #[test]
    fn linear_all_bins_on_a_hand_computed_case() {
        // p = 0.5 + c / 4: [1.0, 0.5, 0.5, 0.25]; mean 0.5625; variance
        // (0.4375^2 + 2 * 0.0625^2 + 0.3125^2) / 4 = 0.07421875; sigma = 0.27243118397.
        // a = (p - 127/255 + 3 sigma) / (6 sigma).
        let v = values(&small_case(), Normalization::LinearAllBins);
        let expected = [0.8070872, 0.5011996, 0.5011996, 0.3482557];
        for (got, want) in v.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{v:?}");
        }
    }

    #[test]
    fn linear_all_bins_clips_outliers() {
        // One bin at +200 among 1296: sigma is small, the bin goes far above 1.
        let mut h = DvsHistogram::new(240, 180, 36, 200);
        for _ in 0..200 {
            h.add(&on(0, 0));
        }
        let v = values(&h, Normalization::LinearAllBins);
        assert_eq!(v[h.bin_index(0, 0).unwrap()], 1.0);
        assert!(v.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn clear_empties_the_bins() {
        let mut h = small_case();
        h.clear();
        assert_eq!(h.counts(), &[0, 0, 0, 0]);
        assert_eq!(h.event_count(), 0);
    }

    #[test]
    #[should_panic(expected = "side * side")]
    fn a_wrong_output_length_panics() {
        small_case().normalize_into(Normalization::SigmaNonzero, &mut [0.0; 5]);
    }

    fn events_strategy() -> impl Strategy<Value = Vec<DvsEvent>> {
        proptest::collection::vec((0u16..250, 0u16..190, any::<bool>()), 0..2000).prop_map(|v| {
            v.into_iter()
                .map(|(x, y, p)| DvsEvent::new(0, x, y, p))
                .collect()
        })
    }

    proptest! {
        #[test]
        fn values_stay_in_unit_range_and_zero_bins_are_grey(
            events in events_strategy(),
            color_scale in 1u32..300,
            side_index in 0usize..3,
        ) {
            let side = crate::params::ALLOWED_SIDES[side_index];
            let mut h = DvsHistogram::new(240, 180, side, color_scale);
            let inside = h.add_all(&events);
            prop_assert_eq!(
                inside,
                events.iter().filter(|e| e.x < 240 && e.y < 180).count()
            );
            let cs = color_scale as i32;
            prop_assert!(h.counts().iter().all(|c| (-cs..=cs).contains(c)));
            for n in [Normalization::SigmaNonzero, Normalization::LinearAllBins] {
                let v = values(&h, n);
                prop_assert!(v.iter().all(|v| (0.0..=1.0).contains(v)), "{:?}", n);
            }
            let v = values(&h, Normalization::SigmaNonzero);
            for (c, v) in h.counts().iter().zip(&v) {
                if *c == 0 {
                    prop_assert_eq!(*v, ZERO_COUNT_VALUE);
                }
            }
        }

        #[test]
        fn flipping_polarities_mirrors_nonzero_bins_around_one_half(events in events_strategy()) {
            let mut h = DvsHistogram::new(240, 180, 36, 200);
            h.add_all(&events);
            let flipped: Vec<DvsEvent> = events
                .iter()
                .map(|e| DvsEvent::new(e.t_us, e.x, e.y, !e.is_on()))
                .collect();
            let mut g = DvsHistogram::new(240, 180, 36, 200);
            g.add_all(&flipped);
            let (a, b) = (
                values(&h, Normalization::SigmaNonzero),
                values(&g, Normalization::SigmaNonzero),
            );
            for ((c, a), b) in h.counts().iter().zip(&a).zip(&b) {
                if *c == 0 {
                    prop_assert_eq!(*a, ZERO_COUNT_VALUE);
                    prop_assert_eq!(*b, ZERO_COUNT_VALUE);
                } else {
                    prop_assert!((a + b - 1.0).abs() < 1e-6, "{} {} {}", c, a, b);
                }
            }
        }
    }
}
