//! `iaac._core.sampled_loop_*`: the stability analysis of one axis' sampled force loop (verdict,
//! pole radius, ki bound, b floor), thin wrappers of [`iaac_core::stability`], which holds the
//! method, the model and the validation.

use iaac_core::Error;
use iaac_core::admittance::AxisParams;
use iaac_core::stability::{DEFAULT_RTOL, Feedback, SampledLoop};
use pyo3::prelude::*;

use crate::errors::{IntoPyResult, core_error};

/// The loop of contact stiffness `ke`, period `dt`, `delay` samples and the feedback filter given
/// by `taps` (an FIR) or `first_order_alpha` (the first-order low-pass), at most one of them.
fn sampled_loop(
    ke: f64,
    dt: f64,
    delay: i64,
    taps: Option<Vec<f64>>,
    first_order_alpha: Option<f64>,
) -> PyResult<SampledLoop> {
    let feedback = match (taps, first_order_alpha) {
        (None, None) => Feedback::DIRECT,
        (Some(taps), None) => Feedback::fir(&taps).py()?,
        (None, Some(alpha)) => Feedback::first_order(alpha).py()?,
        (Some(_), Some(_)) => {
            return Err(core_error(Error::Conflict {
                parameter: "first_order_alpha",
                other: "taps",
                reason: "the feedback path holds one filter: pass an FIR's taps or the first-order low-pass's alpha",
            }));
        }
    };
    // A negative count is refused with the core's own words, not as an overflow.
    let delay = usize::try_from(delay).map_err(|_| {
        core_error(Error::OutOfRange {
            parameter: "delay",
            value: delay as f64,
            allowed: "0 to 32 samples (stability::MAX_DELAY)",
        })
    })?;
    SampledLoop::new(ke, dt, delay, &feedback).py()
}

/// Whether the sampled closed loop is asymptotically stable (every pole strictly inside the unit
/// circle), by the Routh–Hurwitz sign test on its bilinear image; ki = 0 is not (the integrator's
/// pole is exactly on z = 1). The loop: the Tustin admittance (13) with m, b, k, ki, the spring
/// `ke`, `delay` samples between command and measurement, and the law acting on the force through
/// the FIR `taps` (newest sample first) or the first-order low-pass
/// y(n) = y(n−1) + α (x(n) − y(n−1)) with α = `first_order_alpha`, or unfiltered.
#[pyfunction(name = "sampled_loop_stable")]
#[pyo3(signature = (m, b, k, ki, ke, dt, delay = 1, taps = None, first_order_alpha = None))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn stable(
    m: f64,
    b: f64,
    k: f64,
    ki: f64,
    ke: f64,
    dt: f64,
    delay: i64,
    taps: Option<Vec<f64>>,
    first_order_alpha: Option<f64>,
) -> PyResult<bool> {
    let l = sampled_loop(ke, dt, delay, taps, first_order_alpha)?;
    l.is_stable(&AxisParams::new(m, b, k, ki).py()?).py()
}

/// The largest pole modulus max |z| of the sampled closed loop (the loop of
/// `sampled_loop_stable`), to about 2e-13 near 1, by bisection on the sign test.
#[pyfunction(name = "sampled_loop_pole_radius")]
#[pyo3(signature = (m, b, k, ki, ke, dt, delay = 1, taps = None, first_order_alpha = None))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn pole_radius(
    m: f64,
    b: f64,
    k: f64,
    ki: f64,
    ke: f64,
    dt: f64,
    delay: i64,
    taps: Option<Vec<f64>>,
    first_order_alpha: Option<f64>,
) -> PyResult<f64> {
    let l = sampled_loop(ke, dt, delay, taps, first_order_alpha)?;
    l.pole_radius(&AxisParams::new(m, b, k, ki).py()?).py()
}

/// The largest ki for which the sampled loop with m, b, k is stable (the upper end of the stable
/// interval starting at ki = 0+): the scan and bisection of `iaac.analysis.discrete_ki_bound`
/// on the sign test, to relative tolerance `rtol`; 0.0 when no scanned ki is stable, inf when
/// none destabilizes it.
#[pyfunction(name = "sampled_loop_ki_bound")]
#[pyo3(signature = (m, b, k, ke, dt, delay = 1, taps = None, first_order_alpha = None, rtol = DEFAULT_RTOL))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn ki_bound(
    py: Python<'_>,
    m: f64,
    b: f64,
    k: f64,
    ke: f64,
    dt: f64,
    delay: i64,
    taps: Option<Vec<f64>>,
    first_order_alpha: Option<f64>,
    rtol: f64,
) -> PyResult<f64> {
    let l = sampled_loop(ke, dt, delay, taps, first_order_alpha)?;
    py.detach(|| l.ki_bound(m, b, k, rtol)).py()
}

/// The smallest damping b ≤ `b_max` at which every pole of the sampled loop with m, k, ki lies
/// strictly inside |z| < `max_radius` (1: stable; below 1: a margin), found by a geometric scan
/// down from `b_max` and bisection to `rtol`; None when `b_max` does not achieve it.
#[pyfunction(name = "sampled_loop_b_floor")]
#[pyo3(signature = (m, k, ki, ke, dt, b_max, delay = 1, taps = None, first_order_alpha = None, max_radius = 1.0, rtol = DEFAULT_RTOL))]
// One parameter per argument of the Python signature above.
#[allow(clippy::too_many_arguments)]
pub fn b_floor(
    py: Python<'_>,
    m: f64,
    k: f64,
    ki: f64,
    ke: f64,
    dt: f64,
    b_max: f64,
    delay: i64,
    taps: Option<Vec<f64>>,
    first_order_alpha: Option<f64>,
    max_radius: f64,
    rtol: f64,
) -> PyResult<Option<f64>> {
    let l = sampled_loop(ke, dt, delay, taps, first_order_alpha)?;
    py.detach(|| l.b_floor(m, k, ki, max_radius, b_max, rtol))
        .py()
}

/// Adds the four functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(stable, m)?)?;
    m.add_function(wrap_pyfunction!(pole_radius, m)?)?;
    m.add_function(wrap_pyfunction!(ki_bound, m)?)?;
    m.add_function(wrap_pyfunction!(b_floor, m)?)?;
    Ok(())
}
