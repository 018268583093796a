//! Float64 drift of the two realizations of the law against an extended-precision evaluation of
//! the same law, open loop and closed through a spring: the measurement behind `iaac reproduce`'s
//! accuracy section (the paper's claim that (14) "improves calculation accuracy").
//!
//! A thin wrapper of [`iaac_core::accuracy::drift`], which holds the double-double reference, the
//! loops and the validation.

use iaac_core::accuracy::drift;
use iaac_core::admittance::AxisParams;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{IntoPyResult, value_error};

/// Relative drift `max |ex − ref| / max |ref|` of the direct form (14) and of the cascade, with
/// `ref` eq. (14) in double-double, at each checkpoint (s) of one run at period `dt`.
///
/// Open loop (`ke = None`): the input is seeded white noise uniform in ±`noise` N (force error).
/// Closed loop (`ke` in N/m): each realization runs its own loop x(n) = xr(n−1), f = −ke x,
/// ef = f + w(n) − `fd` with the same seeded noise w in ±`noise` N; the reference runs the same
/// loop in double-double. Returns a dict of lists: `t`, `direct`, `cascade` and `reference_cross`
/// (the double-double cascade against the double-double (14): how exact the yardstick is), plus
/// `scale`, max |ref| in m. The run is released from the GIL.
#[pyfunction(name = "accuracy_drift")]
#[pyo3(signature = (*, m, b, k, ki, dt, checkpoints, seed = 0x1AAC, noise = 1.0, ke = None, fd = 5.0))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn accuracy_drift<'py>(
    py: Python<'py>,
    m: f64,
    b: f64,
    k: f64,
    ki: f64,
    dt: f64,
    checkpoints: Vec<f64>,
    seed: u64,
    noise: f64,
    ke: Option<f64>,
    fd: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let p = AxisParams::new(m, b, k, ki).py()?;
    // fd only enters the closed loop, but the function has always refused a non-finite one.
    if ke.is_none() && !fd.is_finite() {
        return Err(value_error("fd", format!("= {fd} must be finite")));
    }
    let d = py
        .detach(|| drift(p, dt, &checkpoints, seed, noise, ke.map(|ke| (ke, fd))))
        .py()?;
    let out = PyDict::new(py);
    out.set_item("t", d.t)?;
    out.set_item("direct", d.direct)?;
    out.set_item("cascade", d.cascade)?;
    out.set_item("reference_cross", d.reference_cross)?;
    out.set_item("scale", d.scale)?;
    Ok(out)
}
