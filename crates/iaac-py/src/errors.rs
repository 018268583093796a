//! The one mapping from Rust errors to Python exceptions.
//!
//! Every invalid parameter or input becomes `ValueError` (a value outside its range, a non-finite
//! number, a wrong length) or `TypeError` (a value of the wrong kind); the message is the Rust
//! error's Display, which names the parameter, the value and what is allowed.

use pyo3::PyErr;
use pyo3::exceptions::{PyTypeError, PyValueError};

/// Converts an iaac-core error into the Python exception a caller expects.
pub fn core_error(error: iaac_core::Error) -> PyErr {
    PyValueError::new_err(error.to_string())
}

/// A `ValueError` naming `parameter`, with the given explanation.
pub fn value_error(parameter: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("parameter `{parameter}`: {message}"))
}

/// A `TypeError` naming `parameter`, with what was expected and what was given.
pub fn type_error(parameter: &str, expected: &str, got: &str) -> PyErr {
    PyTypeError::new_err(format!(
        "parameter `{parameter}` must be {expected}, got {got}"
    ))
}

/// Extension trait: `.py()?` on an iaac-core result raises the mapped Python exception.
pub trait IntoPyResult<T> {
    /// Maps the error through [`core_error`].
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, iaac_core::Error> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(core_error)
    }
}
