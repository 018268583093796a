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

/// Refuses a value that is NaN, infinite or not strictly positive.
pub(crate) fn positive(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(AppError::OutOfRange {
            parameter,
            value,
            allowed: "a finite value > 0",
        })
    }
}

/// Refuses a value that is NaN, infinite or negative.
pub(crate) fn non_negative(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(AppError::OutOfRange {
            parameter,
            value,
            allowed: "a finite value >= 0",
        })
    }
}

/// Refuses a value that is NaN or infinite.
pub(crate) fn finite(parameter: &'static str, value: f64) -> Result<f64, AppError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(AppError::OutOfRange {
            parameter,
            value,
            allowed: "a finite value",
        })
    }
}
