//! The digital decision: which of the ten classes, raw (the argmax) and smoothed by jAER's
//! leaky states.

use predator_messages::{
    CNN_OUTPUTS, CNN_OUTPUT_NONE, SIDE_CENTER, SIDE_LEFT, SIDE_NONE, SIDE_RIGHT, SIZE_MEDIUM,
    SIZE_NONE, SIZE_SMALL, SIZE_XL,
};

/// Where the prey is in the field of view, or that there is none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Left third.
    Left,
    /// Centre third.
    Center,
    /// Right third.
    Right,
    /// No prey visible.
    None,
}

impl Side {
    /// In state order (L, C, R, N), as the leaky filter indexes them.
    pub const ALL: [Side; 4] = [Side::Left, Side::Center, Side::Right, Side::None];

    /// Position in [`Side::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The `SIDE_*` constant of the messages.
    pub fn code(self) -> u8 {
        match self {
            Side::Left => SIDE_LEFT,
            Side::Center => SIDE_CENTER,
            Side::Right => SIDE_RIGHT,
            Side::None => SIDE_NONE,
        }
    }
}

/// How big the prey looks (small is far).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Size {
    /// Small: far.
    Small,
    /// Medium.
    Medium,
    /// Extra large: close.
    Xl,
}

impl Size {
    /// In state order (S, M, XL).
    pub const ALL: [Size; 3] = [Size::Small, Size::Medium, Size::Xl];

    /// Position in [`Size::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The `SIZE_*` constant of the messages.
    pub fn code(self) -> u8 {
        match self {
            Size::Small => SIZE_SMALL,
            Size::Medium => SIZE_MEDIUM,
            Size::Xl => SIZE_XL,
        }
    }
}

/// One of the ten classes: a side with a size, or "no prey" (which has no size).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    side: Side,
    size: Option<Size>,
}

impl Decision {
    /// "No prey" (class N).
    pub const NONE: Decision = Decision {
        side: Side::None,
        size: None,
    };

    /// A prey at `side` of `size`; `Side::None` gives [`Decision::NONE`] whatever the size.
    pub fn new(side: Side, size: Size) -> Self {
        match side {
            Side::None => Self::NONE,
            _ => Self {
                side,
                size: Some(size),
            },
        }
    }

    /// The class at CNN output index `class` (`3 * side + size`, 9 for N); `None` above 9.
    pub fn from_class(class: usize) -> Option<Self> {
        match class {
            CNN_OUTPUT_NONE => Some(Self::NONE),
            0..CNN_OUTPUT_NONE => Some(Self::new(Side::ALL[class / 3], Size::ALL[class % 3])),
            _ => None,
        }
    }

    /// The CNN output index of this class (`3 * side + size`, 9 for N).
    pub fn class(self) -> usize {
        match self.size {
            Some(size) => 3 * self.side.index() + size.index(),
            None => CNN_OUTPUT_NONE,
        }
    }

    /// The side.
    pub fn side(self) -> Side {
        self.side
    }

    /// The size; `None` exactly for "no prey".
    pub fn size(self) -> Option<Size> {
        self.size
    }

    /// True for "no prey".
    pub fn is_none(self) -> bool {
        self.side == Side::None
    }

    /// The same side with another size (unchanged for "no prey").
    pub(crate) fn with_size(self, size: Option<Size>) -> Self {
        match (self.side, size) {
            (Side::None, _) | (_, None) => self,
            (side, Some(size)) => Self::new(side, size),
        }
    }

    /// The `SIDE_*` constant.
    pub fn side_code(self) -> u8 {
        self.side.code()
    }

    /// The `SIZE_*` constant (`SIZE_NONE` for "no prey").
    pub fn size_code(self) -> u8 {
        self.size.map_or(SIZE_NONE, Size::code)
    }
}

/// Index of the largest of `values`; ties go to the lowest index. Inputs are validated
/// probabilities, so there is no NaN.
pub fn argmax(values: &[f32; CNN_OUTPUTS]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate().skip(1) {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// The raw digital decision: the class of the largest output.
pub fn raw_decision(values: &[f32; CNN_OUTPUTS]) -> Decision {
    let class = argmax(values);
    Decision::from_class(class).unwrap_or(Decision::NONE)
}

/// Start value of every leaky state (jAER).
pub const LEAKY_START: f64 = 0.5;

/// jAER's leaky decision filter: one state per side (L, C, R, N) and per size (S, M, XL), each
/// in `0..=1`, starting at 0.5. Per raw decision the raw side's state gains `step`, capped at
/// one, and every other side state loses `step`, floored at zero; the size states do the same
/// only when the raw decision is not N (a "no prey" output says nothing about the size). The
/// filtered side and size are the largest states.
///
/// Ties (the reference is silent on them) keep the previous winner when it is among the tied,
/// else go to the lowest index: a tie is no evidence for a change. The size winner is kept
/// across "no prey" stretches, so the size resumes where it was.
#[derive(Debug, Clone)]
pub struct LeakyFilter {
    step: f64,
    sides: [f64; 4],
    sizes: [f64; 3],
    side_winner: Option<usize>,
    size_winner: Option<usize>,
}

/// The largest of `states`, with the tie rule of [`LeakyFilter`].
fn winner(states: &[f64], previous: Option<usize>) -> usize {
    let max = states.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    match previous {
        Some(p) if states[p] == max => p,
        _ => states.iter().position(|&s| s == max).unwrap_or(0),
    }
}

/// `target` up by `step`, the others down by `step`, all within `0..=1`.
fn leak(states: &mut [f64], target: usize, step: f64) {
    for (i, s) in states.iter_mut().enumerate() {
        *s = if i == target {
            (*s + step).min(1.0)
        } else {
            (*s - step).max(0.0)
        };
    }
}

impl LeakyFilter {
    /// A filter in its start state; `step` in `(0, 1]` (validated by the params).
    pub fn new(step: f64) -> Self {
        Self {
            step,
            sides: [LEAKY_START; 4],
            sizes: [LEAKY_START; 3],
            side_winner: None,
            size_winner: None,
        }
    }

    /// Back to the start state.
    pub fn reset(&mut self) {
        *self = Self::new(self.step);
    }

    /// One raw decision in, the filtered decision out.
    pub fn update(&mut self, raw: Decision) -> Decision {
        leak(&mut self.sides, raw.side().index(), self.step);
        if let Some(size) = raw.size() {
            leak(&mut self.sizes, size.index(), self.step);
        }
        let side = winner(&self.sides, self.side_winner);
        let size = winner(&self.sizes, self.size_winner);
        self.side_winner = Some(side);
        self.size_winner = Some(size);
        Decision::new(Side::ALL[side], Size::ALL[size])
    }

    /// The side states, L, C, R, N.
    pub fn side_states(&self) -> [f64; 4] {
        self.sides
    }

    /// The size states, S, M, XL.
    pub fn size_states(&self) -> [f64; 3] {
        self.sizes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(c: usize) -> Decision {
        Decision::from_class(c).expect("class 0..=9")
    }

    #[test]
    fn classes_map_to_side_and_size_and_back() {
        for c in 0..CNN_OUTPUTS {
            let d = class(c);
            assert_eq!(d.class(), c);
            if c == 9 {
                assert_eq!((d.side_code(), d.size_code()), (SIDE_NONE, SIZE_NONE));
                assert!(d.is_none());
            } else {
                assert_eq!(usize::from(d.side_code()), c / 3);
                assert_eq!(usize::from(d.size_code()), c % 3);
            }
        }
        assert_eq!(Decision::from_class(10), None);
        assert_eq!(class(4).side(), Side::Center);
        assert_eq!(class(4).size(), Some(Size::Medium));
        assert_eq!(Decision::new(Side::None, Size::Xl), Decision::NONE);
    }

    #[test]
    fn argmax_takes_the_largest_and_the_lowest_index_on_ties() {
        let mut o = [0.05; CNN_OUTPUTS];
        o[7] = 0.5;
        assert_eq!(argmax(&o), 7);
        o[2] = 0.5;
        assert_eq!(argmax(&o), 2);
        assert_eq!(argmax(&[0.1; CNN_OUTPUTS]), 0);
        o[9] = 0.9;
        assert_eq!(raw_decision(&o), Decision::NONE);
    }

    #[test]
    fn step_1_is_no_filtering() {
        let mut f = LeakyFilter::new(1.0);
        for c in [0, 8, 9, 4, 9, 9, 2, 6, 3, 5] {
            assert_eq!(f.update(class(c)), class(c), "class {c}");
        }
        // After R:S... C:XL (class 5): sides one-hot at C, sizes one-hot at XL.
        assert_eq!(f.side_states(), [0.0, 1.0, 0.0, 0.0]);
        assert_eq!(f.size_states(), [0.0, 0.0, 1.0]);
    }

    #[test]
    fn step_half_follows_the_hand_computed_sequence() {
        // States written LCRN / SMXL; start 0.5 everywhere.
        let mut f = LeakyFilter::new(0.5);
        // 1. raw L:S -> LCRN 1,0,0,0; SMXL 1,0,0 -> L:S.
        assert_eq!(f.update(class(0)), class(0));
        assert_eq!(f.side_states(), [1.0, 0.0, 0.0, 0.0]);
        // 2. raw C:M -> LCRN .5,.5,0,0 (tie L/C: keep L); SMXL .5,.5,0 (tie: keep S) -> L:S.
        assert_eq!(f.update(class(4)), class(0));
        assert_eq!(f.side_states(), [0.5, 0.5, 0.0, 0.0]);
        assert_eq!(f.size_states(), [0.5, 0.5, 0.0]);
        // 3. raw C:M -> LCRN 0,1,0,0; SMXL 0,1,0 -> C:M.
        assert_eq!(f.update(class(4)), class(4));
        // 4. raw N -> LCRN 0,.5,0,.5 (tie C/N: keep C); sizes untouched -> C:M.
        assert_eq!(f.update(class(9)), class(4));
        assert_eq!(f.size_states(), [0.0, 1.0, 0.0]);
        // 5. raw R:XL -> LCRN 0,0,.5,0 -> R; SMXL 0,.5,.5 (tie M/XL: keep M) -> R:M.
        assert_eq!(f.update(class(8)), class(7));
        // 6. raw N -> LCRN 0,0,0,.5 -> N.
        assert_eq!(f.update(class(9)), Decision::NONE);
        // 7. raw N -> LCRN 0,0,0,1; sizes hold at 0,.5,.5 -> N.
        assert_eq!(f.update(class(9)), Decision::NONE);
        // 8. raw L:XL -> LCRN .5,0,0,.5 (tie L/N: keep N) -> N; SMXL 0,0,1.
        assert_eq!(f.update(class(2)), Decision::NONE);
        // 9. raw L:XL -> LCRN 1,0,0,0 -> L; SMXL 0,0,1 -> L:XL.
        assert_eq!(f.update(class(2)), class(2));
    }

    #[test]
    fn a_tie_without_the_previous_winner_goes_to_the_lowest_index() {
        // Step 0.25. 1. raw R:S: LCRN .25,.25,.75,.25 -> R. 2. raw C:S: 0,.5,.5,0 -> tie C/R,
        // R was the winner -> R. 3. raw L:S: .25,.25,.25,0 -> tie L/C/R, keep R. 4. raw N:
        // 0,0,0,.25 -> N. 5. raw C:S: 0,.25,0,0 -> C.
        let mut f = LeakyFilter::new(0.25);
        assert_eq!(f.update(class(6)).side(), Side::Right);
        assert_eq!(f.update(class(3)).side(), Side::Right);
        assert_eq!(f.update(class(0)).side(), Side::Right);
        assert_eq!(f.update(class(9)).side(), Side::None);
        assert_eq!(f.update(class(3)).side(), Side::Center);
        // The lowest-index rule alone: states L = C tied, previous winner N not among them.
        assert_eq!(winner(&[0.5, 0.5, 0.0, 0.25], Some(3)), 0);
        assert_eq!(winner(&[0.5, 0.5, 0.0, 0.25], None), 0);
        assert_eq!(winner(&[0.5, 0.5, 0.0, 0.25], Some(1)), 1);
    }

    #[test]
    fn reset_returns_to_the_start_state() {
        let mut f = LeakyFilter::new(0.25);
        f.update(class(5));
        f.reset();
        assert_eq!(f.side_states(), [0.5; 4]);
        assert_eq!(f.size_states(), [0.5; 3]);
        // From the start state one N gives N.
        assert_eq!(f.update(class(9)), Decision::NONE);
    }
}
