//! Training parameters and their validation.

use serde::{Deserialize, Serialize};

/// Largest number of epochs.
pub const MAX_EPOCHS: usize = 10_000;

/// Largest batch (inputs per optimiser step).
pub const MAX_BATCH: usize = 65_536;

/// Smallest and largest peak learning rate.
pub const LR_RANGE: (f64, f64) = (1e-7, 1.0);

/// How the network is trained.
///
/// Optimiser: Adam (β1 0.9, β2 0.999, ε 1e-8, no weight decay; burn's implementation) on the
/// class-weighted cross-entropy of the softmax. Learning rate: cosine decay per step from `lr`
/// at the first step to `lr · final_lr_fraction` at the last step of the last epoch. Class
/// balancing (`balance`): each input's loss is weighted by `n / (K · n_c)` for its class `c`
/// (see [`crate::balanced_weights`]), so every class present counts as much as any other
/// although the N class dominates the recordings; the batch loss is the weighted mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainParams {
    /// Epochs (passes over the training split), `1..=10000`. Default 4: 100k inputs of 36x36 took
    /// 6.1 minutes an epoch (300 inputs/s, test pass included) on the shared 2-core machine.
    pub epochs: usize,
    /// Inputs per optimiser step, `1..=65536`. Default 64. The last batch of an epoch holds the
    /// remainder.
    pub batch: usize,
    /// Peak learning rate of Adam (dimensionless), `1e-7..=1`. Default 0.002.
    pub lr: f64,
    /// Learning rate at the last step as a fraction of `lr`, `0..=1`. Default 0.02.
    pub final_lr_fraction: f64,
    /// Seed of the initial weights and of every epoch's order. Default 0.
    pub seed: u64,
    /// Weight the loss by inverse class frequency. Default true.
    pub balance: bool,
    /// Soft side targets ([`crate::side_targets`]) with this margin, `0..=0.5`: each target's
    /// mass is shared between its side and the neighbouring one so that eq. 1-5 reads its
    /// labelled bearing, its class keeping at least `0.5 + margin`. `None`: one-hot targets.
    /// Default `None`.
    pub soft_sides: Option<f64>,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            epochs: 4,
            batch: 64,
            lr: 0.002,
            final_lr_fraction: 0.02,
            seed: 0,
            balance: true,
            soft_sides: None,
        }
    }
}

/// A training parameter out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// An integer parameter out of range.
    #[error("{param} = {value} is not in {min}..={max}")]
    Count {
        /// The parameter.
        param: &'static str,
        /// Its value.
        value: usize,
        /// Smallest allowed.
        min: usize,
        /// Largest allowed.
        max: usize,
    },
    /// A real parameter out of range (or not finite).
    #[error("{param} = {value} is not in {min}..={max}")]
    Real {
        /// The parameter.
        param: &'static str,
        /// Its value.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
}

impl TrainParams {
    /// Checks every range (see the field docs).
    pub fn validate(&self) -> Result<(), ParamsError> {
        let count = |param, value: usize, max| {
            if (1..=max).contains(&value) {
                Ok(())
            } else {
                Err(ParamsError::Count {
                    param,
                    value,
                    min: 1,
                    max,
                })
            }
        };
        count("epochs", self.epochs, MAX_EPOCHS)?;
        count("batch", self.batch, MAX_BATCH)?;
        let real = |param, value: f64, (min, max): (f64, f64)| {
            if value.is_finite() && (min..=max).contains(&value) {
                Ok(())
            } else {
                Err(ParamsError::Real {
                    param,
                    value,
                    min,
                    max,
                })
            }
        };
        real("lr", self.lr, LR_RANGE)?;
        real("final_lr_fraction", self.final_lr_fraction, (0.0, 1.0))?;
        if let Some(margin) = self.soft_sides {
            real("soft_sides", margin, (0.0, 0.5))?;
        }
        Ok(())
    }

    /// The margin of the soft side targets as the loss uses it.
    pub fn side_margin(&self) -> Option<f32> {
        self.soft_sides.map(|m| m as f32)
    }

    /// The learning rate of step `step` (0-based) of a run of `total` steps: cosine from `lr`
    /// to `lr · final_lr_fraction`.
    pub fn lr_at(&self, step: u64, total: u64) -> f64 {
        let last = total.saturating_sub(1).max(1) as f64;
        let t = (step as f64 / last).clamp(0.0, 1.0);
        let low = self.lr * self.final_lr_fraction;
        low + (self.lr - low) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid() {
        assert_eq!(TrainParams::default().validate(), Ok(()));
    }

    #[test]
    fn a_batch_of_zero_is_refused_naming_the_parameter() {
        let params = TrainParams {
            batch: 0,
            ..TrainParams::default()
        };
        assert!(matches!(
            params.validate(),
            Err(ParamsError::Count {
                param: "batch",
                value: 0,
                ..
            })
        ));
    }

    #[test]
    fn a_nan_learning_rate_is_refused() {
        let params = TrainParams {
            lr: f64::NAN,
            ..TrainParams::default()
        };
        assert!(matches!(
            params.validate(),
            Err(ParamsError::Real { param: "lr", .. })
        ));
    }

    #[test]
    fn the_learning_rate_falls_from_peak_to_the_final_fraction() {
        let params = TrainParams::default();
        assert!((params.lr_at(0, 100) - params.lr).abs() < 1e-12);
        let end = params.lr * params.final_lr_fraction;
        assert!((params.lr_at(99, 100) - end).abs() < 1e-12);
        assert!(params.lr_at(50, 100) < params.lr && params.lr_at(50, 100) > end);
    }
}
