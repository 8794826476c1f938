//! The training loop: Adam on the class-weighted cross-entropy, cosine learning rate,
//! evaluation on the test split and a checkpoint after every epoch.

use crate::checkpoint::{
    self, CheckpointError, CheckpointMeta, CheckpointPaths, CHECKPOINT_FORMAT,
};
use crate::data::{balanced_weights, epoch_order, side_targets, Images, CLASSES};
use crate::init::he_uniform;
use crate::net::{batch_tensor, InferBackend, Net, TrainBackend};
use crate::params::{ParamsError, TrainParams};
use crate::progress::{EpochReport, Progress, StepReport};
use burn::module::AutodiffModule;
use burn::optim::adaptor::OptimizerAdaptor;
use burn::optim::{Adam, AdamConfig, GradientsParams, Optimizer};
use burn::record::{BinBytesRecorder, FullPrecisionSettings, Recorder};
use burn::tensor::activation::log_softmax;
use burn::tensor::backend::Backend;
use burn::tensor::{Tensor, TensorData};
use predator_inferencer::{Arch, Model, ModelError};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Inputs per batch of an evaluation pass.
const EVAL_BATCH: usize = 256;

/// Adam's ε (burn's default is 1e-5; 1e-8 is the usual value).
const ADAM_EPSILON: f32 = 1e-8;

type Optim = OptimizerAdaptor<Adam, Net<TrainBackend>, TrainBackend>;
type OptimRecord = <Optim as Optimizer<Net<TrainBackend>, TrainBackend>>::Record;
type OptimRecorder = BinBytesRecorder<FullPrecisionSettings>;

/// Why training cannot start or go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A parameter is out of range.
    #[error("training parameters: {0}")]
    Params(#[from] ParamsError),
    /// The architecture or the weights are not a valid model.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The inputs' side differs from the network's.
    #[error("{split} inputs are {side}x{side}, the network takes {input_side}x{input_side}")]
    Side {
        /// `train` or `test`.
        split: &'static str,
        /// The inputs' side (pixels).
        side: usize,
        /// The network's input side (pixels).
        input_side: usize,
    },
    /// An input's class is not an output of the network.
    #[error("{split} input {index}: class {class} but the network has {outputs} outputs")]
    Class {
        /// `train` or `test`.
        split: &'static str,
        /// The input's index in its split.
        index: usize,
        /// Its class.
        class: u8,
        /// The network's outputs.
        outputs: usize,
    },
    /// The training split is empty.
    #[error("the training split has no input")]
    NoTrainingInput,
    /// A checkpoint cannot be written or read.
    #[error("checkpoint: {0}")]
    Checkpoint(#[from] CheckpointError),
}

/// Accuracy of a model on labelled inputs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Inputs evaluated.
    pub inputs: usize,
    /// Fraction whose argmax is the label, `0..=1`.
    pub accuracy: f64,
    /// Mean of the per-class accuracies over the classes present, `0..=1`.
    pub balanced_accuracy: f64,
    /// Counts: `confusion[label][predicted]`.
    pub confusion: Vec<Vec<u64>>,
}

/// The end of a run, printed as one JSON line by `predator-train`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainSummary {
    /// Epochs done in all (resumed ones included).
    pub epochs: usize,
    /// Training accuracy of the last epoch, `0..=1`.
    pub train_accuracy: f64,
    /// Test accuracy after the last epoch, `0..=1` (null without a test split).
    pub test_accuracy: Option<f64>,
    /// Balanced test accuracy after the last epoch, `0..=1`.
    pub test_balanced_accuracy: Option<f64>,
    /// Mean training loss of the last epoch.
    pub train_loss: f64,
    /// Training throughput of this run (inputs per second, test passes excluded).
    pub images_per_s: f64,
    /// Wall time of this run in seconds (test passes and checkpoints included).
    pub seconds: f64,
    /// Inputs of the training split.
    pub train_inputs: usize,
    /// Inputs of the test split.
    pub test_inputs: usize,
    /// The seed.
    pub seed: u64,
}

/// A network being trained, with its optimiser and where it is in the schedule.
pub struct Trainer {
    arch: Arch,
    params: TrainParams,
    net: Net<TrainBackend>,
    optim: Optim,
    epochs_done: usize,
    steps_done: u64,
    history: Vec<EpochReport>,
    device: <TrainBackend as Backend>::Device,
}

fn adam() -> Optim {
    AdamConfig::new().with_epsilon(ADAM_EPSILON).init()
}

impl Trainer {
    /// A trainer for `arch` from seeded He-uniform weights ([`he_uniform`] with
    /// `params.seed`).
    pub fn new(arch: &Arch, params: TrainParams) -> Result<Self, TrainError> {
        params.validate()?;
        let model = he_uniform(arch, params.seed)?;
        Ok(Self::from_model(&model, params))
    }

    /// A trainer that starts from `model`'s weights with a fresh optimiser (fine-tuning);
    /// `params` must be valid.
    pub fn from_model(model: &Model, params: TrainParams) -> Self {
        let device = Default::default();
        Self {
            arch: model.arch().clone(),
            params,
            net: Net::from_model(model, &device),
            optim: adam(),
            epochs_done: 0,
            steps_done: 0,
            history: Vec::new(),
            device,
        }
    }

    /// Continues from a checkpoint's weights file (`W.ckpt-E.safetensors`; the optimiser state
    /// and metadata beside it). The checkpoint's parameters hold; `epochs`, when given,
    /// replaces the total number of epochs (which stretches the learning-rate schedule).
    pub fn resume(weights: &Path, epochs: Option<usize>) -> Result<Self, TrainError> {
        let paths = CheckpointPaths::from_weights(weights);
        let meta = checkpoint::read_meta(&paths.meta)?;
        let model = Model::load(&paths.weights).map_err(CheckpointError::from)?;
        let mut params = meta.params;
        if let Some(epochs) = epochs {
            params.epochs = epochs;
        }
        params.validate()?;
        let bytes = checkpoint::read(&paths.optimizer)?;
        let mut trainer = Self::from_model(&model, params);
        let record: OptimRecord =
            Recorder::<TrainBackend>::load(&OptimRecorder::default(), bytes, &trainer.device)
                .map_err(|source| CheckpointError::Optimizer {
                    path: paths.optimizer.clone(),
                    source,
                })?;
        trainer.optim = adam().load_record(record);
        trainer.epochs_done = meta.epochs_done;
        trainer.steps_done = meta.steps_done;
        trainer.history = meta.history;
        Ok(trainer)
    }

    /// The architecture.
    pub fn arch(&self) -> &Arch {
        &self.arch
    }

    /// The parameters.
    pub fn params(&self) -> &TrainParams {
        &self.params
    }

    /// Epochs done.
    pub fn epochs_done(&self) -> usize {
        self.epochs_done
    }

    /// One report per epoch done.
    pub fn history(&self) -> &[EpochReport] {
        &self.history
    }

    /// The current weights as a [`Model`].
    pub fn model(&self) -> Result<Model, ModelError> {
        self.net.to_model(&self.arch)
    }

    fn check(&self, split: &'static str, data: &Images) -> Result<(), TrainError> {
        if data.side != self.arch.input_side {
            return Err(TrainError::Side {
                split,
                side: data.side,
                input_side: self.arch.input_side,
            });
        }
        let outputs = self.arch.outputs();
        if let Some((index, &class)) = data
            .classes
            .iter()
            .enumerate()
            .find(|(_, &c)| usize::from(c) >= outputs)
        {
            return Err(TrainError::Class {
                split,
                index,
                class,
                outputs,
            });
        }
        Ok(())
    }

    /// Trains one epoch over `train` (in the seeded order of [`epoch_order`]), then evaluates
    /// on `test` when given.
    pub fn run_epoch(
        &mut self,
        train: &Images,
        test: Option<&Images>,
        progress: &mut dyn Progress,
    ) -> Result<EpochReport, TrainError> {
        self.check("train", train)?;
        if let Some(test) = test {
            self.check("test", test)?;
        }
        if train.is_empty() {
            return Err(TrainError::NoTrainingInput);
        }
        let classes = self.arch.outputs();
        let weights = if self.params.balance {
            balanced_weights(&train.class_counts())
        } else {
            [1.0; CLASSES]
        };
        let margin = self.params.side_margin();
        let batch = self.params.batch;
        let steps = train.len().div_ceil(batch);
        let total_steps = (steps * self.params.epochs) as u64;
        let order = epoch_order(train.len(), self.params.seed, self.epochs_done);
        let start = Instant::now();
        let (mut loss_sum, mut weight_sum, mut right, mut seen) = (0.0f64, 0.0f64, 0usize, 0usize);
        // A clone shares the tensors; the old ones are dropped when the epoch's net replaces it.
        let mut net = self.net.clone();
        for (step, chunk) in order.chunks(batch).enumerate() {
            let lr = self.params.lr_at(self.steps_done, total_steps);
            let input = batch_tensor::<TrainBackend>(train.gather(chunk), train.side, &self.device);
            let mut target = vec![0.0f32; chunk.len() * classes];
            let mut batch_weight = 0.0f64;
            for (row, &i) in chunk.iter().enumerate() {
                let c = usize::from(train.classes[i]);
                let w = weights.get(c).copied().unwrap_or(1.0);
                let bearing = train.bearings_deg.get(i).copied().unwrap_or(f32::NAN);
                let soft = side_targets(train.classes[i], bearing, margin);
                for (t, p) in target[row * classes..(row + 1) * classes]
                    .iter_mut()
                    .zip(soft)
                {
                    *t = w * p;
                }
                batch_weight += f64::from(w);
            }
            let target = Tensor::<TrainBackend, 2>::from_data(
                TensorData::new(target, [chunk.len(), classes]),
                &self.device,
            );
            let logits = net.logits(input);
            let predicted = argmax_rows(logits.clone().detach());
            right += chunk
                .iter()
                .zip(&predicted)
                .filter(|(&i, &p)| usize::from(train.classes[i]) == p)
                .count();
            seen += chunk.len();
            let weighted = (log_softmax(logits, 1) * target).sum();
            let loss = weighted.neg().div_scalar(batch_weight.max(1e-12));
            let loss_value = f64::from(loss.clone().into_scalar());
            loss_sum += loss_value * batch_weight;
            weight_sum += batch_weight;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = self.optim.step(lr, net, grads);
            self.steps_done += 1;
            let elapsed = start.elapsed().as_secs_f64();
            progress.step(&StepReport {
                epoch: self.epochs_done + 1,
                epochs: self.params.epochs,
                step: step + 1,
                steps,
                images_per_s: seen as f64 / elapsed.max(1e-9),
                loss: loss_sum / weight_sum.max(1e-12),
                accuracy: right as f64 / seen as f64,
                lr,
            });
        }
        let seconds = start.elapsed().as_secs_f64();
        self.net = net;
        self.epochs_done += 1;
        let evaluation = test.map(|t| self.evaluate(t));
        let report = EpochReport {
            epoch: self.epochs_done,
            train_loss: loss_sum / weight_sum.max(1e-12),
            train_accuracy: right as f64 / seen.max(1) as f64,
            test_accuracy: evaluation.as_ref().map(|e| e.accuracy),
            test_balanced_accuracy: evaluation.as_ref().map(|e| e.balanced_accuracy),
            images_per_s: seen as f64 / seconds.max(1e-9),
            seconds,
        };
        self.history.push(report);
        progress.epoch(&report);
        Ok(report)
    }

    /// The current network's accuracy on `data` (burn's forward pass without autodiff).
    pub fn evaluate(&self, data: &Images) -> Evaluation {
        evaluate(&self.net.valid(), self.arch.outputs(), data)
    }

    /// Writes the checkpoint of the epochs done beside `out` (see [`crate::checkpoint`]) and
    /// returns its weights file.
    pub fn save_checkpoint(&self, out: &Path) -> Result<PathBuf, TrainError> {
        let paths = CheckpointPaths::for_epoch(out, self.epochs_done);
        self.model()?
            .save(&paths.weights)
            .map_err(CheckpointError::from)?;
        let bytes =
            Recorder::<TrainBackend>::record(&OptimRecorder::default(), self.optim.to_record(), ())
                .map_err(|source| CheckpointError::Optimizer {
                    path: paths.optimizer.clone(),
                    source,
                })?;
        checkpoint::write(&paths.optimizer, &bytes)?;
        checkpoint::write_meta(
            &paths.meta,
            &CheckpointMeta {
                format: CHECKPOINT_FORMAT.to_owned(),
                epochs_done: self.epochs_done,
                steps_done: self.steps_done,
                params: self.params.clone(),
                history: self.history.clone(),
            },
        )?;
        Ok(paths.weights)
    }

    /// Trains the remaining epochs; with `out`, writes a checkpoint after each epoch and the
    /// final weights to `out`.
    pub fn run(
        &mut self,
        train: &Images,
        test: Option<&Images>,
        out: Option<&Path>,
        progress: &mut dyn Progress,
    ) -> Result<TrainSummary, TrainError> {
        let start = Instant::now();
        let (mut images, mut train_seconds) = (0usize, 0.0f64);
        while self.epochs_done < self.params.epochs {
            let report = self.run_epoch(train, test, progress)?;
            images += train.len();
            train_seconds += report.seconds;
            if let Some(out) = out {
                self.save_checkpoint(out)?;
            }
        }
        if let Some(out) = out {
            self.model()?.save(out).map_err(CheckpointError::from)?;
        }
        let last = self.history.last().copied();
        Ok(TrainSummary {
            epochs: self.epochs_done,
            train_accuracy: last.map_or(0.0, |r| r.train_accuracy),
            test_accuracy: last.and_then(|r| r.test_accuracy),
            test_balanced_accuracy: last.and_then(|r| r.test_balanced_accuracy),
            train_loss: last.map_or(f64::NAN, |r| r.train_loss),
            images_per_s: images as f64 / train_seconds.max(1e-9),
            seconds: start.elapsed().as_secs_f64(),
            train_inputs: train.len(),
            test_inputs: test.map_or(0, Images::len),
            seed: self.params.seed,
        })
    }
}

/// The argmax of each row of a `[n, classes]` tensor.
fn argmax_rows<B: Backend>(scores: Tensor<B, 2>) -> Vec<usize> {
    crate::net::rows(scores)
        .iter()
        .map(|row| {
            row.iter()
                .enumerate()
                .fold((0, f32::NEG_INFINITY), |best, (i, &v)| {
                    if v > best.1 {
                        (i, v)
                    } else {
                        best
                    }
                })
                .0
        })
        .collect()
}

/// `net`'s accuracy on `data` (`outputs` classes), in batches of 256.
pub fn evaluate(net: &Net<InferBackend>, outputs: usize, data: &Images) -> Evaluation {
    let device = Default::default();
    let mut confusion = vec![vec![0u64; outputs]; outputs];
    let indices: Vec<usize> = (0..data.len()).collect();
    for chunk in indices.chunks(EVAL_BATCH) {
        let input = batch_tensor::<InferBackend>(data.gather(chunk), data.side, &device);
        for (&i, p) in chunk.iter().zip(argmax_rows(net.logits(input))) {
            if let Some(row) = confusion.get_mut(usize::from(data.classes[i])) {
                row[p.min(outputs - 1)] += 1;
            }
        }
    }
    let right: u64 = (0..outputs).map(|c| confusion[c][c]).sum();
    let per_class: Vec<f64> = confusion
        .iter()
        .enumerate()
        .filter_map(|(c, row)| {
            let n: u64 = row.iter().sum();
            (n > 0).then(|| row[c] as f64 / n as f64)
        })
        .collect();
    Evaluation {
        inputs: data.len(),
        accuracy: right as f64 / data.len().max(1) as f64,
        balanced_accuracy: per_class.iter().sum::<f64>() / per_class.len().max(1) as f64,
        confusion,
    }
}
