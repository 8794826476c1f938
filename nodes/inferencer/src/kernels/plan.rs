//! The weights and buffers laid out for the kernels, once, when an [`Inferencer`] is made.
//!
//! A conv block's input is stored as four zero-padded "parity planes" per channel: plane
//! `(rp, cp)` holds the padded pixels of even or odd row and column, `padded[2a + rp][2b + cp]`
//! at `a * stride + b`. The conv output at `(2i + dy, 2j + dx)` under tap `(ky, kx)` then reads
//! plane `((dy + ky) & 1, (dx + kx) & 1)` at a constant offset from the pooled position
//! `q = i * stride + j`, so one vector over consecutive `q` computes the four outputs of
//! `LANES` pool windows with plain loads, and the 2x2 pool is a lane-wise maximum of four
//! accumulators: conv, pool and ReLU are fused, no shuffles. Columns `j >= pooled side` of each
//! row are computed and dropped (the Winograd kernel's layout keeps column-shifted copies of
//! each plane instead and wastes no column, see [`Layout`]). Odd conv sides follow Caffe's ceil
//! rounding: the last window holds one row or column, and the missing outputs are masked out of
//! the maximum.
//!
//! [`Inferencer`]: crate::Inferencer

use crate::arch::{ConvShape, FcShape};
use crate::model::Model;

/// Alignment of sizes and strides in floats (the widest vector, two AVX-512 registers).
const ALIGN: usize = 32;

/// `n` rounded up to a multiple of `to`.
pub(crate) fn round_up(n: usize, to: usize) -> usize {
    n.div_ceil(to) * to
}

/// The parity-plane layout of a conv block's input.
///
/// Each parity plane is kept in `copies` copies, copy `m` shifted left by `m` columns. The
/// spatial kernel uses one copy with a row stride of `pooled side + k / 2`, so a window's
/// column offset `c / 2` stays inside the row (the last `k / 2` columns of every row are
/// computed and dropped). The Winograd kernel, whose reads are few, uses `k / 2 + 1` copies
/// and a row stride of exactly the pooled side: column offset `c / 2` is copy `c / 2`, and no
/// column is wasted.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    /// Zero padding.
    pub padding: usize,
    /// Row stride of a plane copy.
    pub stride: usize,
    /// Column-shifted copies of each plane.
    pub copies: usize,
    /// Floats per plane copy.
    pub plane: usize,
}

impl Layout {
    /// The layout of the input of `s` for vectors of `lanes`.
    fn of(s: &ConvShape, lanes: usize) -> Self {
        let half = s.kernel / 2;
        let (stride, copies) = if use_winograd(s) {
            (s.pooled_side, half + 1)
        } else {
            (s.pooled_side + half, 1)
        };
        let qmax = round_up(s.pooled_side * stride, lanes);
        let rows = s.pooled_side + half;
        let plane = round_up((rows * stride).max(qmax + half * (stride + 1)), ALIGN);
        Self {
            padding: s.padding,
            stride,
            copies,
            plane,
        }
    }

    /// Floats per channel.
    pub fn ci_stride(&self) -> usize {
        4 * self.copies * self.plane
    }

    /// Offset in a channel of padded row `r` of plane copy 0 (`r` even or odd plane pair).
    pub fn row_off(&self, r: usize) -> usize {
        (r & 1) * 2 * self.copies * self.plane + (r >> 1) * self.stride
    }

    /// Offset of padded column `c` in the plane pair of a row: its parity plane, copy
    /// `min(c / 2, copies - 1)` and the rest of `c / 2` as columns.
    pub fn col_off(&self, c: usize) -> usize {
        let m = (c >> 1).min(self.copies - 1);
        ((c & 1) * self.copies + m) * self.plane + (c >> 1) - m
    }

    /// Every index in a channel that holds input pixel `(y, x)` (unpadded coordinates).
    pub fn targets(&self, y: usize, x: usize) -> impl Iterator<Item = usize> + '_ {
        let (r, c) = (y + self.padding, x + self.padding);
        let b = c >> 1;
        (0..self.copies.min(b + 1))
            .filter(move |&m| b - m < self.stride)
            .map(move |m| self.row_off(r) + ((c & 1) * self.copies + m) * self.plane + b - m)
    }
}

/// One register block of output channels of the spatial kernel.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Block {
    /// First output channel.
    pub co: usize,
    /// Channels in the block (`1..=5`).
    pub nc: usize,
    /// Offset of its weights, laid out `[ci][ky][kx][nc]`.
    pub w_off: usize,
}

/// The spatial kernel's layout of one conv block.
#[derive(Debug, Clone)]
pub(crate) struct Spatial {
    /// Pooled positions computed per output channel (a multiple of the lanes).
    pub qmax: usize,
    /// Offset in a channel of padded row `r` (`0..=k`) of a window's rows: parity plane pair
    /// and row `r / 2`.
    pub row_off: Vec<u32>,
    /// Offset of padded column `c` (`0..=k`): parity plane and column `c / 2`.
    pub col_off: Vec<u32>,
    /// The output-channel blocks.
    pub blocks: Vec<Block>,
    /// Weights by block.
    pub weights: Vec<f32>,
    /// `3 x qmax` additive masks of window outputs 1..3: `-inf` where the window's second row
    /// or column lies past an odd conv output, else 0.
    pub masks: Vec<f32>,
}

/// A conv block laid out for the kernels.
#[derive(Debug, Clone)]
pub(crate) struct ConvPlan {
    /// Input channels.
    pub cin: usize,
    /// Output channels.
    pub cout: usize,
    /// Kernel side.
    pub k: usize,
    /// Floats per input channel.
    pub ci_stride: usize,
    /// The spatial kernel's layout (also the input geometry of the Winograd kernel).
    pub sp: Spatial,
    /// The Winograd kernel's transforms, when this block runs it.
    pub wino: Option<Winograd>,
    /// One bias per output channel.
    pub bias: Vec<f32>,
    /// Pooled outputs before scattering.
    pub tmp: Vec<f32>,
    /// Per valid pooled position: its index in `tmp` (channel 0).
    pub scatter_src: Vec<u32>,
    /// Floats between channels in `tmp`.
    pub src_ch_stride: usize,
    /// Per valid pooled position: its index in the next layer's input (channel 0).
    pub scatter_dst: Vec<u32>,
    /// Floats per channel in the next layer's input.
    pub dst_ch_stride: usize,
}

/// The Winograd kernel's layout of one conv block (see `winograd.rs`).
#[derive(Debug, Clone)]
pub(crate) struct Winograd {
    /// Tile side, `k + 1`.
    pub n: usize,
    /// Transformed kernels `G g Gᵀ`, `[xi][ci][co]`.
    pub u: Vec<f32>,
    /// Transformed inputs of up to two position vectors, `[ci][xi][2][lanes]`.
    pub vbuf: Vec<f32>,
    /// Element-wise products of one block, `[c][xi][2][lanes]`.
    pub mbuf: Vec<f32>,
}

/// Whether a conv block runs the Winograd kernel: kernel 3 or 5 (tiles of at most 6x6, where
/// f32 keeps the error near 1e-6) and enough input channels to share the transforms.
pub(crate) fn use_winograd(s: &ConvShape) -> bool {
    (s.kernel == 3 || s.kernel == 5) && s.in_channels >= 4
}

/// The Winograd layout of block `s` with weights `weight`.
fn winograd(s: &ConvShape, weight: &[f32], lanes: usize) -> Winograd {
    let (k, cin, cout) = (s.kernel, s.in_channels, s.out_channels);
    let n = k + 1;
    let (_, g, _) = super::winograd::matrices(k);
    let mut u = vec![0.0; n * n * cin * cout];
    for co in 0..cout {
        for ci in 0..cin {
            let w = &weight[(co * cin + ci) * k * k..][..k * k];
            // G w Gᵀ in f64.
            for a in 0..n {
                for b in 0..n {
                    let mut sum = 0.0;
                    for ky in 0..k {
                        for kx in 0..k {
                            sum += g[a * k + ky] * f64::from(w[ky * k + kx]) * g[b * k + kx];
                        }
                    }
                    u[((a * n + b) * cin + ci) * cout + co] = sum as f32;
                }
            }
        }
    }
    Winograd {
        n,
        u,
        vbuf: vec![0.0; 2 * cin * n * n * lanes],
        mbuf: vec![0.0; 2 * 8 * n * n * lanes],
    }
}

/// A fully connected layer laid out for the kernels.
#[derive(Debug, Clone)]
pub(crate) struct FcPlan {
    /// Inputs, padded with zero weights to a multiple of [`ALIGN`].
    pub in_pad: usize,
    /// Outputs.
    pub rows: usize,
    /// Weights `[out][in_pad]`.
    pub weights: Vec<f32>,
    /// One bias per output.
    pub bias: Vec<f32>,
    /// ReLU after it (all but the last).
    pub relu: bool,
}

/// Vector geometry of an instruction set.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Geometry {
    /// Lanes per vector.
    pub lanes: usize,
    /// Output channels per register block of the spatial kernel.
    pub spatial_block: usize,
}

/// Everything the kernels need.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    /// Input pixel of each entry of `input_dst`.
    pub input_src: Vec<u32>,
    /// Where in the first conv input each of those pixels goes.
    pub input_dst: Vec<u32>,
    /// The conv blocks.
    pub conv: Vec<ConvPlan>,
    /// The fully connected layers.
    pub fc: Vec<FcPlan>,
    /// Input buffer of each conv layer then each FC layer, then the logits.
    pub bufs: Vec<Vec<f32>>,
}

impl Plan {
    /// Lays out `model` for the geometry `g`.
    pub fn new(model: &Model, g: Geometry) -> Self {
        let arch = model.arch();
        let shapes = arch.conv_shapes();
        let fc_shapes = arch.fc_shapes();
        let layouts: Vec<Layout> = shapes.iter().map(|s| Layout::of(s, g.lanes)).collect();
        let mut bufs: Vec<Vec<f32>> = shapes
            .iter()
            .zip(&layouts)
            .map(|(s, l)| vec![0.0; s.in_channels * l.ci_stride()])
            .collect();
        bufs.extend(
            fc_shapes
                .iter()
                .map(|s| vec![0.0; round_up(s.in_features, ALIGN)]),
        );
        bufs.push(vec![0.0; arch.outputs()]);
        let side = arch.input_side;
        let (mut input_src, mut input_dst) = (Vec::new(), Vec::new());
        for k in 0..side * side {
            for d in layouts[0].targets(k / side, k % side) {
                input_src.push(k as u32);
                input_dst.push(d as u32);
            }
        }
        let conv = (0..shapes.len())
            .map(|n| conv_plan(&shapes[n], &layouts[n], layouts.get(n + 1), model, n, g))
            .collect();
        let fc = fc_shapes
            .iter()
            .zip(model.fc())
            .enumerate()
            .map(|(n, (s, layer))| fc_plan(s, &layer.weight, &layer.bias, n + 1 < fc_shapes.len()))
            .collect();
        Self {
            input_src,
            input_dst,
            conv,
            fc,
            bufs,
        }
    }
}

/// Splits `count` into parts of at most `max`, as even as possible.
fn split(count: usize, max: usize) -> Vec<usize> {
    let parts = count.div_ceil(max);
    (0..parts)
        .map(|b| count / parts + usize::from(b < count % parts))
        .collect()
}

/// Lays out conv block `n`.
fn conv_plan(
    s: &ConvShape,
    layout: &Layout,
    next: Option<&Layout>,
    model: &Model,
    n: usize,
    g: Geometry,
) -> ConvPlan {
    let layer = &model.conv()[n];
    let hq = s.pooled_side;
    let sp = spatial(s, &layer.weight, layout, g);
    let (tmp, src_ch_stride) = (vec![0.0; s.out_channels * sp.qmax], sp.qmax);
    let (mut scatter_src, mut scatter_dst) = (Vec::new(), Vec::new());
    let dst_ch_stride = match next {
        Some(l) => {
            for p in 0..hq * hq {
                for d in l.targets(p / hq, p % hq) {
                    scatter_src.push(((p / hq) * layout.stride + p % hq) as u32);
                    scatter_dst.push(d as u32);
                }
            }
            l.ci_stride()
        }
        None => {
            for p in 0..hq * hq {
                scatter_src.push(((p / hq) * layout.stride + p % hq) as u32);
                scatter_dst.push(p as u32);
            }
            hq * hq
        }
    };
    ConvPlan {
        cin: s.in_channels,
        cout: s.out_channels,
        k: s.kernel,
        ci_stride: layout.ci_stride(),
        wino: use_winograd(s).then(|| winograd(s, &layer.weight, g.lanes)),
        sp,
        bias: layer.bias.clone(),
        tmp,
        scatter_src,
        src_ch_stride,
        scatter_dst,
        dst_ch_stride,
    }
}

/// The spatial kernel's layout (its offsets and masks also serve the Winograd kernel).
fn spatial(s: &ConvShape, weight: &[f32], l: &Layout, g: Geometry) -> Spatial {
    let k = s.kernel;
    let stride = l.stride;
    let qmax = round_up(s.pooled_side * stride, g.lanes);
    let row_off = (0..=k).map(|r| l.row_off(r) as u32).collect();
    let col_off = (0..=k).map(|c| l.col_off(c) as u32).collect();
    let mut blocks = Vec::new();
    let mut co = 0;
    for nc in split(s.out_channels, g.spatial_block) {
        blocks.push(Block {
            co,
            nc,
            w_off: co * s.in_channels * k * k,
        });
        co += nc;
    }
    let mut weights = vec![0.0; s.out_channels * s.in_channels * k * k];
    for b in &blocks {
        for ci in 0..s.in_channels {
            for t in 0..k * k {
                for c in 0..b.nc {
                    let src = ((b.co + c) * s.in_channels + ci) * k * k + t;
                    weights[b.w_off + (ci * k * k + t) * b.nc + c] = weight[src];
                }
            }
        }
    }
    let hq = s.pooled_side;
    let mut masks = vec![0.0; 3 * qmax];
    for i in 0..hq {
        for j in 0..hq {
            for out in 1..4 {
                let (y, x) = (2 * i + out / 2, 2 * j + out % 2);
                if y >= s.conv_side || x >= s.conv_side {
                    masks[(out - 1) * qmax + i * stride + j] = f32::NEG_INFINITY;
                }
            }
        }
    }
    Spatial {
        qmax,
        row_off,
        col_off,
        blocks,
        weights,
        masks,
    }
}

/// Lays out a fully connected layer.
fn fc_plan(s: &FcShape, weight: &[f32], bias: &[f32], relu: bool) -> FcPlan {
    let in_pad = round_up(s.in_features, ALIGN);
    let mut weights = vec![0.0; s.out_features * in_pad];
    for (row, src) in weights
        .chunks_exact_mut(in_pad)
        .zip(weight.chunks_exact(s.in_features))
    {
        row[..s.in_features].copy_from_slice(src);
    }
    FcPlan {
        in_pad,
        rows: s.out_features,
        weights,
        bias: bias.to_vec(),
        relu,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;

    #[test]
    fn pred18_runs_its_first_layer_spatially_and_its_second_by_winograd() {
        let shapes = Arch::pred18(36).conv_shapes();
        assert!(
            !use_winograd(&shapes[0]),
            "one input channel: the transforms would not pay"
        );
        assert!(use_winograd(&shapes[1]));
    }

    #[test]
    fn every_input_pixel_lands_where_the_kernels_read_it() {
        for arch in [Arch::pred18(36), Arch::pred18(54)] {
            for s in arch.conv_shapes() {
                let l = Layout::of(&s, 8);
                for (y, x) in [(0, 0), (s.in_side - 1, s.in_side - 1), (3, s.in_side / 2)] {
                    let (r, c) = (y + s.padding, x + s.padding);
                    // Read by the window column offset `c / 2` of copy `min(c / 2, copies - 1)`.
                    let read = l.row_off(r) + l.col_off(c);
                    let stored: Vec<usize> = l.targets(y, x).collect();
                    assert!(
                        stored.contains(&read),
                        "{s:?} ({y}, {x}): {read} not in {stored:?}"
                    );
                    assert!(stored.iter().all(|&i| i < l.ci_stride()));
                }
            }
        }
    }
}
