//! The error type of the application side (SII builder, object dictionary, devices, world):
//! every refusal names the parameter, the value and what would have been valid.

/// A configuration the application side refuses to build.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AppError {
    /// A numeric parameter outside its valid range.
    #[error("parameter `{parameter}` = {value} is out of range; allowed: {allowed}")]
    OutOfRange {
        /// Name of the parameter, as the API spells it.
        parameter: &'static str,
        /// The offending value.
        value: f64,
        /// The valid range, in words.
        allowed: &'static str,
    },
    /// A text parameter (a string, a name) that cannot be used.
    #[error("parameter `{parameter}` = {value:?} is invalid; allowed: {allowed}")]
    InvalidText {
        /// Name of the parameter.
        parameter: &'static str,
        /// The offending text.
        value: String,
        /// What would have been valid.
        allowed: &'static str,
    },
    /// An object dictionary entry referred to that does not exist.
    #[error("object {index:#06x}:{sub:02x} does not exist in the object dictionary")]
    NoSuchObject {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// An object dictionary entry defined twice.
    #[error("object {index:#06x}:{sub:02x} is defined twice")]
    DuplicateObject {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
    },
    /// The world's geometry or contact model refused a parameter.
    #[error("world model: {0}")]
    Model(#[from] iaac_core::Error),
}

impl AppError {
    /// A refusal of one of iaac-core's value checks as the application side reports it: always
    /// [`AppError::OutOfRange`] naming the parameter (the configuration loader turns that name
    /// into the key it came from), never [`AppError::Model`].
    fn from_check(e: iaac_core::Error) -> Self {
        match e {
            iaac_core::Error::NotFinite { parameter, value } => AppError::OutOfRange {
                parameter,
                value,
                allowed: "a finite value",
            },
            iaac_core::Error::OutOfRange {
                parameter,
                value,
                allowed,
            } => AppError::OutOfRange {
                parameter,
                value,
                allowed,
            },
            other => AppError::Model(other),
        }
    }
}

// The checks are iaac-core's (one predicate and one wording for the whole workspace); only the
// error type is this crate's.

/// Refuses a value that is NaN, infinite or not strictly positive.
pub(crate) fn positive(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    iaac_core::error::positive(parameter, value).map_err(AppError::from_check)
}

/// Refuses a value that is NaN, infinite or negative.
pub(crate) fn non_negative(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    iaac_core::error::non_negative(parameter, value).map_err(AppError::from_check)
}

/// Refuses a value that is NaN or infinite.
pub(crate) fn finite(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    iaac_core::error::finite(parameter, value).map_err(AppError::from_check)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_name_the_parameter_as_out_of_range() {
        assert_eq!(positive("force_range", 2.0), Ok(2.0));
        assert_eq!(non_negative("noise", 0.0), Ok(0.0));
        for (e, parameter) in [
            (positive("force_range", 0.0), "force_range"),
            (positive("force_range", f64::NAN), "force_range"),
            (non_negative("noise", -1.0), "noise"),
            (finite("bias", f64::INFINITY), "bias"),
        ] {
            let e = e.unwrap_err();
            assert!(
                matches!(e, AppError::OutOfRange { parameter: p, .. } if p == parameter),
                "{e}"
            );
        }
        assert_eq!(
            positive("force_range", -1.0).unwrap_err().to_string(),
            "parameter `force_range` = -1 is out of range; allowed: a value > 0"
        );
    }
}
