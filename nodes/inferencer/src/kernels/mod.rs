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
        input_pixels,
        input_reach,
        input_rows,
        input_src,
        input_dst,
        conv,
        fc,
        bufs,
    } = plan;
    let first = &mut bufs[0];
    assert!(input.len() >= *input_pixels && first.len() >= *input_reach);
    for r in input_rows.iter() {
        // SAFETY: the plan keeps each row's 16 pixels inside `input_pixels` and its runs
        // inside `input_reach`; both lengths are asserted above.
        unsafe {
            let v = input
                .as_ptr()
                .add(r[0] as usize)
                .cast::<[f32; 16]>()
                .read_unaligned();
            let d = first.as_mut_ptr();
            for run in 0..4 {
                let to = d.add(r[run + 1] as usize).cast::<[f32; 4]>();
                to.write_unaligned([v[run], v[run + 4], v[run + 8], v[run + 12]]);
            }
        }
    }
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
    for (n, layer) in fc.iter_mut().enumerate() {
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
    let (ss, ds) = (layer.src_ch_stride, layer.dst_ch_stride);
    assert!(layer.tmp.len() >= layer.cout * ss && next.len() >= layer.cout * ds);
    assert!(layer.scatter_src.len() == layer.scatter_dst.len());
    for co in 0..layer.cout {
        let src = &layer.tmp[co * ss..(co + 1) * ss];
        let dst = &mut next[co * ds..(co + 1) * ds];
        // Plain arrays: compiled with the kernels' instruction set, the element moves below
        // become one load, two shuffles and two stores (or the reverse) per row.
        for &[s, e, o] in &layer.scatter_split {
            let (s, e, o) = (s as usize, e as usize, o as usize);
            // SAFETY: the plan keeps `s + 8` inside `src_ch_stride` and `e + 4`, `o + 4`
            // inside `dst_ch_stride` (asserted in `conv_plan`), the lengths of these slices.
            unsafe {
                let v = src.as_ptr().add(s).cast::<[f32; 8]>().read_unaligned();
                let d = dst.as_mut_ptr();
                d.add(e)
                    .cast::<[f32; 4]>()
                    .write_unaligned([v[0], v[2], v[4], v[6]]);
                d.add(o)
                    .cast::<[f32; 4]>()
                    .write_unaligned([v[1], v[3], v[5], v[7]]);
            }
        }
        for &[d, e, o] in &layer.scatter_merge {
            let (d, e, o) = (d as usize, e as usize, o as usize);
            // SAFETY: as above, with the roles of the two slices swapped.
            unsafe {
                let ev = src.as_ptr().add(e).cast::<[f32; 4]>().read_unaligned();
                let od = src.as_ptr().add(o).cast::<[f32; 4]>().read_unaligned();
                let v = [ev[0], od[0], ev[1], od[1], ev[2], od[2], ev[3], od[3]];
                dst.as_mut_ptr()
                    .add(d)
                    .cast::<[f32; 8]>()
                    .write_unaligned(v);
            }
        }
        for (&s, &d) in layer.scatter_src.iter().zip(&layer.scatter_dst) {
            // SAFETY: the plan made every source index below `src_ch_stride` and every
            // destination index below `dst_ch_stride` (checked in `conv_plan`), the lengths of
            // these channel slices.
            unsafe { *dst.get_unchecked_mut(d as usize) = *src.get_unchecked(s as usize) };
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

/// One fully connected layer: `out = W x + b`, ReLU if the plan says so. Input-major: each
/// non-zero input adds its weight column to the outputs, a chunk of output vectors at a time in
/// registers; zero inputs are skipped (exactly: they add nothing).
///
/// # Safety
/// `x` holds `inputs` floats, `out` at least `rows`; the CPU has `S`'s set.
#[inline(always)]
unsafe fn fc_layer<S: Simd>(layer: &mut FcPlan, x: &[f32], out: &mut [f32]) {
    let n = layer.inputs;
    assert!(x.len() >= n && out.len() >= layer.rows && layer.nonzero.len() >= n);
    let mut count = 0;
    for (i, &v) in x[..n].iter().enumerate() {
        layer.nonzero[count] = i as u32;
        count += usize::from(v != 0.0);
    }
    let nonzero = &layer.nonzero[..count];
    let padded = layer.out.len();
    assert!(layer.bias.len() == padded && layer.weights.len() >= n * padded);
    for &(row0, nv) in &layer.chunks {
        assert!(row0 + nv * S::LANES <= padded && (1..=plan::FC_CHUNK_VECTORS).contains(&nv));
        // SAFETY: the chunk's `n * nv * LANES` weights start at `row0 * n` (the plan's layout,
        // sizes asserted), every index in `nonzero` is below `n`, and `out` holds the chunk.
        unsafe {
            let w = layer.weights.as_ptr().add(row0 * n);
            let o = layer.out.as_mut_ptr().add(row0);
            let b = layer.bias.as_ptr().add(row0);
            match nv {
                1 => fc_chunk::<S, 1>(w, x, nonzero, b, o),
                2 => fc_chunk::<S, 2>(w, x, nonzero, b, o),
                3 => fc_chunk::<S, 3>(w, x, nonzero, b, o),
                4 => fc_chunk::<S, 4>(w, x, nonzero, b, o),
                5 => fc_chunk::<S, 5>(w, x, nonzero, b, o),
                6 => fc_chunk::<S, 6>(w, x, nonzero, b, o),
                7 => fc_chunk::<S, 7>(w, x, nonzero, b, o),
                8 => fc_chunk::<S, 8>(w, x, nonzero, b, o),
                9 => fc_chunk::<S, 9>(w, x, nonzero, b, o),
                10 => fc_chunk::<S, 10>(w, x, nonzero, b, o),
                11 => fc_chunk::<S, 11>(w, x, nonzero, b, o),
                12 => fc_chunk::<S, 12>(w, x, nonzero, b, o),
                13 => fc_chunk::<S, 13>(w, x, nonzero, b, o),
                _ => fc_chunk::<S, 14>(w, x, nonzero, b, o),
            }
        }
    }
    for (o, &v) in out[..layer.rows].iter_mut().zip(&layer.out) {
        *o = if layer.relu { v.max(0.0) } else { v };
    }
}

/// How many non-zero inputs ahead the fully connected kernel prefetches weight columns
/// (measured on the shipped weights and recorded inputs: 8 and 16 alike, both faster than 2
/// or none).
const FC_PREFETCH_AHEAD: usize = 8;

/// Asks for the cache line of `p` in every cache level (a hint: never faults).
#[inline(always)]
fn prefetch(p: *const f32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64, and a prefetch of any address is only a hint.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// `NV` output vectors: bias plus, for each listed input, its value times its weights.
///
/// # Safety
/// `w` holds `NV * LANES` weights per input of `x`, every index of `nonzero` is inside `x`,
/// `bias` and `out` hold `NV * LANES`; the CPU has `S`'s set.
#[inline(always)]
unsafe fn fc_chunk<S: Simd, const NV: usize>(
    w: *const f32,
    x: &[f32],
    nonzero: &[u32],
    bias: *const f32,
    out: *mut f32,
) {
    let width = NV * S::LANES;
    // SAFETY: see the contract.
    unsafe {
        let mut acc = [S::zero(); NV];
        for (v, acc) in acc.iter_mut().enumerate() {
            *acc = S::load(bias.add(v * S::LANES));
        }
        for (k, &i) in nonzero.iter().enumerate() {
            let i = i as usize;
            let xv = S::splat(*x.get_unchecked(i));
            let col = w.add(i * width);
            // The columns read are not consecutive once inputs are skipped: fetch ahead.
            if let Some(&ahead) = nonzero.get(k + FC_PREFETCH_AHEAD) {
                let ahead = w.add(ahead as usize * width);
                for line in (0..width).step_by(16) {
                    prefetch(ahead.add(line));
                }
            }
            for (v, acc) in acc.iter_mut().enumerate() {
                *acc = S::fma(S::load(col.add(v * S::LANES)), xv, *acc);
            }
        }
        for (v, acc) in acc.iter().enumerate() {
            S::store(out.add(v * S::LANES), *acc);
        }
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
