//! The one error of the controller's decision logic: a parameter out of its range.
//!
//! [`FieldParams::validate`](crate::field::FieldParams::validate),
//! [`FsmParams::validate`](crate::fsm::FsmParams::validate),
//! [`SafetyParams::validate`](crate::fsm::SafetyParams::validate) and
//! [`Controller::new`](crate::fsm::Controller::new) all report a [`ParamsError`].

use std::fmt;

/// The allowed interval of a numeric parameter, `(min, max]` or `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// Upper end (always allowed).
    pub max: f64,
}

impl Bounds {
    /// `(0, max]`: a positive number up to `max`.
    pub const fn positive(max: f64) -> Self {
        Self {
            min: 0.0,
            min_inclusive: false,
            max,
        }
    }

    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        Self {
            min,
            min_inclusive: true,
            max,
        }
    }

    /// Whether `value` lies in the interval; false for NaN.
    pub fn contains(&self, value: f64) -> bool {
        let above_min = if self.min_inclusive {
            value >= self.min
        } else {
            value > self.min
        };
        above_min && value <= self.max
    }
}

impl fmt::Display for Bounds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_inclusive { '[' } else { '(' };
        write!(f, "{open}{}, {}]", self.min, self.max)
    }
}

/// How a parameter must compare with another one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// Strictly greater.
    Above,
    /// Greater or equal.
    AtLeast,
    /// Smaller or equal.
    AtMost,
}

impl fmt::Display for Relation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Above => "greater than",
            Self::AtLeast => "at least",
            Self::AtMost => "at most",
        })
    }
}

/// A controller parameter out of its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// A parameter that is not a number in its own interval (NaN and infinities never are).
    #[error("{parameter} = {value} is not a number in {bounds}")]
    OutOfRange {
        /// The parameter, spelled as in a configuration file.
        parameter: &'static str,
        /// The value given, in the parameter's unit.
        value: f64,
        /// The allowed interval, in the parameter's unit.
        bounds: Bounds,
    },
    /// A parameter that must compare in a given way with another one and does not.
    #[error("{parameter} = {value} must be {relation} {other} = {other_value}")]
    Order {
        /// The parameter at fault, spelled as in a configuration file.
        parameter: &'static str,
        /// Its value.
        value: f64,
        /// How it must compare with `other`.
        relation: Relation,
        /// The parameter it is compared with.
        other: &'static str,
        /// That parameter's value.
        other_value: f64,
    },
}

impl ParamsError {
    /// The name of the parameter at fault, as it is spelled in a configuration file
    /// (`"safety_radius_m"`).
    pub fn parameter(&self) -> &'static str {
        match self {
            Self::OutOfRange { parameter, .. } | Self::Order { parameter, .. } => parameter,
        }
    }
}

/// `Ok` when `value` lies in `bounds`, else [`ParamsError::OutOfRange`] naming `parameter`.
pub(crate) fn check(
    parameter: &'static str,
    value: f64,
    bounds: Bounds,
) -> Result<(), ParamsError> {
    if bounds.contains(value) {
        Ok(())
    } else {
        Err(ParamsError::OutOfRange {
            parameter,
            value,
            bounds,
        })
    }
}

/// `Ok` when `value` compares with `other_value` as `relation` says, else
/// [`ParamsError::Order`]. Both values must already be checked finite.
pub(crate) fn check_order(
    parameter: &'static str,
    value: f64,
    relation: Relation,
    other: &'static str,
    other_value: f64,
) -> Result<(), ParamsError> {
    let holds = match relation {
        Relation::Above => value > other_value,
        Relation::AtLeast => value >= other_value,
        Relation::AtMost => value <= other_value,
    };
    if holds {
        Ok(())
    } else {
        Err(ParamsError::Order {
            parameter,
            value,
            relation,
            other,
            other_value,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_reject_nan_and_respect_the_open_end() {
        let b = Bounds::positive(2.0);
        assert!(!b.contains(0.0));
        assert!(b.contains(1e-9));
        assert!(b.contains(2.0));
        assert!(!b.contains(2.000_001));
        assert!(!b.contains(f64::NAN));
        assert!(!b.contains(f64::INFINITY));
        let c = Bounds::closed(0.0, 1.0);
        assert!(c.contains(0.0));
        assert!(!c.contains(-1e-12));
        assert_eq!(b.to_string(), "(0, 2]");
        assert_eq!(c.to_string(), "[0, 1]");
    }

    #[test]
    fn errors_name_their_parameter_and_print_both_sides() {
        let e = check("safety_radius_m", -1.0, Bounds::positive(100.0)).expect_err("negative");
        assert_eq!(e.parameter(), "safety_radius_m");
        assert_eq!(
            e.to_string(),
            "safety_radius_m = -1 is not a number in (0, 100]"
        );
        let e = check_order(
            "soft_radius_m",
            0.5,
            Relation::Above,
            "safety_radius_m",
            0.7,
        )
        .expect_err("below");
        assert_eq!(e.parameter(), "soft_radius_m");
        assert_eq!(
            e.to_string(),
            "soft_radius_m = 0.5 must be greater than safety_radius_m = 0.7"
        );
        assert!(check_order("a", 1.0, Relation::AtLeast, "b", 1.0).is_ok());
        assert!(check_order("a", 1.0, Relation::Above, "b", 1.0).is_err());
        assert!(check_order("a", 1.5, Relation::AtMost, "b", 1.0).is_err());
    }
}
