//! The sampled force loop of one axis and its verdicts: stable, every pole within a radius, the
//! largest pole radius.

use super::feedback::Feedback;
use super::hurwitz::{circle_parameter, circle_radius, is_hurwitz, is_inside_circle};
use super::poly::Poly;
use super::{MAX_DELAY, RADIUS_TOLERANCE};
use crate::admittance::AxisParams;
use crate::error::{Error, positive};

/// The structure of one axis' sampled force loop — contact stiffness, control period,
/// measurement delay and feedback filter — against which gain sets are judged.
///
/// The law is the Tustin image of the admittance (12), H(s) = (s + ki)/(s (m s² + b s + k)), as
/// eq. (13) discretizes it; the contact is the spring f = ke (xe − x) of (15) with ideal position
/// tracking; the force read at sample n answers the command sent `delay` samples before; the law
/// acts on that force through the filter G(z). With L(z) = ke z⁻ᵈ H(z) the closed loop is
/// F/Fd = L/(1 + L G), and its poles are the roots of its characteristic polynomial.
///
/// That polynomial is formed in the bilinear variable p = (z − 1)/(z + 1): Tustin is s = p/h with
/// h = dt/2, z⁻¹ = (1 − p)/(1 + p), so with G = Ng/Dg (see [`Feedback`])
///
/// ```text
/// P(p) = (1 + p)ᵈ Dg(p) · p (m p² + b h p + k h²)  +  ke h² (1 − p)ᵈ Ng(p) · (p + ki h)
/// ```
///
/// exactly, of degree d + N − 1 + 3, with its coefficients computed from the gains without
/// cancellation; |z| < 1 iff Re p < 0. Construction forms the two gain-independent factors once
/// ((1 + p)ᵈ Dg and ke h² (1 − p)ᵈ Ng), so that judging a gain set costs O(n) to assemble P plus
/// the sign test, with nothing allocated: a value can be built once and consulted at a low rate
/// from a real-time thread. Every method is deterministic (plain float64 arithmetic in a fixed
/// order, no iteration that depends on convergence).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledLoop {
    ke: f64,
    dt: f64,
    delay: usize,
    /// (1 + p)ᵈ Dg(p): multiplies the admittance's denominator.
    lead: Poly,
    /// ke h² (1 − p)ᵈ Ng(p): multiplies the admittance's numerator.
    lag: Poly,
    /// The filter, for the loop's frequency response.
    pub(crate) feedback: Feedback,
}

impl SampledLoop {
    /// The loop with contact stiffness `ke` (> 0), period `dt` (> 0), `delay` whole samples of
    /// measurement delay (at most [`MAX_DELAY`]; 1 for a real loop, 0 for the exact Tustin image
    /// of the continuous loop (17)) and the filter `feedback`.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] or [`Error::NotFinite`] naming `ke`, `dt` or `delay`; `NotFinite`
    /// naming `ke` when ke h² overflows.
    pub fn new(ke: f64, dt: f64, delay: usize, feedback: &Feedback) -> crate::Result<Self> {
        let ke = positive("ke", ke)?;
        let dt = positive("dt", dt)?;
        if delay > MAX_DELAY {
            return Err(Error::OutOfRange {
                parameter: "delay",
                value: delay as f64,
                allowed: "0 to 32 samples (stability::MAX_DELAY)",
            });
        }
        let h = 0.5 * dt;
        let gain = ke * h * h;
        if !gain.is_finite() {
            return Err(Error::NotFinite {
                parameter: "ke",
                value: gain,
            });
        }
        let mut lead = feedback.den;
        let mut lag = Poly::constant(0.0);
        lag.add_scaled(&feedback.num, gain, 0);
        for _ in 0..delay {
            lead.mul_linear(1.0, 1.0);
            lag.mul_linear(1.0, -1.0);
        }
        Ok(Self {
            ke,
            dt,
            delay,
            lead,
            lag,
            feedback: *feedback,
        })
    }

    /// The contact stiffness ke (N/m).
    pub fn ke(&self) -> f64 {
        self.ke
    }

    /// The control period (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The measurement delay, in samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// The number of closed-loop poles: 3 + delay + the filter's order.
    pub fn degree(&self) -> usize {
        self.lead.degree() + 3
    }

    /// The characteristic polynomial P(p) for the gains m, b, k, ki (unvalidated): coefficient
    /// by coefficient, m·lead·p³ + b h·lead·p² + k h²·lead·p + lag·p + ki h·lag (see the type's
    /// docs).
    ///
    /// Always summed in this one order, whichever gain a search varies, so that a search's verdict
    /// at a gain and [`SampledLoop::is_stable`] at the same gain are the same arithmetic, bit for
    /// bit (the bound a search returns is then judged stable by every entry point).
    pub(crate) fn polynomial(&self, m: f64, b: f64, k: f64, ki: f64) -> Poly {
        let h = 0.5 * self.dt;
        let hh = h * h;
        let lead = |i: usize, shift: usize| i.checked_sub(shift).map_or(0.0, |j| self.lead.get(j));
        Poly::from_fn(self.degree() + 1, |i| {
            let lag_p = i.checked_sub(1).map_or(0.0, |j| self.lag.get(j));
            m * lead(i, 3)
                + b * (h * lead(i, 2))
                + k * (hh * lead(i, 1))
                + lag_p
                + ki * (h * self.lag.get(i))
        })
    }

    /// The characteristic polynomial in p for a gain set, validated and finite.
    pub(crate) fn characteristic(&self, gains: &AxisParams) -> crate::Result<Poly> {
        gains.validate()?;
        let p = self.polynomial(gains.m, gains.b, gains.k, gains.ki);
        if let Some(&v) = p.coefficients().iter().find(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                parameter: "characteristic polynomial",
                value: v,
            });
        }
        Ok(p)
    }

    /// Whether the closed loop with these gains is asymptotically stable: every pole strictly
    /// inside the unit circle (`gains.u_max` plays no part: this is the linear loop).
    ///
    /// Decided by the Routh–Hurwitz sign test on P(p), no root found. ki = 0 puts the
    /// integrator's pole exactly on z = 1 (P(0) = 0) and is reported unstable.
    ///
    /// # Errors
    /// Invalid gains (as [`AxisParams::validate`]); a characteristic polynomial that overflows.
    pub fn is_stable(&self, gains: &AxisParams) -> crate::Result<bool> {
        Ok(is_hurwitz(self.characteristic(gains)?.coefficients()))
    }

    /// Whether every pole lies strictly inside the circle |z| < `radius`: the stability verdict
    /// with a margin (`radius` = 1 is [`SampledLoop::is_stable`] exactly).
    ///
    /// # Errors
    /// As [`SampledLoop::is_stable`]; `radius` not finite and > 0.
    pub fn poles_within(&self, gains: &AxisParams, radius: f64) -> crate::Result<bool> {
        let radius = positive("radius", radius)?;
        let p = self.characteristic(gains)?;
        Ok(is_inside_circle(p.coefficients(), circle_parameter(radius)))
    }

    /// The largest pole modulus max |z| of the closed loop (< 1: stable), to about 2e-13 near 1.
    ///
    /// Found by bisection on [`SampledLoop::poles_within`] over the map parameter
    /// α = (ρ − 1)/(ρ + 1) ∈ (−1, 1), starting from the verdict at ρ = 1: about 43 sign tests,
    /// deterministic, nothing allocated. The result is the smallest radius found to contain every
    /// pole, so it is never below the true radius by more than rounding; a stable loop whose
    /// slowest pole lies within the tolerance of the unit circle is reported as 1.0 (decide
    /// stability with [`SampledLoop::is_stable`], not with this). ∞ when the poles lie beyond
    /// about 1e13.
    ///
    /// # Errors
    /// As [`SampledLoop::is_stable`].
    pub fn pole_radius(&self, gains: &AxisParams) -> crate::Result<f64> {
        let p = self.characteristic(gains)?;
        let c = p.coefficients();
        // inside(hi) holds (or hi = 1, ρ = ∞, not yet shown); inside(lo) fails (or lo = −1, ρ = 0).
        let (mut lo, mut hi) = if is_hurwitz(c) {
            (-1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        while hi - lo > RADIUS_TOLERANCE {
            let mid = 0.5 * (lo + hi);
            if is_inside_circle(c, mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(if hi >= 1.0 {
            f64::INFINITY
        } else {
            circle_radius(hi)
        })
    }
}
