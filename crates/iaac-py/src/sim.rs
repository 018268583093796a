//! `iaac._core.simulate`: the closed-loop simulator of the paper's section 4 loop (Fig. 6), with
//! the one-sample measurement delay, on one axis or six.

use iaac_core::admittance::{Cascade, DirectForm, Realization};
use iaac_core::sim::{FilterSpec, Scenario, Scenario6, simulate, simulate6};
use iaac_core::{AxisLaw, SixAxisLaw, Vector6};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::admittance::PyIntegralAdmittance;
use crate::baselines::{PyAdaptivePosition, PyAdaptiveVelocity, PyClassicalAdmittance};
use crate::convert::{self, per_axis};
use crate::errors::{IntoPyResult, type_error, value_error};
use crate::filter::{PyFirFilter, PyFirstOrderLowPass};
use crate::profile::{profile_arg, profiles6};

type BoxedAxisLaw = Box<dyn AxisLaw + Send>;
type BoxedSixAxisLaw = Box<dyn SixAxisLaw + Send>;

fn law_type_error(law: &Bound<'_, PyAny>) -> PyErr {
    type_error(
        "law",
        "an iaac.IntegralAdmittance, ClassicalAdmittance, AdaptivePosition or AdaptiveVelocity",
        &law.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default(),
    )
}

/// A fresh copy (at rest) of one axis of a Python law object.
fn axis_law(law: &Bound<'_, PyAny>, axis: usize) -> PyResult<BoxedAxisLaw> {
    if let Ok(l) = law.cast::<PyIntegralAdmittance>() {
        let l = l.borrow();
        let p = l.inner.params(axis).py()?;
        let dt = l.inner.dt();
        return Ok(match l.inner.realization() {
            Realization::Cascade => Box::new(Cascade::new(p, dt).py()?),
            Realization::Direct => Box::new(DirectForm::new(p, dt).py()?),
        });
    }
    if let Ok(l) = law.cast::<PyClassicalAdmittance>() {
        return Ok(Box::new(l.borrow().inner.axis(axis).py()?.clone()));
    }
    if let Ok(l) = law.cast::<PyAdaptivePosition>() {
        return Ok(Box::new(l.borrow().inner.axis(axis).py()?.clone()));
    }
    if let Ok(l) = law.cast::<PyAdaptiveVelocity>() {
        return Ok(Box::new(l.borrow().inner.axis(axis).py()?.clone()));
    }
    Err(law_type_error(law))
}

/// A fresh copy (at rest) of a six-axis Python law object.
fn six_axis_law(law: &Bound<'_, PyAny>) -> PyResult<BoxedSixAxisLaw> {
    let mut out: BoxedSixAxisLaw = if let Ok(l) = law.cast::<PyIntegralAdmittance>() {
        Box::new(l.borrow().inner.clone())
    } else if let Ok(l) = law.cast::<PyClassicalAdmittance>() {
        Box::new(l.borrow().inner.clone())
    } else if let Ok(l) = law.cast::<PyAdaptivePosition>() {
        Box::new(l.borrow().inner.clone())
    } else if let Ok(l) = law.cast::<PyAdaptiveVelocity>() {
        Box::new(l.borrow().inner.clone())
    } else {
        return Err(law_type_error(law));
    };
    out.reset();
    Ok(out)
}

/// The sample period a law object was made for.
fn law_dt(law: &Bound<'_, PyAny>) -> PyResult<f64> {
    if let Ok(l) = law.cast::<PyIntegralAdmittance>() {
        return Ok(l.borrow().inner.dt());
    }
    if let Ok(l) = law.cast::<PyClassicalAdmittance>() {
        return Ok(l.borrow().inner.axis(0).py()?.dt());
    }
    if let Ok(l) = law.cast::<PyAdaptivePosition>() {
        return Ok(l.borrow().inner.axis(0).py()?.dt());
    }
    if let Ok(l) = law.cast::<PyAdaptiveVelocity>() {
        return Ok(l.borrow().inner.axis(0).py()?.dt());
    }
    Err(law_type_error(law))
}

/// The loop's period: the law's, or `dt` when it is the law's too (a law runs at the period it
/// was made for; a loop at another would silently change its gains).
fn loop_dt(law: &Bound<'_, PyAny>, dt: Option<f64>) -> PyResult<f64> {
    let own = law_dt(law)?;
    match dt {
        Some(dt) if (dt - own).abs() > 1e-12 * own => Err(value_error(
            "dt",
            format!(
                "= {dt} differs from the law's dt = {own}; allowed: the law's own period \
                     (omit dt, or make the law with dt = {dt})"
            ),
        )),
        _ => Ok(own),
    }
}

/// The filter's sample rate must be the loop's.
fn check_filter_rate(filter: Option<&Bound<'_, PyAny>>, dt: f64) -> PyResult<()> {
    let Some(f) = filter.filter(|f| !f.is_none()) else {
        return Ok(());
    };
    let rate = if let Ok(fir) = f.cast::<PyFirFilter>() {
        fir.borrow().design.sample_rate_hz()
    } else if let Ok(lp) = f.cast::<PyFirstOrderLowPass>() {
        lp.borrow().sample_rate_hz
    } else {
        return Ok(()); // refused by filter_spec, by its type
    };
    let loop_rate = 1.0 / dt;
    if (rate - loop_rate).abs() > 1e-9 * loop_rate {
        return Err(value_error(
            "filter",
            format!(
                "sample_rate_hz = {rate} differs from the loop's {loop_rate} Hz (1/dt); \
                     allowed: a filter designed for the loop's rate"
            ),
        ));
    }
    Ok(())
}

fn filter_spec(filter: Option<&Bound<'_, PyAny>>) -> PyResult<FilterSpec> {
    let Some(f) = filter.filter(|f| !f.is_none()) else {
        return Ok(FilterSpec::None);
    };
    if let Ok(fir) = f.cast::<PyFirFilter>() {
        return Ok(FilterSpec::Fir(fir.borrow().design.clone()));
    }
    if let Ok(lp) = f.cast::<PyFirstOrderLowPass>() {
        return Ok(FilterSpec::FirstOrder {
            cutoff_hz: lp.borrow().cutoff_hz,
        });
    }
    Err(type_error(
        "filter",
        "None, an iaac.FirFilter or an iaac.FirstOrderLowPass",
        &f.get_type().name()?.to_string(),
    ))
}

/// Steps from `duration` (s) or `steps`, never both.
fn length(duration: Option<f64>, steps: Option<i64>) -> PyResult<Option<Length>> {
    match (duration, steps) {
        (Some(_), Some(_)) => Err(value_error(
            "duration",
            "give either `duration` or `steps`, not both",
        )),
        (Some(d), None) => Ok(Some(Length::Seconds(d))),
        (None, Some(n)) if n <= 0 => Err(value_error(
            "steps",
            format!("= {n} is out of range; allowed: an integer >= 1"),
        )),
        (None, Some(n)) => Ok(Some(Length::Steps(n as usize))),
        (None, None) => Ok(None),
    }
}

enum Length {
    Seconds(f64),
    Steps(usize),
}

fn seed(seed: i64) -> PyResult<u64> {
    u64::try_from(seed).map_err(|_| {
        value_error(
            "seed",
            format!("= {seed} is out of range; allowed: 0 to 2**64 - 1"),
        )
    })
}

/// Runs the section 4 loop (Fig. 6) with a fresh copy of `law` and returns its trace as a dict
/// of arrays; with `axis` an int the single-axis loop on that axis of the law, else all six.
#[pyfunction(name = "simulate")]
#[pyo3(signature = (
    law, *, dt = None, duration = None, steps = None, ke = None, contact = "unilateral",
    surface = None, desired_position = None, desired_force = None, noise = None, seed = 0,
    filter = None, initial_position = None, axis = None,
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_py<'py>(
    py: Python<'py>,
    law: &Bound<'py, PyAny>,
    dt: Option<f64>,
    duration: Option<f64>,
    steps: Option<i64>,
    ke: Option<&Bound<'py, PyAny>>,
    contact: &str,
    surface: Option<&Bound<'py, PyAny>>,
    desired_position: Option<&Bound<'py, PyAny>>,
    desired_force: Option<&Bound<'py, PyAny>>,
    noise: Option<&Bound<'py, PyAny>>,
    seed: i64,
    filter: Option<&Bound<'py, PyAny>>,
    initial_position: Option<&Bound<'py, PyAny>>,
    axis: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let contact = crate::environment::contact(contact)?;
    let dt = loop_dt(law, dt)?;
    check_filter_rate(filter, dt)?;
    let filter = filter_spec(filter)?;
    let length = length(duration, steps)?;
    let seed = self::seed(seed)?;
    let out = PyDict::new(py);
    match axis {
        Some(axis) => {
            let axis = convert::axis("axis", axis)?;
            let mut b = Scenario::builder().dt(dt).contact(contact).filter(filter);
            b = match length {
                Some(Length::Seconds(s)) => b.duration(s),
                Some(Length::Steps(n)) => b.steps(n),
                None => b,
            };
            if let Some(ke) = ke {
                b = b.ke(convert::scalar("ke", ke)?);
            }
            if let Some(p) = surface {
                b = b.surface(profile_arg("surface", p)?);
            }
            if let Some(p) = desired_position {
                b = b.desired_position(profile_arg("desired_position", p)?);
            }
            if let Some(p) = desired_force {
                b = b.desired_force(profile_arg("desired_force", p)?);
            }
            if let Some(a) = noise {
                b = b.noise(convert::scalar("noise", a)?, seed);
            }
            if let Some(x0) = initial_position {
                b = b.initial_position(convert::scalar("initial_position", x0)?);
            }
            let scenario = b.build().py()?;
            let mut law = axis_law(law, axis)?;
            let trace = py.detach(|| simulate(law.as_mut(), &scenario));
            for (name, v) in [
                ("t", trace.t),
                ("xe", trace.xe),
                ("xd", trace.xd),
                ("xr", trace.xr),
                ("x", trace.x),
                ("f", trace.f),
                ("f_measured", trace.f_measured),
                ("f_filtered", trace.f_filtered),
                ("fd", trace.fd),
                ("ef", trace.ef),
                ("ex", trace.ex),
            ] {
                out.set_item(name, PyArray1::from_vec(py, v))?;
            }
        }
        None => {
            let mut b = Scenario6::builder().dt(dt).contact(contact).filter(filter);
            b = match length {
                Some(Length::Seconds(s)) => b.duration(s),
                Some(Length::Steps(n)) => b.steps(n),
                None => b,
            };
            if let Some(ke) = ke {
                b = b.ke(Vector6::from(per_axis("ke", ke)?));
            }
            for (name, arg) in [
                ("surface", surface),
                ("desired_position", desired_position),
                ("desired_force", desired_force),
            ] {
                if let Some(p) = arg {
                    for (i, prof) in profiles6(name, p)?.into_iter().enumerate() {
                        b = match name {
                            "surface" => b.surface(i, prof),
                            "desired_position" => b.desired_position(i, prof),
                            _ => b.desired_force(i, prof),
                        };
                    }
                }
            }
            if let Some(a) = noise {
                b = b.noise(Vector6::from(per_axis("noise", a)?), seed);
            }
            if let Some(x0) = initial_position {
                b = b.initial_position(Vector6::from(per_axis("initial_position", x0)?));
            }
            let scenario = b.build().py()?;
            let mut law = six_axis_law(law)?;
            let trace = py.detach(|| simulate6(law.as_mut(), &scenario));
            out.set_item("t", PyArray1::from_vec(py, trace.t))?;
            for (name, v) in [
                ("xe", trace.xe),
                ("xd", trace.xd),
                ("xr", trace.xr),
                ("x", trace.x),
                ("f", trace.f),
                ("f_measured", trace.f_measured),
                ("f_filtered", trace.f_filtered),
                ("fd", trace.fd),
                ("ef", trace.ef),
                ("ex", trace.ex),
            ] {
                out.set_item(name, convert::flat_to_py(py, v, 6))?;
            }
        }
    }
    Ok(out)
}
