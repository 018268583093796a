//! The one mapping from Rust errors to Python exceptions, and the exceptions iaac defines
//! (`iaac.errors` re-exports them).
//!
//! Every invalid parameter or input becomes `ValueError` (a value outside its range, a non-finite
//! number, a wrong length) or `TypeError` (a value of the wrong kind); the message is the Rust
//! error's Display, which names the parameter, the value and what is allowed. A refused run
//! configuration is [`ConfigError`] (a `ValueError` with the key, the value and what is
//! allowed as attributes); an engine that refuses or fails is [`EngineError`].

use iaac_daemon::config::ConfigError as RunConfigError;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::{PyErr, create_exception};

create_exception!(
    _core,
    ConfigError,
    PyValueError,
    "A refused run configuration: `key` (the key path as the file writes it, e.g. \
     `controller.ki[2]`), `value` (what was found, shortened), `allowed`, and `unstable` (the \
     stability check's refusal of gains in range); the message says it all in one line."
);

create_exception!(
    _core,
    EngineError,
    PyRuntimeError,
    "The engine refused or failed: a start that found no bus or a drive that would not \
     enable, a command while it is not running or with the command ring full, a cycle that is \
     gone. The message is one line."
);

create_exception!(
    _core,
    RealtimeRefused,
    PyOSError,
    "The kernel refused a real-time option of the emulator's serving thread (SCHED_FIFO without \
     CAP_SYS_NICE or an RLIMIT_RTPRIO, mlockall without CAP_IPC_LOCK, a CPU that is not online) \
     before any socket was opened. `option` is the option it belongs to (`fifo` or `cpu`); the \
     message names the call, the errno and what grants it, in one line."
);

/// A [`RealtimeRefused`] for `option`, with its message.
pub fn realtime_refused(py: Python<'_>, option: &str, message: impl std::fmt::Display) -> PyErr {
    let err = RealtimeRefused::new_err(message.to_string());
    // Setting an attribute on a fresh exception instance cannot fail.
    let _ = err.value(py).setattr("option", option);
    err
}

/// The Python exception of a configuration refusal, with its fields as attributes.
pub fn config_error(py: Python<'_>, e: RunConfigError) -> PyErr {
    let err = ConfigError::new_err(e.message.clone());
    let value = err.value(py);
    for (name, v) in [
        ("key", &e.key),
        ("value", &e.value),
        ("allowed", &e.allowed),
    ] {
        // Setting an attribute on a fresh exception instance cannot fail.
        let _ = value.setattr(name, v.as_str());
    }
    let _ = value.setattr("unstable", e.unstable);
    err
}

/// An [`EngineError`] with the given message.
pub fn engine_error(message: impl std::fmt::Display) -> PyErr {
    EngineError::new_err(message.to_string())
}

/// Registers the exceptions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("EngineError", m.py().get_type::<EngineError>())?;
    m.add("RealtimeRefused", m.py().get_type::<RealtimeRefused>())
}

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
