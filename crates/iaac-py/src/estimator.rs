//! `iaac._core.StiffnessEstimator`: the online contact-stiffness estimator of one axis
//! (`iaac_core::estimator`).

use iaac_core::estimator::{EstimatorConfig, StiffnessEstimator};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;

use crate::errors::{IntoPyResult, value_error};

/// Least squares with forgetting on the spring f = c0 + c1 s − ke x in contact (s: the tool's
/// travel along the surface), sampled only while the force changes (docs/design.md §2.10).
#[pyclass(name = "StiffnessEstimator", module = "iaac._core")]
pub struct PyStiffnessEstimator {
    inner: StiffnessEstimator,
}

#[pymethods]
impl PyStiffnessEstimator {
    #[new]
    #[pyo3(signature = (dt, *, memory_s = None, contact_force = None, min_excitation = None,
                        excitation_window_s = None, min_samples = None,
                        max_relative_sigma = None, confidence_z = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dt: f64,
        memory_s: Option<f64>,
        contact_force: Option<f64>,
        min_excitation: Option<f64>,
        excitation_window_s: Option<f64>,
        min_samples: Option<f64>,
        max_relative_sigma: Option<f64>,
        confidence_z: Option<f64>,
    ) -> PyResult<Self> {
        let d = EstimatorConfig::new(dt);
        let config = EstimatorConfig {
            dt,
            memory_s: memory_s.unwrap_or(d.memory_s),
            contact_force: contact_force.unwrap_or(d.contact_force),
            min_excitation: min_excitation.unwrap_or(d.min_excitation),
            excitation_window_s: excitation_window_s.unwrap_or(d.excitation_window_s),
            min_samples: min_samples.unwrap_or(d.min_samples),
            max_relative_sigma: max_relative_sigma.unwrap_or(d.max_relative_sigma),
            confidence_z: confidence_z.unwrap_or(d.confidence_z),
        };
        Ok(Self {
            inner: StiffnessEstimator::new(config).py()?,
        })
    }

    /// One sample: tip position x (m, positive retracts), force f (N, positive in compression)
    /// and the travel along the surface s (m). Returns whether it was taken.
    #[pyo3(signature = (x, f, s = 0.0))]
    fn update(&mut self, x: f64, f: f64, s: f64) -> bool {
        self.inner.update(x, f, s)
    }

    /// Every sample of equal-length arrays (s: None for a tool that does not travel); the
    /// number taken.
    #[pyo3(signature = (x, f, s = None))]
    fn update_many(
        &mut self,
        x: PyReadonlyArray1<'_, f64>,
        f: PyReadonlyArray1<'_, f64>,
        s: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<usize> {
        let (x, f) = (x.as_slice()?, f.as_slice()?);
        let s = match &s {
            Some(s) => Some(s.as_slice()?),
            None => None,
        };
        for (name, len) in [("f", f.len()), ("s", s.map_or(x.len(), <[f64]>::len))] {
            if len != x.len() {
                return Err(value_error(
                    name,
                    format!("has {len} samples; x has {}", x.len()),
                ));
            }
        }
        Ok((0..x.len())
            .filter(|&n| self.inner.update(x[n], f[n], s.map_or(0.0, |s| s[n])))
            .count())
    }

    /// Forgets everything.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The estimate as a dict (ke, sigma, samples, confident, upper), or None.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        let Some(e) = self.inner.estimate() else {
            return Ok(None);
        };
        let d = pyo3::types::PyDict::new(py);
        d.set_item("ke", e.ke)?;
        d.set_item("sigma", e.sigma)?;
        d.set_item("samples", e.samples)?;
        d.set_item("confident", e.confident)?;
        d.set_item("upper", e.upper)?;
        Ok(Some(d))
    }
}
