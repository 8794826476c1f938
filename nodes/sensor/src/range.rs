//! The range check of a number parameter, shared by the sources' parameters.

/// A number parameter outside its inclusive range `min..=max` (NaN is outside every range).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("`{param}` = {value} is outside {min}..={max}")]
pub struct OutOfRange {
    /// The parameter, as spelled in a config.
    pub param: &'static str,
    /// Its value.
    pub value: f64,
    /// The smallest accepted value.
    pub min: f64,
    /// The largest accepted value.
    pub max: f64,
}

impl OutOfRange {
    /// `Ok` when `value` lies in `min..=max`.
    pub(crate) fn check(param: &'static str, value: f64, min: f64, max: f64) -> Result<(), Self> {
        if (min..=max).contains(&value) {
            Ok(())
        } else {
            Err(Self {
                param,
                value,
                min,
                max,
            })
        }
    }
}
