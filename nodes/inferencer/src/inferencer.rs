//! The fast path: [`Inferencer`] owns the laid-out weights and every buffer, and runs a frame
//! with no allocation on the instruction set it was made for.

use crate::kernels::{
    self,
    plan::{Geometry, Plan},
};
use crate::model::Model;
use crate::reference::InferError;

/// An instruction-set path of the kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// AVX-512F, 16 lanes (x86-64).
    Avx512,
    /// AVX2 with FMA, 8 lanes (x86-64).
    Avx2,
    /// Plain Rust the compiler vectorises for the target (any CPU, e.g. the robot's ARM board).
    Portable,
}

impl Isa {
    /// The paths this CPU runs, fastest first (`Portable` always last).
    pub fn available() -> Vec<Isa> {
        [Isa::Avx512, Isa::Avx2, Isa::Portable]
            .into_iter()
            .filter(|i| i.is_available())
            .collect()
    }

    /// The fastest path this CPU runs.
    pub fn best() -> Isa {
        Self::available().first().copied().unwrap_or(Isa::Portable)
    }

    /// Whether this CPU runs the path (detected at run time).
    pub fn is_available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Lower-case name: `avx512`, `avx2`, `portable`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Portable => "portable",
        }
    }

    /// The vector geometry of the path.
    fn geometry(self) -> Geometry {
        use kernels::simd::Simd;
        fn of<S: Simd>() -> Geometry {
            Geometry {
                lanes: S::LANES,
                spatial_block: S::CONV_BLOCK,
            }
        }
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => of::<kernels::simd::Avx512>(),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => of::<kernels::simd::Avx2>(),
            _ => of::<kernels::simd::Portable>(),
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why an [`Inferencer`] cannot be made for a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum IsaError {
    /// This CPU lacks the instruction set.
    #[error("this CPU does not run the {isa} path")]
    Unavailable {
        /// The path asked for.
        isa: Isa,
    },
}

/// The network laid out for one instruction set, with every scratch buffer: [`infer`]
/// allocates nothing.
///
/// [`infer`]: Inferencer::infer
#[derive(Debug, Clone)]
pub struct Inferencer {
    isa: Isa,
    inputs: usize,
    outputs: usize,
    plan: Plan,
}

impl Inferencer {
    /// Lays `model` out for the fastest path of this CPU ([`Isa::best`]).
    pub fn new(model: &Model) -> Self {
        Self::build(model, Isa::best())
    }

    /// Lays `model` out for `isa` (for tests and benches), if this CPU runs it.
    pub fn with_isa(model: &Model, isa: Isa) -> Result<Self, IsaError> {
        if !isa.is_available() {
            return Err(IsaError::Unavailable { isa });
        }
        Ok(Self::build(model, isa))
    }

    fn build(model: &Model, isa: Isa) -> Self {
        Self {
            isa,
            inputs: model.arch().inputs(),
            outputs: model.arch().outputs(),
            plan: Plan::new(model, isa.geometry()),
        }
    }

    /// The path this inferencer runs.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// Values per input frame (`input_side²`).
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Probabilities per frame (classes).
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Runs one frame, `input` row-major with row 0 at the top and values `0..1`, writing the
    /// softmax probabilities to `out` (`N` must be the network's class count, 10 for PRED18's).
    pub fn infer<const N: usize>(
        &mut self,
        input: &[f32],
        out: &mut [f32; N],
    ) -> Result<(), InferError> {
        self.infer_slice(input, out)
    }

    /// As [`infer`](Self::infer), for an output slice of any length.
    pub fn infer_slice(&mut self, input: &[f32], out: &mut [f32]) -> Result<(), InferError> {
        if input.len() != self.inputs {
            return Err(InferError::InputLength {
                expected: self.inputs,
                found: input.len(),
            });
        }
        if out.len() != self.outputs {
            return Err(InferError::OutputLength {
                expected: self.outputs,
                found: out.len(),
            });
        }
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `with_isa` and `new` made this inferencer only after detecting AVX-512F.
            Isa::Avx512 => unsafe { kernels::forward_avx512(&mut self.plan, input, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: made only after detecting AVX2 and FMA.
            Isa::Avx2 => unsafe { kernels::forward_avx2(&mut self.plan, input, out) },
            _ => kernels::forward_portable(&mut self.plan, input, out),
        }
        Ok(())
    }
}
