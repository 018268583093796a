//! The traditional laws the paper compares IAAC with, on six axes: classical admittance and the
//! adaptive position (1)–(2) and velocity (4)–(5) forms.

use iaac_core::baselines::{
    AdaptiveOptions, AdaptivePosition, AdaptiveVelocity, ClassicalAdmittance, Reading, SixAxis,
    UpdateOrder,
};
use iaac_core::{AxisLaw, SixAxisLaw, Vector6};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{batch6, per_axis, scalar, vector6, vector6_to_py};
use crate::errors::{IntoPyResult, value_error};

fn options(reading: &str, update: &str) -> PyResult<AdaptiveOptions> {
    let reading = match reading {
        "literal" => Reading::Literal,
        "continuous" => Reading::ContinuousLimit,
        other => {
            return Err(value_error(
                "reading",
                format!(
                    "= {other:?} is not known; allowed: \"literal\" (eqs. (2)/(5) as printed) or \"continuous\" (the limit (7))"
                ),
            ));
        }
    };
    let order = match update {
        "before" => UpdateOrder::BeforeUse,
        "after" => UpdateOrder::AfterUse,
        other => {
            return Err(value_error(
                "update",
                format!(
                    "= {other:?} is not known; allowed: \"before\" or \"after\" (Ω updated before or after its use in the sample)"
                ),
            ));
        }
    };
    Ok(AdaptiveOptions { reading, order })
}

/// The batch and single-sample paths every six-axis baseline shares.
fn step_law<'py, L: AxisLaw>(
    law: &mut SixAxis<L>,
    py: Python<'py>,
    ef: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let ef = vector6("force_error", ef)?;
    let mut ex = Vector6::zeros();
    law.step_mut(&ef, &mut ex);
    Ok(vector6_to_py(py, &ex))
}

fn filter_law<'py, L: AxisLaw + Clone + Send>(
    law: &mut SixAxis<L>,
    py: Python<'py>,
    ef: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    batch6(py, "force_error", ef, law, |law, ef, ex| {
        for (e, x) in ef.iter().zip(ex.iter_mut()) {
            law.step_mut(e, x);
        }
    })
}

/// Classical admittance m ëx + b ėx + k ex = ef on six axes (no integral: a steady-state error).
#[pyclass(name = "ClassicalAdmittance", module = "iaac._core")]
pub struct PyClassicalAdmittance {
    pub(crate) inner: SixAxis<ClassicalAdmittance>,
}

#[pymethods]
impl PyClassicalAdmittance {
    #[new]
    fn new(
        m: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        k: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let (m, b, k, dt) = (
            per_axis("m", m)?,
            per_axis("b", b)?,
            per_axis("k", k)?,
            scalar("dt", dt)?,
        );
        let inner =
            SixAxis::try_from_fn(|i| ClassicalAdmittance::new(m[i], b[i], k[i], dt)).py()?;
        Ok(Self { inner })
    }
}

/// step, filter, reset and dt of a six-axis law class (its field `inner: SixAxis<_>`).
macro_rules! six_axis_law_methods {
    ($class:ty) => {
        #[pymethods]
        impl $class {
            /// One sample: force error (6,) → correction (6,).
            fn step<'py>(
                &mut self,
                py: Python<'py>,
                force_error: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                step_law(&mut self.inner, py, force_error)
            }

            /// (N, 6) force errors → (N, 6) corrections, continuing from the current state.
            fn filter<'py>(
                &mut self,
                py: Python<'py>,
                force_error: &Bound<'py, PyAny>,
            ) -> PyResult<Bound<'py, PyArray2<f64>>> {
                filter_law(&mut self.inner, py, force_error)
            }

            /// Returns every axis to rest.
            fn reset(&mut self) {
                self.inner.reset();
            }

            /// The sample period the law was made for, s.
            #[getter]
            fn dt(&self) -> f64 {
                // Every axis has the period it was made with; axis 0 exists.
                self.inner.axis(0).map_or(f64::NAN, |a| a.dt())
            }
        }
    };
}

/// eta_bound and omega of an adaptive law class.
macro_rules! adaptive_methods {
    ($class:ty) => {
        six_axis_law_methods!($class);

        #[pymethods]
        impl $class {
            /// The paper's stated bound on η per axis: T b / (T b + m), eq. (3)/(6).
            #[getter]
            fn eta_bound<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                per_axis_of(py, &self.inner, Adaptive::eta_bound)
            }

            /// The compensation term Ω per axis.
            #[getter]
            fn omega<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
                per_axis_of(py, &self.inner, Adaptive::omega)
            }
        }
    };
}

six_axis_law_methods!(PyClassicalAdmittance);
adaptive_methods!(PyAdaptivePosition);
adaptive_methods!(PyAdaptiveVelocity);

/// The per-axis bound (3)/(6) and Ω of a six-axis adaptive law.
trait Adaptive {
    fn eta_bound(&self) -> f64;
    fn omega(&self) -> f64;
}

impl Adaptive for AdaptivePosition {
    fn eta_bound(&self) -> f64 {
        AdaptivePosition::eta_bound(self)
    }
    fn omega(&self) -> f64 {
        AdaptivePosition::omega(self)
    }
}

impl Adaptive for AdaptiveVelocity {
    fn eta_bound(&self) -> f64 {
        AdaptiveVelocity::eta_bound(self)
    }
    fn omega(&self) -> f64 {
        AdaptiveVelocity::omega(self)
    }
}

fn per_axis_of<'py, L: AxisLaw + Adaptive>(
    py: Python<'py>,
    law: &SixAxis<L>,
    f: fn(&L) -> f64,
) -> Bound<'py, PyArray1<f64>> {
    let v: [f64; 6] = std::array::from_fn(|i| f(law.axis(i).expect("axis in range")));
    PyArray1::from_slice(py, &v)
}

/// Traditional adaptive admittance, compensation in the position term, eqs. (1)–(2).
#[pyclass(name = "AdaptivePosition", module = "iaac._core")]
pub struct PyAdaptivePosition {
    pub(crate) inner: SixAxis<AdaptivePosition>,
}

#[pymethods]
impl PyAdaptivePosition {
    #[new]
    #[pyo3(signature = (m, b, k, eta, dt, reading = "literal", update = "before"))]
    fn new(
        m: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        k: &Bound<'_, PyAny>,
        eta: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        reading: &str,
        update: &str,
    ) -> PyResult<Self> {
        let (m, b, k, eta) = (
            per_axis("m", m)?,
            per_axis("b", b)?,
            per_axis("k", k)?,
            per_axis("eta", eta)?,
        );
        let (dt, opts) = (scalar("dt", dt)?, options(reading, update)?);
        let inner =
            SixAxis::try_from_fn(|i| AdaptivePosition::new(m[i], b[i], k[i], eta[i], dt, opts))
                .py()?;
        Ok(Self { inner })
    }
}

/// Traditional adaptive admittance, compensation in the velocity term, eqs. (4)–(5).
#[pyclass(name = "AdaptiveVelocity", module = "iaac._core")]
pub struct PyAdaptiveVelocity {
    pub(crate) inner: SixAxis<AdaptiveVelocity>,
}

#[pymethods]
impl PyAdaptiveVelocity {
    #[new]
    #[pyo3(signature = (m, b, eta, dt, reading = "literal", update = "before"))]
    fn new(
        m: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
        eta: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        reading: &str,
        update: &str,
    ) -> PyResult<Self> {
        let (m, b, eta) = (per_axis("m", m)?, per_axis("b", b)?, per_axis("eta", eta)?);
        let (dt, opts) = (scalar("dt", dt)?, options(reading, update)?);
        let inner =
            SixAxis::try_from_fn(|i| AdaptiveVelocity::new(m[i], b[i], eta[i], dt, opts)).py()?;
        Ok(Self { inner })
    }
}
