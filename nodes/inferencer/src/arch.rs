//! The network's architecture: which layers, their sizes, and the shapes that follow.
//!
//! The family is conv-ReLU-pool-FC: the input is one channel of `S x S` (`S` in
//! [`INPUT_SIDES`]); each conv block is a Caffe convolution (cross-correlation, stride 1, zero
//! padding on every side) then ReLU then a 2x2 max pool of stride 2; then fully connected layers,
//! ReLU after every one but the last, and a softmax over the last one's outputs.
//!
//! Pooling follows Caffe's ceil rounding: a map of odd side `h` pools to `(h + 1) / 2`, the last
//! window holding the last row (or column) alone; an even side `h` pools to `h / 2`.

use serde::{Deserialize, Serialize};

/// The input sides the accumulator makes (pixels).
pub const INPUT_SIDES: [usize; 3] = [36, 54, 72];

/// Largest channel count of a conv layer.
pub const MAX_CHANNELS: usize = 1024;

/// Largest conv kernel side (pixels).
pub const MAX_KERNEL: usize = 15;

/// Largest number of outputs of a fully connected layer.
pub const MAX_FC_OUTPUTS: usize = 65_536;

/// The key of the architecture JSON in the safetensors metadata.
pub const ARCH_METADATA_KEY: &str = "predator.arch";

/// One conv block: convolution, ReLU, 2x2 max pool of stride 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvSpec {
    /// Output channels (feature maps), `1..=1024`.
    pub out_channels: usize,
    /// Kernel side in pixels (square kernels), `1..=15`.
    pub kernel: usize,
    /// Zero padding on every side in pixels, `0..kernel`.
    pub padding: usize,
}

/// One fully connected layer (ReLU after it unless it is the last).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FcSpec {
    /// Outputs, `1..=65536`; the last layer's outputs are the class probabilities.
    pub out_features: usize,
}

/// A whole network of the family, as stored in the weights file's metadata.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arch {
    /// Side of the square one-channel input in pixels, one of [`INPUT_SIDES`].
    pub input_side: usize,
    /// The conv blocks, first to last (at least one).
    pub conv: Vec<ConvSpec>,
    /// The fully connected layers, first to last (at least one).
    pub fc: Vec<FcSpec>,
}

/// Why an architecture is not one this crate runs.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ArchError {
    /// The input side is not one the accumulator makes.
    #[error("input side {side} is not one of 36, 54, 72")]
    InputSide {
        /// The side found (pixels).
        side: usize,
    },
    /// No conv block.
    #[error("the network has no conv layer")]
    NoConv,
    /// No fully connected layer.
    #[error("the network has no fully connected layer")]
    NoFc,
    /// A conv layer's channel count is out of range.
    #[error("{layer}: out_channels {value} is not in 1..=1024")]
    Channels {
        /// The layer (`conv1`, ...).
        layer: String,
        /// The value found.
        value: usize,
    },
    /// A conv layer's kernel side is out of range.
    #[error("{layer}: kernel {value} is not in 1..=15")]
    Kernel {
        /// The layer.
        layer: String,
        /// The value found.
        value: usize,
    },
    /// A conv layer's padding is not smaller than its kernel.
    #[error("{layer}: padding {value} is not in 0..{kernel}")]
    Padding {
        /// The layer.
        layer: String,
        /// The value found.
        value: usize,
        /// The layer's kernel side.
        kernel: usize,
    },
    /// A conv layer's input is smaller than its padded kernel.
    #[error("{layer}: its {side}x{side} input is smaller than the kernel {kernel} with padding {padding}")]
    MapTooSmall {
        /// The layer.
        layer: String,
        /// Side of its input map (pixels).
        side: usize,
        /// Its kernel side.
        kernel: usize,
        /// Its padding.
        padding: usize,
    },
    /// A fully connected layer's width is out of range.
    #[error("{layer}: out_features {value} is not in 1..=65536")]
    FcOutputs {
        /// The layer (`fc1`, ...).
        layer: String,
        /// The value found.
        value: usize,
    },
}

/// The shapes of one conv block, derived from the architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvShape {
    /// Input channels.
    pub in_channels: usize,
    /// Output channels.
    pub out_channels: usize,
    /// Input side (pixels).
    pub in_side: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Padding.
    pub padding: usize,
    /// Side of the convolution's output (`in + 2 padding - kernel + 1`).
    pub conv_side: usize,
    /// Side after the pool (`ceil(conv_side / 2)`, Caffe's rounding).
    pub pooled_side: usize,
}

/// The shapes of one fully connected layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FcShape {
    /// Inputs (for the first, the last pooled map flattened channel, row, column).
    pub in_features: usize,
    /// Outputs.
    pub out_features: usize,
}

impl Arch {
    /// PRED18's network for an input of `side` pixels: conv 10@5x5 pad 2, pool, conv 20@5x5
    /// pad 2, pool, FC 100, FC 10.
    pub fn pred18(side: usize) -> Self {
        Self {
            input_side: side,
            conv: vec![
                ConvSpec {
                    out_channels: 10,
                    kernel: 5,
                    padding: 2,
                },
                ConvSpec {
                    out_channels: 20,
                    kernel: 5,
                    padding: 2,
                },
            ],
            fc: vec![FcSpec { out_features: 100 }, FcSpec { out_features: 10 }],
        }
    }

    /// Checks every size (see [`ArchError`]).
    pub fn validate(&self) -> Result<(), ArchError> {
        if !INPUT_SIDES.contains(&self.input_side) {
            return Err(ArchError::InputSide {
                side: self.input_side,
            });
        }
        if self.conv.is_empty() {
            return Err(ArchError::NoConv);
        }
        if self.fc.is_empty() {
            return Err(ArchError::NoFc);
        }
        let mut side = self.input_side;
        for (n, c) in self.conv.iter().enumerate() {
            let layer = conv_name(n);
            if !(1..=MAX_CHANNELS).contains(&c.out_channels) {
                return Err(ArchError::Channels {
                    layer,
                    value: c.out_channels,
                });
            }
            if !(1..=MAX_KERNEL).contains(&c.kernel) {
                return Err(ArchError::Kernel {
                    layer,
                    value: c.kernel,
                });
            }
            if c.padding >= c.kernel {
                return Err(ArchError::Padding {
                    layer,
                    value: c.padding,
                    kernel: c.kernel,
                });
            }
            if side + 2 * c.padding < c.kernel {
                return Err(ArchError::MapTooSmall {
                    layer,
                    side,
                    kernel: c.kernel,
                    padding: c.padding,
                });
            }
            side = (side + 2 * c.padding - c.kernel + 1).div_ceil(2);
        }
        for (n, f) in self.fc.iter().enumerate() {
            if !(1..=MAX_FC_OUTPUTS).contains(&f.out_features) {
                return Err(ArchError::FcOutputs {
                    layer: fc_name(n),
                    value: f.out_features,
                });
            }
        }
        Ok(())
    }

    /// The conv blocks' shapes (for a valid architecture).
    pub fn conv_shapes(&self) -> Vec<ConvShape> {
        let mut side = self.input_side;
        let mut channels = 1;
        self.conv
            .iter()
            .map(|c| {
                let conv_side = (side + 2 * c.padding + 1).saturating_sub(c.kernel);
                let shape = ConvShape {
                    in_channels: channels,
                    out_channels: c.out_channels,
                    in_side: side,
                    kernel: c.kernel,
                    padding: c.padding,
                    conv_side,
                    pooled_side: conv_side.div_ceil(2),
                };
                side = shape.pooled_side;
                channels = c.out_channels;
                shape
            })
            .collect()
    }

    /// The fully connected layers' shapes (for a valid architecture).
    pub fn fc_shapes(&self) -> Vec<FcShape> {
        let mut inputs = self
            .conv_shapes()
            .last()
            .map_or(self.input_side * self.input_side, |s| {
                s.out_channels * s.pooled_side * s.pooled_side
            });
        self.fc
            .iter()
            .map(|f| {
                let shape = FcShape {
                    in_features: inputs,
                    out_features: f.out_features,
                };
                inputs = f.out_features;
                shape
            })
            .collect()
    }

    /// Number of inputs (`input_side²`).
    pub fn inputs(&self) -> usize {
        self.input_side * self.input_side
    }

    /// Number of outputs (classes) of the last layer.
    pub fn outputs(&self) -> usize {
        self.fc.last().map_or(0, |f| f.out_features)
    }

    /// Every tensor the weights file holds: name and shape, in order.
    pub fn tensors(&self) -> Vec<(String, Vec<usize>)> {
        let mut out = Vec::new();
        for (n, s) in self.conv_shapes().iter().enumerate() {
            out.push((
                format!("{}.weight", conv_name(n)),
                vec![s.out_channels, s.in_channels, s.kernel, s.kernel],
            ));
            out.push((format!("{}.bias", conv_name(n)), vec![s.out_channels]));
        }
        for (n, s) in self.fc_shapes().iter().enumerate() {
            out.push((
                format!("{}.weight", fc_name(n)),
                vec![s.out_features, s.in_features],
            ));
            out.push((format!("{}.bias", fc_name(n)), vec![s.out_features]));
        }
        out
    }

    /// Number of parameters (weights and biases).
    pub fn parameters(&self) -> usize {
        self.tensors()
            .iter()
            .map(|(_, s)| s.iter().product::<usize>())
            .sum()
    }

    /// Multiply-adds per frame as the layer sizes say (padding included, the way the network
    /// is usually counted): `conv_side² · out · in · k²` per conv, `in · out` per FC.
    pub fn macs(&self) -> usize {
        let conv: usize = self
            .conv_shapes()
            .iter()
            .map(|s| {
                s.conv_side * s.conv_side * s.out_channels * s.in_channels * s.kernel * s.kernel
            })
            .sum();
        let fc: usize = self
            .fc_shapes()
            .iter()
            .map(|s| s.in_features * s.out_features)
            .sum();
        conv + fc
    }

    /// One line per layer, e.g. `conv1 10@5x5 pad 2: 1x36x36 -> 10x36x36, ReLU, pool -> 10x18x18`.
    pub fn describe(&self) -> String {
        let mut lines = vec![format!("input 1x{0}x{0}", self.input_side)];
        for (n, s) in self.conv_shapes().iter().enumerate() {
            lines.push(format!(
                "{} {}@{}x{} pad {}: {}x{}x{} -> {}x{}x{}, ReLU, max pool 2x2/2 -> {}x{}x{}",
                conv_name(n),
                s.out_channels,
                s.kernel,
                s.kernel,
                s.padding,
                s.in_channels,
                s.in_side,
                s.in_side,
                s.out_channels,
                s.conv_side,
                s.conv_side,
                s.out_channels,
                s.pooled_side,
                s.pooled_side
            ));
        }
        let fcs = self.fc_shapes();
        for (n, s) in fcs.iter().enumerate() {
            let after = if n + 1 == fcs.len() {
                "softmax"
            } else {
                "ReLU"
            };
            lines.push(format!(
                "{} {} -> {}, {after}",
                fc_name(n),
                s.in_features,
                s.out_features
            ));
        }
        lines.join("\n")
    }
}

/// The name of conv layer `n` (0-based): `conv1`, `conv2`, ...
pub fn conv_name(n: usize) -> String {
    format!("conv{}", n + 1)
}

/// The name of fully connected layer `n` (0-based): `fc1`, `fc2`, ...
pub fn fc_name(n: usize) -> String {
    format!("fc{}", n + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pred18_at_36_has_the_papers_shapes_and_about_2_1_million_macs() {
        let arch = Arch::pred18(36);
        arch.validate().expect("valid");
        let c = arch.conv_shapes();
        assert_eq!((c[0].conv_side, c[0].pooled_side), (36, 18));
        assert_eq!((c[1].conv_side, c[1].pooled_side), (18, 9));
        assert_eq!(arch.fc_shapes()[0].in_features, 20 * 9 * 9);
        assert_eq!(arch.macs(), 324_000 + 1_620_000 + 162_000 + 1000);
        assert_eq!(arch.parameters(), 260 + 5020 + 162_100 + 1010);
    }

    #[test]
    fn odd_maps_pool_with_caffes_ceil_rounding() {
        let arch = Arch::pred18(54);
        let c = arch.conv_shapes();
        assert_eq!((c[1].conv_side, c[1].pooled_side), (27, 14));
        assert_eq!(arch.fc_shapes()[0].in_features, 20 * 14 * 14);
    }

    #[test]
    fn an_input_side_of_40_is_refused() {
        assert_eq!(
            Arch::pred18(40).validate(),
            Err(ArchError::InputSide { side: 40 })
        );
    }

    #[test]
    fn padding_as_large_as_the_kernel_is_refused() {
        let mut arch = Arch::pred18(36);
        arch.conv[1].padding = 5;
        assert!(matches!(
            arch.validate(),
            Err(ArchError::Padding { value: 5, .. })
        ));
    }
}
