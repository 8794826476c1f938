//! Winograd's minimal filtering F(2x2, kxk) for conv blocks with many input channels: the 2x2
//! output tile is exactly one pool window, so pooling stays fused.
//!
//! With `n = k + 1` interpolation points (`0, 1, -1, 2, -2, ...` and infinity), a tile of
//! `n x n` padded inputs `d` and a kernel `g` give the four outputs
//! `Y = Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A` (Toom-Cook: `G` evaluates at the points, `Aᵀ` is the
//! transposed evaluation of the output, `Bᵀ` the transposed inverse of the `n`-point
//! evaluation). Per tile and pair of channels that is `n²` multiply-adds instead of `4 k²`
//! (36 instead of 100 for k = 5); the transforms are shared across the channels. The input uses
//! the spatial kernel's parity-plane layout, one vector over pooled positions `q`, so the tile
//! at `q` reads its `n²` inputs with plain loads.

use super::plan::{ConvPlan, Winograd};
use super::simd::Simd;

/// Largest tile side supported (`k = 5`).
pub(crate) const MAX_N: usize = 6;

/// The interpolation points, in order, before infinity.
const POINTS: [f64; MAX_N - 1] = [0.0, 1.0, -1.0, 2.0, -2.0];

/// The transforms for kernel side `k` (`n = k + 1 <= 6`): `(Bᵀ n x n, G n x k, Aᵀ 2 x n)`,
/// row-major, in f64.
pub(crate) fn matrices(k: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = k + 1;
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
    let e2: Vec<Vec<f64>> = (0..n).map(|xi| eval(xi, 2)).collect();
    let at: Vec<f64> = (0..2)
        .flat_map(|row| e2.iter().map(move |e| e[row]))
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

/// `Bᵀ` for k = 3 (points 0, 1, -1, infinity), as [`matrices`] computes it.
const BT4: [[f32; 4]; 4] = [
    [1.0, 0.0, -1.0, 0.0],
    [0.0, 0.5, 0.5, 0.0],
    [0.0, -0.5, 0.5, 0.0],
    [0.0, -1.0, 0.0, 1.0],
];

/// `Aᵀ` for k = 3.
const AT4: [[f32; 4]; 2] = [[1.0, 1.0, 1.0, 0.0], [0.0, 1.0, -1.0, 1.0]];

/// `Bᵀ` for k = 5 (points 0, 1, -1, 2, -2, infinity), as [`matrices`] computes it.
const BT6: [[f32; 6]; 6] = [
    [1.0, 0.0, -1.25, 0.0, 0.25, 0.0],
    [0.0, 2.0 / 3.0, 2.0 / 3.0, -1.0 / 6.0, -1.0 / 6.0, 0.0],
    [0.0, -2.0 / 3.0, 2.0 / 3.0, 1.0 / 6.0, -1.0 / 6.0, 0.0],
    [0.0, -1.0 / 12.0, -1.0 / 24.0, 1.0 / 12.0, 1.0 / 24.0, 0.0],
    [0.0, 1.0 / 12.0, -1.0 / 24.0, -1.0 / 12.0, 1.0 / 24.0, 0.0],
    [0.0, 4.0, 0.0, -5.0, 0.0, 1.0],
];

/// `Aᵀ` for k = 5.
const AT6: [[f32; 6]; 2] = [
    [1.0, 1.0, 1.0, 1.0, 1.0, 0.0],
    [0.0, 1.0, -1.0, 2.0, -2.0, 1.0],
];

/// `c * x + acc`, with the constant `c` folded: nothing for 0, an add for 1.
#[inline(always)]
unsafe fn madd<S: Simd>(c: f32, x: S::V, acc: S::V) -> S::V {
    // SAFETY: the caller has `S`'s instruction set.
    unsafe {
        if c == 0.0 {
            acc
        } else if c == 1.0 {
            S::add(acc, x)
        } else {
            S::fma(S::splat(c), x, acc)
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
            3 => layer_n::<S, 4>(layer, input, &BT4, &AT4),
            _ => layer_n::<S, 6>(layer, input, &BT6, &AT6),
        }
    }
}

/// [`conv_layer`] for tiles of `N x N` with the constant transforms `bt` and `at`: two
/// position vectors at a time (each broadcast transformed weight serves both), then one.
#[inline(always)]
unsafe fn layer_n<S: Simd, const N: usize>(
    layer: &mut ConvPlan,
    input: &[f32],
    bt: &[[f32; N]; N],
    at: &[[f32; N]; 2],
) {
    let ConvPlan {
        sp,
        wino,
        bias,
        tmp,
        cin,
        cout,
        ci_stride,
        k,
        ..
    } = layer;
    let Some(w) = wino.as_mut() else { return };
    let (l, cin, cout, qmax, nn) = (S::LANES, *cin, *cout, sp.qmax, N * N);
    assert!(w.n == N && *k + 1 == N && sp.row_off.len() >= N && sp.col_off.len() >= N);
    assert!(input.len() >= cin * *ci_stride && qmax.is_multiple_of(l));
    assert!(w.vbuf.len() >= 2 * cin * nn * l && w.mbuf.len() >= 2 * 8 * nn * l);
    assert!(w.u.len() >= nn * cin * cout && tmp.len() >= cout * qmax && sp.masks.len() >= 3 * qmax);
    assert!(bias.len() >= cout);
    let t = Tile {
        input: input.as_ptr(),
        ci_stride: *ci_stride,
        cin,
        cout,
        qmax,
        sp,
        bias,
        bt,
        at,
    };
    let mut q = 0;
    while q + 2 * l <= qmax {
        // SAFETY: `q + 2 * LANES <= qmax` and the buffers are sized as asserted above.
        unsafe { t.run::<S, 2>(w, tmp, q) };
        q += 2 * l;
    }
    if q < qmax {
        // SAFETY: as above, for the last vector.
        unsafe { t.run::<S, 1>(w, tmp, q) };
    }
}

/// What every tile position of a layer shares.
struct Tile<'a, const N: usize> {
    input: *const f32,
    ci_stride: usize,
    cin: usize,
    cout: usize,
    qmax: usize,
    sp: &'a super::plan::Spatial,
    bias: &'a [f32],
    bt: &'a [[f32; N]; N],
    at: &'a [[f32; N]; 2],
}

impl<const N: usize> Tile<'_, N> {
    /// `Q` position vectors from `q`: input transform, products, output transform, pool.
    ///
    /// # Safety
    /// `q + Q * LANES <= qmax`, the buffers sized as [`layer_n`] asserts; `S`'s set present.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // Matrix products index several arrays at once.
    unsafe fn run<S: Simd, const Q: usize>(&self, w: &mut Winograd, tmp: &mut [f32], q: usize) {
        let (l, nn, bt, at, sp) = (S::LANES, N * N, self.bt, self.at, self.sp);
        // SAFETY (whole body): reads stay in the input planes (offsets `row_off[u] + col_off[v]
        // + q + Q * LANES <= ci_stride`, as the spatial kernel's), `vbuf` holds
        // `cin * n² * 2 * LANES`, `mbuf` `8 * n² * 2 * LANES`, `u` `n² * cin * cout`, `tmp`
        // `cout * qmax`, masks `3 * qmax`.
        unsafe {
            let vb = w.vbuf.as_mut_ptr();
            for ci in 0..self.cin {
                for qv in 0..Q {
                    let base = self.input.add(ci * self.ci_stride + q + qv * l);
                    // T = Bᵀ X, one column of X at a time.
                    let mut t = [[S::zero(); N]; N];
                    for v in 0..N {
                        let x: [S::V; N] = std::array::from_fn(|u| {
                            S::load(base.add((sp.row_off[u] + sp.col_off[v]) as usize))
                        });
                        for a in 0..N {
                            let mut acc = S::zero();
                            for u in 0..N {
                                acc = madd::<S>(bt[a][u], x[u], acc);
                            }
                            t[a][v] = acc;
                        }
                    }
                    // V = T B, one row of T at a time; stored `[ci][xi][Q][LANES]`.
                    for (a, ta) in t.iter().enumerate() {
                        for b in 0..N {
                            let mut acc = S::zero();
                            for v in 0..N {
                                acc = madd::<S>(bt[b][v], ta[v], acc);
                            }
                            S::store(vb.add(((ci * nn + a * N + b) * Q + qv) * l), acc);
                        }
                    }
                }
            }
            let block = 8 / Q;
            let mut co = 0;
            while co < self.cout {
                let nb = (self.cout - co).min(block);
                let p = Products {
                    u: w.u.as_ptr(),
                    v: vb,
                    m: w.mbuf.as_mut_ptr(),
                    cin: self.cin,
                    cout: self.cout,
                    co,
                };
                match nb {
                    1 => p.run::<S, N, Q, 1>(),
                    2 => p.run::<S, N, Q, 2>(),
                    3 => p.run::<S, N, Q, 3>(),
                    4 => p.run::<S, N, Q, 4>(),
                    5 => p.run::<S, N, Q, 5>(),
                    6 => p.run::<S, N, Q, 6>(),
                    7 => p.run::<S, N, Q, 7>(),
                    _ => p.run::<S, N, Q, 8>(),
                }
                for qv in 0..Q {
                    let qq = q + qv * l;
                    let masks = [
                        S::load(sp.masks.as_ptr().add(qq)),
                        S::load(sp.masks.as_ptr().add(self.qmax + qq)),
                        S::load(sp.masks.as_ptr().add(2 * self.qmax + qq)),
                    ];
                    for c in 0..nb {
                        let m = w.mbuf.as_ptr().add(c * nn * Q * l + qv * l);
                        // Z = Aᵀ M (2 x N), one column of M at a time; Y = Z A (2 x 2).
                        let mut z = [[S::zero(); N]; 2];
                        for b in 0..N {
                            let col: [S::V; N] =
                                std::array::from_fn(|a| S::load(m.add((a * N + b) * Q * l)));
                            for (r, zr) in z.iter_mut().enumerate() {
                                let mut acc = S::zero();
                                for a in 0..N {
                                    acc = madd::<S>(at[r][a], col[a], acc);
                                }
                                zr[b] = acc;
                            }
                        }
                        let mut y = [S::zero(); 4];
                        for (r, zr) in z.iter().enumerate() {
                            for s in 0..2 {
                                let mut acc = S::zero();
                                for b in 0..N {
                                    acc = madd::<S>(at[s][b], zr[b], acc);
                                }
                                y[r * 2 + s] = acc;
                            }
                        }
                        let top = S::max(
                            S::max(y[0], S::add(y[1], masks[0])),
                            S::max(S::add(y[2], masks[1]), S::add(y[3], masks[2])),
                        );
                        let out = S::max(S::add(top, S::splat(self.bias[co + c])), S::zero());
                        S::store(tmp.as_mut_ptr().add((co + c) * self.qmax + qq), out);
                    }
                }
                co += nb;
            }
        }
    }
}

/// The element-wise products of a block of output channels from `co`.
struct Products {
    u: *const f32,
    v: *const f32,
    m: *mut f32,
    cin: usize,
    cout: usize,
    co: usize,
}

impl Products {
    /// `M[c][xi][qv] = sum over ci of U[xi][ci][co + c] * V[ci][xi][qv]` for `NB` channels and
    /// `Q` position vectors.
    ///
    /// # Safety
    /// `v` holds `cin * N² * Q * LANES`, `m` room for `NB * N² * Q * LANES`, `u`
    /// `N² * cin * cout` with `co + NB <= cout`.
    #[inline(always)]
    unsafe fn run<S: Simd, const N: usize, const Q: usize, const NB: usize>(&self) {
        let (l, nn) = (S::LANES, N * N);
        // SAFETY: see the contract.
        unsafe {
            for xi in 0..nn {
                let ux = self.u.add(xi * self.cin * self.cout + self.co);
                let mut acc = [[S::zero(); Q]; NB];
                for ci in 0..self.cin {
                    let vp = self.v.add((ci * nn + xi) * Q * l);
                    let v: [S::V; Q] = std::array::from_fn(|qv| S::load(vp.add(qv * l)));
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
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 1D identity behind the 2D one: `Aᵀ [(G g) ⊙ (Bᵀ d)]` is the correlation of `d` by
    /// `g`, for every kernel side supported.
    #[test]
    fn the_transforms_compute_a_two_output_correlation() {
        for k in 1..MAX_N {
            let n = k + 1;
            let (bt, g, at) = matrices(k);
            let gk: Vec<f64> = (0..k).map(|t| 0.3 + t as f64 * 0.7).collect();
            let d: Vec<f64> = (0..n).map(|s| 1.0 - s as f64 * 0.45).collect();
            let gg: Vec<f64> = (0..n)
                .map(|xi| (0..k).map(|t| g[xi * k + t] * gk[t]).sum())
                .collect();
            let bd: Vec<f64> = (0..n)
                .map(|xi| (0..n).map(|s| bt[xi * n + s] * d[s]).sum())
                .collect();
            for out in 0..2 {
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
            (3, BT4.concat(), AT4.concat()),
            (5, BT6.concat(), AT6.concat()),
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
}
