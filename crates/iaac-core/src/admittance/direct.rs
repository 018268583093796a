//! Eq. (14) verbatim: the fused third-order direct form.

use super::coefficients::Coefficients;
use super::dot2::{Split, dot2};
use super::params::{AxisParams, PLAIN_NAMES, ParamNames, check_dt, refuse_u_max};
use crate::AxisLaw;

/// The paper's difference equation (14), a third-order direct form (type I) on the histories
/// ef(n−1..n−3) and ex(n−1..n−3):
///
/// ex(n) = Σ_{i=0..3} num_i ef(n−i) − Σ_{i=1..3} den_i ex(n−i), num = T²/(2 a0)·b, den = a/a0.
///
/// The seven products are summed with a compensated dot product (Dot2; see the private module `dot2`): the only rounding
/// left in a sample is that of the stored coefficients (13) and one rounding of ex(n). That makes
/// it at least as accurate as `scipy.signal.lfilter` on the same coefficients, whose transposed
/// form rounds several times per sample; what remains — the coefficients' own rounding — is the
/// trap below, and no evaluation order removes it.
///
/// Kept as an option for comparison with the paper. It is fragile in float64: with k = 0 its two
/// poles at z = 1 are perturbed by coefficient rounding and the response drifts from the exact
/// law (docs/design.md §2.8, `examples/accuracy.rs`). It cannot saturate u (eq. (10)) because u does not
/// exist in it; a `u_max` is refused with [`crate::Error::Conflict`].
#[derive(Debug, Clone, PartialEq)]
pub struct DirectForm {
    params: AxisParams,
    coeffs: Coefficients,
    /// num_0..3 and −den_1..3, split once for [`dot2`].
    weights: [Split; 7],
    /// ef(n), ef(n−1), ef(n−2), ef(n−3), ex(n−1), ex(n−2), ex(n−3), split as they arrive; slot
    /// 0 is written with the new sample at each step.
    history: [Split; 7],
}

/// The coefficients of (14) in the order of the history: num_0..3, then −den_1..3.
fn weights(c: &Coefficients) -> [Split; 7] {
    let (n, d) = (c.num(), c.den());
    [n[0], n[1], n[2], n[3], -d[1], -d[2], -d[3]].map(Split::new)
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
            weights: weights(&coeffs),
            history: [Split::default(); 7],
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
        self.weights = weights(&self.coeffs);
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

    /// Continues from ex = `x` moving at ėx = `v` (back-calculation, as
    /// [`super::Cascade::continue_from`]): the output history becomes the straight line through
    /// x with slope v, ex(n−i) = x − (i − 1)·v·T; the ef history is kept.
    pub fn continue_from(&mut self, x: f64, v: f64) {
        let step = v * self.coeffs.dt();
        for i in 0..3 {
            self.history[4 + i] = Split::new(x - i as f64 * step);
        }
    }
}

impl AxisLaw for DirectForm {
    /// Eq. (14).
    #[inline(always)]
    fn step(&mut self, ef: f64) -> f64 {
        let h = &mut self.history;
        h[0] = Split::new(ef);
        let ex = dot2(&self.weights, h);
        // Shift: ef(n−1..n−3) ← ef(n..n−2), ex(n−1..n−3) ← ex(n..n−2).
        h.copy_within(4..6, 5);
        h[4] = Split::new(ex);
        h.copy_within(0..3, 1);
        ex
    }

    fn reset(&mut self) {
        self.history = [Split::default(); 7];
    }
}
