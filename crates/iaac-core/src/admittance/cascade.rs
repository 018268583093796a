//! The two-stage realization: trapezoidal integrator → saturation with anti-windup →
//! second-order Tustin admittance.

use super::params::{AxisParams, PLAIN_NAMES, ParamNames, check_dt};
use super::section::Section;
use crate::AxisLaw;

/// The default realization of the law (9)/(10), in the order of the paper's Figure 3:
///
/// 1. z(n) = z(n−1) + T/2 (ki ef(n) + ki ef(n−1)): trapezoidal (Tustin) integral of ki·ef. The
///    integrand is ki·ef, not ef, so a change of ki leaves z — and u — continuous (bumpless).
/// 2. u(n) = ef(n) + z(n), saturated to |u| ≤ u_max (eq. (10)).
/// 3. m ëx + b ėx + k ex = sat(u) by the trapezoidal rule on the physical states ex, ėx, which
///    is the Tustin map of 1/(m s² + b s + k); a change of m, b, k keeps ex and ėx (bumpless).
///
/// Without saturation this is the same law as eq. (14) in exact arithmetic (the product of the
/// two Tustin maps is (13)); in float64 it stays within ~1e-12 of an extended-precision
/// evaluation of the law over an hour at 1 kHz with k = 0, where (14) drifts (see
/// `examples/accuracy.rs`).
///
/// **Anti-windup** (conditional integration plus clamping): when the integrator step would drive
/// u beyond u_max, z integrates only up to the value that puts u on the bound (z = ±u_max − ef)
/// — or holds, if it is already past it because ef alone is large; and z is always kept in
/// [−u_max, u_max], so the integral never stores more than the saturation can pass. After a long
/// saturated episode the stored integral is exactly what holds u at the bound, so the command
/// reverses as soon as ef does (no windup delay, no impact spike from a wound-up integrator).
#[derive(Debug, Clone, PartialEq)]
pub struct Cascade {
    pub(super) params: AxisParams,
    pub(super) dt: f64,
    /// (T/2)·ki: the trapezoid's weight of one sample of ef.
    pub(super) h_ki: f64,
    /// Saturation bound, +∞ without saturation.
    pub(super) bound: f64,
    /// Whether a bound is set (skips the anti-windup logic when not).
    pub(super) limited: bool,
    pub(super) section: Section,
    /// Integral state z(n−1) = ki ∫ ef.
    pub(super) z: f64,
    /// Half-trapezoid (T/2)·ki·ef(n−1) of the previous sample, with the ki of that sample.
    pub(super) half_prev: f64,
    /// Last (saturated) input of the admittance.
    pub(super) u: f64,
    /// Whether the last u was clipped.
    pub(super) saturated: bool,
}

impl Cascade {
    /// The cascade at rest; refuses invalid parameters and `dt` ≤ 0.
    pub fn new(params: AxisParams, dt: f64) -> crate::Result<Self> {
        Self::new_as(params, dt, &PLAIN_NAMES)
    }

    pub(crate) fn new_as(params: AxisParams, dt: f64, names: &ParamNames) -> crate::Result<Self> {
        let dt = check_dt(dt)?;
        params.validate_as(names)?;
        Ok(Self {
            params,
            dt,
            h_ki: 0.5 * dt * params.ki,
            bound: params.bound(),
            limited: params.u_max.is_some(),
            section: Section::new(params.m, params.b, params.k, dt),
            z: 0.0,
            half_prev: 0.0,
            u: 0.0,
            saturated: false,
        })
    }

    /// New parameters between samples, bumpless: ex and ėx are kept, and with integral action
    /// (ki > 0) the integral z takes up the change of the damping and spring forces,
    /// z += Δb·ėx + Δk·ex, so that m ëx = u − b ėx − k ex is unchanged too: a switch at
    /// equilibrium starts no transient, and the integral then settles the new equilibrium at
    /// its own pace (with ki = 0 there is no integral to absorb it and z is kept). A lower u_max
    /// clamps z into the new bound, which moves u but not ex. Refuses invalid parameters.
    pub fn set_params(&mut self, params: AxisParams) -> crate::Result<()> {
        self.set_params_as(params, &PLAIN_NAMES)
    }

    pub(crate) fn set_params_as(
        &mut self,
        params: AxisParams,
        names: &ParamNames,
    ) -> crate::Result<()> {
        params.validate_as(names)?;
        if params.ki > 0.0 {
            let (x, v) = (self.section.x(), self.section.v());
            let absorbed = (params.b - self.params.b) * v + (params.k - self.params.k) * x;
            if absorbed.is_finite() {
                self.z += absorbed;
                self.section.shift_input(absorbed);
            }
        }
        self.params = params;
        self.h_ki = 0.5 * self.dt * params.ki;
        self.bound = params.bound();
        self.limited = params.u_max.is_some();
        self.saturated &= self.limited;
        self.section.set(params.m, params.b, params.k);
        self.z = clip(self.z, self.bound);
        Ok(())
    }

    /// The parameters in use.
    pub fn params(&self) -> AxisParams {
        self.params
    }

    /// The sample period.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The last input of the admittance stage, sat(ef + z) (for telemetry).
    pub fn u(&self) -> f64 {
        self.u
    }

    /// The integral state z = ki ∫ ef after the last sample.
    pub fn integral(&self) -> f64 {
        self.z
    }

    /// Whether u_max was active in the last sample: u was clipped or the integration was
    /// limited by the anti-windup.
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// The velocity ėx after the last sample.
    pub fn velocity(&self) -> f64 {
        self.section.v()
    }

    /// Continues from ex = `x`, ėx = `v` (back-calculation): when a limit downstream (the
    /// engine's bound on the reference's speed and acceleration) let the output move less than
    /// the law asked, the law carries on from where the output really is, so it never stores a
    /// velocity the arm did not have. The integral is kept.
    pub fn continue_from(&mut self, x: f64, v: f64) {
        self.section.continue_from(x, v);
    }
}

/// Clamps to [−bound, bound], letting NaN through (so a bad input stays visible).
#[inline(always)]
fn clip(u: f64, bound: f64) -> f64 {
    if u > bound {
        bound
    } else if u < -bound {
        -bound
    } else {
        u
    }
}

/// The integral, the input and whether u_max was active, for a sample whose trial step (z_try,
/// u_try = ef + z_try) left the bound: shared by [`Cascade`] and the lanes of
/// [`super::lanes::CascadeLanes`], so both round alike.
///
/// Conditional integration: a step that would drive u past the bound integrates only up to the
/// bound (z = ±u_max − ef) and never unwinds z on account of a large ef alone.
#[inline(always)]
pub(super) fn saturate(
    ef: f64,
    z_old: f64,
    z_try: f64,
    u_try: f64,
    bound: f64,
) -> (f64, f64, bool) {
    let (z, winds) = if u_try > bound && z_try > z_old {
        (z_old.max(bound - ef), true)
    } else if u_try < -bound && z_try < z_old {
        (z_old.min(-bound - ef), true)
    } else {
        (z_try, false)
    };
    let z_lim = clip(z, bound);
    let u_raw = ef + z_lim;
    let u = clip(u_raw, bound);
    (z_lim, u, winds || z_lim != z || u != u_raw)
}

impl AxisLaw for Cascade {
    #[inline(always)]
    fn step(&mut self, ef: f64) -> f64 {
        let half = self.h_ki * ef;
        let z_old = self.z;
        // z(n) = z(n−1) + T/2 (ki ef(n) + ki ef(n−1)), each half with its own sample's ki.
        let z_try = z_old + (half + self.half_prev);
        self.half_prev = half;
        if !self.limited {
            self.z = z_try;
            self.u = ef + z_try;
            return self.section.step(self.u);
        }
        let bound = self.bound;
        let u_try = ef + z_try;
        if u_try.abs() <= bound && z_try.abs() <= bound {
            // Inside the bound (the usual case): the linear law.
            self.z = z_try;
            self.u = u_try;
            self.saturated = false;
            return self.section.step(u_try);
        }
        let (z, u, saturated) = saturate(ef, z_old, z_try, u_try, bound);
        self.z = z;
        self.u = u;
        self.saturated = saturated;
        self.section.step(u)
    }

    fn reset(&mut self) {
        self.section.reset();
        self.z = 0.0;
        self.half_prev = 0.0;
        self.u = 0.0;
        self.saturated = false;
    }
}
