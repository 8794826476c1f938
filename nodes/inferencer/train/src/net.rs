//! The network in burn, built from an [`Arch`], and the conversion of its weights to and from a
//! [`Model`] (Caffe layout both ways).
//!
//! Every tensor keeps Caffe's layout, so the conversion is a copy: a conv weight is
//! `[out][in][kh][kw]`, an FC weight `[out][in]`, the FC input flattened channel, row, column.
//! Pooling has Caffe's ceil rounding for odd maps (checked against
//! [`predator_inferencer::reference::forward`] at 54x54, whose second conv map is 27x27).

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::relu;
use burn::tensor::backend::Backend;
use burn::tensor::module::max_pool2d;
use burn::tensor::{Int, Tensor, TensorData};
use predator_inferencer::{Arch, Layer, Model, ModelError};

/// The CPU backend used for inference and evaluation (burn's ndarray backend, `f32`).
pub type InferBackend = burn::backend::NdArray<f32>;

/// The CPU backend used for training: [`InferBackend`] with automatic differentiation.
pub type TrainBackend = burn::backend::Autodiff<InferBackend>;

/// One conv block: convolution (stride 1, zero padding), ReLU, 2x2 max pool of stride 2 with
/// ceil rounding.
#[derive(Module, Debug)]
pub struct ConvBlock<B: Backend> {
    /// Weight `[out, in, k, k]` (Caffe and burn layout).
    pub weight: Param<Tensor<B, 4>>,
    /// Bias `[out]`.
    pub bias: Param<Tensor<B, 1>>,
    /// Zero padding on every side (pixels).
    pub padding: usize,
}

/// One fully connected layer (ReLU after it unless it is the last).
#[derive(Module, Debug)]
pub struct FcLayer<B: Backend> {
    /// Weight `[out, in]` (Caffe layout).
    pub weight: Param<Tensor<B, 2>>,
    /// Bias `[out]`.
    pub bias: Param<Tensor<B, 1>>,
}

/// A network of the conv-ReLU-pool-FC family as a burn module.
#[derive(Module, Debug)]
pub struct Net<B: Backend> {
    /// The conv blocks, first to last.
    pub conv: Vec<ConvBlock<B>>,
    /// The fully connected layers, first to last.
    pub fc: Vec<FcLayer<B>>,
}

/// A parameter with a fixed id: the `n`-th tensor of [`Arch::tensors`] gets id `n + 1`, so an
/// optimiser state saved with one net applies to a net rebuilt from the same checkpoint.
fn param<B: Backend, const D: usize>(
    n: usize,
    values: &[f32],
    shape: [usize; D],
    device: &B::Device,
) -> Param<Tensor<B, D>> {
    let tensor = Tensor::<B, D>::from_data(TensorData::new(values.to_vec(), shape), device);
    Param::initialized(ParamId::from(n as u64 + 1), tensor.require_grad())
}

/// A tensor's values, row-major, as `f32`.
fn values<B: Backend, const D: usize>(tensor: Tensor<B, D>) -> Vec<f32> {
    // The backend stores f32 (both backends here are `NdArray<f32>`), so the conversion cannot
    // fail; `convert` makes it hold for any float element type.
    tensor
        .into_data()
        .convert::<f32>()
        .into_vec::<f32>()
        .unwrap_or_default()
}

impl<B: Backend> Net<B> {
    /// The burn network holding `model`'s weights (copied, Caffe layout kept).
    pub fn from_model(model: &Model, device: &B::Device) -> Self {
        let arch = model.arch();
        let mut n = 0;
        let conv = arch
            .conv_shapes()
            .iter()
            .zip(model.conv())
            .map(|(s, layer)| {
                let weight = param(
                    n,
                    &layer.weight,
                    [s.out_channels, s.in_channels, s.kernel, s.kernel],
                    device,
                );
                let bias = param(n + 1, &layer.bias, [s.out_channels], device);
                n += 2;
                ConvBlock {
                    weight,
                    bias,
                    padding: s.padding,
                }
            })
            .collect();
        let fc = arch
            .fc_shapes()
            .iter()
            .zip(model.fc())
            .map(|(s, layer)| {
                let weight = param(n, &layer.weight, [s.out_features, s.in_features], device);
                let bias = param(n + 1, &layer.bias, [s.out_features], device);
                n += 2;
                FcLayer { weight, bias }
            })
            .collect();
        Self { conv, fc }
    }

    /// The weights as a [`Model`] of `arch` (checked by [`Model::new`]: a shape that does not
    /// match `arch` or a weight that is not finite is an error).
    pub fn to_model(&self, arch: &Arch) -> Result<Model, ModelError> {
        let conv = self
            .conv
            .iter()
            .map(|c| Layer {
                weight: values(c.weight.val()),
                bias: values(c.bias.val()),
            })
            .collect();
        let fc = self
            .fc
            .iter()
            .map(|f| Layer {
                weight: values(f.weight.val()),
                bias: values(f.bias.val()),
            })
            .collect();
        Model::new(arch.clone(), conv, fc)
    }

    /// The logits (before the softmax) of a batch `[n, 1, side, side]`: `[n, classes]`.
    ///
    /// Inside, the activations are laid out `[channels, rows, columns, n]` (the batch last),
    /// so that each conv is one gather of rows (im2col, [`conv_gemm`]) and one matrix
    /// product, and each FC one matrix product, without transposes between layers.
    pub fn logits(&self, input: Tensor<B, 4>) -> Tensor<B, 2> {
        let mut x = input.permute([1, 2, 3, 0]);
        for c in &self.conv {
            x = relu(conv_gemm(x, c.weight.val(), c.bias.val(), c.padding));
            x = max_pool_2x2(x);
        }
        let [c, h, w, n] = x.dims();
        let mut x: Tensor<B, 2> = x.reshape([c * h * w, n]);
        let last = self.fc.len().saturating_sub(1);
        for (i, f) in self.fc.iter().enumerate() {
            x = f.weight.val().matmul(x) + f.bias.val().unsqueeze_dim::<2>(1);
            if i < last {
                x = relu(x);
            }
        }
        x.transpose()
    }

    /// The class probabilities (softmax of [`Net::logits`]) of a batch: `[n, classes]`.
    pub fn probabilities(&self, input: Tensor<B, 4>) -> Tensor<B, 2> {
        burn::tensor::activation::softmax(self.logits(input), 1)
    }
}

/// A Caffe convolution (cross-correlation, stride 1, zero padding `padding`) of `input`
/// `[c, h, h, n]` (batch last) by `weight` `[o, c, k, k]` plus `bias` `[o]`: `[o, ho, ho, n]`
/// with `ho = h + 2 padding - k + 1`.
///
/// One gather (im2col) makes the `[c·k², ho²·n]` matrix of input rows, in the weight's
/// `(c, ky, kx)` order, the taps that fall in the padding reading an appended zero row; one
/// matrix product by the weight as `[o, c·k²]` (matrixmultiply's SIMD GEMM) makes the output.
/// burn 0.20's ndarray `conv2d` and its gradients are direct loops, 4-5x slower for this net
/// in training; autodiff differentiates the gather and the product on its own.
pub fn conv_gemm<B: Backend>(
    input: Tensor<B, 4>,
    weight: Tensor<B, 4>,
    bias: Tensor<B, 1>,
    padding: usize,
) -> Tensor<B, 4> {
    let [c, h, w, n] = input.dims();
    let [o, _, k, _] = weight.dims();
    let device = input.device();
    let rows = c * h * w;
    let flat: Tensor<B, 2> = input.reshape([rows, n]);
    let flat = Tensor::cat(vec![flat, Tensor::zeros([1, n], &device)], 0);
    let (ho, wo) = (h + 2 * padding + 1 - k, w + 2 * padding + 1 - k);
    let mut index = Vec::with_capacity(c * k * k * ho * wo);
    for ci in 0..c {
        for ky in 0..k {
            for kx in 0..k {
                for y in 0..ho {
                    for x in 0..wo {
                        let (iy, ix) = (
                            (y + ky).wrapping_sub(padding),
                            (x + kx).wrapping_sub(padding),
                        );
                        index.push(if iy < h && ix < w {
                            ((ci * h + iy) * w + ix) as i64
                        } else {
                            rows as i64
                        });
                    }
                }
            }
        }
    }
    let len = index.len();
    let index = Tensor::<B, 1, Int>::from_data(TensorData::new(index, [len]), &device);
    let columns: Tensor<B, 2> = flat.select(0, index).reshape([c * k * k, ho * wo * n]);
    let out = weight.reshape([o, c * k * k]).matmul(columns) + bias.reshape([o, 1]);
    out.reshape([o, ho, wo, n])
}

/// 2x2 max pool of stride 2 of `[c, h, w, n]` (batch last) with Caffe's ceil rounding:
/// burn's pool (`ceil_mode`) on the map turned to `[c, n, h, w]`, and back.
pub fn max_pool_2x2<B: Backend>(input: Tensor<B, 4>) -> Tensor<B, 4> {
    let x = input.permute([0, 3, 1, 2]);
    let x = max_pool2d(x, [2, 2], [2, 2], [0, 0], [1, 1], true);
    x.permute([0, 2, 3, 1])
}

/// A batch tensor `[n, 1, side, side]` from `n` inputs of `side²` values each, concatenated.
pub fn batch_tensor<B: Backend>(values: Vec<f32>, side: usize, device: &B::Device) -> Tensor<B, 4> {
    let n = values.len() / (side * side).max(1);
    Tensor::from_data(TensorData::new(values, [n, 1, side, side]), device)
}

/// The probabilities of one batch as rows of `classes` values (host side).
pub fn rows<B: Backend>(probabilities: Tensor<B, 2>) -> Vec<Vec<f32>> {
    let [_, classes] = probabilities.dims();
    values(probabilities)
        .chunks(classes.max(1))
        .map(<[f32]>::to_vec)
        .collect()
}
