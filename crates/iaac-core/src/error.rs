//! The crate's error type and the parameter checks every constructor shares. The checks are
//! public so that the crates built on this one (the engine, the vocabulary of iaac-proto) refuse a
//! value with the same error and the same words instead of a copy of each check.

/// Everything that can go wrong in iaac-core. Constructors refuse bad parameters up front, so a
/// value of any type in this crate is always valid to `step`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is NaN or infinite.
    #[error("parameter `{parameter}` must be finite, got {value}")]
    NotFinite {
        /// Name of the parameter, as the API spells it.
        parameter: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A parameter is finite but outside its valid range.
    #[error("parameter `{parameter}` = {value} is out of range; allowed: {allowed}")]
    OutOfRange {
        /// Name of the parameter, as the API spells it.
        parameter: &'static str,
        /// The offending value.
        value: f64,
        /// The valid range, in words (for example `m > 0`).
        allowed: &'static str,
    },
    /// Two parameters that are valid alone cannot be used together.
    #[error("parameter `{parameter}` conflicts with `{other}`: {reason}")]
    Conflict {
        /// The parameter that was refused.
        parameter: &'static str,
        /// The parameter it conflicts with.
        other: &'static str,
        /// Why they cannot go together.
        reason: &'static str,
    },
    /// Two buffers that must have the same length do not.
    #[error("buffer `{parameter}` has length {got}; expected {expected}")]
    Length {
        /// Name of the buffer, as the API spells it.
        parameter: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// A buffer that must hold at least one element is empty.
    #[error("buffer `{parameter}` is empty; it needs at least one element")]
    Empty {
        /// Name of the buffer, as the API spells it.
        parameter: &'static str,
    },
    /// An axis index outside 0..6.
    #[error("axis {axis} does not exist; allowed: 0 to 5")]
    Axis {
        /// The index that was asked for.
        axis: usize,
    },
    /// A pose outside the arm's workspace: its wrist centre is too far from (or too close to)
    /// the shoulder centre for any elbow angle.
    #[error(
        "target out of reach: its wrist centre lies {distance} m from the shoulder; reachable: {min} m to {max} m"
    )]
    Unreachable {
        /// Shoulder-centre to wrist-centre distance the target asks for, in metres.
        distance: f64,
        /// The smallest reachable distance, in metres.
        min: f64,
        /// The largest reachable distance, in metres.
        max: f64,
    },
    /// A pose inside the workspace that no arm angle and no branch reaches within the joint
    /// limits.
    #[error(
        "no arm angle keeps every joint within its limits; joint {joint} would need {value} rad (allowed: {lower} to {upper})"
    )]
    JointLimits {
        /// The joint (1 to 7) that blocks the solution at the requested or current arm angle.
        joint: usize,
        /// The angle that joint would need there, in radians.
        value: f64,
        /// Its lower limit, in radians.
        lower: f64,
        /// Its upper limit, in radians.
        upper: f64,
    },
}

/// Refuses a non-finite `value`.
///
/// # Errors
/// [`Error::NotFinite`] naming `parameter`.
pub fn finite(parameter: &'static str, value: f64) -> crate::Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NotFinite { parameter, value })
    }
}

/// Refuses a value that is not finite or not strictly positive.
///
/// # Errors
/// [`Error::NotFinite`] or [`Error::OutOfRange`] naming `parameter`.
pub fn positive(parameter: &'static str, value: f64) -> crate::Result<f64> {
    let value = finite(parameter, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            parameter,
            value,
            allowed: "a value > 0",
        })
    }
}

/// Refuses a value that is not finite or negative.
///
/// # Errors
/// [`Error::NotFinite`] or [`Error::OutOfRange`] naming `parameter`.
pub fn non_negative(parameter: &'static str, value: f64) -> crate::Result<f64> {
    let value = finite(parameter, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::OutOfRange {
            parameter,
            value,
            allowed: "a value >= 0",
        })
    }
}

/// Refuses an axis index outside 0..6.
pub(crate) fn axis(axis: usize) -> crate::Result<usize> {
    if axis < 6 {
        Ok(axis)
    } else {
        Err(Error::Axis { axis })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_parameter_and_the_range() {
        let e = positive("m", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `m` = -1 is out of range; allowed: a value > 0"
        );
        let e = non_negative("ki", f64::NAN).unwrap_err();
        assert!(matches!(
            e,
            Error::NotFinite {
                parameter: "ki",
                ..
            }
        ));
        assert!(non_negative("b", 0.0).is_ok());
        assert!(axis(6).is_err());
    }
}
