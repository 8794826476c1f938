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
}

impl Images {
    /// No inputs yet, of `side` pixels.
    pub fn new(side: usize) -> Self {
        Self {
            side,
            ..Self::default()
        }
    }

    /// Appends one input; `values` must hold `side²` values.
    pub fn push(&mut self, values: &[f32], class: u8, origin: u8) {
        self.values.extend_from_slice(values);
        self.classes.push(class);
        self.origins.push(origin);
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
