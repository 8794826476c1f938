//! The spatial conv kernel: vectors over pooled positions (see `plan.rs`).

use super::plan::{ConvPlan, Kernel, Spatial};
use super::simd::Simd;

/// One conv block: convolution, pool and ReLU into `layer.tmp`.
///
/// # Safety
/// `input` holds `cin * ci_stride` floats laid out by the plan; the CPU has `S`'s set.
#[inline(always)]
pub(super) unsafe fn conv_layer<S: Simd>(layer: &mut ConvPlan, input: &[f32]) {
    let ConvPlan {
        kernel: Kernel::Spatial(sp),
        bias,
        tmp,
        k,
        cin,
        ci_stride,
        ..
    } = layer
    else {
        return;
    };
    let Spatial {
        blocks,
        weights,
        masks,
        row_off,
        col_off,
        qmax,
    } = sp;
    assert!(input.len() >= *cin * *ci_stride && qmax.is_multiple_of(S::LANES));
    assert!(*k >= 1 && row_off.len() == *k + 1 && col_off.len() == *k + 1);
    assert!(tmp.len() >= bias.len() * *qmax && masks.len() >= 3 * *qmax);
    let args = ConvArgs {
        input: input.as_ptr(),
        ci_stride: *ci_stride,
        cin: *cin,
        k: *k,
        row_off,
        col_off,
        masks: masks.as_ptr(),
        qmax: *qmax,
    };
    for b in blocks.iter() {
        let w = weights[b.w_off..].as_ptr();
        let bias = &bias[b.co..b.co + b.nc];
        let out = tmp[b.co * *qmax..(b.co + b.nc) * *qmax].as_mut_ptr();
        // SAFETY: the plan laid out `nc * cin * k * k` weights at `w_off`, `nc * qmax` outputs
        // from `co * qmax`, and sized the input planes so every read stays inside them.
        unsafe {
            match b.nc {
                1 => conv_block::<S, 1>(&args, w, bias, out),
                2 => conv_block::<S, 2>(&args, w, bias, out),
                3 => conv_block::<S, 3>(&args, w, bias, out),
                4 => conv_block::<S, 4>(&args, w, bias, out),
                _ => conv_block::<S, 5>(&args, w, bias, out),
            }
        }
    }
}

/// What every block of a conv layer shares.
struct ConvArgs<'a> {
    input: *const f32,
    ci_stride: usize,
    cin: usize,
    k: usize,
    row_off: &'a [u32],
    col_off: &'a [u32],
    masks: *const f32,
    qmax: usize,
}

/// `NC` output channels over every pooled position, 4 accumulators (the pool window's
/// `(dy, dx)`) per channel, then mask, max, bias and ReLU.
///
/// For one kernel row `ky`, window rows `dy = 0, 1` read padded rows `ky + dy`; along the row,
/// padded column `c` serves `(dx = 0, kx = c)` and `(dx = 1, kx = c - 1)`, so each input
/// vector is loaded once for two taps and each broadcast weight kept for the next column.
///
/// # Safety
/// As [`conv_layer`]; `w` holds `cin * k * k * NC` weights (`[ci][ky][kx][NC]`), `out` room
/// for `NC * qmax`.
#[inline(always)]
unsafe fn conv_block<S: Simd, const NC: usize>(
    a: &ConvArgs<'_>,
    w: *const f32,
    bias: &[f32],
    out: *mut f32,
) {
    let k = a.k;
    let mut q = 0;
    while q < a.qmax {
        // SAFETY (whole block): every pointer stays inside the buffers the plan sized for this
        // layer: inputs up to `3 * plane + (k / 2) * (stride + 1) + qmax` per channel, weights
        // `cin * k * k * NC`, masks `3 * qmax`, outputs `NC * qmax`.
        unsafe {
            // acc[c][0..4] = (dy, dx) = (0, 0), (0, 1), (1, 0), (1, 1).
            let mut acc = [[S::zero(); 4]; NC];
            for ci in 0..a.cin {
                let base = a.input.add(ci * a.ci_stride + q);
                for ky in 0..k {
                    let r0 = base.add(a.row_off[ky] as usize);
                    let r1 = base.add(a.row_off[ky + 1] as usize);
                    let wr = w.add((ci * k + ky) * k * NC);
                    // Column 0: only (dx = 0, kx = 0).
                    let x0 = S::load(r0);
                    let x1 = S::load(r1);
                    let mut wp = [S::zero(); NC];
                    for c in 0..NC {
                        let wn = S::splat(*wr.add(c));
                        acc[c][0] = S::fma(wn, x0, acc[c][0]);
                        acc[c][2] = S::fma(wn, x1, acc[c][2]);
                        wp[c] = wn;
                    }
                    for col in 1..k {
                        let off = a.col_off[col] as usize;
                        let x0 = S::load(r0.add(off));
                        let x1 = S::load(r1.add(off));
                        let wc = wr.add(col * NC);
                        for c in 0..NC {
                            let wn = S::splat(*wc.add(c));
                            acc[c][0] = S::fma(wn, x0, acc[c][0]);
                            acc[c][2] = S::fma(wn, x1, acc[c][2]);
                            acc[c][1] = S::fma(wp[c], x0, acc[c][1]);
                            acc[c][3] = S::fma(wp[c], x1, acc[c][3]);
                            wp[c] = wn;
                        }
                    }
                    // Column k: only (dx = 1, kx = k - 1).
                    let off = a.col_off[k] as usize;
                    let x0 = S::load(r0.add(off));
                    let x1 = S::load(r1.add(off));
                    for c in 0..NC {
                        acc[c][1] = S::fma(wp[c], x0, acc[c][1]);
                        acc[c][3] = S::fma(wp[c], x1, acc[c][3]);
                    }
                }
            }
            let m1 = S::load(a.masks.add(q));
            let m2 = S::load(a.masks.add(a.qmax + q));
            let m3 = S::load(a.masks.add(2 * a.qmax + q));
            for (c, acc) in acc.iter().enumerate() {
                let top = S::max(
                    S::max(acc[0], S::add(acc[1], m1)),
                    S::max(S::add(acc[2], m2), S::add(acc[3], m3)),
                );
                let y = S::max(S::add(top, S::splat(bias[c])), S::zero());
                S::store(out.add(c * a.qmax + q), y);
            }
        }
        q += S::LANES;
    }
}
