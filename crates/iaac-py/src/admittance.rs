//! `iaac._core.IntegralAdmittance`: the six-axis IAAC law.

use iaac_core::admittance::{AxisParams, IntegralAdmittance, Realization};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{self, batch6, per_axis, per_axis_opt, vector6, vector6_to_py};
use crate::errors::{IntoPyResult, value_error};

/// Parses the realization's name.
pub fn realization(name: &str) -> PyResult<Realization> {
    match name {
        "cascade" => Ok(Realization::Cascade),
        "direct" => Ok(Realization::Direct),
        other => Err(value_error(
            "realization",
            format!("= {other:?} is not known; allowed: \"cascade\" (default) or \"direct\""),
        )),
    }
}

fn realization_name(r: Realization) -> &'static str {
    match r {
        Realization::Cascade => "cascade",
        Realization::Direct => "direct",
    }
}

/// Builds six parameter sets from per-axis arrays (validated by the law itself).
pub fn axis_params(
    m: [f64; 6],
    b: [f64; 6],
    k: [f64; 6],
    ki: [f64; 6],
    u_max: Option<[f64; 6]>,
) -> [AxisParams; 6] {
    std::array::from_fn(|i| AxisParams {
        m: m[i],
        b: b[i],
        k: k[i],
        ki: ki[i],
        u_max: u_max.map(|u| u[i]),
    })
}

/// (num, den) coefficient arrays.
type NumDen<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Integral adaptive admittance control on six axes (x, y, z, rx, ry, rz), eq. (9)–(14).
#[pyclass(name = "IntegralAdmittance", module = "iaac._core")]
pub struct PyIntegralAdmittance {
    pub(crate) inner: IntegralAdmittance,
}

impl PyIntegralAdmittance {
    fn column(&self, f: impl Fn(&AxisParams) -> f64) -> [f64; 6] {
        std::array::from_fn(|i| f(&self.inner.params(i).expect("axis in range")))
    }

    /// Applies new parameters to all six axes atomically: all are validated before any changes.
    fn replace(&mut self, edit: impl Fn(&mut AxisParams, usize)) -> PyResult<()> {
        let mut next = self.inner.clone();
        for i in 0..6 {
            let mut p = self.inner.params(i).py()?;
            edit(&mut p, i);
            next.set_params(i, p).py()?;
        }
        self.inner = next;
        Ok(())
    }
}

#[pymethods]
impl PyIntegralAdmittance {
    #[new]
    #[pyo3(signature = (m, b, k, ki, dt, u_max = None, realization = "cascade"))]
    fn new(
        m: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        k: &Bound<'_, PyAny>,
        ki: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        u_max: Option<&Bound<'_, PyAny>>,
        realization: &str,
    ) -> PyResult<Self> {
        let params = axis_params(
            per_axis("m", m)?,
            per_axis("b", b)?,
            per_axis("k", k)?,
            per_axis("ki", ki)?,
            per_axis_opt("u_max", u_max)?,
        );
        let dt = convert::scalar("dt", dt)?;
        let inner = IntegralAdmittance::new(params, dt, self::realization(realization)?).py()?;
        Ok(Self { inner })
    }

    /// One sample: force error (6,) → position correction ex (6,).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        force_error: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ef = vector6("force_error", force_error)?;
        let mut ex = iaac_core::Vector6::zeros();
        self.inner.step_mut(&ef, &mut ex);
        Ok(vector6_to_py(py, &ex))
    }

    /// A whole (N, 6) force-error record → (N, 6) corrections, continuing from the current state.
    fn filter<'py>(
        &mut self,
        py: Python<'py>,
        force_error: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let inner = &mut self.inner;
        batch6(py, "force_error", force_error, |ef, ex| {
            inner
                .filter_mut(ef, ex)
                .expect("batch6 sizes the output to the input")
        })
    }

    /// (num, den) of eq. (13) for one axis, normalized so that den[0] = 1.
    #[pyo3(signature = (axis = 0))]
    fn coefficients<'py>(&self, py: Python<'py>, axis: i64) -> PyResult<NumDen<'py>> {
        let c = self.inner.coefficients(convert::axis("axis", axis)?).py()?;
        Ok((
            PyArray1::from_slice(py, &c.num()),
            PyArray1::from_slice(py, &c.den()),
        ))
    }

    /// Returns every axis to rest.
    fn reset(&mut self) {
        iaac_core::SixAxisLaw::reset(&mut self.inner);
    }

    /// Enables or disables force control on one axis (a disabled axis yields ex = 0).
    fn set_enabled(&mut self, axis: i64, enabled: bool) -> PyResult<()> {
        self.inner
            .set_enabled(convert::axis("axis", axis)?, enabled)
            .py()
    }

    #[getter]
    fn enabled(&self) -> [bool; 6] {
        self.inner.enabled()
    }

    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }

    #[getter]
    fn realization(&self) -> &'static str {
        realization_name(self.inner.realization())
    }

    #[getter]
    fn m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.column(|p| p.m))
    }

    #[setter]
    fn set_m(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = per_axis("m", value)?;
        self.replace(|p, i| p.m = v[i])
    }

    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.column(|p| p.b))
    }

    #[setter]
    fn set_b(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = per_axis("b", value)?;
        self.replace(|p, i| p.b = v[i])
    }

    #[getter]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.column(|p| p.k))
    }

    #[setter]
    fn set_k(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = per_axis("k", value)?;
        self.replace(|p, i| p.k = v[i])
    }

    #[getter]
    fn ki<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.column(|p| p.ki))
    }

    #[setter]
    fn set_ki(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let v = per_axis("ki", value)?;
        self.replace(|p, i| p.ki = v[i])
    }

    #[getter]
    fn u_max<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        let first = self.inner.params(0).ok()?.u_max?;
        Some(PyArray1::from_slice(
            py,
            &self.column(|p| p.u_max.unwrap_or(first)),
        ))
    }

    #[setter]
    fn set_u_max(&mut self, value: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let v = per_axis_opt("u_max", value)?;
        self.replace(|p, i| p.u_max = v.map(|u| u[i]))
    }

    /// The input u = ef + ki ∫ ef of the admittance stage after saturation (cascade only).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.u().map(|u| vector6_to_py(py, &u))
    }

    /// Which axes were saturated at the last step.
    #[getter]
    fn saturated(&self) -> [bool; 6] {
        self.inner.saturated()
    }

    fn __repr__(&self) -> String {
        let p = self.inner.params(0).expect("axis 0");
        format!(
            "IntegralAdmittance(m={}, b={}, k={}, ki={}, dt={}, u_max={:?}, realization={:?})",
            p.m,
            p.b,
            p.k,
            p.ki,
            self.inner.dt(),
            p.u_max,
            self.realization()
        )
    }
}

/// Whether one axis' gains lie in the range the engine accepts at period `dt`
/// (`AxisParams::check_sampled`: where the sampled analysis describes the law): `None`, or the
/// refused parameter's name, its value and the allowed range in words.
#[pyfunction]
#[pyo3(signature = (m, b, k, ki, dt))]
pub fn sampled_gain_error(
    m: f64,
    b: f64,
    k: f64,
    ki: f64,
    dt: f64,
) -> Option<(&'static str, f64, String)> {
    let params = AxisParams {
        m,
        b,
        k,
        ki,
        u_max: None,
    };
    match params.check_sampled(dt) {
        Ok(()) => None,
        Err(iaac_core::Error::OutOfRange {
            parameter,
            value,
            allowed,
        }) => Some((parameter, value, allowed.to_string())),
        Err(iaac_core::Error::NotFinite { parameter, value }) => {
            Some((parameter, value, "a finite number".to_string()))
        }
        Err(e) => Some(("dt", dt, e.to_string())),
    }
}
