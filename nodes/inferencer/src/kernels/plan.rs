//! The weights and buffers laid out for the kernels, once, when an [`Inferencer`] is made.
//!
//! A conv block's input is stored as zero-padded "phase planes" per channel: with phase `p`,
//! plane `(rp, cp)` holds the padded pixels whose row is `rp` and column `cp` modulo `p`,
//! `padded[p a + rp][p b + cp]` at `a * stride + b`. A vector over consecutive positions `q`
//! then reads, for any fixed offset into the window, `LANES` windows `p` pixels apart with one
//! plain load: no gathers, no shuffles.
//!
//! - The spatial kernel uses parity planes (`p = 2`): its windows are pool windows, `q = i *
//!   stride + j` for pooled `(i, j)`; the conv output at `(2i + dy, 2j + dx)` under tap
//!   `(ky, kx)` reads plane `((dy + ky) & 1, (dx + kx) & 1)` at a constant offset from `q`, so
//!   the four outputs of a window are four accumulators and the 2x2 pool is their lane-wise
//!   maximum: conv, pool and ReLU fused. The row stride is `pooled side + k / 2`, so a window's
//!   column offset stays inside the row; the last `k / 2` columns of each row are computed and
//!   dropped.
//! - The Winograd kernel uses planes modulo 4 (`p = 4`): its windows are 4x4 output tiles (2x2
//!   pool windows), `q = I * stride + J` for tile `(I, J)`, and its `(k + 3)²` inputs lie at most
//!   one row and one column of a plane past `q`, so the row stride is `tiles + 1`; or `tiles`
//!   where the column past the tiles holds only padding that reads the same as the next row's
//!   first column (see `winograd_compact`). A compact layout leaves no gaps between tile
//!   positions, so a last vector that would hold one or two tiles is not run: those tiles'
//!   pool windows are computed directly (`Winograd::tail`).
//!
//! Odd conv sides follow Caffe's ceil rounding: the last window holds one row or column, and
//! the missing outputs are masked out of the maximum.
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

/// The phase-plane layout of a conv block's input.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    /// Zero padding.
    pub padding: usize,
    /// Phase: 2 for the spatial kernel, 4 for the Winograd kernel.
    pub phase: usize,
    /// Row stride of a plane.
    pub stride: usize,
    /// Rows of a plane.
    pub rows: usize,
    /// Positions computed per output channel (a multiple of the lanes).
    pub qmax: usize,
    /// Floats per plane.
    pub plane: usize,
}

impl Layout {
    /// The layout of the input of `s` for vectors of `lanes`.
    fn of(s: &ConvShape, lanes: usize) -> Self {
        // Windows per row and column, and how far past a window's position its reads reach
        // inside a plane: one row and one column for a tile of at most 8 (two plane steps of
        // 4), `k / 2` of each for a pool window's `k + 1` (steps of 2).
        let (phase, windows, stride, rows, reach) = if use_winograd(s) {
            let tiles = winograd_tiles(s);
            let stride = if winograd_compact(s) {
                tiles
            } else {
                tiles + 1
            };
            (4, tiles, stride, tiles + 1, stride + 1)
        } else {
            let half = s.kernel / 2;
            let stride = s.pooled_side + half;
            (2, s.pooled_side, stride, stride, half * (stride + 1))
        };
        let qmax = round_up(windows * stride, lanes);
        let plane = round_up((rows * stride).max(qmax + reach), ALIGN);
        Self {
            padding: s.padding,
            phase,
            stride,
            rows,
            qmax,
            plane,
        }
    }

    /// Floats per channel.
    pub fn ci_stride(&self) -> usize {
        self.phase * self.phase * self.plane
    }

    /// Offset in a channel of padded row `r`: its plane row and row in the plane.
    pub fn row_off(&self, r: usize) -> usize {
        (r % self.phase) * self.phase * self.plane + (r / self.phase) * self.stride
    }

    /// Offset of padded column `c` in a plane row: its plane column and column in the plane.
    pub fn col_off(&self, c: usize) -> usize {
        (c % self.phase) * self.plane + c / self.phase
    }

    /// The index in a channel that holds input pixel `(y, x)` (unpadded coordinates), if a
    /// kernel reads it.
    pub fn target(&self, y: usize, x: usize) -> Option<usize> {
        let (r, c) = (y + self.padding, x + self.padding);
        (c / self.phase < self.stride && r / self.phase < self.rows)
            .then(|| self.row_off(r) + self.col_off(c))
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

/// The Winograd kernel's layout of one conv block (see `winograd.rs`).
#[derive(Debug, Clone)]
pub(crate) struct Winograd {
    /// Tile side, `k + 3`.
    pub n: usize,
    /// Tile positions per output channel in `tmp` (a multiple of the lanes).
    pub qmax: usize,
    /// Tile positions the vector kernel computes (a multiple of the lanes, at most `qmax`);
    /// the tiles from `qvec` on are `tail`'s.
    pub qvec: usize,
    /// The pool windows of the tiles past `qvec`, computed directly.
    pub tail: Vec<TailWindow>,
    /// Offsets in a channel of each tail window's `(k + 1)²` inputs, `[window][r][c]`.
    pub tail_patch: Vec<u32>,
    /// The kernels for the tail, `[ci][ky][kx][co]`, the channels padded to the lanes.
    pub tail_weights: Vec<f32>,
    /// Offset in a channel of tile input `(u, v)` from the tile's position, `[u][v]`.
    pub off: Vec<u32>,
    /// Transformed kernels `G g Gᵀ`, `[xi][ci][co]`.
    pub u: Vec<f32>,
    /// `16 x qmax` additive masks of the tile's outputs `(r, s)`: `-inf` where `(4I + r, 4J +
    /// s)` lies past an odd conv side inside a kept pool window, else 0; empty when the conv
    /// side is even (every output of a kept window exists).
    pub masks: Vec<f32>,
    /// Transformed inputs of up to two position vectors, `[xi][ci][2][lanes]`.
    pub vbuf: Vec<f32>,
    /// Element-wise products of one block of output channels, `[co][xi][2][lanes]`.
    pub mbuf: Vec<f32>,
}

/// One pool window of a tile the vector kernel leaves out.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TailWindow {
    /// Its place in `tmp` for channel 0: `window * qmax + q`.
    pub at: usize,
    /// Which of its four conv outputs exist (`[dy * 2 + dx]`; past an odd conv side they do
    /// not).
    pub outputs: [bool; 4],
}

/// How one conv block runs.
#[derive(Debug, Clone)]
pub(crate) enum Kernel {
    /// Direct convolution on parity planes.
    Spatial(Spatial),
    /// Winograd F(4x4, kxk) on planes modulo 4.
    Winograd(Winograd),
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
    /// The kernel and its layout.
    pub kernel: Kernel,
    /// One bias per output channel.
    pub bias: Vec<f32>,
    /// Pooled outputs before scattering.
    pub tmp: Vec<f32>,
    /// Eight consecutive floats of `tmp` whose even and odd elements land on two runs of four
    /// in the next layer's input: `[src, dst of the evens, dst of the odds]` (channel 0).
    pub scatter_split: Vec<[u32; 3]>,
    /// Eight consecutive floats of the next layer's input whose even and odd elements come from
    /// two runs of four in `tmp`: `[dst, src of the evens, src of the odds]` (channel 0).
    pub scatter_merge: Vec<[u32; 3]>,
    /// Per valid pooled position no row above covers: its index in `tmp` (channel 0).
    pub scatter_src: Vec<u32>,
    /// Floats between channels in `tmp`.
    pub src_ch_stride: usize,
    /// Per valid pooled position no row above covers: its index in the next layer's input
    /// (channel 0).
    pub scatter_dst: Vec<u32>,
    /// Floats per channel in the next layer's input.
    pub dst_ch_stride: usize,
}

/// Whether a conv block runs the Winograd kernel: kernel 3 or 5 (tiles of at most 8x8, where
/// f32 keeps the error near 1e-6), and either one input channel (the products fuse into the
/// output transform) or enough to share the transforms.
pub(crate) fn use_winograd(s: &ConvShape) -> bool {
    (s.kernel == 3 || s.kernel == 5) && (s.in_channels == 1 || s.in_channels >= 4)
}

/// Whether the planes of block `s` can go without the spare column past the tiles (row stride
/// `tiles` instead of `tiles + 1`). A tile of the last column reads one plane column past the
/// tiles, padded columns `4 tiles` and on, whose place is then the next plane row's first,
/// padded columns `0..4`. Exact when every such column an existing output reads (up to
/// `in_side + 2 padding - 1`) is right padding and lands on left padding: both zero, so
/// `4 tiles >= in_side + padding`. PRED18's second block (18 inputs, padding 2, 5 tiles) is one;
/// its 25 tiles then take three vectors of 8 and one tail tile instead of 30 positions in four
/// vectors.
fn winograd_compact(s: &ConvShape) -> bool {
    4 * winograd_tiles(s) >= s.in_side + s.padding
}

/// Winograd tiles per side of block `s`: each 4x4 tile is 2x2 pool windows.
fn winograd_tiles(s: &ConvShape) -> usize {
    s.pooled_side.div_ceil(2)
}

/// The Winograd layout of block `s` with weights `weight`, input layout `l`.
fn winograd(s: &ConvShape, weight: &[f32], l: &Layout, lanes: usize) -> Winograd {
    let (k, cin, cout) = (s.kernel, s.in_channels, s.out_channels);
    let n = k + 3;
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
    let off = (0..n * n)
        .map(|t| (l.row_off(t / n) + l.col_off(t % n)) as u32)
        .collect();
    let qmax = l.qmax;
    let mut masks = Vec::new();
    if s.conv_side % 2 == 1 {
        masks = vec![0.0; 16 * qmax];
        let tiles = winograd_tiles(s);
        for ti in 0..tiles {
            for tj in 0..tiles {
                for out in 0..16 {
                    let (y, x) = (4 * ti + out / 4, 4 * tj + out % 4);
                    if y >= s.conv_side || x >= s.conv_side {
                        masks[out * qmax + ti * l.stride + tj] = f32::NEG_INFINITY;
                    }
                }
            }
        }
    }
    // Tile positions run `0..tiles * stride` (the last is `(tiles - 1) * (stride + 1)`); a
    // compact layout has no gaps, so a short last vector (at most a quarter of the lanes) is
    // cheaper as direct windows than as a mostly empty vector.
    let tiles = winograd_tiles(s);
    let positions = tiles * l.stride;
    let short = positions % lanes;
    let qvec = if l.stride == tiles && short > 0 && short <= lanes / 4 {
        positions - short
    } else {
        qmax
    };
    let (mut tail, mut tail_patch) = (Vec::new(), Vec::new());
    for q in qvec..positions.min(qmax) {
        let (ti, tj) = (q / l.stride, q % l.stride);
        for win in 0..4 {
            let (pi, pj) = (2 * ti + win / 2, 2 * tj + win % 2);
            if pi >= s.pooled_side || pj >= s.pooled_side {
                continue;
            }
            let outputs = std::array::from_fn(|o| {
                2 * pi + o / 2 < s.conv_side && 2 * pj + o % 2 < s.conv_side
            });
            tail.push(TailWindow {
                at: win * qmax + q,
                outputs,
            });
            for r in 0..=k {
                for c in 0..=k {
                    tail_patch.push((l.row_off(2 * pi + r) + l.col_off(2 * pj + c)) as u32);
                }
            }
        }
    }
    let cpad = round_up(cout, lanes);
    let mut tail_weights = Vec::new();
    if !tail.is_empty() {
        tail_weights = vec![0.0; cin * k * k * cpad];
        for co in 0..cout {
            for ci in 0..cin {
                for t in 0..k * k {
                    tail_weights[(ci * k * k + t) * cpad + co] =
                        weight[(co * cin + ci) * k * k + t];
                }
            }
        }
    }
    Winograd {
        n,
        qmax,
        qvec,
        tail,
        tail_patch,
        tail_weights,
        off,
        u,
        masks,
        vbuf: vec![0.0; 2 * cin * n * n * lanes],
        mbuf: vec![0.0; 2 * cout.min(super::winograd::MAX_BLOCK) * n * n * lanes],
    }
}

/// Most output vectors one pass of the fully connected kernel keeps in registers: 14
/// accumulators and the broadcast input fit AVX2's 16 registers (PRED18's FC 100 is 13
/// vectors of 8: one pass).
pub(crate) const FC_CHUNK_VECTORS: usize = 14;

/// A fully connected layer laid out for the kernels: input-major, so that an input that is
/// zero (most of them after ReLU and pooling) costs nothing, its weights never read.
#[derive(Debug, Clone)]
pub(crate) struct FcPlan {
    /// Inputs.
    pub inputs: usize,
    /// Outputs.
    pub rows: usize,
    /// Output chunks: first row and vectors (at most [`FC_CHUNK_VECTORS`]), one pass each.
    pub chunks: Vec<(usize, usize)>,
    /// Weights by chunk, each `[input][vectors * lanes]` (rows past `rows` zero).
    pub weights: Vec<f32>,
    /// One bias per output, padded with zeros to whole vectors.
    pub bias: Vec<f32>,
    /// ReLU after it (all but the last).
    pub relu: bool,
    /// Scratch: the indices of the non-zero inputs of the frame.
    pub nonzero: Vec<u32>,
    /// Scratch: the outputs, padded to whole vectors.
    pub out: Vec<f32>,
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
    /// Pixels of an input frame.
    pub input_pixels: usize,
    /// How far into the first conv input the rows below write.
    pub input_reach: usize,
    /// Sixteen consecutive input pixels whose elements `4 m + r` land on four runs `r` of
    /// four in the first conv input: `[first pixel, start of run 0, ..., start of run 3]`.
    pub input_rows: Vec<[u32; 5]>,
    /// Input pixel of each entry of `input_dst` (those no row covers).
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
        // Consecutive input pixels go to the four planes in turn: rows of 16, four to each
        // plane; the rest one by one, by destination, so the writes go forward.
        let pairs: Vec<(u32, u32)> = (0..side * side)
            .filter_map(|k| Some((k as u32, layouts[0].target(k / side, k % side)? as u32)))
            .collect();
        let (input_rows, rest) = if layouts[0].phase == 4 {
            group_rows::<4, 5>(&pairs)
        } else {
            (Vec::new(), pairs)
        };
        assert!(input_rows.iter().all(|r| r[0] as usize + 16 <= side * side));
        let input_reach = input_rows
            .iter()
            .flat_map(|r| r[1..].iter().map(|&d| d as usize + 4))
            .max()
            .unwrap_or(0);
        assert!(input_reach <= bufs[0].len());
        let mut rest: Vec<(u32, u32)> = rest.into_iter().map(|(s, d)| (d, s)).collect();
        rest.sort_unstable();
        let (input_dst, input_src): (Vec<u32>, Vec<u32>) = rest.into_iter().unzip();
        let conv = (0..shapes.len())
            .map(|n| conv_plan(&shapes[n], &layouts[n], layouts.get(n + 1), model, n, g))
            .collect();
        let fc = fc_shapes
            .iter()
            .zip(model.fc())
            .enumerate()
            .map(|(n, (s, layer))| {
                fc_plan(
                    s,
                    &layer.weight,
                    &layer.bias,
                    n + 1 < fc_shapes.len(),
                    g.lanes,
                )
            })
            .collect();
        Self {
            input_pixels: side * side,
            input_reach,
            input_rows,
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

/// Groups `(a, b)` pairs sorted by `a` into rows of `4 W`: `a` consecutive, and element `i`'s
/// `b` the `i / W`-th of run `i % W` (each run consecutive). A row is `[a, start of run 0, ...,
/// start of run W - 1]` (`R = W + 1`); pairs no row takes are returned in order.
fn group_rows<const W: usize, const R: usize>(
    pairs: &[(u32, u32)],
) -> (Vec<[u32; R]>, Vec<(u32, u32)>) {
    assert!(R == W + 1);
    let row = |p: &[(u32, u32)]| -> Option<[u32; R]> {
        let p = p.get(..4 * W)?;
        let mut r = [0; R];
        r[0] = p[0].0;
        for w in 0..W {
            r[w + 1] = p[w].1;
        }
        (0..4 * W)
            .all(|i| p[i].0 == r[0] + i as u32 && p[i].1 == r[i % W + 1] + (i / W) as u32)
            .then_some(r)
    };
    let (mut rows, mut rest, mut at) = (Vec::new(), Vec::new(), 0);
    while at < pairs.len() {
        if let Some(r) = row(&pairs[at..]) {
            rows.push(r);
            at += 4 * W;
        } else {
            rest.push(pairs[at]);
            at += 1;
        }
    }
    (rows, rest)
}

/// Eight moves of a scatter: `[start of the consecutive side, start of the evens' run, start
/// of the odds' run]`.
type ScatterRow = [u32; 3];

/// Groups a scatter's `(src, dst)` pairs into rows of eight the scatter moves with vector
/// shuffles, for the two patterns the layouts make: a pooled row of one window in `tmp` is
/// consecutive, and in the next block's planes modulo 4 its even and odd columns fall on two
/// planes (`split`); a pooled row of the FC input is consecutive and its even and odd columns
/// come from two windows of `tmp` (`merge`). Returns the split rows, the merge rows and the
/// pairs neither covers.
fn scatter_rows(mut pairs: Vec<(u32, u32)>) -> (Vec<ScatterRow>, Vec<ScatterRow>, Vec<(u32, u32)>) {
    pairs.sort_unstable();
    let (split, rest) = group_rows::<2, 3>(&pairs);
    let mut flipped: Vec<(u32, u32)> = rest.into_iter().map(|(s, d)| (d, s)).collect();
    flipped.sort_unstable();
    let (merge, rest) = group_rows::<2, 3>(&flipped);
    (
        split,
        merge,
        rest.into_iter().map(|(d, s)| (s, d)).collect(),
    )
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
    let (kernel, src_ch_stride) = if use_winograd(s) {
        let w = winograd(s, &layer.weight, layout, g.lanes);
        let stride = w.qmax;
        (Kernel::Winograd(w), 4 * stride)
    } else {
        let sp = spatial(s, &layer.weight, layout, g);
        let stride = sp.qmax;
        (Kernel::Spatial(sp), stride)
    };
    // Where pooled `(i, j)` lies in `tmp`: the spatial kernel stores `[co][q]` with
    // `q = i * stride + j`; the Winograd kernel `[co][window of the tile][tile q]`.
    let src = |i: usize, j: usize| -> u32 {
        let at = match kernel {
            Kernel::Spatial(_) => i * layout.stride + j,
            Kernel::Winograd(_) => {
                ((i % 2) * 2 + j % 2) * layout.qmax + (i / 2) * layout.stride + j / 2
            }
        };
        at as u32
    };
    let (mut scatter_src, mut scatter_dst) = (Vec::new(), Vec::new());
    let dst_ch_stride = match next {
        Some(l) => {
            for p in 0..hq * hq {
                if let Some(d) = l.target(p / hq, p % hq) {
                    scatter_src.push(src(p / hq, p % hq));
                    scatter_dst.push(d as u32);
                }
            }
            l.ci_stride()
        }
        None => {
            for p in 0..hq * hq {
                scatter_src.push(src(p / hq, p % hq));
                scatter_dst.push(p as u32);
            }
            hq * hq
        }
    };
    // The scatter reads and writes unchecked: every index inside its channel. The pairs left
    // over are sorted by destination, so their writes go forward through the next layer.
    assert!(scatter_src.iter().all(|&i| (i as usize) < src_ch_stride));
    assert!(scatter_dst.iter().all(|&i| (i as usize) < dst_ch_stride));
    let pairs: Vec<(u32, u32)> = scatter_src.into_iter().zip(scatter_dst).collect();
    let (scatter_split, scatter_merge, mut rest) = scatter_rows(pairs);
    assert!(scatter_split.iter().all(|&[s, e, o]| {
        s as usize + 8 <= src_ch_stride
            && e as usize + 4 <= dst_ch_stride
            && o as usize + 4 <= dst_ch_stride
    }));
    assert!(scatter_merge.iter().all(|&[d, e, o]| {
        d as usize + 8 <= dst_ch_stride
            && e as usize + 4 <= src_ch_stride
            && o as usize + 4 <= src_ch_stride
    }));
    rest.sort_unstable_by_key(|&(_, d)| d);
    let (scatter_src, scatter_dst): (Vec<u32>, Vec<u32>) = rest.into_iter().unzip();
    ConvPlan {
        cin: s.in_channels,
        cout: s.out_channels,
        k: s.kernel,
        ci_stride: layout.ci_stride(),
        kernel,
        bias: layer.bias.clone(),
        tmp: vec![0.0; s.out_channels * src_ch_stride],
        scatter_split,
        scatter_merge,
        scatter_src,
        src_ch_stride,
        scatter_dst,
        dst_ch_stride,
    }
}

/// The spatial kernel's layout.
fn spatial(s: &ConvShape, weight: &[f32], l: &Layout, g: Geometry) -> Spatial {
    let k = s.kernel;
    let stride = l.stride;
    let qmax = l.qmax;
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

/// Lays out a fully connected layer for vectors of `lanes`.
fn fc_plan(s: &FcShape, weight: &[f32], bias: &[f32], relu: bool, lanes: usize) -> FcPlan {
    let (inputs, rows) = (s.in_features, s.out_features);
    let vectors = rows.div_ceil(lanes);
    let mut chunks = Vec::new();
    let mut row = 0;
    for nv in split(vectors, FC_CHUNK_VECTORS) {
        chunks.push((row, nv));
        row += nv * lanes;
    }
    let padded = vectors * lanes;
    let mut weights = vec![0.0; inputs * padded];
    for &(row0, nv) in &chunks {
        let width = nv * lanes;
        let base = row0 * inputs;
        for i in 0..inputs {
            for c in 0..width.min(rows.saturating_sub(row0)) {
                weights[base + i * width + c] = weight[(row0 + c) * inputs + i];
            }
        }
    }
    let mut padded_bias = vec![0.0; padded];
    padded_bias[..rows].copy_from_slice(bias);
    FcPlan {
        inputs,
        rows,
        chunks,
        weights,
        bias: padded_bias,
        relu,
        nonzero: vec![0; inputs],
        out: vec![0.0; padded],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;

    #[test]
    fn pred18_runs_both_conv_blocks_by_winograd_and_a_7x7_spatially() {
        for s in Arch::pred18(36).conv_shapes() {
            assert!(use_winograd(&s), "{s:?}");
        }
        let mut wide = Arch::pred18(36);
        wide.conv[0].kernel = 7;
        wide.conv[0].padding = 3;
        assert!(!use_winograd(&wide.conv_shapes()[0]));
    }

    #[test]
    fn pred18s_second_block_drops_the_spare_column_and_computes_its_last_tile_directly() {
        let shapes = Arch::pred18(36).conv_shapes();
        // The first block's column past its 9 tiles holds data (padded 36..40, data to 37).
        assert!(!winograd_compact(&shapes[0]));
        assert_eq!(Layout::of(&shapes[0], 8).stride, 10);
        let s = shapes[1];
        assert!(winograd_compact(&s));
        let weight = vec![0.0; s.out_channels * s.in_channels * s.kernel * s.kernel];
        let l = Layout::of(&s, 8);
        assert_eq!((l.stride, l.qmax), (5, 32));
        // 25 tiles: three vectors of 8 and tile 24, whose one kept pool window is (8, 8).
        let w = winograd(&s, &weight, &l, 8);
        assert_eq!((w.qvec, w.tail.len()), (24, 1));
        assert_eq!((w.tail[0].at, w.tail[0].outputs), (24, [true; 4]));
        // 16 lanes: 25 tiles are 16 and 9, too many for the tail: two vectors.
        let w = winograd(&s, &weight, &Layout::of(&s, 16), 16);
        assert_eq!((w.qvec, w.tail.len()), (32, 0));
    }

    #[test]
    fn a_compact_layout_reads_zero_wherever_an_output_reads_padding() {
        // PRED18 and the agreement tests' compact shapes: every tap of every existing output
        // reads its pixel's own place, or, on padding, a place no pixel is written to.
        let arch = |input_side, conv: Vec<(usize, usize, usize)>| Arch {
            input_side,
            conv: conv
                .into_iter()
                .map(|(out_channels, kernel, padding)| crate::arch::ConvSpec {
                    out_channels,
                    kernel,
                    padding,
                })
                .collect(),
            fc: vec![crate::arch::FcSpec { out_features: 10 }],
        };
        let mut compact = 0;
        for arch in [
            Arch::pred18(36),
            arch(54, vec![(6, 7, 0), (8, 3, 0), (12, 3, 1)]),
            arch(36, vec![(10, 3, 0), (20, 5, 2)]),
        ] {
            for s in arch.conv_shapes() {
                if !use_winograd(&s) || !winograd_compact(&s) {
                    continue;
                }
                compact += 1;
                let l = Layout::of(&s, 8);
                let (p, side) = (s.padding, s.in_side);
                let written: std::collections::HashSet<usize> = (0..side * side)
                    .filter_map(|i| l.target(i / side, i % side))
                    .collect();
                for y in 0..s.conv_side {
                    for x in 0..s.conv_side {
                        for ky in 0..s.kernel {
                            for kx in 0..s.kernel {
                                let (r, c) = (y + ky, x + kx);
                                let at = l.row_off(r) + l.col_off(c);
                                let data = (p..p + side).contains(&r) && (p..p + side).contains(&c);
                                if data {
                                    assert_eq!(Some(at), l.target(r - p, c - p), "{s:?}");
                                } else {
                                    assert!(!written.contains(&at), "{s:?} ({r}, {c}): {at}");
                                }
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(compact, 5);
    }

    /// PRED18 at every input side (Winograd blocks) and at 54 with a 7x7 first block (the
    /// spatial kernel's layout).
    fn layout_archs() -> [Arch; 4] {
        let mut wide = Arch::pred18(54);
        wide.conv[0].kernel = 7;
        wide.conv[0].padding = 3;
        [Arch::pred18(36), Arch::pred18(54), Arch::pred18(72), wide]
    }

    /// `(a[i], b[i])` for every `i`.
    fn pairs(a: &[u32], b: &[u32]) -> Vec<(u32, u32)> {
        a.iter().copied().zip(b.iter().copied()).collect()
    }

    /// The `(src, dst)` moves of a conv plan's scatter, rows expanded, sorted.
    fn moves(c: &ConvPlan) -> Vec<(u32, u32)> {
        let mut m = pairs(&c.scatter_src, &c.scatter_dst);
        for &[s, e, o] in &c.scatter_split {
            m.extend((0..8).map(|i| (s + i, if i % 2 == 0 { e } else { o } + i / 2)));
        }
        for &[d, e, o] in &c.scatter_merge {
            m.extend((0..8).map(|i| (if i % 2 == 0 { e } else { o } + i / 2, d + i)));
        }
        m.sort_unstable();
        m
    }

    #[test]
    fn the_scatter_rows_move_each_pooled_output_once_and_cover_most_of_pred18() {
        // Against the plain list of moves the plan had before grouping, for every net and
        // lane width; and PRED18 at 36 must not fall back to single moves: each pooled row of
        // 9 is one row of 8 and one move.
        for arch in layout_archs() {
            let model = Model::random(&arch, 3).unwrap();
            let shapes = arch.conv_shapes();
            for lanes in [8, 16] {
                let g = Geometry {
                    lanes,
                    spatial_block: 2,
                };
                let plan = Plan::new(&model, g);
                for (n, c) in plan.conv.iter().enumerate() {
                    let s = &shapes[n];
                    let layout = Layout::of(s, lanes);
                    let next = shapes.get(n + 1).map(|t| Layout::of(t, lanes));
                    let hq = s.pooled_side;
                    let src = |i: usize, j: usize| -> u32 {
                        (match c.kernel {
                            Kernel::Spatial(_) => i * layout.stride + j,
                            Kernel::Winograd(_) => {
                                ((i % 2) * 2 + j % 2) * layout.qmax
                                    + (i / 2) * layout.stride
                                    + j / 2
                            }
                        }) as u32
                    };
                    let mut want: Vec<(u32, u32)> = (0..hq * hq)
                        .filter_map(|p| {
                            let d = match &next {
                                Some(l) => l.target(p / hq, p % hq)?,
                                None => p,
                            };
                            Some((src(p / hq, p % hq), d as u32))
                        })
                        .collect();
                    want.sort_unstable();
                    assert_eq!(moves(c), want, "{arch:?} block {n}, {lanes} lanes");
                    if arch == Arch::pred18(36) {
                        // Block 0: 4 windows of 9x9 tiles; block 1: 9 rows of the FC input.
                        let (rows, single) = (hq * hq / 9, hq * hq / 9);
                        let grouped = c.scatter_split.len() + c.scatter_merge.len();
                        assert_eq!((grouped, c.scatter_src.len()), (rows, single), "block {n}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_input_rows_put_each_pixel_in_its_place_once() {
        for arch in [Arch::pred18(36), Arch::pred18(54), Arch::pred18(72)] {
            let model = Model::random(&arch, 4).unwrap();
            let g = Geometry {
                lanes: 8,
                spatial_block: 2,
            };
            let plan = Plan::new(&model, g);
            let layout = Layout::of(&arch.conv_shapes()[0], 8);
            let side = arch.input_side;
            let mut got = pairs(&plan.input_src, &plan.input_dst);
            for r in &plan.input_rows {
                got.extend((0..16).map(|i| (r[0] + i, r[i as usize % 4 + 1] + i / 4)));
            }
            got.sort_unstable();
            let want: Vec<(u32, u32)> = (0..side * side)
                .map(|k| (k as u32, layout.target(k / side, k % side).unwrap() as u32))
                .collect();
            assert_eq!(got, want, "{arch:?}");
            // Padding 2: pixels 2.. of each row start a plane column; 36 = 2 + 2 * 16 + 2.
            if side == 36 {
                assert_eq!(
                    (plan.input_rows.len(), plan.input_src.len()),
                    (2 * 36, 4 * 36)
                );
            }
        }
    }

    #[test]
    fn every_input_pixel_has_its_own_place_inside_its_channel() {
        for arch in layout_archs() {
            for s in arch.conv_shapes() {
                let l = Layout::of(&s, 8);
                let mut seen = std::collections::HashSet::new();
                for y in 0..s.in_side {
                    for x in 0..s.in_side {
                        // The kernels read padded `(y + p, x + p)` at `row_off + col_off`.
                        let at = l.target(y, x);
                        let (r, c) = (y + s.padding, x + s.padding);
                        assert_eq!(at, Some(l.row_off(r) + l.col_off(c)), "{s:?} ({y}, {x})");
                        let at = at.unwrap_or(usize::MAX);
                        assert!(at < l.ci_stride(), "{s:?} ({y}, {x}): {at}");
                        assert!(seen.insert(at), "{s:?} ({y}, {x}) shares {at}");
                    }
                }
            }
        }
    }
}
