//! The CNN's target class of a labelled moment, from a TargetLabeler label or the simulator.
//!
//! PRED18 trains on 10 classes: L/C/R x S/M/XL, plus N (no prey). The mapping from a label box
//! to a class is [inferred] (the paper does not give it exactly): the side is the third of the
//! field of view that holds the box centre; the size class comes from thresholds at the mean
//! minus and plus one standard deviation of the labelled box widths of the recording.

use predator_messages::CNN_OUTPUT_NONE;

/// Size-class thresholds in pixels of box width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeThresholds {
    /// Below this a box is S.
    pub small_below: f64,
    /// Above this a box is XL.
    pub xl_above: f64,
}

impl SizeThresholds {
    /// Mean -+ one standard deviation of `widths` (None when there are none).
    pub fn from_widths(widths: impl IntoIterator<Item = f64>) -> Option<Self> {
        let w: Vec<f64> = widths
            .into_iter()
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        if w.is_empty() {
            return None;
        }
        let n = w.len() as f64;
        let mean = w.iter().sum::<f64>() / n;
        let sd = (w.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        Some(Self {
            small_below: mean - sd,
            xl_above: mean + sd,
        })
    }
}

/// The side class (0 L, 1 C, 2 R) of a target centred at column `x` on a sensor `sensor_width`
/// wide: the third of the width that holds it.
pub fn side_of(x: f64, sensor_width: u16) -> usize {
    let third = f64::from(sensor_width) / 3.0;
    if x < third {
        0
    } else if x < 2.0 * third {
        1
    } else {
        2
    }
}

/// The size class (0 S, 1 M, 2 XL) of a prey `distance_m` from the camera: XL within
/// `xl_within_m`, S beyond `small_beyond_m`, else M.
pub fn size_of_distance(distance_m: f64, xl_within_m: f64, small_beyond_m: f64) -> usize {
    if distance_m <= xl_within_m {
        2
    } else if distance_m > small_beyond_m {
        0
    } else {
        1
    }
}

/// The class index (paper order: 0 L:S .. 8 R:XL, 9 N) of a box centred at `x` with width
/// `width` on a sensor `sensor_width` wide; `None` for no prey.
pub fn class_of(target: Option<(f64, f64)>, sensor_width: u16, sizes: SizeThresholds) -> usize {
    let Some((x, width)) = target else {
        return CNN_OUTPUT_NONE;
    };
    let side = side_of(x, sensor_width);
    let size = if width < sizes.small_below {
        0
    } else if width > sizes.xl_above {
        2
    } else {
        1
    };
    3 * side + size
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_are_mean_minus_and_plus_one_sd() {
        let t = SizeThresholds::from_widths([10.0, 20.0, 30.0]).unwrap();
        let sd = (200.0f64 / 3.0).sqrt();
        assert!((t.small_below - (20.0 - sd)).abs() < 1e-9);
        assert!((t.xl_above - (20.0 + sd)).abs() < 1e-9);
        assert!(SizeThresholds::from_widths([]).is_none());
    }

    #[test]
    fn classes_follow_the_papers_order() {
        let t = SizeThresholds {
            small_below: 15.0,
            xl_above: 25.0,
        };
        assert_eq!(class_of(None, 240, t), 9);
        assert_eq!(class_of(Some((10.0, 10.0)), 240, t), 0); // L:S
        assert_eq!(class_of(Some((120.0, 20.0)), 240, t), 4); // C:M
        assert_eq!(class_of(Some((200.0, 40.0)), 240, t), 8); // R:XL
        assert_eq!(
            class_of(Some((80.0, 20.0)), 240, t),
            4,
            "80 is the start of the centre third"
        );
    }
}
