//! Parameter validation errors shared by every constructor.

use core::fmt;

/// A parameter that failed validation: its name, the value given and the valid range.
///
/// The range is printed in interval notation, `(0, inf)` for "strictly positive".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamError {
    /// The parameter's name as it appears in the API and the robot description.
    pub name: &'static str,
    /// The rejected value.
    pub value: f64,
    /// Lower end of the valid range.
    pub min: f64,
    /// Upper end of the valid range.
    pub max: f64,
    /// Whether `min` itself is excluded.
    pub min_open: bool,
    /// Whether `max` itself is excluded.
    pub max_open: bool,
}

/// A number as a person reads it: plain, or in exponent form when it is huge or tiny (so
/// 1e308 is not printed as 309 digits).
struct Readable(f64);

impl fmt::Display for Readable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a.is_finite() && a != 0.0 && !(1e-5..1e15).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_open { '(' } else { '[' };
        let close = if self.max_open { ')' } else { ']' };
        write!(
            f,
            "invalid {} = {}: valid range is {}{}, {}{}",
            self.name,
            Readable(self.value),
            open,
            Readable(self.min),
            Readable(self.max),
            close
        )
    }
}

impl core::error::Error for ParamError {}

/// Checks `min (<|<=) value (<|<=) max`; NaN always fails.
pub(crate) fn check(
    name: &'static str,
    value: f64,
    min: f64,
    max: f64,
    min_open: bool,
    max_open: bool,
) -> Result<f64, ParamError> {
    let above = if min_open { value > min } else { value >= min };
    let below = if max_open { value < max } else { value <= max };
    if above && below && !value.is_nan() {
        Ok(value)
    } else {
        Err(ParamError { name, value, min, max, min_open, max_open })
    }
}

/// Strictly positive and finite.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, ParamError> {
    check(name, value, 0.0, f64::INFINITY, true, true)
}

/// Non-negative and finite.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, ParamError> {
    check(name, value, 0.0, f64::INFINITY, false, true)
}

/// Any finite value.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, ParamError> {
    check(name, value, f64::NEG_INFINITY, f64::INFINITY, true, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_nan_and_names_range() {
        let e = positive("pulley_radius", f64::NAN).unwrap_err();
        assert_eq!(e.name, "pulley_radius");
        assert!(positive("x", 0.0).is_err());
        assert!(positive("x", f64::INFINITY).is_err());
        assert_eq!(non_negative("x", 0.0), Ok(0.0));
        assert!(finite("x", f64::NEG_INFINITY).is_err());
    }
}
