//! The logical constraints of PRED18 on the final decision: changes a prey cannot make in one
//! step between two CNN outputs are refused.
//!
//! Each rule compares the candidate (the leaky filter's decision) with the previous *final*
//! decision, and each can be switched off:
//! 1. **centre <-> none** (`constrain_center_none`): the prey leaves and enters the field of view
//!    through a side, so C -> N and N -> C are refused.
//! 2. **left <-> right** (`constrain_left_right`): the prey crosses the centre, so L -> R and
//!    R -> L are refused.
//! 3. **resume side** (`constrain_resume_side`): after N, of L and R only the side of the final
//!    decision just before N may come back (the prey comes back where it left). When the side
//!    before N was C (possible only with rule 1 off) or there was none (N since the start), either
//!    may come back.
//! 4. **small <-> extra large** (`constrain_small_xl`, the paper's addition to jAER): the apparent
//!    size grows and shrinks through medium, so S -> XL and XL -> S are refused.
//!
//! A refusal by rules 1 to 3 keeps the whole previous final decision; a refusal by rule 4 keeps
//! the previous size and takes the new side. With no previous decision (the start, or after a
//! reset) anything is accepted.
//!
//! The rules are there to ride out a glitch of the CNN, not to deny what it keeps saying: with a
//! timeout ([`Constraints::with_timeout`]), candidates refused for that long in a row (sensor
//! time) are accepted. Without one (the original's behaviour), a prey that really left through
//! the centre (a fast turn, an occlusion, a prey driven away after a catch) would stay "centre"
//! as long as the CNN says "none".
//!
//! With rules 1 and 3 on, a prey that appears in the centre while the final decision is N stays
//! N until it is seen left or right (and, after having left by one side, until it is seen on that
//! side): that is the original's behaviour, and the reason each rule can be switched off.

use crate::decision::{Decision, Side, Size};

/// Which of the rules are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rules {
    /// Rule 1: refuse C <-> N.
    pub center_none: bool,
    /// Rule 2: refuse L <-> R.
    pub left_right: bool,
    /// Rule 3: after N, only the side before N among L and R.
    pub resume_side: bool,
    /// Rule 4: refuse S <-> XL (size only).
    pub small_xl: bool,
}

impl Rules {
    /// Every rule on (the default).
    pub const ALL: Rules = Rules {
        center_none: true,
        left_right: true,
        resume_side: true,
        small_xl: true,
    };

    /// Every rule off: the final decision is the candidate.
    pub const NONE: Rules = Rules {
        center_none: false,
        left_right: false,
        resume_side: false,
        small_xl: false,
    };
}

/// The constraint checker and the history it needs.
#[derive(Debug, Clone)]
pub struct Constraints {
    rules: Rules,
    previous: Option<Decision>,
    /// The side of the final decision just before the current stretch of N (`None` when the
    /// stretch began at the start).
    side_before_none: Option<Side>,
    /// Candidates refused this long in a row are accepted, in µs of sensor time.
    timeout_us: Option<i64>,
    /// Sensor time of the first refusal of the current run of refusals.
    refused_since_us: Option<i64>,
}

fn is_pair(a: Side, b: Side, x: Side, y: Side) -> bool {
    (a == x && b == y) || (a == y && b == x)
}

impl Constraints {
    /// A checker with no history.
    pub fn new(rules: Rules) -> Self {
        Self::with_timeout(rules, None)
    }

    /// A checker with no history that accepts candidates refused for `timeout_us` of sensor
    /// time in a row (`None`: never).
    pub fn with_timeout(rules: Rules, timeout_us: Option<i64>) -> Self {
        Self {
            rules,
            previous: None,
            side_before_none: None,
            timeout_us,
            refused_since_us: None,
        }
    }

    /// Forgets the history: the next candidate is accepted whatever it is.
    pub fn reset(&mut self) {
        *self = Self::with_timeout(self.rules, self.timeout_us);
    }

    /// [`Self::apply`] for a candidate at sensor time `t_us`: one refused after a run of
    /// refusals as long as the timeout is accepted.
    pub fn apply_at(&mut self, candidate: Decision, t_us: i64) -> Decision {
        let refused = self
            .previous
            .is_some_and(|p| self.refuses_side(p, candidate) || self.refuses_size(p, candidate));
        if !refused {
            self.refused_since_us = None;
            return self.apply(candidate);
        }
        let since = *self.refused_since_us.get_or_insert(t_us);
        if self.timeout_us.is_some_and(|limit| t_us - since >= limit) {
            self.refused_since_us = None;
            return self.record(candidate);
        }
        self.apply(candidate)
    }

    /// The previous final decision, if any.
    pub fn previous(&self) -> Option<Decision> {
        self.previous
    }

    /// True when rules 1 to 3 refuse the side change from `previous` to `candidate`.
    fn refuses_side(&self, previous: Decision, candidate: Decision) -> bool {
        let (from, to) = (previous.side(), candidate.side());
        if self.rules.center_none && is_pair(from, to, Side::Center, Side::None) {
            return true;
        }
        if self.rules.left_right && is_pair(from, to, Side::Left, Side::Right) {
            return true;
        }
        if self.rules.resume_side && from == Side::None && matches!(to, Side::Left | Side::Right) {
            if let Some(before @ (Side::Left | Side::Right)) = self.side_before_none {
                return to != before;
            }
        }
        false
    }

    /// True when rule 4 refuses the size change.
    fn refuses_size(&self, previous: Decision, candidate: Decision) -> bool {
        self.rules.small_xl
            && matches!(
                (previous.size(), candidate.size()),
                (Some(Size::Small), Some(Size::Xl)) | (Some(Size::Xl), Some(Size::Small))
            )
    }

    /// The final decision for `candidate`, which becomes the previous one.
    pub fn apply(&mut self, candidate: Decision) -> Decision {
        let decision = match self.previous {
            None => candidate,
            Some(previous) if self.refuses_side(previous, candidate) => previous,
            Some(previous) if self.refuses_size(previous, candidate) => {
                candidate.with_size(previous.size())
            }
            Some(_) => candidate,
        };
        self.record(decision)
    }

    /// Makes `decision` the previous final decision, noting where the prey was when it enters N.
    fn record(&mut self, decision: Decision) -> Decision {
        if decision.is_none() {
            match self.previous {
                // Entering N: remember where the prey was.
                Some(previous) if !previous.is_none() => {
                    self.side_before_none = Some(previous.side())
                }
                // N from the start: no side to resume.
                None => self.side_before_none = None,
                // Staying in N.
                Some(_) => {}
            }
        }
        self.previous = Some(decision);
        decision
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn class(c: usize) -> Decision {
        Decision::from_class(c).expect("class 0..=9")
    }

    /// Final classes for candidate classes.
    fn run(rules: Rules, candidates: &[usize]) -> Vec<usize> {
        let mut c = Constraints::new(rules);
        candidates
            .iter()
            .map(|&k| c.apply(class(k)).class())
            .collect()
    }

    // Classes: 0 L:S 1 L:M 2 L:XL 3 C:S 4 C:M 5 C:XL 6 R:S 7 R:M 8 R:XL 9 N.

    #[test]
    fn a_candidate_refused_for_the_timeout_in_a_row_is_accepted() {
        let mut c = Constraints::with_timeout(Rules::ALL, Some(1000));
        assert_eq!(c.apply_at(class(5), 0).class(), 5);
        // C:XL -> N is refused until N has been said for 1000 µs in a row.
        assert_eq!(c.apply_at(class(9), 100).class(), 5);
        assert_eq!(c.apply_at(class(9), 900).class(), 5);
        // An accepted candidate ends the run: the clock starts again.
        assert_eq!(c.apply_at(class(4), 1000).class(), 4);
        assert_eq!(c.apply_at(class(9), 1100).class(), 4);
        assert_eq!(c.apply_at(class(9), 2099).class(), 4);
        assert_eq!(c.apply_at(class(9), 2100).class(), 9);
        // Back from N the side rules hold again: the prey left from the centre, so either side.
        assert_eq!(c.apply_at(class(0), 2200).class(), 0);
        // Without a timeout, the original's behaviour: refused for ever.
        let mut c = Constraints::new(Rules::ALL);
        assert_eq!(c.apply_at(class(5), 0).class(), 5);
        assert_eq!(c.apply_at(class(9), 1_000_000_000).class(), 5);
    }

    #[test]
    fn anything_is_accepted_first_and_with_every_rule_off() {
        assert_eq!(run(Rules::ALL, &[9]), [9]);
        assert_eq!(run(Rules::ALL, &[3]), [3]);
        let jumps = [3, 9, 3, 0, 8, 0, 9, 6, 2];
        assert_eq!(run(Rules::NONE, &jumps), jumps);
    }

    #[test]
    fn center_none_refuses_both_ways_and_only_when_on() {
        let on = Rules {
            center_none: true,
            ..Rules::NONE
        };
        // C:M -> N refused (keeps C:M); N via L -> C refused (keeps N).
        assert_eq!(run(on, &[4, 9, 1, 9, 3]), [4, 4, 1, 9, 9]);
        assert_eq!(run(Rules::NONE, &[4, 9, 1, 9, 3]), [4, 9, 1, 9, 3]);
    }

    #[test]
    fn left_right_refuses_both_ways_and_only_when_on() {
        let on = Rules {
            left_right: true,
            ..Rules::NONE
        };
        // L:S -> R:S refused; via C:S to R:S accepted; R:S -> L:M refused.
        assert_eq!(run(on, &[0, 6, 3, 6, 1]), [0, 0, 3, 6, 6]);
        assert_eq!(run(Rules::NONE, &[0, 6, 3, 6, 1]), [0, 6, 3, 6, 1]);
    }

    #[test]
    fn after_none_only_the_side_before_it_resumes() {
        let on = Rules {
            resume_side: true,
            ..Rules::NONE
        };
        // Left L:S, then N, then R:S refused (stays N), C:S accepted (rule 3 does not cover C),
        // later N again from C: any side resumes, R:M accepted.
        assert_eq!(run(on, &[0, 9, 6, 1, 9, 3, 9, 7]), [0, 9, 9, 1, 9, 3, 9, 7]);
        // N from the start: either side may come.
        assert_eq!(run(on, &[9, 8]), [9, 8]);
        // Left before N: L resumes; the memory is of the latest exit (R), so L is then refused.
        assert_eq!(run(on, &[0, 9, 0, 3, 6, 9, 0, 6]), [0, 9, 0, 3, 6, 9, 9, 6]);
        assert_eq!(run(Rules::NONE, &[0, 9, 6]), [0, 9, 6]);
    }

    #[test]
    fn small_xl_keeps_the_size_and_takes_the_side() {
        let on = Rules {
            small_xl: true,
            ..Rules::NONE
        };
        // L:S -> C:XL: side C taken, size S kept -> C:S. C:S -> C:M ok, C:M -> R:XL ok,
        // R:XL -> R:S refused -> R:XL; N has no size; N -> L:S after it is free.
        assert_eq!(run(on, &[0, 5, 4, 8, 6, 9, 2]), [0, 3, 4, 8, 8, 9, 2]);
        assert_eq!(run(Rules::NONE, &[0, 5]), [0, 5]);
    }

    #[test]
    fn a_refused_side_keeps_the_whole_decision_even_with_a_size_change() {
        // L:S -> R:XL, both L<->R and S<->XL: the whole L:S stays.
        assert_eq!(run(Rules::ALL, &[0, 8]), [0, 0]);
        // L:M -> R:S: L<->R refused, L:M stays (not L:S).
        assert_eq!(run(Rules::ALL, &[1, 6]), [1, 1]);
    }

    #[test]
    fn all_rules_together_follow_the_hand_computed_sequence() {
        // R:S, R:XL (size refused: R:S), R:M, N, C:M (C<->N refused: N), L:M (not the side
        // before N: refused, N), R:XL (side R ok; previous size is none: R:XL), C:XL, N (refused:
        // C:XL), C:S (size refused: C:XL), L:S (size refused: L:XL).
        assert_eq!(
            run(Rules::ALL, &[6, 8, 7, 9, 4, 1, 8, 5, 9, 3, 0]),
            [6, 6, 7, 9, 9, 9, 8, 5, 5, 5, 2]
        );
    }

    #[test]
    fn reset_forgets_the_history() {
        let mut c = Constraints::new(Rules::ALL);
        c.apply(class(3));
        assert_eq!(c.apply(class(9)), class(3));
        c.reset();
        assert_eq!(c.previous(), None);
        assert_eq!(c.apply(class(9)), Decision::NONE);
        // N from the start after reset: any side.
        assert_eq!(c.apply(class(6)), class(6));
    }
}
