//! Float64 drift of the two realizations of the law against an extended-precision evaluation of
//! the same law, open loop and closed through a spring: the measurement behind `iaac reproduce`'s
//! accuracy section (the paper's claim that (14) "improves calculation accuracy").
//!
//! The yardstick is iaac-core's double-double reference (`src/admittance/reference.rs`, the one
//! its accuracy tests and `examples/accuracy.rs` use), included by path as the example does, so
//! that the test-only module stays out of iaac-core's public API.

#[path = "../../iaac-core/src/admittance/reference.rs"]
#[allow(dead_code)]
mod reference;

use iaac_core::AxisLaw;
use iaac_core::admittance::{AxisParams, Cascade, DirectForm};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use reference::{CascadeRef, DirectRef, RelErr, WhiteNoise};
use twofloat::TwoFloat;

use crate::errors::{IntoPyResult, value_error};

/// One closed loop with the one-sample delay, in float64: x(n) = xr(n−1), f = ke (xe − x) with
/// xe = xd = 0 (a bilateral spring, the paper's linear model), ef = f + w(n) − fd.
struct Loop64<L: AxisLaw> {
    law: L,
    xr: f64,
}

impl<L: AxisLaw> Loop64<L> {
    fn step(&mut self, ke: f64, fd: f64, w: f64) -> f64 {
        let f = ke * (0.0 - self.xr);
        self.xr = self.law.step(f + w - fd);
        self.xr
    }
}

/// The same loop around a double-double law: x and f are carried in double-double; the force
/// error enters the reference law rounded to float64 (its input type), a per-sample rounding of
/// relative size 1e-16 that the stable loop does not accumulate.
struct LoopRef<S: FnMut(f64) -> TwoFloat> {
    step: S,
    xr: TwoFloat,
}

impl<S: FnMut(f64) -> TwoFloat> LoopRef<S> {
    fn step(&mut self, ke: f64, fd: f64, w: f64) -> TwoFloat {
        let f = -(self.xr * ke);
        let ef = f64::from(f + w - fd);
        self.xr = (self.step)(ef);
        self.xr
    }
}

/// Drift per checkpoint of the direct form, the cascade and the yardstick, and max |ref|.
type Drift = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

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
    let direct = DirectForm::new(p, dt).py()?;
    let cascade = Cascade::new(p, dt).py()?;
    if checkpoints.is_empty() {
        return Err(value_error("checkpoints", "must hold at least one time"));
    }
    let mut last = 0.0;
    for &t in &checkpoints {
        if !(t.is_finite() && t > last) {
            return Err(value_error(
                "checkpoints",
                format!("= {t} must be finite, > 0 and increasing"),
            ));
        }
        last = t;
    }
    if !(noise.is_finite() && noise >= 0.0) {
        return Err(value_error(
            "noise",
            format!("= {noise} must be finite and >= 0"),
        ));
    }
    if !fd.is_finite() {
        return Err(value_error("fd", format!("= {fd} must be finite")));
    }
    if let Some(ke) = ke
        && !(ke.is_finite() && ke > 0.0)
    {
        return Err(value_error("ke", format!("= {ke} must be finite and > 0")));
    }
    let ends: Vec<u64> = checkpoints
        .iter()
        .map(|t| (t / dt).round() as u64)
        .collect();
    let (direct_err, cascade_err, cross_err, scale): Drift = py.detach(|| {
        let mut e_direct = RelErr::default();
        let mut e_cascade = RelErr::default();
        let mut e_cross = RelErr::default();
        let mut out: Drift = (Vec::new(), Vec::new(), Vec::new(), 0.0);
        let mut w = WhiteNoise::new(seed);
        let mut n = 0u64;
        let mut direct_ref = DirectRef::new(m, b, k, ki, dt);
        let mut cascade_ref = CascadeRef::new(m, b, k, ki, dt);
        match ke {
            None => {
                let (mut direct, mut cascade) = (direct, cascade);
                for &end in &ends {
                    while n < end {
                        let ef = noise * w.sample();
                        let r = direct_ref.step(ef);
                        out.3 = f64::max(out.3, f64::from(r).abs());
                        e_direct.add(direct.step(ef), r);
                        e_cascade.add(cascade.step(ef), r);
                        e_cross.add_wide(cascade_ref.step(ef), r);
                        n += 1;
                    }
                    out.0.push(e_direct.get());
                    out.1.push(e_cascade.get());
                    out.2.push(e_cross.get());
                }
            }
            Some(ke) => {
                let mut direct = Loop64 {
                    law: direct,
                    xr: 0.0,
                };
                let mut cascade = Loop64 {
                    law: cascade,
                    xr: 0.0,
                };
                let zero = TwoFloat::from(0.0);
                let mut reference = LoopRef {
                    step: |e| direct_ref.step(e),
                    xr: zero,
                };
                let mut cross = LoopRef {
                    step: |e| cascade_ref.step(e),
                    xr: zero,
                };
                for &end in &ends {
                    while n < end {
                        let wn = noise * w.sample();
                        let r = reference.step(ke, fd, wn);
                        out.3 = f64::max(out.3, f64::from(r).abs());
                        e_direct.add(direct.step(ke, fd, wn), r);
                        e_cascade.add(cascade.step(ke, fd, wn), r);
                        e_cross.add_wide(cross.step(ke, fd, wn), r);
                        n += 1;
                    }
                    out.0.push(e_direct.get());
                    out.1.push(e_cascade.get());
                    out.2.push(e_cross.get());
                }
            }
        }
        out
    });
    let d = PyDict::new(py);
    d.set_item("t", checkpoints)?;
    d.set_item("direct", direct_err)?;
    d.set_item("cascade", cascade_err)?;
    d.set_item("reference_cross", cross_err)?;
    d.set_item("scale", scale)?;
    Ok(d)
}
