//! The plain forward pass: obviously correct loops in `f64`, the yardstick of the kernels.

use crate::model::Model;

/// Why a frame cannot be run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InferError {
    /// The input is not `input_side²` values.
    #[error("input: {found} values, the network takes {expected}")]
    InputLength {
        /// Values the network takes.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// The output buffer is not one value per class.
    #[error("output: room for {found} values, the network makes {expected}")]
    OutputLength {
        /// Values the network makes.
        expected: usize,
        /// Room given.
        found: usize,
    },
}

/// Runs `input` (row-major, row 0 at the top, values `0..1`) through `model` with Caffe
/// semantics and returns the softmax probabilities.
pub fn forward(model: &Model, input: &[f32]) -> Result<Vec<f32>, InferError> {
    let arch = model.arch();
    if input.len() != arch.inputs() {
        return Err(InferError::InputLength {
            expected: arch.inputs(),
            found: input.len(),
        });
    }
    let mut map: Vec<f64> = input.iter().map(|&v| f64::from(v)).collect();
    for (shape, layer) in arch.conv_shapes().iter().zip(model.conv()) {
        let (cin, cout, h, k, p) = (
            shape.in_channels,
            shape.out_channels,
            shape.in_side,
            shape.kernel,
            shape.padding,
        );
        let ho = shape.conv_side;
        // Convolution (cross-correlation) with zero padding, then ReLU.
        let mut conv = vec![0.0f64; cout * ho * ho];
        for o in 0..cout {
            for y in 0..ho {
                for x in 0..ho {
                    let mut sum = f64::from(layer.bias[o]);
                    for i in 0..cin {
                        for ky in 0..k {
                            for kx in 0..k {
                                let (iy, ix) = (
                                    (y + ky) as isize - p as isize,
                                    (x + kx) as isize - p as isize,
                                );
                                if iy < 0 || ix < 0 || iy >= h as isize || ix >= h as isize {
                                    continue;
                                }
                                let v = map[(i * h + iy as usize) * h + ix as usize];
                                let w = layer.weight[((o * cin + i) * k + ky) * k + kx];
                                sum += f64::from(w) * v;
                            }
                        }
                    }
                    conv[(o * ho + y) * ho + x] = sum.max(0.0);
                }
            }
        }
        // Max pool 2x2 stride 2, Caffe's ceil rounding: the last window of an odd side is clipped.
        let hq = shape.pooled_side;
        let mut pooled = vec![f64::NEG_INFINITY; cout * hq * hq];
        for o in 0..cout {
            for y in 0..ho {
                for x in 0..ho {
                    let cell = &mut pooled[(o * hq + y / 2) * hq + x / 2];
                    *cell = cell.max(conv[(o * ho + y) * ho + x]);
                }
            }
        }
        map = pooled;
    }
    let fcs = arch.fc_shapes();
    for (n, (shape, layer)) in fcs.iter().zip(model.fc()).enumerate() {
        let mut out = vec![0.0f64; shape.out_features];
        for (j, o) in out.iter_mut().enumerate() {
            let row = &layer.weight[j * shape.in_features..(j + 1) * shape.in_features];
            let sum: f64 = row.iter().zip(&map).map(|(&w, &v)| f64::from(w) * v).sum();
            *o = sum + f64::from(layer.bias[j]);
            if n + 1 < fcs.len() {
                *o = o.max(0.0);
            }
        }
        map = out;
    }
    let top = map.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let total: f64 = map.iter().map(|v| (v - top).exp()).sum();
    Ok(map
        .iter()
        .map(|v| ((v - top).exp() / total) as f32)
        .collect())
}
