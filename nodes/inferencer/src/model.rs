//! The model: an architecture and its weights, checked once when built.

use crate::arch::{Arch, ArchError};

/// Weights and biases of one layer, row-major in Caffe order: a conv weight is
/// `[out][in][kh][kw]`, an FC weight `[out][in]` with `in` flattened channel, row, column.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// The weights, row-major in the order above.
    pub weight: Vec<f32>,
    /// One bias per output.
    pub bias: Vec<f32>,
}

/// A network of the conv-ReLU-pool-FC family with its weights, every size and value checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    arch: Arch,
    conv: Vec<Layer>,
    fc: Vec<Layer>,
}

/// Why weights do not make a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The architecture is not one this crate runs.
    #[error("architecture: {0}")]
    Arch(#[from] ArchError),
    /// The number of layers differs from the architecture's.
    #[error("{kind} layers: {found} given, the architecture has {expected}")]
    LayerCount {
        /// `conv` or `fc`.
        kind: &'static str,
        /// Layers in the architecture.
        expected: usize,
        /// Layers given.
        found: usize,
    },
    /// A tensor has the wrong number of values.
    #[error("tensor {tensor}: {found} values, its shape {shape:?} needs {expected}")]
    Length {
        /// The tensor (`conv1.weight`, ...).
        tensor: String,
        /// Its shape in the architecture.
        shape: Vec<usize>,
        /// Values it needs.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A tensor holds NaN or an infinity.
    #[error("tensor {tensor}: value {value} at index {index} is not finite")]
    NonFinite {
        /// The tensor.
        tensor: String,
        /// Flat index of the first bad value.
        index: usize,
        /// The value.
        value: f32,
    },
}

/// What `predator model info` prints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelInfo {
    /// One line per layer ([`Arch::describe`]).
    pub architecture: String,
    /// Weights and biases.
    pub parameters: usize,
    /// Multiply-adds per frame ([`Arch::macs`]).
    pub macs_per_frame: usize,
}

impl std::fmt::Display for ModelInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.architecture)?;
        writeln!(f, "parameters: {}", self.parameters)?;
        write!(f, "multiply-adds per frame: {}", self.macs_per_frame)
    }
}

impl Model {
    /// Builds a model, checking the architecture, every tensor's length and that every value is
    /// finite.
    pub fn new(arch: Arch, conv: Vec<Layer>, fc: Vec<Layer>) -> Result<Self, ModelError> {
        arch.validate()?;
        if conv.len() != arch.conv.len() {
            return Err(ModelError::LayerCount {
                kind: "conv",
                expected: arch.conv.len(),
                found: conv.len(),
            });
        }
        if fc.len() != arch.fc.len() {
            return Err(ModelError::LayerCount {
                kind: "fc",
                expected: arch.fc.len(),
                found: fc.len(),
            });
        }
        let model = Self { arch, conv, fc };
        let shapes = model.arch.tensors();
        for ((name, shape), values) in shapes.into_iter().zip(model.tensor_values()) {
            let expected: usize = shape.iter().product();
            if values.len() != expected {
                return Err(ModelError::Length {
                    tensor: name,
                    shape,
                    expected,
                    found: values.len(),
                });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ModelError::NonFinite {
                    tensor: name,
                    index,
                    value,
                });
            }
        }
        Ok(model)
    }

    /// A model with seeded random weights (uniform, scaled by `1/sqrt(fan_in)` so activations
    /// stay of order one) for tests and benches; the same seed gives the same weights on every
    /// machine.
    pub fn random(arch: &Arch, seed: u64) -> Result<Self, ModelError> {
        arch.validate()?;
        let mut rng = SplitMix64::new(seed);
        let mut layer = |fan_in: usize, weights: usize, biases: usize| {
            let scale = 1.0 / (fan_in as f32).sqrt();
            Layer {
                weight: (0..weights).map(|_| rng.symmetric() * scale).collect(),
                bias: (0..biases).map(|_| rng.symmetric() * 0.1).collect(),
            }
        };
        let conv = arch
            .conv_shapes()
            .iter()
            .map(|s| {
                let fan_in = s.in_channels * s.kernel * s.kernel;
                layer(fan_in, s.out_channels * fan_in, s.out_channels)
            })
            .collect();
        let fc = arch
            .fc_shapes()
            .iter()
            .map(|s| {
                layer(
                    s.in_features,
                    s.in_features * s.out_features,
                    s.out_features,
                )
            })
            .collect();
        Self::new(arch.clone(), conv, fc)
    }

    /// The architecture.
    pub fn arch(&self) -> &Arch {
        &self.arch
    }

    /// The conv layers' weights, first to last.
    pub fn conv(&self) -> &[Layer] {
        &self.conv
    }

    /// The fully connected layers' weights, first to last.
    pub fn fc(&self) -> &[Layer] {
        &self.fc
    }

    /// Architecture text, parameter count and multiply-adds per frame.
    pub fn info(&self) -> ModelInfo {
        ModelInfo {
            architecture: self.arch.describe(),
            parameters: self.arch.parameters(),
            macs_per_frame: self.arch.macs(),
        }
    }

    /// Every tensor's values in the order of [`Arch::tensors`].
    pub fn tensor_values(&self) -> Vec<&[f32]> {
        self.conv
            .iter()
            .chain(&self.fc)
            .flat_map(|l| [l.weight.as_slice(), l.bias.as_slice()])
            .collect()
    }

    /// Every tensor: name, shape and values, in the order of [`Arch::tensors`].
    pub fn tensors(&self) -> Vec<(String, Vec<usize>, &[f32])> {
        self.arch
            .tensors()
            .into_iter()
            .zip(self.tensor_values())
            .map(|((name, shape), values)| (name, shape, values))
            .collect()
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny seeded generator, so that random weights and
/// test inputs never change with a dependency's version.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`, 24 bits.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `[-1, 1)`.
    pub fn symmetric(&mut self) -> f32 {
        self.unit() * 2.0 - 1.0
    }
}
