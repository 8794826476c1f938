//! Stage parameters: the one contract every stage's `params` table follows, and the one kind of
//! error a parameter check gives.
//!
//! A stage's parameters are a serde struct that implements [`StageParams`]: the launcher
//! deserialises the config's `params` table into it, lets it resolve file paths against the
//! config's folder and validate itself, and hands it to the node process as JSON; the node
//! process reads it back with [`crate::StageNode::from_launcher`] and validates again. Every check
//! reports a [`ParamError`], which names the parameter as it is spelled in a config (dotted for a
//! nested table: `field.soft_radius_m`), the value, and what was allowed.
//!
//! ```
//! use predator_runtime::{Bounds, ParamError};
//! let e = ParamError::check("tick_ms", 0.0, Bounds::closed(1.0, 100.0)).unwrap_err();
//! assert_eq!(e.to_string(), "tick_ms = 0 is not a number in [1, 100]");
//! assert_eq!(e.nested("fsm").parameter(), "fsm.tick_ms");
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// The parameters of a stage: deserialised from the launch config, resolved, validated.
pub trait StageParams: DeserializeOwned + Serialize {
    /// Makes relative file paths absolute against `base` (the launch config's folder; `.` in the
    /// node process, where they are absolute already) and checks that the files are usable.
    /// Most stages name no files: the default does nothing.
    fn resolve(&mut self, base: &Path) -> Result<(), ParamError> {
        let _ = base;
        Ok(())
    }

    /// Checks every parameter; the first one at fault is reported.
    fn validate(&self) -> Result<(), ParamError>;

    /// Deserialises, resolves and validates in that order: what the launcher does with a
    /// config's table, and the node process with the launcher's JSON.
    fn checked<'de, D: serde::Deserializer<'de>>(
        de: D,
        base: &Path,
    ) -> Result<Self, CheckedParamsError<D::Error>>
    where
        Self: Sized,
    {
        let mut params = Self::deserialize(de).map_err(CheckedParamsError::Shape)?;
        params.resolve(base).map_err(CheckedParamsError::Value)?;
        params.validate().map_err(CheckedParamsError::Value)?;
        Ok(params)
    }
}

/// Why [`StageParams::checked`] refused a table.
#[derive(Debug, thiserror::Error)]
pub enum CheckedParamsError<E: std::error::Error + 'static> {
    /// Not the shape of the stage's parameters (an unknown key, a wrong type).
    #[error(transparent)]
    Shape(E),
    /// The right shape, but a value is refused.
    #[error(transparent)]
    Value(ParamError),
}

/// The allowed interval of a numeric parameter: `(min, max]` or `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// Upper end (always allowed); `f64::MAX` for "any finite number".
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

    /// `[min, any finite number]`.
    pub const fn at_least(min: f64) -> Self {
        Self::closed(min, f64::MAX)
    }

    /// Whether `value` lies in the interval; false for NaN and infinities.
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
        if self.max == f64::MAX {
            write!(f, "{open}{}, finite)", self.min)
        } else {
            write!(f, "{open}{}, {}]", self.min, self.max)
        }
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

impl Relation {
    fn holds(self, value: f64, other: f64) -> bool {
        match self {
            Self::Above => value > other,
            Self::AtLeast => value >= other,
            Self::AtMost => value <= other,
        }
    }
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

/// A parameter a stage refuses. Every variant names the parameter as spelled in a config, dotted
/// for a nested table, and its message starts with that name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// A number outside its interval (NaN and infinities are outside every interval).
    #[error("{parameter} = {value} is not a number in {bounds}")]
    OutOfRange {
        /// The parameter.
        parameter: String,
        /// The value given, in the parameter's unit.
        value: f64,
        /// The allowed interval, in the parameter's unit.
        bounds: Bounds,
    },
    /// A number that must compare in a given way with another parameter and does not.
    #[error("{parameter} = {value} must be {relation} {other} = {other_value}")]
    Order {
        /// The parameter at fault.
        parameter: String,
        /// Its value.
        value: f64,
        /// How it must compare with `other`.
        relation: Relation,
        /// The parameter it is compared with (dotted like `parameter`).
        other: String,
        /// That parameter's value.
        other_value: f64,
    },
    /// A value that is not one of a fixed set.
    #[error("{parameter} = {value} is not one of {}", allowed.join(", "))]
    NotOneOf {
        /// The parameter.
        parameter: String,
        /// The value given, as the config spells it.
        value: String,
        /// The allowed values.
        allowed: Vec<String>,
    },
    /// A value of the right type that cannot be used (a file that cannot be read, an address
    /// that does not parse), with the reason.
    #[error("{parameter} = {value}: {source}")]
    Unusable {
        /// The parameter.
        parameter: String,
        /// The value given.
        value: String,
        /// Why it cannot be used.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Equal when the same parameter is refused for the same reason (an [`ParamError::Unusable`]'s
/// reasons compare by their text). As with the numbers they hold, a NaN value is never equal.
impl PartialEq for ParamError {
    fn eq(&self, other: &Self) -> bool {
        use ParamError::*;
        match (self, other) {
            (
                OutOfRange {
                    parameter,
                    value,
                    bounds,
                },
                OutOfRange {
                    parameter: p,
                    value: v,
                    bounds: b,
                },
            ) => (parameter, value, bounds) == (p, v, b),
            (
                Order {
                    parameter,
                    value,
                    relation,
                    other,
                    other_value,
                },
                Order {
                    parameter: p,
                    value: v,
                    relation: r,
                    other: o,
                    other_value: ov,
                },
            ) => (parameter, value, relation, other, other_value) == (p, v, r, o, ov),
            (
                NotOneOf {
                    parameter,
                    value,
                    allowed,
                },
                NotOneOf {
                    parameter: p,
                    value: v,
                    allowed: a,
                },
            ) => (parameter, value, allowed) == (p, v, a),
            (
                Unusable {
                    parameter,
                    value,
                    source,
                },
                Unusable {
                    parameter: p,
                    value: v,
                    source: s,
                },
            ) => (parameter, value) == (p, v) && source.to_string() == s.to_string(),
            _ => false,
        }
    }
}

impl ParamError {
    /// `Ok` when `value` lies in `bounds`, else [`ParamError::OutOfRange`].
    pub fn check(parameter: &str, value: f64, bounds: Bounds) -> Result<(), Self> {
        if bounds.contains(value) {
            Ok(())
        } else {
            Err(Self::OutOfRange {
                parameter: parameter.to_string(),
                value,
                bounds,
            })
        }
    }

    /// `Ok` when `value` compares with `other_value` as `relation` says, else
    /// [`ParamError::Order`].
    pub fn check_order(
        parameter: &str,
        value: f64,
        relation: Relation,
        other: &str,
        other_value: f64,
    ) -> Result<(), Self> {
        if relation.holds(value, other_value) {
            Ok(())
        } else {
            Err(Self::Order {
                parameter: parameter.to_string(),
                value,
                relation,
                other: other.to_string(),
                other_value,
            })
        }
    }

    /// `Ok` when `value` is one of `allowed`, else [`ParamError::NotOneOf`].
    pub fn check_one_of<T: PartialEq + fmt::Display>(
        parameter: &str,
        value: T,
        allowed: &[T],
    ) -> Result<(), Self> {
        if allowed.contains(&value) {
            Ok(())
        } else {
            Err(Self::NotOneOf {
                parameter: parameter.to_string(),
                value: value.to_string(),
                allowed: allowed.iter().map(ToString::to_string).collect(),
            })
        }
    }

    /// [`ParamError::Unusable`] for `parameter` = `value`, because of `source`.
    pub fn unusable(
        parameter: &str,
        value: impl fmt::Display,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        Self::Unusable {
            parameter: parameter.to_string(),
            value: value.to_string(),
            source: source.into(),
        }
    }

    /// The parameter at fault, dotted for a nested table (`ros2.domain_id`).
    pub fn parameter(&self) -> &str {
        match self {
            Self::OutOfRange { parameter, .. }
            | Self::Order { parameter, .. }
            | Self::NotOneOf { parameter, .. }
            | Self::Unusable { parameter, .. } => parameter,
        }
    }

    /// The same error for the parameter inside the table `group` (`group.parameter`); an
    /// [`ParamError::Order`]'s other parameter is taken to be in the same table unless its name
    /// is dotted already.
    pub fn nested(mut self, group: &str) -> Self {
        let prefix = |name: &mut String| *name = format!("{group}.{name}");
        match &mut self {
            Self::Order {
                parameter, other, ..
            } => {
                prefix(parameter);
                if !other.contains('.') {
                    prefix(other);
                }
            }
            Self::OutOfRange { parameter, .. }
            | Self::NotOneOf { parameter, .. }
            | Self::Unusable { parameter, .. } => prefix(parameter),
        }
        self
    }
}

/// Why a path that must name a readable file cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileProblem {
    /// The path is empty.
    #[error("a file is required")]
    Empty,
    /// Nothing is there.
    #[error("no such file")]
    Missing,
    /// A directory is there, where a file is expected.
    #[error("is a directory, not a file")]
    Directory,
    /// Something else is there (a socket, a device).
    #[error("not a regular file")]
    NotRegular,
    /// It cannot be looked at (permissions, a broken link).
    #[error("cannot be read: {0}")]
    Unreadable(#[source] std::io::Error),
}

impl FileProblem {
    /// What is at `path`: `None` for a regular file (through links), else the problem.
    pub fn of(path: &Path) -> Option<Self> {
        if path.as_os_str().is_empty() {
            return Some(Self::Empty);
        }
        match std::fs::metadata(path) {
            Ok(m) if m.is_file() => None,
            Ok(m) if m.is_dir() => Some(Self::Directory),
            Ok(_) => Some(Self::NotRegular),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Some(Self::Missing),
            Err(e) => Some(Self::Unreadable(e)),
        }
    }
}

/// The file parameter `parameter` = `path`, resolved against `base` (the launch config's folder)
/// and made absolute, or [`ParamError::Unusable`] with a [`FileProblem`] when it is not a
/// regular file: every stage parameter that names a file goes through here, so a directory, a
/// missing file and an empty path are told apart alike everywhere.
pub fn resolve_file(parameter: &str, base: &Path, path: &Path) -> Result<PathBuf, ParamError> {
    if path.as_os_str().is_empty() {
        return Err(ParamError::unusable(parameter, "\"\"", FileProblem::Empty));
    }
    let joined = base.join(path);
    if let Some(problem) = FileProblem::of(&joined) {
        return Err(ParamError::unusable(parameter, joined.display(), problem));
    }
    Ok(std::fs::canonicalize(&joined).unwrap_or(joined))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_parameter_tells_a_directory_a_missing_file_and_an_empty_path_apart() {
        let dir = std::env::temp_dir().join(format!("predator-file-param-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("f.bin"), b"x").unwrap();
        let problem = |p: &str| match resolve_file("path", &dir, Path::new(p)).unwrap_err() {
            ParamError::Unusable {
                source, parameter, ..
            } => {
                assert_eq!(parameter, "path");
                source.to_string()
            }
            other => panic!("{other}"),
        };
        assert_eq!(problem("sub"), "is a directory, not a file");
        assert_eq!(problem("none.bin"), "no such file");
        assert_eq!(problem(""), "a file is required");
        let resolved = resolve_file("path", &dir, Path::new("f.bin")).unwrap();
        assert!(
            resolved.is_absolute() && resolved.ends_with("f.bin"),
            "{}",
            resolved.display()
        );
        let e = resolve_file("weights", &dir, Path::new("sub")).unwrap_err();
        assert!(e.to_string().starts_with("weights = "), "{e}");
        assert!(
            e.to_string().ends_with("sub: is a directory, not a file"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bounds_reject_nan_and_infinity_and_respect_the_open_end() {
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
        let a = Bounds::at_least(0.0);
        assert!(a.contains(1e300));
        assert!(!a.contains(f64::INFINITY));
        assert_eq!(a.to_string(), "[0, finite)");
    }

    #[test]
    fn each_error_names_its_parameter_first_and_shows_what_was_allowed() {
        let cases: [(ParamError, &str); 4] = [
            (
                ParamError::check("safety_radius_m", -1.0, Bounds::positive(100.0)).unwrap_err(),
                "safety_radius_m = -1 is not a number in (0, 100]",
            ),
            (
                ParamError::check_order(
                    "soft_radius_m",
                    0.5,
                    Relation::Above,
                    "safety_radius_m",
                    0.7,
                )
                .unwrap_err(),
                "soft_radius_m = 0.5 must be greater than safety_radius_m = 0.7",
            ),
            (
                ParamError::check_one_of("side", 40, &[36, 54, 72]).unwrap_err(),
                "side = 40 is not one of 36, 54, 72",
            ),
            (
                ParamError::unusable("path", "/nope", "no such file"),
                "path = /nope: no such file",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
            assert!(text.starts_with(e.parameter()), "{text}");
        }
        assert!(ParamError::check_order("a", 1.0, Relation::AtLeast, "b", 1.0).is_ok());
        assert!(ParamError::check_order("a", 1.0, Relation::Above, "b", 1.0).is_err());
        assert!(ParamError::check_order("a", 1.5, Relation::AtMost, "b", 1.0).is_err());
    }

    #[test]
    fn a_nested_error_is_dotted_and_keeps_a_dotted_other_parameter() {
        let e = ParamError::check_order("goal_m", 0.5, Relation::Above, "field.safety_m", 0.7)
            .unwrap_err()
            .nested("fsm");
        assert_eq!(e.parameter(), "fsm.goal_m");
        assert_eq!(
            e.to_string(),
            "fsm.goal_m = 0.5 must be greater than field.safety_m = 0.7"
        );
        let e = ParamError::check_order("soft_m", 0.5, Relation::Above, "hard_m", 0.7)
            .unwrap_err()
            .nested("field");
        assert!(e.to_string().ends_with("field.hard_m = 0.7"), "{e}");
    }
}
