//! APS (intensity) frames for the CNN, and the training augmentations.
//!
//! A frame is subsampled to `side` x `side` by nearest pixel, no averaging: output column `i`
//! takes sensor column `floor(i * width / side)` (0, 6, 13, 20, 26, 33, ... for 240 -> 36) and
//! output row `j` counted from the bottom takes sensor row `floor(j * height / side)` (0, 5, ...,
//! 175 for 180 -> 36). jAER stepped a `float` stride, whose rounding picks a column one lower
//! at a few places (99 instead of 100 for 240 -> 36); the exact integer form is used here. The
//! samples are then min-max normalised to `0..=1` and written upright (row 0 = top).

use predator_messages::{ApsFrame, APS_MAX_PIXELS, CNN_OUTPUTS, CNN_OUTPUT_NONE};

/// Why an APS frame cannot be turned into a CNN input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ApsError {
    /// The frame has a zero width or height.
    #[error("APS frame {width}x{height} is empty")]
    Empty {
        /// Frame width in pixels.
        width: u16,
        /// Frame height in pixels.
        height: u16,
    },
    /// `width * height` exceeds what [`ApsFrame::pixels`] holds.
    #[error("APS frame {width}x{height} has more than {max_pixels} pixels")]
    TooLarge {
        /// Frame width in pixels.
        width: u16,
        /// Frame height in pixels.
        height: u16,
        /// [`APS_MAX_PIXELS`].
        max_pixels: usize,
    },
    /// The output slice is not `side * side` long, or `side` is 0.
    #[error("output holds {len} values, side {side} needs side * side > 0")]
    OutputSize {
        /// The side asked for.
        side: u16,
        /// Length of the output slice.
        len: usize,
    },
}

/// The source index that output index `i` samples when `source_len` pixels are subsampled to
/// `side`: `floor(i * source_len / side)`.
pub fn sample_index(i: usize, source_len: usize, side: usize) -> usize {
    i * source_len / side
}

/// Subsamples `frame` to `side` x `side`, min-max normalised, upright, into `out`
/// (`side * side` long). A constant frame (max = min) gives all 0.
pub fn subsample_normalized(frame: &ApsFrame, side: u16, out: &mut [f32]) -> Result<(), ApsError> {
    let (width, height) = (usize::from(frame.width), usize::from(frame.height));
    if width == 0 || height == 0 {
        return Err(ApsError::Empty {
            width: frame.width,
            height: frame.height,
        });
    }
    if width * height > APS_MAX_PIXELS {
        return Err(ApsError::TooLarge {
            width: frame.width,
            height: frame.height,
            max_pixels: APS_MAX_PIXELS,
        });
    }
    let s = usize::from(side);
    if s == 0 || out.len() != s * s {
        return Err(ApsError::OutputSize {
            side,
            len: out.len(),
        });
    }
    let (mut min, mut max) = (u16::MAX, u16::MIN);
    for (r, out_row) in out.chunks_exact_mut(s).enumerate() {
        // Upright: output row r (from the top) is sampled row s - 1 - r from the bottom.
        let y = sample_index(s - 1 - r, height, s);
        let row = &frame.pixels[y * width..(y + 1) * width];
        for (i, o) in out_row.iter_mut().enumerate() {
            let v = row[sample_index(i, width, s)];
            min = min.min(v);
            max = max.max(v);
            *o = f32::from(v);
        }
    }
    if max == min {
        out.fill(0.0);
    } else {
        // u16 values and their differences are exact in f32; dividing (not multiplying by a
        // reciprocal) maps the maximum to exactly 1.
        let (lo, range) = (f32::from(min), f32::from(max) - f32::from(min));
        for o in out.iter_mut() {
            *o = ((*o - lo) / range).clamp(0.0, 1.0);
        }
    }
    Ok(())
}

/// Training augmentation: adds `shift` to every value and clips to `0..=1`.
pub fn exposure_shift(values: &mut [f32], shift: f32) {
    for v in values {
        *v = (*v + shift).clamp(0.0, 1.0);
    }
}

/// Training augmentation: mirrors a `side` x `side` row-major image left to right. Pair it with
/// [`mirror_label`].
///
/// # Panics
/// When `values.len() != side * side`.
pub fn mirror_horizontal(values: &mut [f32], side: usize) {
    assert_eq!(values.len(), side * side, "values must be side * side");
    if side == 0 {
        return;
    }
    for row in values.chunks_exact_mut(side) {
        row.reverse();
    }
}

/// The class of a horizontally mirrored image, in the paper's order (0 L:S, 1 L:M, 2 L:XL,
/// 3 C:S, 4 C:M, 5 C:XL, 6 R:S, 7 R:M, 8 R:XL, 9 N): L and R swap, the size stays, C and N stay.
/// `None` for a class index of 10 or more.
pub fn mirror_label(class: usize) -> Option<usize> {
    match class {
        0..=2 => Some(class + 6),
        6..=8 => Some(class - 6),
        c if c < CNN_OUTPUTS => {
            debug_assert!(c == CNN_OUTPUT_NONE || (3..=5).contains(&c));
            Some(c)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame(width: u16, height: u16, f: impl Fn(usize, usize) -> u16) -> Box<ApsFrame> {
        let mut pixels = vec![0u16; APS_MAX_PIXELS];
        for y in 0..usize::from(height) {
            for x in 0..usize::from(width) {
                pixels[y * usize::from(width) + x] = f(x, y);
            }
        }
        Box::new(ApsFrame {
            stamp: Default::default(),
            frame_start_t_us: 0,
            frame_end_t_us: 0,
            exposure_start_t_us: 0,
            exposure_end_t_us: 0,
            width,
            height,
            reserved: 0,
            pixels: pixels.try_into().expect("APS_MAX_PIXELS"),
        })
    }

    #[test]
    fn column_and_row_indices_for_240x180_to_36() {
        let cols: Vec<usize> = (0..6).map(|i| sample_index(i, 240, 36)).collect();
        assert_eq!(cols, [0, 6, 13, 20, 26, 33]);
        assert_eq!(sample_index(15, 240, 36), 100);
        assert_eq!(sample_index(35, 240, 36), 233);
        let rows: Vec<usize> = (0..36).map(|j| sample_index(j, 180, 36)).collect();
        assert_eq!(rows, (0..36).map(|j| 5 * j).collect::<Vec<_>>());
    }

    #[test]
    fn subsampling_picks_those_pixels_upright() {
        // Encode the position: value = x + 240 * (y / 5).
        let f = frame(240, 180, |x, y| (x + 240 * (y / 5)) as u16);
        let mut out = vec![f32::NAN; 36 * 36];
        subsample_normalized(&f, 36, &mut out).unwrap();
        let max = (233 + 240 * 35) as f32; // the sample at (233, 175); min is 0 at (0, 0)
        let at = |col: usize, row_from_top: usize| out[row_from_top * 36 + col] * max;
        // Bottom-left sample (0, 0) is the last row.
        assert_eq!(at(0, 35), 0.0);
        // Sample column 3 = sensor x 20, row from the bottom 0 -> y 0.
        assert!((at(3, 35) - 20.0).abs() < 1e-2);
        // Top row = sample row 35 from the bottom = sensor y 175 -> 240 * 35 + x.
        assert!((at(5, 0) - (33.0 + 240.0 * 35.0)).abs() < 1e-1);
        assert!((at(35, 0) - (233.0 + 240.0 * 35.0)).abs() < 1e-1);
    }

    #[test]
    fn min_max_normalises_to_unit_range() {
        let f = frame(4, 2, |x, y| [[10, 20, 30, 50], [10, 10, 10, 110]][y][x]);
        let mut out = [0.0; 4];
        // 4 -> 2 columns: x 0 and 2; 2 -> 2 rows: y 0 and 1.
        subsample_normalized(&f, 2, &mut out).unwrap();
        // Upright: top row is y 1 -> [10, 10]; bottom row y 0 -> [10, 30]; min 10, max 30.
        assert_eq!(out, [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn a_constant_frame_gives_zeros() {
        let f = frame(240, 180, |_, _| 77);
        let mut out = vec![f32::NAN; 36 * 36];
        subsample_normalized(&f, 36, &mut out).unwrap();
        assert!(out.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn bad_frames_are_errors() {
        let mut out = vec![0.0; 36 * 36];
        let mut f = frame(240, 180, |_, _| 0);
        f.width = 0;
        assert_eq!(
            subsample_normalized(&f, 36, &mut out),
            Err(ApsError::Empty {
                width: 0,
                height: 180
            })
        );
        f.width = 347;
        f.height = 260;
        assert_eq!(
            subsample_normalized(&f, 36, &mut out),
            Err(ApsError::TooLarge {
                width: 347,
                height: 260,
                max_pixels: APS_MAX_PIXELS
            })
        );
        f.width = 346;
        assert_eq!(subsample_normalized(&f, 36, &mut out), Ok(()));
        assert_eq!(
            subsample_normalized(&f, 35, &mut out),
            Err(ApsError::OutputSize {
                side: 35,
                len: 1296
            })
        );
    }

    #[test]
    fn exposure_shift_clips() {
        let mut v = [0.0, 0.25, 0.9, 1.0];
        exposure_shift(&mut v, 0.2);
        assert_eq!(v, [0.2, 0.45, 1.0, 1.0]);
        exposure_shift(&mut v, -0.5);
        assert_eq!(v, [0.0, 0.0, 0.5, 0.5]);
    }

    #[test]
    fn mirror_reverses_each_row() {
        let mut v: Vec<f32> = (0..9).map(|i| i as f32).collect();
        mirror_horizontal(&mut v, 3);
        assert_eq!(v, [2.0, 1.0, 0.0, 5.0, 4.0, 3.0, 8.0, 7.0, 6.0]);
        mirror_horizontal(&mut v, 3);
        assert_eq!(v, (0..9).map(|i| i as f32).collect::<Vec<_>>());
    }

    #[test]
    fn mirror_label_swaps_left_and_right() {
        let mirrored: Vec<usize> = (0..10).map(|c| mirror_label(c).unwrap()).collect();
        assert_eq!(mirrored, [6, 7, 8, 3, 4, 5, 0, 1, 2, 9]);
        assert_eq!(mirror_label(10), None);
        for c in 0..10 {
            assert_eq!(
                predator_messages::CNN_OUTPUT_NAMES[mirror_label(c).unwrap()]
                    .split(':')
                    .nth(1),
                predator_messages::CNN_OUTPUT_NAMES[c].split(':').nth(1),
                "size kept"
            );
        }
    }

    proptest! {
        #[test]
        fn aps_values_stay_in_unit_range_with_both_extremes(
            seed in any::<u64>(),
            w in 1u16..346,
            h in 1u16..260,
            side_index in 0usize..3,
        ) {
            let side = crate::params::ALLOWED_SIDES[side_index];
            let f = frame(w, h, |x, y| {
                ((seed ^ (x as u64 * 0x9E37_79B9) ^ (y as u64 * 0x85EB_CA6B)) % 1024) as u16
            });
            let mut out = vec![f32::NAN; usize::from(side).pow(2)];
            subsample_normalized(&f, side, &mut out).unwrap();
            prop_assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
            let max = out.iter().cloned().fold(0.0f32, f32::max);
            let all_zero = out.iter().all(|v| *v == 0.0);
            prop_assert!(all_zero || max == 1.0);
            prop_assert!(out.contains(&0.0));
        }
    }
}
