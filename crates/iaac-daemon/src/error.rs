//! The daemon's error: every refusal names the configuration key it is about.

/// Why a run configuration was refused or a run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The JSON does not parse or does not match the schema (an unknown key, a wrong type, a
    /// missing key); `key` is the path where it went wrong (`controller.filter.taps`).
    #[error("config key `{key}`: {message}")]
    Schema {
        /// Dotted key path (`.` at the top level).
        key: String,
        /// What serde said.
        message: String,
    },
    /// A value outside its valid range.
    #[error("config key `{key}` = {value}: allowed {allowed}")]
    Invalid {
        /// Dotted key path with indices (`controller.ki[2]`).
        key: String,
        /// The value found.
        value: String,
        /// The valid range.
        allowed: String,
    },
    /// The engine refused the configuration or could not start.
    #[error("engine: {0}")]
    Engine(#[from] iaac_engine::Error),
}

/// Result with the daemon's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// An [`Error::Invalid`] for `key` = `value`.
pub fn invalid(key: impl Into<String>, value: impl std::fmt::Display, allowed: &str) -> Error {
    Error::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.to_owned(),
    }
}

/// `value` if finite, else an error naming `key`.
pub fn finite(key: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(invalid(key, value, "a finite number"))
    }
}

/// `value` if finite and > 0, else an error naming `key`.
pub fn positive(key: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(invalid(key, value, "a finite number > 0"))
    }
}

/// `value` if finite and ≥ 0, else an error naming `key`.
pub fn non_negative(key: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(invalid(key, value, "a finite number >= 0"))
    }
}
