//! Eq. (14) verbatim: the fused third-order direct form.

use super::coefficients::Coefficients;
use super::params::{AxisParams, PLAIN_NAMES, ParamNames, check_dt, refuse_u_max};
use crate::AxisLaw;

/// The paper's difference equation (14), a third-order direct form (type I) on the histories
/// ef(n−1..n−3) and ex(n−1..n−3):
///
/// ex(n) = Σ_{i=0..3} num_i ef(n−i) − Σ_{i=1..3} den_i ex(n−i), num = T²/(2 a0)·b, den = a/a0.
///
/// Kept as an option for comparison with the paper. It is fragile in float64: with k = 0 its two
/// poles at z = 1 are perturbed by coefficient rounding and the response drifts from the exact
/// law (DESIGN §2.8, `examples/accuracy.rs`). It cannot saturate u (eq. (10)) because u does not
/// exist in it; a `u_max` is refused with [`crate::Error::Conflict`].
#[derive(Debug, Clone, PartialEq)]
pub struct DirectForm {
    params: AxisParams,
    coeffs: Coefficients,
    /// ef(n−1), ef(n−2), ef(n−3).
    ef: [f64; 3],
    /// ex(n−1), ex(n−2), ex(n−3).
    ex: [f64; 3],
}

impl DirectForm {
    /// The direct form at rest; refuses invalid parameters, `dt` ≤ 0 and any `u_max`.
    pub fn new(params: AxisParams, dt: f64) -> crate::Result<Self> {
        Self::new_as(params, dt, &PLAIN_NAMES)
    }

    pub(crate) fn new_as(params: AxisParams, dt: f64, names: &ParamNames) -> crate::Result<Self> {
        let dt = check_dt(dt)?;
        params.validate_as(names)?;
        refuse_u_max(names[4], &params)?;
        let coeffs = Coefficients::of(&params, dt)?;
        Ok(Self {
            params,
            coeffs,
            ef: [0.0; 3],
            ex: [0.0; 3],
        })
    }

    /// New parameters between samples. The histories are kept, so the output continues from
    /// the last ex values; refuses invalid parameters and any `u_max`.
    pub fn set_params(&mut self, params: AxisParams) -> crate::Result<()> {
        self.set_params_as(params, &PLAIN_NAMES)
    }

    pub(crate) fn set_params_as(
        &mut self,
        params: AxisParams,
        names: &ParamNames,
    ) -> crate::Result<()> {
        params.validate_as(names)?;
        refuse_u_max(names[4], &params)?;
        self.coeffs = Coefficients::of(&params, self.coeffs.dt())?;
        self.params = params;
        Ok(())
    }

    /// The parameters in use.
    pub fn params(&self) -> AxisParams {
        self.params
    }

    /// The coefficients (13) in use.
    pub fn coefficients(&self) -> Coefficients {
        self.coeffs
    }

    /// The sample period.
    pub fn dt(&self) -> f64 {
        self.coeffs.dt()
    }
}

impl AxisLaw for DirectForm {
    /// Eq. (14).
    #[inline(always)]
    fn step(&mut self, ef: f64) -> f64 {
        let n = self.coeffs.num();
        let d = self.coeffs.den();
        let [e1, e2, e3] = self.ef;
        let [x1, x2, x3] = self.ex;
        let ex =
            (n[0] * ef + n[1] * e1 + n[2] * e2 + n[3] * e3) - (d[1] * x1 + d[2] * x2 + d[3] * x3);
        self.ef = [ef, e1, e2];
        self.ex = [ex, x1, x2];
        ex
    }

    fn reset(&mut self) {
        self.ef = [0.0; 3];
        self.ex = [0.0; 3];
    }
}
