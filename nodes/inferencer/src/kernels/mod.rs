//! The fast forward pass: one generic implementation over [`simd::Simd`], compiled once per
//! instruction set with that set enabled.

pub(crate) mod plan;
pub(crate) mod simd;
mod spatial;
mod winograd;

use plan::{ConvPlan, FcPlan, Plan};
use simd::Simd;

/// Runs one frame: `input` (already length-checked) to the probabilities in `out` (length
/// checked).
///
/// # Safety
/// The CPU must have `S`'s instruction set.
#[inline(always)]
unsafe fn forward<S: Simd>(plan: &mut Plan, input: &[f32], out: &mut [f32]) {
    let Plan {
        input_src,
        input_dst,
        conv,
        fc,
        bufs,
    } = plan;
    let first = &mut bufs[0];
    for (&src, &dst) in input_src.iter().zip(input_dst.iter()) {
        first[dst as usize] = input[src as usize];
    }
    for (n, layer) in conv.iter_mut().enumerate() {
        let (head, tail) = bufs.split_at_mut(n + 1);
        // SAFETY: the plan sized `head[n]` and `layer.tmp` for this layer (the kernels
        // assert it), and the caller guarantees the instruction set.
        unsafe {
            if matches!(layer.kernel, plan::Kernel::Winograd(_)) {
                winograd::conv_layer::<S>(layer, &head[n]);
            } else {
                spatial::conv_layer::<S>(layer, &head[n]);
            }
        }
        scatter(layer, &mut tail[0]);
    }
    let base = conv.len();
    for (n, layer) in fc.iter().enumerate() {
        let (head, tail) = bufs.split_at_mut(base + n + 1);
        // SAFETY: as above, for `fc_layer`.
        unsafe { fc_layer::<S>(layer, &head[base + n], &mut tail[0]) };
    }
    let Some(logits) = bufs.last() else { return };
    softmax(logits, out);
}

/// Writes a conv layer's pooled outputs to the next layer's input.
#[inline(always)]
fn scatter(layer: &ConvPlan, next: &mut [f32]) {
    for co in 0..layer.cout {
        let src = &layer.tmp[co * layer.src_ch_stride..];
        let dst = &mut next[co * layer.dst_ch_stride..(co + 1) * layer.dst_ch_stride];
        for (&s, &d) in layer.scatter_src.iter().zip(&layer.scatter_dst) {
            dst[d as usize] = src[s as usize];
        }
    }
}

/// Softmax of `logits` into `out`, in `f32`.
fn softmax(logits: &[f32], out: &mut [f32]) {
    let top = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut total = 0.0;
    for (o, &l) in out.iter_mut().zip(logits) {
        *o = (l - top).exp();
        total += *o;
    }
    for o in out.iter_mut() {
        *o /= total;
    }
}

/// One fully connected layer: `out = W x + b`, ReLU if the plan says so. Four rows at a time,
/// two accumulators per row.
///
/// # Safety
/// `x` holds `in_pad` floats, `out` at least `rows`; the CPU has `S`'s set.
#[inline(always)]
unsafe fn fc_layer<S: Simd>(layer: &FcPlan, x: &[f32], out: &mut [f32]) {
    let n = layer.in_pad;
    assert!(x.len() >= n && out.len() >= layer.rows && n.is_multiple_of(2 * S::LANES));
    assert!(layer.weights.len() >= layer.rows * n);
    let xp = x.as_ptr();
    let wp = layer.weights.as_ptr();
    let mut r = 0;
    while r < layer.rows {
        let nr = (layer.rows - r).min(4);
        let mut sums = [0.0f32; 4];
        // SAFETY: rows `r..r + nr` of `in_pad` weights exist (asserted above) and `x` holds
        // `in_pad` floats; `in_pad` is a multiple of two vectors.
        unsafe {
            let mut acc = [[S::zero(); 2]; 4];
            let mut i = 0;
            while i < n {
                let x0 = S::load(xp.add(i));
                let x1 = S::load(xp.add(i + S::LANES));
                for (k, acc) in acc.iter_mut().enumerate().take(nr) {
                    let row = wp.add((r + k) * n + i);
                    acc[0] = S::fma(S::load(row), x0, acc[0]);
                    acc[1] = S::fma(S::load(row.add(S::LANES)), x1, acc[1]);
                }
                i += 2 * S::LANES;
            }
            for (s, acc) in sums.iter_mut().zip(&acc) {
                *s = S::hsum(S::add(acc[0], acc[1]));
            }
        }
        for k in 0..nr {
            let v = sums[k] + layer.bias[r + k];
            out[r + k] = if layer.relu { v.max(0.0) } else { v };
        }
        r += nr;
    }
}

/// The portable path.
pub(crate) fn forward_portable(plan: &mut Plan, input: &[f32], out: &mut [f32]) {
    // SAFETY: the portable "instruction set" is plain Rust, present everywhere.
    unsafe { forward::<simd::Portable>(plan, input, out) }
}

/// The AVX2+FMA path.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn forward_avx2(plan: &mut Plan, input: &[f32], out: &mut [f32]) {
    // SAFETY: the caller checked AVX2 and FMA.
    unsafe { forward::<simd::Avx2>(plan, input, out) }
}

/// The AVX-512F path.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(crate) unsafe fn forward_avx512(plan: &mut Plan, input: &[f32], out: &mut [f32]) {
    // SAFETY: the caller checked AVX-512F.
    unsafe { forward::<simd::Avx512>(plan, input, out) }
}
