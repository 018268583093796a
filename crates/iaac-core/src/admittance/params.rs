//! The per-axis parameters of the law and their validation.

use crate::error::{Error, non_negative, positive};

/// The parameters of one axis of eq. (9)/(10): m(ëx) + b(ėx) + k ex = u, u = ef + ki ∫ ef dt,
/// optionally saturated to |u| ≤ u_max (eq. (10)).
///
/// The fields are public so that configurations can be written as literals; every law validates
/// them (with [`AxisParams::validate`]) when it is built or re-parameterized, so an invalid set
/// never reaches a `step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisParams {
    /// Virtual inertia m (kg or kg·m²), > 0.
    pub m: f64,
    /// Virtual damping b (N·s/m or N·m·s/rad), ≥ 0.
    pub b: f64,
    /// Virtual stiffness k (N/m or N·m/rad), ≥ 0; k = 0 gives the force-tracking law of the
    /// paper's sections 4 and 5.
    pub k: f64,
    /// Integral gain ki (1/s) of the force error, ≥ 0 (eq. (9)); the closed loop with a spring
    /// ke is stable for ki < b (k + ke) / (m ke) (eq. (21)).
    pub ki: f64,
    /// Saturation bound u_M of u = ef + ki ∫ ef (eq. (10)), > 0, in force units; `None` for no
    /// saturation. Only the cascade realization can saturate.
    pub u_max: Option<f64>,
}

/// Names under which [`AxisParams`] fields are reported in errors, in the order m, b, k, ki, u_max.
pub(crate) type ParamNames = [&'static str; 5];

/// The names of a lone axis.
pub(crate) const PLAIN_NAMES: ParamNames = ["m", "b", "k", "ki", "u_max"];

impl AxisParams {
    /// A validated parameter set without saturation.
    pub fn new(m: f64, b: f64, k: f64, ki: f64) -> crate::Result<Self> {
        let p = Self {
            m,
            b,
            k,
            ki,
            u_max: None,
        };
        p.validate()?;
        Ok(p)
    }

    /// The same parameters with the saturation bound u_max (> 0) of eq. (10).
    pub fn with_u_max(self, u_max: f64) -> crate::Result<Self> {
        let p = Self {
            u_max: Some(u_max),
            ..self
        };
        p.validate()?;
        Ok(p)
    }

    /// Checks every field: finite, m > 0, b ≥ 0, k ≥ 0, ki ≥ 0, u_max > 0 when given. The error
    /// names the first offending field, its value and the valid range.
    pub fn validate(&self) -> crate::Result<()> {
        self.validate_as(&PLAIN_NAMES)
    }

    /// [`AxisParams::validate`] with the field names of a particular axis (`"z.ki"`, …).
    pub(crate) fn validate_as(&self, names: &ParamNames) -> crate::Result<()> {
        positive(names[0], self.m)?;
        non_negative(names[1], self.b)?;
        non_negative(names[2], self.k)?;
        non_negative(names[3], self.ki)?;
        if let Some(u_max) = self.u_max {
            positive(names[4], u_max)?;
        }
        Ok(())
    }

    /// Checks that the gains lie where the sampled analysis of the loop (Tustin's map of the
    /// admittance, the stability check with its measurement delay) describes what the law does
    /// at the sample period `dt`. Each limit is a dimensionless product, so it holds at any rate:
    ///
    /// - `m` in [1e-6, 1e6]: the virtual inertia of a manipulator's admittance (kg or kg·m²);
    /// - `k·T²/m ≤ 1`: the admittance's natural frequency √(k/m) at most 1/T. Beyond it the
    ///   bilinear map folds the resonance onto z ≈ −1, an undamped oscillation at the Nyquist
    ///   rate that no continuous model predicts (a huge k builds up the velocity state that way);
    /// - `b·T/m ≤ 10`: its fastest real mode at most 10/T (Tustin puts it at z ≥ −2/3, a decaying
    ///   alternation; beyond, the mode rings for many samples);
    /// - `ki·T ≤ 1`: the integral's time constant at least one sample.
    ///
    /// These are the ranges the engine accepts (configuration and live gain changes); the law
    /// itself runs outside them (a sweep may map where it breaks down).
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming the field (with the names of [`AxisParams::validate`]).
    pub fn check_sampled(&self, dt: f64) -> crate::Result<()> {
        self.check_sampled_as(dt, &PLAIN_NAMES)
    }

    /// [`AxisParams::check_sampled`] with the field names of a particular axis.
    pub(crate) fn check_sampled_as(&self, dt: f64, names: &ParamNames) -> crate::Result<()> {
        self.validate_as(names)?;
        let dt = check_dt(dt)?;
        if !(1e-6..=1e6).contains(&self.m) {
            return Err(Error::OutOfRange {
                parameter: names[0],
                value: self.m,
                allowed: "1e-6 to 1e6 (kg or kg m^2)",
            });
        }
        let checks = [
            (names[2], self.k, self.k * dt * dt / self.m, 1.0, SAMPLED_K),
            (names[1], self.b, self.b * dt / self.m, 10.0, SAMPLED_B),
            (names[3], self.ki, self.ki * dt, 1.0, SAMPLED_KI),
        ];
        for (parameter, value, ratio, limit, allowed) in checks {
            if ratio > limit {
                return Err(Error::OutOfRange {
                    parameter,
                    value,
                    allowed,
                });
            }
        }
        Ok(())
    }

    /// The saturation bound as a number: +∞ without saturation, so that the per-sample code runs
    /// one branch-free path (clamping to ±∞ is the identity).
    pub(crate) fn bound(&self) -> f64 {
        self.u_max.unwrap_or(f64::INFINITY)
    }
}

/// The words of [`AxisParams::check_sampled`]'s limits, as errors print them.
const SAMPLED_K: &str = "k <= m/T^2 (natural frequency sqrt(k/m) at most 1/T, T the period)";
/// See [`SAMPLED_K`].
const SAMPLED_B: &str = "b <= 10 m/T (fastest mode b/m at most 10/T, T the period)";
/// See [`SAMPLED_K`].
const SAMPLED_KI: &str = "ki <= 1/T (integral time constant at least one period T)";

/// Refuses a sample period that is not finite and strictly positive.
pub(crate) fn check_dt(dt: f64) -> crate::Result<f64> {
    positive("dt", dt)
}

/// Refuses a `u_max` for a realization that cannot saturate.
pub(crate) fn refuse_u_max(parameter: &'static str, p: &AxisParams) -> crate::Result<()> {
    match p.u_max {
        Some(_) => Err(Error::Conflict {
            parameter,
            other: "realization",
            reason: "the direct form (14) fuses the integrator and the admittance, so u has no \
                     place to be saturated; use the cascade realization",
        }),
        None => Ok(()),
    }
}
