//! The inferencer stage's parameters and its per-input step, testable without IPC.

use std::path::{Path, PathBuf};

use predator_messages::{CnnInput, CnnOutput, Stamp, CNN_OUTPUTS};
use predator_runtime::{ParamError, StageParams};
use serde::{Deserialize, Serialize};

use crate::arch::fc_name;
use crate::{Inferencer, Isa, Model};

/// Which kernels run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IsaChoice {
    /// The fastest this CPU runs (AVX-512F, else AVX2+FMA, else portable).
    #[default]
    Auto,
    /// AVX-512F (x86-64).
    Avx512,
    /// AVX2 with FMA (x86-64).
    Avx2,
    /// Plain Rust, vectorised by the compiler for any CPU.
    Portable,
}

/// Parameters of the inferencer stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InferencerParams {
    /// The weights (safetensors with the architecture in its metadata), relative to the launch
    /// config's folder. Default `../models/pred18.safetensors` (the shipped weights, from
    /// `config/`). Checked whole when the config is: a missing, truncated or mismatched file, or
    /// one whose last layer does not make the 10 classes of `cnn/output`, is one error naming the
    /// file and the tensor, before anything starts (and `predator check` refuses weights whose
    /// input side is not the one the config's accumulator makes).
    pub weights: PathBuf,
    /// The kernels: `auto` (default), `avx512`, `avx2` or `portable`.
    pub isa: IsaChoice,
}

impl Default for InferencerParams {
    fn default() -> Self {
        Self {
            weights: PathBuf::from("../models/pred18.safetensors"),
            isa: IsaChoice::Auto,
        }
    }
}

impl InferencerParams {
    /// The instruction set chosen, when this CPU runs it.
    pub fn isa(&self) -> Result<Isa, ParamError> {
        let isa = match self.isa {
            IsaChoice::Auto => return Ok(Isa::best()),
            IsaChoice::Avx512 => Isa::Avx512,
            IsaChoice::Avx2 => Isa::Avx2,
            IsaChoice::Portable => Isa::Portable,
        };
        if isa.is_available() {
            Ok(isa)
        } else {
            Err(ParamError::unusable(
                "isa",
                isa.name(),
                crate::IsaError::Unavailable { isa },
            ))
        }
    }

    /// Loads and checks the weights, and that the stage can publish what they make.
    pub fn load(&self) -> Result<Model, ParamError> {
        let unusable = |e: Box<dyn std::error::Error + Send + Sync>| {
            ParamError::unusable("weights", self.weights.display(), e)
        };
        let model = Model::load(&self.weights).map_err(|e| unusable(e.into()))?;
        check_outputs(&model).map_err(|e| unusable(e.into()))?;
        Ok(model)
    }
}

impl StageParams for InferencerParams {
    fn resolve(&mut self, base: &Path) -> Result<(), ParamError> {
        self.weights = predator_runtime::resolve_file("weights", base, &self.weights)?;
        // The whole file is checked here, so `predator check` and the launcher catch it.
        self.load().map(drop)
    }

    fn validate(&self) -> Result<(), ParamError> {
        self.isa().map(drop)
    }
}

/// Why the stage cannot run a network.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum StageError {
    /// The last layer does not make the 10 classes that `cnn/output` carries.
    #[error(
        "tensor {tensor}: {outputs} outputs, the stage publishes {CNN_OUTPUTS} (L/C/R x S/M/XL, N)"
    )]
    Outputs {
        /// The last layer's weight tensor.
        tensor: String,
        /// Its output count.
        outputs: usize,
    },
    /// The instruction set asked for is not this CPU's.
    #[error(transparent)]
    Isa(#[from] crate::IsaError),
}

fn check_outputs(model: &Model) -> Result<(), StageError> {
    let arch = model.arch();
    if arch.outputs() == CNN_OUTPUTS {
        return Ok(());
    }
    Err(StageError::Outputs {
        tensor: format!("{}.weight", fc_name(arch.fc.len().saturating_sub(1))),
        outputs: arch.outputs(),
    })
}

/// A CNN input the network cannot take.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// The input's side is not the network's.
    #[error("CNN input {seq}: side {side}, the network takes {expected}")]
    Side {
        /// The input's sequence number.
        seq: u64,
        /// Its side.
        side: u16,
        /// The network's input side.
        expected: usize,
    },
}

/// The network, ready for one input after another.
pub struct Stage {
    inferencer: Inferencer,
    side: usize,
}

impl std::fmt::Debug for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stage").field("side", &self.side).finish()
    }
}

impl Stage {
    /// The network of `model` on `isa`; its last layer must make the 10 classes.
    pub fn new(model: &Model, isa: Isa) -> Result<Self, StageError> {
        check_outputs(model)?;
        Ok(Self {
            inferencer: Inferencer::with_isa(model, isa)?,
            side: model.arch().input_side,
        })
    }

    /// The instruction set running.
    pub fn isa(&self) -> Isa {
        self.inferencer.isa()
    }

    /// The output for `input` (stamp left to the publisher), with the forward pass's time.
    pub fn infer(&mut self, input: &CnnInput) -> Result<CnnOutput, InputError> {
        let values = input
            .image()
            .filter(|v| v.len() == self.side * self.side)
            .ok_or(InputError::Side {
                seq: input.stamp.seq,
                side: input.side,
                expected: self.side,
            })?;
        let mut probabilities = [0.0f32; CNN_OUTPUTS];
        let start = std::time::Instant::now();
        self.inferencer
            .infer(values, &mut probabilities)
            .expect("the input has the network's size and the network 10 outputs (checked at new)");
        let inference_us = start.elapsed().as_micros().min(u128::from(u32::MAX)) as u32;
        Ok(CnnOutput {
            stamp: Stamp::default(),
            input_seq: input.stamp.seq,
            inference_us,
            input_origin: input.origin,
            reserved: [0; 3],
            probabilities,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Arch;

    fn weights(tag: &str, model: &Model) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("predator-inf-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("w.safetensors");
        model.save(&path).unwrap();
        path
    }

    #[test]
    fn a_36_input_gives_the_reference_probabilities_with_its_origin_and_seq() {
        let model = Model::random(&Arch::pred18(36), 3).unwrap();
        let mut stage = Stage::new(&model, Isa::best()).unwrap();
        let mut input = Box::<CnnInput>::default();
        input.side = 36;
        input.origin = predator_messages::INPUT_ORIGIN_APS;
        input.stamp.seq = 17;
        for (i, v) in input.values[..36 * 36].iter_mut().enumerate() {
            *v = (i % 7) as f32 / 7.0;
        }
        let out = stage.infer(&input).unwrap();
        let reference = crate::reference::forward(&model, input.image().unwrap()).unwrap();
        for (a, b) in out.probabilities.iter().zip(&reference) {
            assert!((a - b).abs() < 1e-5);
        }
        assert_eq!((out.input_seq, out.input_origin), (17, input.origin));
        input.side = 54;
        assert_eq!(
            stage.infer(&input).err(),
            Some(InputError::Side {
                seq: 17,
                side: 54,
                expected: 36
            })
        );
    }

    /// Why resolving parameters naming `path` fails.
    fn resolve_err(path: &Path) -> ParamError {
        InferencerParams {
            weights: path.to_path_buf(),
            ..InferencerParams::default()
        }
        .resolve(Path::new("."))
        .unwrap_err()
    }

    #[test]
    fn resolve_checks_the_weights_file_and_names_it() {
        let path = weights("ok", &Model::random(&Arch::pred18(36), 1).unwrap());
        let mut p = InferencerParams {
            weights: path.file_name().unwrap().into(),
            ..InferencerParams::default()
        };
        p.resolve(path.parent().unwrap()).unwrap();
        assert!(p.weights.is_absolute());
        std::fs::write(&path, b"not safetensors").unwrap();
        let e = resolve_err(&path);
        assert_eq!(e.parameter(), "weights");
        assert!(e.to_string().contains("w.safetensors"), "{e}");
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn weights_without_the_ten_classes_are_refused_at_resolve_naming_the_file_and_tensor() {
        // jAER's steering nets end in 4 outputs: the family runs them, the stage cannot
        // publish them (cnn/output holds PRED18's 10 classes).
        let mut arch = Arch::pred18(36);
        arch.fc.last_mut().unwrap().out_features = 4;
        let model = Model::random(&arch, 1).unwrap();
        let path = weights("outputs", &model);
        let e = resolve_err(&path);
        assert_eq!(e.parameter(), "weights");
        let text = format!("{e} {}", std::error::Error::source(&e).unwrap());
        assert!(text.contains("w.safetensors"), "{text}");
        assert!(
            text.contains("fc2.weight") && text.contains("4 outputs"),
            "{text}"
        );
        assert!(matches!(
            Stage::new(&model, Isa::Portable),
            Err(StageError::Outputs { outputs: 4, .. })
        ));
        let _ = std::fs::remove_dir_all(path.parent().unwrap());
    }

    #[test]
    fn an_instruction_set_this_cpu_lacks_is_refused_by_name() {
        let p = InferencerParams {
            isa: IsaChoice::Portable,
            ..InferencerParams::default()
        };
        assert_eq!(p.isa().unwrap(), Isa::Portable);
        for (choice, isa) in [
            (IsaChoice::Avx512, Isa::Avx512),
            (IsaChoice::Avx2, Isa::Avx2),
        ] {
            let p = InferencerParams {
                isa: choice,
                ..InferencerParams::default()
            };
            assert_eq!(p.isa().is_ok(), isa.is_available());
        }
    }
}
