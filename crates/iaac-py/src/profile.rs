//! `iaac._core.Profile`: time profiles for the desired position xd(t), the desired force fd(t)
//! and the surface height xe(t).

use iaac_core::profile::Profile;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyAnyMethods;

use crate::convert::scalar;
use crate::errors::{IntoPyResult, type_error, value_error};

/// A function of time: constant, step, ramp, sinusoid, quintic transition or piecewise.
#[pyclass(name = "Profile", module = "iaac._core", frozen)]
pub struct PyProfile {
    pub(crate) inner: Profile,
}

#[pymethods]
impl PyProfile {
    /// The constant `value`.
    #[staticmethod]
    fn constant(value: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Profile::constant(value).py()?,
        })
    }

    /// `before` until time `at`, then `after`.
    #[staticmethod]
    fn step(at: f64, before: f64, after: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Profile::step(at, before, after).py()?,
        })
    }

    /// `v0` until `t0`, then rising with `slope` per second.
    #[staticmethod]
    fn ramp(t0: f64, v0: f64, slope: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Profile::ramp(t0, v0, slope).py()?,
        })
    }

    /// offset + amplitude·sin(2π·frequency_hz·t + phase).
    #[staticmethod]
    #[pyo3(signature = (offset, amplitude, frequency_hz, phase = 0.0))]
    fn sinusoid(offset: f64, amplitude: f64, frequency_hz: f64, phase: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Profile::sinusoid(offset, amplitude, frequency_hz, phase).py()?,
        })
    }

    /// A fifth-degree smooth transition from `v0` at `t0` to `v1` at `t1` (zero slope and
    /// curvature at both ends; the paper's loading force, Fig. 7b).
    #[staticmethod]
    fn quintic(t0: f64, t1: f64, v0: f64, v1: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Profile::quintic(t0, t1, v0, v1).py()?,
        })
    }

    /// Segments `[(start_time, profile), ...]` in increasing start time; each segment runs in
    /// its own local time (t − start).
    #[staticmethod]
    fn piecewise(pieces: Vec<(f64, Bound<'_, PyProfile>)>) -> PyResult<Self> {
        let pieces = pieces.into_iter().map(|(t, p)| (t, p.get().inner.clone()));
        Ok(Self {
            inner: Profile::piecewise(pieces).py()?,
        })
    }

    /// The profile a description gives, as the run configuration writes one (JSON text: a
    /// number for a constant, or a table with a `kind`: constant {value}, step {at, before,
    /// after}, ramp {t0, v0, slope}, sinusoid {offset, amplitude, frequency_hz, phase},
    /// quintic {t0, t1, v0, v1}, piecewise {pieces = [{start, profile}, ...]}).
    /// A refusal is a `ConfigError` whose key path starts with `key` (where the description
    /// came from: `scenario.fd.pieces[1].start`).
    #[staticmethod]
    #[pyo3(signature = (spec, key = "profile"))]
    fn from_spec(py: Python<'_>, spec: &str, key: &str) -> PyResult<Self> {
        let parsed = crate::config::parse_profile(key, spec)
            .map_err(|e| crate::config::config_error(py, e))?;
        let inner = parsed.build().map_err(|e| {
            let refusal = iaac_daemon::config::ConfigError::new(key, spec, e.to_string());
            crate::config::config_error(py, refusal)
        })?;
        Ok(Self { inner })
    }

    /// The supremum of |value| over t in [`t0`, `t1`), exact for every piece (inf for a ramp
    /// without end): what a limit is checked against, since sampling misses what lies between
    /// samples.
    #[pyo3(signature = (t0 = 0.0, t1 = f64::INFINITY))]
    fn max_abs(&self, t0: f64, t1: f64) -> f64 {
        self.inner.max_abs_over(t0, t1)
    }

    /// The highest frequency of the sinusoidal pieces that apply at some t in [`t0`, `t1`), Hz
    /// (0 for none).
    #[pyo3(signature = (t0 = 0.0, t1 = f64::INFINITY))]
    fn max_frequency_hz(&self, t0: f64, t1: f64) -> f64 {
        self.inner.max_frequency_hz_over(t0, t1)
    }

    /// The value at time `t`.
    fn eval(&self, t: f64) -> f64 {
        self.inner.eval(t)
    }

    /// `n` samples from `t0` every `dt`.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        t0: f64,
        dt: f64,
        n: usize,
    ) -> Bound<'py, PyArray1<f64>> {
        let mut out = vec![0.0; n];
        self.inner.sample_into(t0, dt, &mut out);
        PyArray1::from_vec(py, out)
    }

    fn __call__(&self, t: f64) -> f64 {
        self.inner.eval(t)
    }

    fn __repr__(&self) -> String {
        format!("Profile({} segment(s))", self.inner.segments())
    }
}

/// A profile argument: a number (constant) or a Profile.
pub fn profile_arg(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<Profile> {
    if let Ok(p) = obj.cast::<PyProfile>() {
        return Ok(p.get().inner.clone());
    }
    match scalar(parameter, obj) {
        Ok(v) => Profile::constant(v).py(),
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyValueError>(obj.py()) => Err(e),
        Err(_) => Err(type_error(
            parameter,
            "a number or an iaac.Profile",
            &obj.get_type().name()?.to_string(),
        )),
    }
}

/// Six profile arguments: one (number or Profile) for all axes, or a sequence of six.
pub fn profiles6(parameter: &str, obj: &Bound<'_, PyAny>) -> PyResult<[Profile; 6]> {
    if obj.cast::<PyProfile>().is_ok() || scalar(parameter, obj).is_ok() {
        let p = profile_arg(parameter, obj)?;
        return Ok(std::array::from_fn(|_| p.clone()));
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(type_error(
            parameter,
            "a number, an iaac.Profile or a sequence of six of them",
            "str",
        ));
    }
    let items: Vec<Bound<'_, PyAny>> = obj
        .try_iter()
        .map_err(|_| {
            type_error(
                parameter,
                "a number, an iaac.Profile or a sequence of six of them",
                &obj.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default(),
            )
        })?
        .collect::<PyResult<_>>()?;
    if items.len() != 6 {
        return Err(value_error(
            parameter,
            format!("must have 6 entries (one per axis), got {}", items.len()),
        ));
    }
    let mut out: [Profile; 6] =
        std::array::from_fn(|_| Profile::constant(0.0).expect("0 is finite"));
    for (i, item) in items.iter().enumerate() {
        out[i] = profile_arg(&format!("{parameter}[{i}]"), item)?;
    }
    Ok(out)
}
