//! `iaac._core.RunConfig`: the run configuration (crates/iaac-daemon `config`) — the one
//! description of a run. Every refusal raises `iaac._core.ConfigError` (crate::errors), with the
//! key, the value and what is allowed as attributes.

use iaac_core::profile::ProfileSpec;
use iaac_daemon::config::{ConfigError, DEFAULT_TOML, RunConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

pub(crate) use crate::errors::config_error;

/// A validated run configuration. Build it with `from_toml`, `from_bytes`, `load` or
/// `default`; read it as plain data with `to_json` (every key, the default's included).
#[pyclass(name = "RunConfig", module = "iaac._core", frozen)]
#[derive(Clone)]
pub struct PyRunConfig {
    pub(crate) inner: RunConfig,
}

fn table_from_json(py: Python<'_>, json: &str) -> PyResult<toml::Table> {
    serde_json::from_str::<toml::Table>(json).map_err(|e| {
        config_error(
            py,
            ConfigError::new(
                "(changes)",
                json,
                format!("a table of the file's keys ({e})"),
            ),
        )
    })
}

#[pymethods]
impl PyRunConfig {
    /// The configuration of TOML text, merged over the embedded default and validated.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let inner = py
            .detach(|| RunConfig::from_toml(text))
            .map_err(|e| config_error(py, e))?;
        Ok(Self { inner })
    }

    /// As `from_toml`, from a file's bytes (refusing text that is not UTF-8).
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        let inner = py
            .detach(|| RunConfig::from_bytes(data))
            .map_err(|e| config_error(py, e))?;
        Ok(Self { inner })
    }

    /// The embedded default (the text `DEFAULT_TOML`).
    #[staticmethod]
    fn default(py: Python<'_>) -> PyResult<Self> {
        Self::from_toml(py, DEFAULT_TOML)
    }

    /// This configuration with `changes` merged in — JSON text of a table in the file's shape,
    /// e.g. `{"cycle": {"clock": "virtual"}}` — validated again.
    fn with_changes(&self, py: Python<'_>, changes: &str) -> PyResult<Self> {
        let table = table_from_json(py, changes)?;
        let inner = self
            .inner
            .with_changes(table)
            .map_err(|e| config_error(py, e))?;
        Ok(Self { inner })
    }

    /// Every key as TOML text (without the default's comments).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// Every key as JSON text (an infinite saturation is the string "inf").
    fn to_json(&self) -> String {
        // Serializing plain data with string keys cannot fail.
        serde_json::to_string(&self.inner).unwrap_or_default()
    }

    /// Every numeric range the schema's checks hold this configuration's keys to, as the checks
    /// state them: a list of dicts `{key, low, high, low_open, high_open, integer}`, first per
    /// key (`controller.m[2]`, `cycle.rate_hz`, …), the cross-section bounds as they are for
    /// this configuration (the filter's cutoff below its rate's Nyquist frequency).
    fn ranges<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in self.inner.ranges() {
            let d = PyDict::new(py);
            d.set_item("key", r.key)?;
            d.set_item("low", r.low)?;
            d.set_item("high", r.high)?;
            d.set_item("low_open", r.low_open)?;
            d.set_item("high_open", r.high_open)?;
            d.set_item("integer", r.integer)?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The task's force axis (0, 1 or 2): the first translational axis of `controller.axes`.
    fn force_axis(&self, py: Python<'_>) -> PyResult<usize> {
        self.inner.force_axis().map_err(|e| config_error(py, e))
    }

    /// The stuck-sensor threshold in effect (0: off): `stuck_samples = "auto"` resolved.
    fn stuck_samples(&self) -> u64 {
        self.inner
            .safety
            .stuck_samples(self.inner.noise_free_sensor())
    }

    /// The ramp time of a live command in force, s: `api.command_ramp_time`, `"auto"` resolved
    /// (the task's loading time, else `safety.force_ramp_time`).
    fn command_ramp_time(&self) -> f64 {
        self.inner.command_ramp_time()
    }

    /// The longest the run can last, s: the duration or every phase at its longest, then the
    /// stop, the enabling and the tare (what the telemetry may have to hold).
    #[getter]
    fn longest_run_s(&self) -> f64 {
        self.inner.longest_run_s()
    }

    /// The force loop's −3 dB bandwidth on `axis` (0 to 5), Hz.
    fn force_bandwidth_hz(&self, py: Python<'_>, axis: usize) -> PyResult<f64> {
        check_axis(axis)?;
        self.inner
            .force_bandwidth_hz(axis)
            .map_err(|e| config_error(py, e))
    }

    /// The largest stable ki of `axis`' sampled loop (the cycle's filter and one sample of
    /// delay, against `controller.ke`), 1/s.
    fn ki_bound(&self, py: Python<'_>, axis: usize) -> PyResult<f64> {
        check_axis(axis)?;
        let p = self.inner.controller.params(axis);
        let lp = self
            .inner
            .sampled_loop(axis)
            .map_err(|e| config_error(py, e))?;
        lp.ki_bound(p.m, p.b, p.k, 1e-9)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Refuses a force profile (JSON text of a profile: a number or a table with a `kind`) on
    /// `axis` over t in [0, `duration`): its exact largest |fd| within the force limit, its
    /// highest frequency within the loop's bandwidth. Raises ConfigError naming `key`.
    #[pyo3(signature = (key, profile_json, axis, duration = f64::INFINITY))]
    fn check_profile(
        &self,
        py: Python<'_>,
        key: &str,
        profile_json: &str,
        axis: usize,
        duration: f64,
    ) -> PyResult<()> {
        check_axis(axis)?;
        let spec = parse_profile(key, profile_json).map_err(|e| config_error(py, e))?;
        self.inner
            .profile_error(key, &spec, axis, duration)
            .map_err(|e| config_error(py, e))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "RunConfig(bus={:?}, rate_hz={}, clock={:?}, phases={})",
            c.bus.interface,
            c.cycle.rate_hz,
            c.cycle.clock,
            c.task.phases.len()
        )
    }
}

fn check_axis(axis: usize) -> PyResult<()> {
    if axis < 6 {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "axis = {axis} is out of range; allowed: 0 to 5"
        )))
    }
}

/// A profile from JSON: a number (a constant) or a table with a `kind`.
pub(crate) fn parse_profile(key: &str, json: &str) -> Result<ProfileSpec, ConfigError> {
    iaac_daemon::config::profile_from_json(json, key)
}

/// Registers the configuration's class, exception and default text.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRunConfig>()?;
    m.add("DEFAULT_TOML", DEFAULT_TOML)?;
    m.add(
        "CAN_FAULT_KINDS",
        iaac_daemon::config::CAN_FAULT_KINDS.to_vec(),
    )?;
    m.add(
        "CAN_LOG_SUFFIXES",
        iaac_daemon::config::CAN_LOG_SUFFIXES.to_vec(),
    )?;
    m.add("CAN_MAX_LOAD", iaac_daemon::config::CAN_MAX_LOAD)?;
    m.add("CAN_FRAME_BITS", iaac_daemon::config::CAN_FRAME_BITS)?;
    Ok(())
}
