//! Inputs held for training: one flat buffer of values and one label per input.

use predator_inferencer::SplitMix64;

/// Number of classes of the PRED18 output (`CNN_OUTPUT_NAMES`; class 9 is N, no prey).
pub const CLASSES: usize = 10;

/// Labelled inputs of one side, held in memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Images {
    /// Side of every input (pixels).
    pub side: usize,
    /// The inputs' values, `side²` per input, concatenated (row 0 = top, `0..=1`).
    pub values: Vec<f32>,
    /// One class per input, `0..CLASSES`.
    pub classes: Vec<u8>,
    /// One origin per input (0 DVS histogram, 1 APS frame).
    pub origins: Vec<u8>,
    /// One true bearing per input, in degrees (positive to the right), of its labelled target;
    /// NaN without a target or when unknown. Used by [`side_targets`].
    pub bearings_deg: Vec<f32>,
}

impl Images {
    /// No inputs yet, of `side` pixels.
    pub fn new(side: usize) -> Self {
        Self {
            side,
            ..Self::default()
        }
    }

    /// Appends one input without a known bearing; `values` must hold `side²` values.
    pub fn push(&mut self, values: &[f32], class: u8, origin: u8) {
        self.push_with_bearing(values, class, origin, f32::NAN);
    }

    /// Appends one input whose target lies at `bearing_deg` (degrees, positive to the right;
    /// NaN for none); `values` must hold `side²` values.
    pub fn push_with_bearing(&mut self, values: &[f32], class: u8, origin: u8, bearing_deg: f32) {
        self.values.extend_from_slice(values);
        self.classes.push(class);
        self.origins.push(origin);
        self.bearings_deg.push(bearing_deg);
    }

    /// Number of inputs.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// Whether there is no input.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// Input `i`'s values.
    pub fn input(&self, i: usize) -> &[f32] {
        let n = self.side * self.side;
        &self.values[i * n..(i + 1) * n]
    }

    /// Inputs per class.
    pub fn class_counts(&self) -> [u64; CLASSES] {
        let mut counts = [0u64; CLASSES];
        for &c in &self.classes {
            if let Some(n) = counts.get_mut(usize::from(c)) {
                *n += 1;
            }
        }
        counts
    }

    /// The values of the inputs at `indices`, concatenated (a batch).
    pub fn gather(&self, indices: &[usize]) -> Vec<f32> {
        let mut out = Vec::with_capacity(indices.len() * self.side * self.side);
        for &i in indices {
            out.extend_from_slice(self.input(i));
        }
        out
    }
}

/// Inverse-frequency class weights: `w_c = n / (K · n_c)` for the `K` classes present
/// (`n` inputs in all, `n_c` of class `c`), 0 for an absent class. Every class then weighs
/// as much in the loss as any other, whatever its share (the N class dominates recordings),
/// and the mean weight over the inputs is 1, so the learning rate means the same with or
/// without balancing.
pub fn balanced_weights(counts: &[u64; CLASSES]) -> [f32; CLASSES] {
    let total: u64 = counts.iter().sum();
    let present = counts.iter().filter(|&&c| c > 0).count() as f64;
    let mut weights = [0.0f32; CLASSES];
    for (w, &c) in weights.iter_mut().zip(counts) {
        if c > 0 {
            *w = (total as f64 / (present * c as f64)) as f32;
        }
    }
    weights
}

/// Half the field of view of the DAVIS240, in degrees: the bearing of a target at the edge.
const HALF_FOV_DEG: f32 = 40.5;

/// The training target of one input: a distribution over the 10 classes.
///
/// Without `margin` (or without a bearing, or for N) it is the one-hot class. With `margin`
/// (`0..0.5`) a target's mass is shared between its side (L, C or R) and the neighbouring side
/// towards its bearing, in its size, so that the extractor's eq. 1-5 on the target itself gives
/// the labelled bearing: with mass `p` on the outer side and `1 - p` on C, eq. 1-5 reads
/// `(90 - atan2(1 - p, ±p)) / 90 · 40.5` degrees, so `p / (1 - p) = tan θ` with
/// `θ = |bearing| / 40.5 · 90` degrees. The share is then clamped so that the labelled class
/// keeps at least `0.5 + margin` (and a C target gives at most `0.5 - margin` away): the
/// argmax of the target stays the labelled class. A network trained on these targets
/// (cross-entropy learns their expectation) reads out a continuous bearing, where one-hot
/// targets only give the three side centres (-40.5, 0, +40.5 degrees).
pub fn side_targets(class: u8, bearing_deg: f32, margin: Option<f32>) -> [f32; CLASSES] {
    let mut target = [0.0f32; CLASSES];
    let c = usize::from(class).min(CLASSES - 1);
    target[c] = 1.0;
    let Some(margin) = margin else {
        return target;
    };
    if c == CLASSES - 1 || !bearing_deg.is_finite() {
        return target;
    }
    let (side, size) = (c / 3, c % 3);
    let theta = (bearing_deg.abs() / HALF_FOV_DEG).min(1.0) * std::f32::consts::FRAC_PI_2;
    let outer = theta.sin() / (theta.sin() + theta.cos());
    // The neighbour towards the bearing, and the share of the outer side (L or R).
    let (neighbour, own) = match side {
        // L or R: the rest goes to C.
        0 | 2 => (1, outer.max(0.5 + margin)),
        // C: the rest goes to the side the target leans to.
        _ => (
            if bearing_deg < 0.0 { 0 } else { 2 },
            1.0 - outer.min(0.5 - margin),
        ),
    };
    target[c] = own;
    target[neighbour * 3 + size] = 1.0 - own;
    target
}

/// The order in which epoch `epoch` (0-based) visits `n` inputs: a Fisher-Yates shuffle from a
/// generator seeded by `seed` and the epoch alone, so a resumed run visits the same order as
/// an uninterrupted one.
pub fn epoch_order(n: usize, seed: u64, epoch: usize) -> Vec<usize> {
    let mut rng = SplitMix64::new(
        seed ^ (epoch as u64)
            .wrapping_add(1)
            .wrapping_mul(0xD1B5_4A32_D192_ED03),
    );
    let mut order: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balanced_weights_make_every_present_class_weigh_the_same() {
        let mut counts = [0u64; CLASSES];
        counts[0] = 10;
        counts[9] = 90;
        let w = balanced_weights(&counts);
        assert!((w[0] * 10.0 - w[9] * 90.0).abs() < 1e-3);
        assert_eq!(w[3], 0.0);
        let mean = (w[0] * 10.0 + w[9] * 90.0) / 100.0;
        assert!((mean - 1.0).abs() < 1e-6);
    }

    /// The extractor's eq. 1-5 bearing (degrees) of a distribution, as `predator eval` reads it.
    fn eq_bearing(o: &[f32; CLASSES]) -> f32 {
        let mean3 = |a: usize| (o[a] + o[a + 1] + o[a + 2]) / 3.0;
        let (l, c, r) = (mean3(0), mean3(3), mean3(6));
        let dy = (c - o[9] / 3.0).max(0.0);
        let alpha = dy.atan2(r - l).to_degrees();
        (90.0 - alpha) / 90.0 * HALF_FOV_DEG
    }

    #[test]
    fn side_targets_read_back_as_the_labelled_bearing_and_keep_the_labelled_class_on_top() {
        // C:M at 10 degrees right, L:XL at 30 left, R:S at 35 right: away from the thirds'
        // borders (15.9 degrees) the targets carry the bearing exactly.
        for (class, bearing) in [(4u8, 10.0f32), (2, -30.0), (6, 35.0), (4, -3.0), (3, 0.0)] {
            let t = side_targets(class, bearing, Some(0.05));
            assert!((t.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{t:?}");
            assert!(
                (eq_bearing(&t) - bearing).abs() < 1e-3,
                "{class} {bearing} {t:?}"
            );
            let top = (0..CLASSES).max_by(|&a, &b| t[a].total_cmp(&t[b])).unwrap();
            assert_eq!(top, usize::from(class), "{t:?}");
        }
        // Near a border the labelled class keeps 0.5 + margin.
        let t = side_targets(0, -16.5, Some(0.05));
        assert!(
            (t[0] - 0.55).abs() < 1e-6 && (t[3] - 0.45).abs() < 1e-6,
            "{t:?}"
        );
        // A C target never needs the clamp: its third ends at 15.9 degrees, where the outer
        // side gets 0.41.
        let t = side_targets(5, 15.8, Some(0.05));
        assert!(t[5] > t[8] && (eq_bearing(&t) - 15.8).abs() < 1e-3, "{t:?}");
        // N, an unknown bearing, or no margin: one-hot.
        let mut n = [0.0; CLASSES];
        n[9] = 1.0;
        assert_eq!(side_targets(9, 5.0, Some(0.05)), n);
        let mut l = [0.0; CLASSES];
        l[1] = 1.0;
        assert_eq!(side_targets(1, f32::NAN, Some(0.05)), l);
        assert_eq!(side_targets(1, -20.0, None), l);
    }

    #[test]
    fn an_epoch_order_is_a_permutation_that_depends_on_seed_and_epoch() {
        let a = epoch_order(100, 7, 0);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_eq!(a, epoch_order(100, 7, 0));
        assert_ne!(a, epoch_order(100, 7, 1));
        assert_ne!(a, epoch_order(100, 8, 0));
    }
}
