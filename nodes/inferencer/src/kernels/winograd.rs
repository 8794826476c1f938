//! Winograd's minimal filtering F(4x4, kxk) for 3x3 and 5x5 conv blocks: the 4x4 output tile
//! is exactly 2x2 pool windows, so pooling stays fused.
//!
//! With `n = k + 3` interpolation points (`0, 1, -1, 2, -2, 1/2, -1/2` as many as needed, then
//! infinity), a tile of `n x n` padded inputs `d` and a kernel `g` give the sixteen outputs
//! `Y = Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A` (Toom-Cook: `G` evaluates at the points, `Aᵀ` is the
//! transposed evaluation of the output, `Bᵀ` the transposed inverse of the `n`-point
//! evaluation). Per tile and pair of channels that is `n²` multiply-adds instead of `16 k²`
//! (64 instead of 400 for k = 5, 2.3 times fewer than F(2x2, 5x5)'s 36 per 4 outputs); the
//! input transform is shared by the output channels, the output transform by the input channels
//! (with one input channel the products fuse into the output transform). The input uses planes
//! modulo 4 (`plan.rs`), one vector over tile positions `q`, so the tile at `q` reads its `n²`
//! inputs with plain loads. In f32 the error of an 8x8 tile is a few 1e-6 of the output's scale
//! (three times F(2x2, 5x5)'s, measured against f64 direct sums over 10 channels); the agreement
//! tests hold every path to 1e-5 on the probabilities.

use super::plan::{ConvPlan, Kernel, Winograd};
use super::simd::Simd;

/// Output tile side.
const M: usize = 4;

/// Most output channels of one block of products (the register accumulators of `Products`;
/// the products buffer holds one block).
pub(super) const MAX_BLOCK: usize = 8;

/// Largest tile side supported (`k = 5`).
const MAX_N: usize = 8;

/// The interpolation points, in order, before infinity.
const POINTS: [f64; MAX_N - 1] = [0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5];

/// The transforms for kernel side `k` (`n = k + 3 <= 8`): `(Bᵀ n x n, G n x k, Aᵀ 4 x n)`,
/// row-major, in f64.
pub(crate) fn matrices(k: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = k + M - 1;
    // Evaluation of a polynomial of `len` coefficients at point `xi` (infinity: the leading one).
    let eval = |xi: usize, len: usize| -> Vec<f64> {
        (0..len)
            .map(|t| {
                if xi == n - 1 {
                    f64::from(u8::from(t == len - 1))
                } else {
                    POINTS[xi].powi(t as i32)
                }
            })
            .collect()
    };
    let g: Vec<f64> = (0..n).flat_map(|xi| eval(xi, k)).collect();
    let em: Vec<Vec<f64>> = (0..n).map(|xi| eval(xi, M)).collect();
    let at: Vec<f64> = (0..M)
        .flat_map(|row| em.iter().map(move |e| e[row]))
        .collect();
    let en: Vec<f64> = (0..n).flat_map(|xi| eval(xi, n)).collect();
    let inv = invert(&en, n);
    // Bᵀ = (En⁻¹)ᵀ.
    let bt: Vec<f64> = (0..n * n).map(|idx| inv[(idx % n) * n + idx / n]).collect();
    (bt, g, at)
}

/// Inverse of an invertible `n x n` matrix (Gauss-Jordan with partial pivoting).
fn invert(m: &[f64], n: usize) -> Vec<f64> {
    let mut a = m.to_vec();
    let mut inv: Vec<f64> = (0..n * n)
        .map(|i| f64::from(u8::from(i / n == i % n)))
        .collect();
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&x, &y| a[x * n + col].abs().total_cmp(&a[y * n + col].abs()))
            .unwrap_or(col);
        for j in 0..n {
            a.swap(col * n + j, pivot * n + j);
            inv.swap(col * n + j, pivot * n + j);
        }
        let p = a[col * n + col];
        for j in 0..n {
            a[col * n + j] /= p;
            inv[col * n + j] /= p;
        }
        for row in (0..n).filter(|&r| r != col) {
            let f = a[row * n + col];
            for j in 0..n {
                a[row * n + j] -= f * a[col * n + j];
                inv[row * n + j] -= f * inv[col * n + j];
            }
        }
    }
    inv
}

/// `x Bᵀ`: the input transform of `N` values (one column or row of a tile), with the
/// constants of `BT6` / `BT8` folded and their symmetric rows paired: rows `2j - 1` and `2j`
/// are `e + o` and `e - o` of the even and odd inputs' sums (the points `±p`).
#[inline(always)]
unsafe fn input_transform<S: Simd, const N: usize>(x: &[S::V; N]) -> [S::V; N] {
    // SAFETY: the caller has `S`'s instruction set.
    unsafe {
        let mut y = [S::zero(); N];
        if N == 8 {
            y[0] = S::fma(S::splat(21.0 / 4.0), S::sub(x[4], x[2]), S::sub(x[0], x[6]));
            y[7] = S::fma(S::splat(21.0 / 4.0), S::sub(x[3], x[5]), S::sub(x[7], x[1]));
            let e = S::fma(
                S::splat(17.0 / 18.0),
                x[4],
                S::mul(S::splat(-2.0 / 9.0), S::add(x[2], x[6])),
            );
            let o = S::fma(
                S::splat(17.0 / 18.0),
                x[3],
                S::mul(S::splat(-2.0 / 9.0), S::add(x[1], x[5])),
            );
            (y[1], y[2]) = (S::add(e, o), S::sub(e, o));
            let e = S::fma(
                S::splat(1.0 / 90.0),
                x[6],
                S::fma(
                    S::splat(-1.0 / 72.0),
                    x[4],
                    S::mul(S::splat(1.0 / 360.0), x[2]),
                ),
            );
            let o = S::fma(
                S::splat(1.0 / 45.0),
                x[5],
                S::fma(
                    S::splat(-1.0 / 36.0),
                    x[3],
                    S::mul(S::splat(1.0 / 180.0), x[1]),
                ),
            );
            (y[3], y[4]) = (S::add(e, o), S::sub(e, o));
            let e = S::fma(
                S::splat(32.0 / 45.0),
                x[6],
                S::fma(
                    S::splat(-32.0 / 9.0),
                    x[4],
                    S::mul(S::splat(128.0 / 45.0), x[2]),
                ),
            );
            let o = S::fma(
                S::splat(16.0 / 45.0),
                x[5],
                S::fma(
                    S::splat(-16.0 / 9.0),
                    x[3],
                    S::mul(S::splat(64.0 / 45.0), x[1]),
                ),
            );
            (y[5], y[6]) = (S::add(e, o), S::sub(e, o));
        } else {
            // N == 6.
            y[0] = S::fma(S::splat(0.25), x[4], S::fma(S::splat(-1.25), x[2], x[0]));
            y[5] = S::add(
                S::fma(S::splat(4.0), x[1], S::mul(S::splat(-5.0), x[3])),
                x[5],
            );
            let e = S::fma(
                S::splat(-1.0 / 6.0),
                x[4],
                S::mul(S::splat(2.0 / 3.0), x[2]),
            );
            let o = S::fma(
                S::splat(-1.0 / 6.0),
                x[3],
                S::mul(S::splat(2.0 / 3.0), x[1]),
            );
            (y[1], y[2]) = (S::add(e, o), S::sub(e, o));
            let e = S::mul(S::splat(1.0 / 24.0), S::sub(x[4], x[2]));
            let o = S::mul(S::splat(1.0 / 12.0), S::sub(x[3], x[1]));
            (y[3], y[4]) = (S::add(e, o), S::sub(e, o));
        }
        y
    }
}

/// `x Aᵀ`: the output transform of `N` values to 4, with the constants of `AT6` / `AT8`
/// folded: the columns of the points `±p` enter as their sum (even rows) or difference (odd
/// rows).
#[inline(always)]
unsafe fn output_transform<S: Simd, const N: usize>(x: &[S::V; N]) -> [S::V; M] {
    // SAFETY: the caller has `S`'s instruction set.
    unsafe {
        let (s1, d1, s2, d2) = (
            S::add(x[1], x[2]),
            S::sub(x[1], x[2]),
            S::add(x[3], x[4]),
            S::sub(x[3], x[4]),
        );
        if N == 8 {
            let (s3, d3) = (S::add(x[5], x[6]), S::sub(x[5], x[6]));
            [
                S::add(S::add(x[0], s1), S::add(s2, s3)),
                S::fma(S::splat(0.5), d3, S::fma(S::splat(2.0), d2, d1)),
                S::fma(S::splat(0.25), s3, S::fma(S::splat(4.0), s2, s1)),
                S::add(
                    S::fma(S::splat(0.125), d3, S::fma(S::splat(8.0), d2, d1)),
                    x[7],
                ),
            ]
        } else {
            // N == 6.
            [
                S::add(x[0], S::add(s1, s2)),
                S::fma(S::splat(2.0), d2, d1),
                S::fma(S::splat(4.0), s2, s1),
                S::add(S::fma(S::splat(8.0), d2, d1), x[5]),
            ]
        }
    }
}

/// One conv block by Winograd: convolution, pool and ReLU into `layer.tmp`.
///
/// # Safety
/// `input` holds `cin * ci_stride` floats laid out by the plan; the CPU has `S`'s set.
#[inline(always)]
pub(super) unsafe fn conv_layer<S: Simd>(layer: &mut ConvPlan, input: &[f32]) {
    // SAFETY: as this function's contract.
    unsafe {
        match layer.k {
            3 => layer_n::<S, 6>(layer, input),
            _ => layer_n::<S, 8>(layer, input),
        }
    }
}

/// [`conv_layer`] for tiles of `N x N`: two position vectors at a time (each broadcast
/// transformed weight serves both), then one.
#[inline(always)]
unsafe fn layer_n<S: Simd, const N: usize>(layer: &mut ConvPlan, input: &[f32]) {
    let ConvPlan {
        kernel: Kernel::Winograd(w),
        bias,
        tmp,
        cin,
        cout,
        ci_stride,
        k,
        ..
    } = layer
    else {
        return;
    };
    let (l, cin, cout, qmax, nn) = (S::LANES, *cin, *cout, w.qmax, N * N);
    assert!(w.n == N && *k + M - 1 == N && w.off.len() == nn);
    assert!(input.len() >= cin * *ci_stride && qmax.is_multiple_of(l));
    assert!(w.off.iter().all(|&o| o as usize + qmax <= *ci_stride));
    assert!(w.vbuf.len() >= 2 * cin * nn * l && w.mbuf.len() >= 2 * cout.min(MAX_BLOCK) * nn * l);
    assert!(w.u.len() >= nn * cin * cout && tmp.len() >= cout * 4 * qmax);
    assert!(w.masks.is_empty() || w.masks.len() >= 16 * qmax);
    assert!(bias.len() >= cout);
    let off: [usize; 64] = std::array::from_fn(|t| w.off.get(t).map_or(0, |&o| o as usize));
    let t = Tile {
        input: input.as_ptr(),
        ci_stride: *ci_stride,
        cin,
        cout,
        qmax,
        off,
        bias,
    };
    let qvec = w.qvec;
    assert!(qvec <= qmax && qvec.is_multiple_of(l));
    let mut q = 0;
    while q + 2 * l <= qvec {
        // SAFETY: `q + 2 * LANES <= qvec <= qmax` and the buffers are sized as asserted above.
        unsafe { t.run::<S, N, 2>(w, tmp, q) };
        q += 2 * l;
    }
    if q < qvec {
        // SAFETY: as above, for the last vector.
        unsafe { t.run::<S, N, 1>(w, tmp, q) };
    }
    if !w.tail.is_empty() {
        // SAFETY: the buffers are checked inside; the caller guarantees `S`'s set.
        unsafe { tail::<S>(w, input, *ci_stride, cin, cout, *k, bias, tmp) };
    }
}

/// The pool windows of the tiles the vector kernel leaves out, by direct convolution with the
/// output channels in the lanes, two vectors of channels at a time: each tap's four input
/// pixels (one per output of the window) are broadcast once for both.
///
/// # Safety
/// The CPU has `S`'s set.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // The conv block's parts, borrowed apart from its Winograd.
unsafe fn tail<S: Simd>(
    w: &Winograd,
    input: &[f32],
    ci_stride: usize,
    cin: usize,
    cout: usize,
    k: usize,
    bias: &[f32],
    tmp: &mut [f32],
) {
    let l = S::LANES;
    let cpad = cout.div_ceil(l) * l;
    let patch_len = (k + 1) * (k + 1);
    assert!(w.tail_weights.len() >= cin * k * k * cpad && bias.len() >= cout);
    assert!(w.tail_patch.len() >= w.tail.len() * patch_len && input.len() >= cin * ci_stride);
    assert!(w.tail_patch.iter().all(|&o| (o as usize) < ci_stride));
    assert!(w
        .tail
        .iter()
        .all(|t| t.at + (cout - 1) * 4 * w.qmax < tmp.len()));
    let d = Direct {
        input: input.as_ptr(),
        ci_stride,
        cin,
        k,
        cpad,
        weights: w.tail_weights.as_ptr(),
    };
    for (n, window) in w.tail.iter().enumerate() {
        let patch = &w.tail_patch[n * patch_len..(n + 1) * patch_len];
        let mut cv = 0;
        while cv < cpad {
            let mut top = [[f32::NEG_INFINITY; 16]; 2];
            // SAFETY: as asserted above: the patch inside a channel, `cv + 2 * LANES <= cpad`
            // (or one vector), the CPU has `S`'s set.
            let nv = if cv + 2 * l <= cpad {
                unsafe { d.window::<S, 2>(patch, cv, window.outputs, &mut top) };
                2
            } else {
                unsafe { d.window::<S, 1>(patch, cv, window.outputs, &mut top) };
                1
            };
            for (v, top) in top[..nv].iter().enumerate() {
                for (lane, &t) in top[..l].iter().enumerate() {
                    let co = cv + v * l + lane;
                    if co < cout {
                        tmp[co * 4 * w.qmax + window.at] = (t + bias[co]).max(0.0);
                    }
                }
            }
            cv += nv * l;
        }
    }
}

/// A conv block's input and the tail's kernels.
struct Direct {
    input: *const f32,
    ci_stride: usize,
    cin: usize,
    k: usize,
    /// Output channels padded to the lanes.
    cpad: usize,
    /// `[ci][ky][kx][cpad]`.
    weights: *const f32,
}

impl Direct {
    /// The maximum over the existing `outputs` of one pool window (inputs at `patch`) for the
    /// `NV` channel vectors from `cv`, into `top` (before bias and ReLU).
    ///
    /// # Safety
    /// `patch` holds `(k + 1)²` offsets inside a channel, `cv + NV * LANES <= cpad`, the CPU
    /// has `S`'s set.
    #[inline(always)]
    unsafe fn window<S: Simd, const NV: usize>(
        &self,
        patch: &[u32],
        cv: usize,
        outputs: [bool; 4],
        top: &mut [[f32; 16]; 2],
    ) {
        let (l, k, side) = (S::LANES, self.k, self.k + 1);
        let mut acc = [[S::zero(); 4]; NV];
        // SAFETY: see the contract; `ci < cin` stays inside the input, the weights hold
        // `cin * k² * cpad`.
        unsafe {
            for ci in 0..self.cin {
                let x = self.input.add(ci * self.ci_stride);
                let wc = self.weights.add(ci * k * k * self.cpad + cv);
                for ky in 0..k {
                    for kx in 0..k {
                        let at = ky * side + kx;
                        let xs = [
                            S::splat(*x.add(*patch.get_unchecked(at) as usize)),
                            S::splat(*x.add(*patch.get_unchecked(at + 1) as usize)),
                            S::splat(*x.add(*patch.get_unchecked(at + side) as usize)),
                            S::splat(*x.add(*patch.get_unchecked(at + side + 1) as usize)),
                        ];
                        let wt = wc.add((ky * k + kx) * self.cpad);
                        for (v, acc) in acc.iter_mut().enumerate() {
                            let wv = S::load(wt.add(v * l));
                            for (a, &xv) in acc.iter_mut().zip(&xs) {
                                *a = S::fma(wv, xv, *a);
                            }
                        }
                    }
                }
            }
            for (v, acc) in acc.iter().enumerate() {
                for (o, a) in acc.iter().enumerate() {
                    if outputs[o] {
                        let mut lanes = [0.0f32; 16];
                        S::store(lanes.as_mut_ptr(), *a);
                        for (t, x) in top[v].iter_mut().zip(&lanes[..l]) {
                            *t = t.max(*x);
                        }
                    }
                }
            }
        }
    }
}

/// What every tile position of a layer shares.
struct Tile<'a> {
    input: *const f32,
    ci_stride: usize,
    cin: usize,
    cout: usize,
    qmax: usize,
    /// Offsets of the tile's inputs, `[u * N + v]`.
    off: [usize; 64],
    bias: &'a [f32],
}

impl Tile<'_> {
    /// `Q` position vectors from `q`: input transform, products, output transform, pool.
    ///
    /// # Safety
    /// `q + Q * LANES <= qmax`, the buffers sized as [`layer_n`] asserts; `S`'s set present.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // Matrix products index several arrays at once.
    unsafe fn run<S: Simd, const N: usize, const Q: usize>(
        &self,
        w: &mut Winograd,
        tmp: &mut [f32],
        q: usize,
    ) {
        let (l, nn) = (S::LANES, N * N);
        // SAFETY (whole body): reads stay in the input planes (offsets `off[t] + q + Q * LANES
        // <= qmax + off[t] <= ci_stride`, asserted), `vbuf` holds `cin * n² * 2 * LANES`,
        // `mbuf` `min(cout, MAX_BLOCK) * n² * 2 * LANES`, `u` `n² * cin * cout`, `tmp` `cout * 4 * qmax`, masks
        // `16 * qmax` when present.
        unsafe {
            let vb = w.vbuf.as_mut_ptr();
            for ci in 0..self.cin {
                for qv in 0..Q {
                    let base = self.input.add(ci * self.ci_stride + q + qv * l);
                    // T = Bᵀ X, one column of X at a time (kept transposed, `t[v][a]`).
                    // Plain loops, not `array::from_fn`: its closures would not be inlined.
                    let mut t = [[S::zero(); N]; N];
                    for v in 0..N {
                        let mut x = [S::zero(); N];
                        for u in 0..N {
                            x[u] = S::load(base.add(self.off[u * N + v]));
                        }
                        t[v] = input_transform::<S, N>(&x);
                    }
                    // V = T B, one row of T at a time; stored `[xi][ci][Q][LANES]` (channels
                    // contiguous: the products read them in turn).
                    for a in 0..N {
                        let mut row = [S::zero(); N];
                        for v in 0..N {
                            row[v] = t[v][a];
                        }
                        for (b, v) in input_transform::<S, N>(&row).into_iter().enumerate() {
                            S::store(vb.add((((a * N + b) * self.cin + ci) * Q + qv) * l), v);
                        }
                    }
                }
            }
            if self.cin == 1 {
                // One input channel: each product is one multiply, done where the output
                // transform reads it (no products buffer).
                self.outputs::<S, N, Q, true>(w, tmp, q, 0..self.cout);
                return;
            }
            let p = Products {
                u: w.u.as_ptr(),
                v: vb,
                m: w.mbuf.as_mut_ptr(),
                cin: self.cin,
                cout: self.cout,
            };
            // Output channels in blocks of at most `MAX_BLOCK`: the products of one block at
            // every position `xi` (its inputs and kernels stay in L1 while the block's channels
            // use them), then its output transforms, so the products buffer holds one block
            // and stays in L1 (all 20 channels of PRED18's second conv did not: 2% slower warm).
            let block = if Q == 2 { 5 } else { MAX_BLOCK };
            let mut co = 0;
            while co < self.cout {
                let nb = (self.cout - co).min(block);
                for xi in 0..nn {
                    match nb {
                        1 => p.run::<S, N, Q, 1>(xi, co),
                        2 => p.run::<S, N, Q, 2>(xi, co),
                        3 => p.run::<S, N, Q, 3>(xi, co),
                        4 => p.run::<S, N, Q, 4>(xi, co),
                        5 => p.run::<S, N, Q, 5>(xi, co),
                        6 => p.run::<S, N, Q, 6>(xi, co),
                        7 => p.run::<S, N, Q, 7>(xi, co),
                        _ => p.run::<S, N, Q, 8>(xi, co),
                    }
                }
                self.outputs::<S, N, Q, false>(w, tmp, q, co..co + nb);
                co += nb;
            }
        }
    }

    /// The output transform of every channel and position vector, then mask, pool, bias and
    /// ReLU into `tmp`. `FUSED` (one input channel): the products are made here from `vbuf`
    /// and `u` instead of read from `mbuf`.
    ///
    /// # Safety
    /// As [`Tile::run`], after its input transform (and products unless `FUSED`).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // Matrix products index several arrays at once.
    unsafe fn outputs<S: Simd, const N: usize, const Q: usize, const FUSED: bool>(
        &self,
        w: &Winograd,
        tmp: &mut [f32],
        q: usize,
        channels: std::ops::Range<usize>,
    ) {
        let (l, nn) = (S::LANES, N * N);
        // SAFETY: as `run`: `mbuf` holds `channels.len() * n² * Q * LANES`, `vbuf` `n² * cin * Q *
        // LANES`, `u` `n² * cin * cout`, `tmp` `cout * 4 * qmax`, masks `16 * qmax`.
        unsafe {
            for co in channels.clone() {
                let bias = S::splat(self.bias[co]);
                for qv in 0..Q {
                    let qq = q + qv * l;
                    let m = w
                        .mbuf
                        .as_ptr()
                        .add((co - channels.start) * nn * Q * l + qv * l);
                    let v = w.vbuf.as_ptr().add(qv * l);
                    let u = w.u.as_ptr().add(co);
                    // Z = Aᵀ M (4 x N), one column of M at a time; Y = Z A (4 x 4).
                    let mut z = [[S::zero(); M]; N];
                    for b in 0..N {
                        let mut col = [S::zero(); N];
                        for a in 0..N {
                            let xi = a * N + b;
                            col[a] = if FUSED {
                                S::mul(S::load(v.add(xi * Q * l)), S::splat(*u.add(xi * self.cout)))
                            } else {
                                S::load(m.add(xi * Q * l))
                            };
                        }
                        z[b] = output_transform::<S, N>(&col);
                    }
                    let mut y = [S::zero(); M * M];
                    for r in 0..M {
                        let mut row = [S::zero(); N];
                        for b in 0..N {
                            row[b] = z[b][r];
                        }
                        let yr = output_transform::<S, N>(&row);
                        y[r * M..(r + 1) * M].copy_from_slice(&yr);
                    }
                    if !w.masks.is_empty() {
                        for (o, yo) in y.iter_mut().enumerate() {
                            let mask = S::load(w.masks.as_ptr().add(o * self.qmax + qq));
                            *yo = S::add(*yo, mask);
                        }
                    }
                    for win in 0..4 {
                        let o = (win / 2) * 2 * M + (win % 2) * 2;
                        let top = S::max(S::max(y[o], y[o + 1]), S::max(y[o + M], y[o + M + 1]));
                        let out = S::max(S::add(top, bias), S::zero());
                        let at = (co * 4 + win) * self.qmax + qq;
                        S::store(tmp.as_mut_ptr().add(at), out);
                    }
                }
            }
        }
    }
}

/// The element-wise products of a block of channels from `co`: `M[co - block start][xi][qv] =
/// sum over ci of U[xi][ci][co] * V[xi][ci][qv]`.
struct Products {
    u: *const f32,
    v: *const f32,
    m: *mut f32,
    cin: usize,
    cout: usize,
}

impl Products {
    /// The products at position `xi` for the `NB` channels from `co` and `Q` position vectors.
    ///
    /// # Safety
    /// `v` holds `N² * cin * Q * LANES`, `m` room for `NB * N² * Q * LANES`, `u`
    /// `N² * cin * cout`; `xi < N²` and `co + NB <= cout`.
    #[inline(always)]
    unsafe fn run<S: Simd, const N: usize, const Q: usize, const NB: usize>(
        &self,
        xi: usize,
        co: usize,
    ) {
        let (l, nn) = (S::LANES, N * N);
        // SAFETY: see the contract.
        unsafe {
            let ux = self.u.add(xi * self.cin * self.cout + co);
            let mut acc = [[S::zero(); Q]; NB];
            for ci in 0..self.cin {
                let vp = self.v.add((xi * self.cin + ci) * Q * l);
                let mut v = [S::zero(); Q];
                for (qv, v) in v.iter_mut().enumerate() {
                    *v = S::load(vp.add(qv * l));
                }
                let uc = ux.add(ci * self.cout);
                for (c, acc) in acc.iter_mut().enumerate() {
                    let u = S::splat(*uc.add(c));
                    for qv in 0..Q {
                        acc[qv] = S::fma(u, v[qv], acc[qv]);
                    }
                }
            }
            for (c, acc) in acc.iter().enumerate() {
                for (qv, a) in acc.iter().enumerate() {
                    S::store(self.m.add(((c * nn + xi) * Q + qv) * l), *a);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::simd::Portable;

    /// `Bᵀ` for k = 3 (points 0, 1, -1, 2, -2, infinity), as [`matrices`] computes it.
    const BT6: [[f32; 6]; 6] = [
        [1.0, 0.0, -1.25, 0.0, 0.25, 0.0],
        [0.0, 2.0 / 3.0, 2.0 / 3.0, -1.0 / 6.0, -1.0 / 6.0, 0.0],
        [0.0, -2.0 / 3.0, 2.0 / 3.0, 1.0 / 6.0, -1.0 / 6.0, 0.0],
        [0.0, -1.0 / 12.0, -1.0 / 24.0, 1.0 / 12.0, 1.0 / 24.0, 0.0],
        [0.0, 1.0 / 12.0, -1.0 / 24.0, -1.0 / 12.0, 1.0 / 24.0, 0.0],
        [0.0, 4.0, 0.0, -5.0, 0.0, 1.0],
    ];

    /// `Aᵀ` for k = 3.
    const AT6: [[f32; 6]; M] = [
        [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
        [0.0, 1.0, -1.0, 2.0, -2.0, 0.0],
        [0.0, 1.0, 1.0, 4.0, 4.0, 0.0],
        [0.0, 1.0, -1.0, 8.0, -8.0, 1.0],
    ];

    /// `Bᵀ` for k = 5 (points 0, 1, -1, 2, -2, 1/2, -1/2, infinity), as [`matrices`] computes it.
    const BT8: [[f32; 8]; 8] = [
        [1.0, 0.0, -21.0 / 4.0, 0.0, 21.0 / 4.0, 0.0, -1.0, 0.0],
        [
            0.0,
            -2.0 / 9.0,
            -2.0 / 9.0,
            17.0 / 18.0,
            17.0 / 18.0,
            -2.0 / 9.0,
            -2.0 / 9.0,
            0.0,
        ],
        [
            0.0,
            2.0 / 9.0,
            -2.0 / 9.0,
            -17.0 / 18.0,
            17.0 / 18.0,
            2.0 / 9.0,
            -2.0 / 9.0,
            0.0,
        ],
        [
            0.0,
            1.0 / 180.0,
            1.0 / 360.0,
            -1.0 / 36.0,
            -1.0 / 72.0,
            1.0 / 45.0,
            1.0 / 90.0,
            0.0,
        ],
        [
            0.0,
            -1.0 / 180.0,
            1.0 / 360.0,
            1.0 / 36.0,
            -1.0 / 72.0,
            -1.0 / 45.0,
            1.0 / 90.0,
            0.0,
        ],
        [
            0.0,
            64.0 / 45.0,
            128.0 / 45.0,
            -16.0 / 9.0,
            -32.0 / 9.0,
            16.0 / 45.0,
            32.0 / 45.0,
            0.0,
        ],
        [
            0.0,
            -64.0 / 45.0,
            128.0 / 45.0,
            16.0 / 9.0,
            -32.0 / 9.0,
            -16.0 / 45.0,
            32.0 / 45.0,
            0.0,
        ],
        [0.0, -1.0, 0.0, 21.0 / 4.0, 0.0, -21.0 / 4.0, 0.0, 1.0],
    ];

    /// `Aᵀ` for k = 5.
    const AT8: [[f32; 8]; M] = [
        [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
        [0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5, 0.0],
        [0.0, 1.0, 1.0, 4.0, 4.0, 0.25, 0.25, 0.0],
        [0.0, 1.0, -1.0, 8.0, -8.0, 0.125, -0.125, 1.0],
    ];

    /// The 1D identity behind the 2D one: `Aᵀ [(G g) ⊙ (Bᵀ d)]` is the correlation of `d` by
    /// `g`, for every kernel side supported.
    #[test]
    fn the_transforms_compute_a_four_output_correlation() {
        for k in 1..=MAX_N - M + 1 {
            let n = k + M - 1;
            let (bt, g, at) = matrices(k);
            let gk: Vec<f64> = (0..k).map(|t| 0.3 + t as f64 * 0.7).collect();
            let d: Vec<f64> = (0..n).map(|s| 1.0 - s as f64 * 0.45).collect();
            let gg: Vec<f64> = (0..n)
                .map(|xi| (0..k).map(|t| g[xi * k + t] * gk[t]).sum())
                .collect();
            let bd: Vec<f64> = (0..n)
                .map(|xi| (0..n).map(|s| bt[xi * n + s] * d[s]).sum())
                .collect();
            for out in 0..M {
                let got: f64 = (0..n).map(|xi| at[out * n + xi] * gg[xi] * bd[xi]).sum();
                let want: f64 = (0..k).map(|t| gk[t] * d[out + t]).sum();
                assert!(
                    (got - want).abs() < 1e-9,
                    "k {k} output {out}: {got} against {want}"
                );
            }
        }
    }

    #[test]
    fn the_constant_transforms_match_the_computed_ones() {
        for (k, bt, at) in [
            (3, BT6.concat(), AT6.concat()),
            (5, BT8.concat(), AT8.concat()),
        ] {
            let (want_bt, _, want_at) = matrices(k);
            for (got, want) in bt.iter().zip(&want_bt).chain(at.iter().zip(&want_at)) {
                assert!(
                    (f64::from(*got) - want).abs() < 1e-7,
                    "k {k}: {got} against {want}"
                );
            }
        }
    }

    /// The folded transforms are the matrices: each unit input gives its column.
    #[test]
    fn the_folded_transforms_multiply_by_the_matrices() {
        fn check<const N: usize>(bt: &[[f32; N]; N], at: &[[f32; N]; M]) {
            for i in 0..N {
                // SAFETY: the portable set is plain Rust.
                let (yb, ya) = unsafe {
                    let x: [[f32; 8]; N] =
                        std::array::from_fn(|j| [f32::from(u8::from(i == j)); 8]);
                    (
                        input_transform::<Portable, N>(&x),
                        output_transform::<Portable, N>(&x),
                    )
                };
                for a in 0..N {
                    assert!(
                        (yb[a][0] - bt[a][i]).abs() < 1e-6,
                        "Bᵀ {N}: [{a}][{i}] {}",
                        yb[a][0]
                    );
                }
                for a in 0..M {
                    assert!(
                        (ya[a][0] - at[a][i]).abs() < 1e-6,
                        "Aᵀ {N}: [{a}][{i}] {}",
                        ya[a][0]
                    );
                }
            }
        }
        check::<6>(&BT6, &AT6);
        check::<8>(&BT8, &AT8);
    }
}
