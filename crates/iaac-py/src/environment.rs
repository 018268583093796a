//! `iaac._core.Spring` and `UniformNoise`: the environment of eq. (15) and the sensor noise of
//! the paper's section 4, on six axes.

use iaac_core::Vector6;
use iaac_core::environment::{Contact, Spring6, UniformNoise6};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::convert::{flat_to_py, per_axis, vector6, vector6_to_py};
use crate::errors::{IntoPyResult, value_error};

/// Parses the contact kind.
pub fn contact(name: &str) -> PyResult<Contact> {
    match name {
        "unilateral" => Ok(Contact::Unilateral),
        "bilateral" => Ok(Contact::Bilateral),
        other => Err(value_error(
            "contact",
            format!(
                "= {other:?} is not known; allowed: \"unilateral\" (default: the surface never pulls) or \"bilateral\" (the paper's linear spring)"
            ),
        )),
    }
}

/// Six springs f = ke·max(0, xe − x) (unilateral) or ke·(xe − x) (bilateral), eq. (15).
#[pyclass(name = "Spring", module = "iaac._core", frozen)]
pub struct PySpring {
    inner: Spring6,
}

#[pymethods]
impl PySpring {
    #[new]
    #[pyo3(signature = (ke, contact = "unilateral"))]
    fn new(ke: &Bound<'_, PyAny>, contact: &str) -> PyResult<Self> {
        let ke = Vector6::from(per_axis("ke", ke)?);
        Ok(Self {
            inner: Spring6::new(ke, self::contact(contact)?).py()?,
        })
    }

    /// The contact force (6,), positive in compression, for the surface at `xe` and the tool at
    /// `x` (each (6,)).
    fn force<'py>(
        &self,
        py: Python<'py>,
        xe: &Bound<'py, PyAny>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(vector6_to_py(
            py,
            &self.inner.force(&vector6("xe", xe)?, &vector6("x", x)?),
        ))
    }

    /// The per-axis stiffness, N/m.
    #[getter]
    fn ke<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector6_to_py(py, &self.inner.ke())
    }

    #[getter]
    fn contact(&self) -> &'static str {
        match self.inner.contact() {
            Contact::Unilateral => "unilateral",
            Contact::Bilateral => "bilateral",
        }
    }
}

/// Uniform noise on [−a, a) per axis, deterministic for a seed (xoshiro256++).
#[pyclass(name = "UniformNoise", module = "iaac._core")]
pub struct PyUniformNoise {
    inner: UniformNoise6,
}

#[pymethods]
impl PyUniformNoise {
    #[new]
    #[pyo3(signature = (amplitude, seed = 0))]
    fn new(amplitude: &Bound<'_, PyAny>, seed: i64) -> PyResult<Self> {
        let amplitude = Vector6::from(per_axis("amplitude", amplitude)?);
        let seed = u64::try_from(seed).map_err(|_| {
            value_error(
                "seed",
                format!("= {seed} is out of range; allowed: 0 to 2**63 - 1"),
            )
        })?;
        Ok(Self {
            inner: UniformNoise6::new(amplitude, seed).py()?,
        })
    }

    /// The next `n` samples of all six axes, (n, 6).
    fn sample<'py>(&mut self, py: Python<'py>, n: usize) -> Bound<'py, PyArray2<f64>> {
        let mut flat = Vec::with_capacity(n * 6);
        for _ in 0..n {
            flat.extend_from_slice(self.inner.sample().as_slice());
        }
        flat_to_py(py, flat, 6)
    }

    /// The per-axis half-widths.
    #[getter]
    fn amplitude<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector6_to_py(py, &self.inner.amplitude())
    }
}
