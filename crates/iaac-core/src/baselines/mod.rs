//! The laws IAAC is compared with: classical admittance and the two traditional adaptive
//! admittance laws of the paper's section 3 (compensation in the position term, eqs. (1)–(3),
//! and in the velocity term, eqs. (4)–(6)), plus [`SixAxis`] to run any single-axis law on six
//! axes.
//!
//! The admittance part of every baseline is the same trapezoidal (Tustin) second-order section
//! the IAAC cascade uses, so comparisons differ only in the force-error compensation.
//!
//! **Reading of (2)/(5)** (docs/design.md §2.5). Eqs. (2) and (5) update Ω once per sample with no T:
//! Ω(i+1) = Ω(i) + η (fd(i+1) − f(i+1)) / k (or / b). Run literally, Ω is η/T times the integral
//! of the force error, so the effective integral gain is η/T; the paper's stated bound
//! 0 < η < T b / (T b + m) (eqs. (3), (6)) is for that reading, and at T = 1 ms, b = 60, m = 0.4
//! it is 0.13 — the η = 0.5 of the paper's Fig. 8 diverges. Eq. (7) reads the sum with Δt, whose
//! continuous limit (8) is an integral gain equal to η. Both readings are offered
//! ([`Reading`]), and whether Ω(i+1) is used in the sample that measured f(i+1) or only in the
//! next one ([`UpdateOrder`]) — the stable limit depends on it.

use crate::Vector6;
use crate::admittance::{Section, check_dt, try_array};
use crate::error::{axis as check_axis, non_negative, positive};
use crate::{AxisLaw, SixAxisLaw};

/// Classical admittance m ëx + b ėx + k ex = ef (no integral term), Tustin-discretized on its
/// physical states. With k > 0 it leaves a steady-state force error against a spring ke with
/// offset N = xe − xd: the force settles at (ke fd + k ke N)/(k + ke) rather than fd.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicalAdmittance {
    section: Section,
    m: f64,
    b: f64,
    k: f64,
    dt: f64,
}

impl ClassicalAdmittance {
    /// At rest; refuses m ≤ 0, b < 0, k < 0, dt ≤ 0 and non-finite values.
    pub fn new(m: f64, b: f64, k: f64, dt: f64) -> crate::Result<Self> {
        let m = positive("m", m)?;
        let b = non_negative("b", b)?;
        let k = non_negative("k", k)?;
        let dt = check_dt(dt)?;
        Ok(Self {
            section: Section::new(m, b, k, dt),
            m,
            b,
            k,
            dt,
        })
    }

    /// Virtual inertia m.
    pub fn m(&self) -> f64 {
        self.m
    }

    /// Virtual damping b.
    pub fn b(&self) -> f64 {
        self.b
    }

    /// Virtual stiffness k.
    pub fn k(&self) -> f64 {
        self.k
    }

    /// The sample period.
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

impl AxisLaw for ClassicalAdmittance {
    #[inline]
    fn step(&mut self, ef: f64) -> f64 {
        self.section.step(ef)
    }

    fn reset(&mut self) {
        self.section.reset();
    }
}

/// How the per-sample update of Ω in eqs. (2)/(5) is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reading {
    /// As printed: Ω(i+1) = Ω(i) + η (fd − f)/k (or /b), no T; an integral gain of η/T.
    #[default]
    Literal,
    /// The sum of eq. (7) times Δt: Ω(i+1) = Ω(i) + η T (fd − f)/k; the continuous limit (8)
    /// is an integral gain equal to η.
    ContinuousLimit,
}

/// When, within a sample, Ω is updated with the new force error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpdateOrder {
    /// Ω(i+1) from f(i+1) is used in the same sample i+1 (the indices of (2)/(5) as printed).
    #[default]
    BeforeUse,
    /// The sample uses Ω(i) and updates it afterwards: one more sample of delay in the loop.
    AfterUse,
}

/// The options of the traditional adaptive laws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AdaptiveOptions {
    /// Literal (2)/(5) or the continuous-limit reading of (7).
    pub reading: Reading,
    /// Ω updated before or after it is used in the sample.
    pub order: UpdateOrder,
}

/// The update of Ω and where it enters, shared by the position and velocity forms.
#[derive(Debug, Clone, PartialEq)]
struct Compensation {
    /// The factor of Ω in the force balance: k (position form) or b (velocity form).
    weight: f64,
    /// Per-sample increment of Ω per unit force error: −η/weight, times T in the
    /// continuous-limit reading.
    gain: f64,
    order: UpdateOrder,
    omega: f64,
}

impl Compensation {
    fn new(weight: f64, eta: f64, dt: f64, options: AdaptiveOptions) -> Self {
        let per_sample = match options.reading {
            Reading::Literal => 1.0,
            Reading::ContinuousLimit => dt,
        };
        // Ω(i+1) = Ω(i) + η (fd − f)/weight = Ω(i) − η ef/weight.
        Self {
            weight,
            gain: -eta * per_sample / weight,
            order: options.order,
            omega: 0.0,
        }
    }

    /// The admittance input ef − weight·Ω for this sample, updating Ω in the chosen order.
    #[inline]
    fn input(&mut self, ef: f64) -> f64 {
        match self.order {
            UpdateOrder::BeforeUse => {
                self.omega += self.gain * ef;
                ef - self.weight * self.omega
            }
            UpdateOrder::AfterUse => {
                let u = ef - self.weight * self.omega;
                self.omega += self.gain * ef;
                u
            }
        }
    }
}

/// The stated bound of eqs. (3)/(6): η < T b / (T b + m).
fn stated_bound(m: f64, b: f64, dt: f64) -> f64 {
    dt * b / (dt * b + m)
}

/// The state and parameters both traditional adaptive laws share: a Tustin section fed with the
/// compensated force error. The two public laws differ only in what they validate, the section's
/// stiffness and Ω's weight.
#[derive(Debug, Clone, PartialEq)]
struct Adaptive {
    section: Section,
    comp: Compensation,
    m: f64,
    b: f64,
    eta: f64,
    dt: f64,
    options: AdaptiveOptions,
}

impl Adaptive {
    /// From validated m, b, η, dt: a section of stiffness `k` and Ω weighted by `weight`.
    fn new(
        m: f64,
        b: f64,
        k: f64,
        weight: f64,
        eta: f64,
        dt: f64,
        options: AdaptiveOptions,
    ) -> Self {
        Self {
            section: Section::new(m, b, k, dt),
            comp: Compensation::new(weight, eta, dt, options),
            m,
            b,
            eta,
            dt,
            options,
        }
    }

    fn eta_bound(&self) -> f64 {
        stated_bound(self.m, self.b, self.dt)
    }

    #[inline]
    fn step(&mut self, ef: f64) -> f64 {
        let u = self.comp.input(ef);
        self.section.step(u)
    }

    fn reset(&mut self) {
        self.section.reset();
        self.comp.omega = 0.0;
    }
}

/// Traditional adaptive admittance, compensation in the position term, eqs. (1)–(2):
/// m ëx + b ėx + k (ex + Ω) = ef, Ω(i+1) = Ω(i) + η (fd(i+1) − f(i+1)) / k.
/// Ω is divided by k, so k > 0 is required.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptivePosition {
    core: Adaptive,
}

impl AdaptivePosition {
    /// At rest; refuses m ≤ 0, b < 0, k ≤ 0, η < 0, dt ≤ 0 and non-finite values. An η above
    /// [`AdaptivePosition::eta_bound`] is accepted (the point of the baseline is to show what it
    /// does); check it with the bound.
    pub fn new(
        m: f64,
        b: f64,
        k: f64,
        eta: f64,
        dt: f64,
        options: AdaptiveOptions,
    ) -> crate::Result<Self> {
        let m = positive("m", m)?;
        let b = non_negative("b", b)?;
        let k = positive("k", k)?;
        let eta = non_negative("eta", eta)?;
        let dt = check_dt(dt)?;
        Ok(Self {
            core: Adaptive::new(m, b, k, k, eta, dt, options),
        })
    }

    /// The sample period.
    pub fn dt(&self) -> f64 {
        self.core.dt
    }

    /// The paper's bound (3): T b / (T b + m).
    pub fn eta_bound(&self) -> f64 {
        self.core.eta_bound()
    }

    /// The update coefficient η.
    pub fn eta(&self) -> f64 {
        self.core.eta
    }

    /// The compensation Ω after the last sample (a position offset).
    pub fn omega(&self) -> f64 {
        self.core.comp.omega
    }

    /// The options it runs with.
    pub fn options(&self) -> AdaptiveOptions {
        self.core.options
    }
}

impl AxisLaw for AdaptivePosition {
    #[inline]
    fn step(&mut self, ef: f64) -> f64 {
        self.core.step(ef)
    }

    fn reset(&mut self) {
        self.core.reset();
    }
}

/// Traditional adaptive admittance, compensation in the velocity term, eqs. (4)–(5):
/// m ëx + b (ėx + Ω) = ef, Ω(i+1) = Ω(i) + η (fd(i+1) − f(i+1)) / b.
/// Ω is divided by b, so b > 0 is required; (4) has no stiffness term.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveVelocity {
    core: Adaptive,
}

impl AdaptiveVelocity {
    /// At rest; refuses m ≤ 0, b ≤ 0, η < 0, dt ≤ 0 and non-finite values. An η above
    /// [`AdaptiveVelocity::eta_bound`] is accepted.
    pub fn new(m: f64, b: f64, eta: f64, dt: f64, options: AdaptiveOptions) -> crate::Result<Self> {
        let m = positive("m", m)?;
        let b = positive("b", b)?;
        let eta = non_negative("eta", eta)?;
        let dt = check_dt(dt)?;
        Ok(Self {
            core: Adaptive::new(m, b, 0.0, b, eta, dt, options),
        })
    }

    /// The sample period.
    pub fn dt(&self) -> f64 {
        self.core.dt
    }

    /// The paper's bound (6): T b / (T b + m).
    pub fn eta_bound(&self) -> f64 {
        self.core.eta_bound()
    }

    /// The update coefficient η.
    pub fn eta(&self) -> f64 {
        self.core.eta
    }

    /// The compensation Ω after the last sample (a velocity offset).
    pub fn omega(&self) -> f64 {
        self.core.comp.omega
    }

    /// The options it runs with.
    pub fn options(&self) -> AdaptiveOptions {
        self.core.options
    }
}

impl AxisLaw for AdaptiveVelocity {
    #[inline]
    fn step(&mut self, ef: f64) -> f64 {
        self.core.step(ef)
    }

    fn reset(&mut self) {
        self.core.reset();
    }
}

/// Any single-axis law on the six axes (x, y, z, rx, ry, rz), so that the engine and the
/// simulator can run a baseline where they run [`crate::admittance::IntegralAdmittance`].
#[derive(Debug, Clone, PartialEq)]
pub struct SixAxis<L: AxisLaw> {
    axes: [L; 6],
}

impl<L: AxisLaw> SixAxis<L> {
    /// From six laws, one per axis.
    pub fn new(axes: [L; 6]) -> Self {
        Self { axes }
    }

    /// Builds axis i with `make(i)`, stopping at the first error.
    pub fn try_from_fn(make: impl FnMut(usize) -> crate::Result<L>) -> crate::Result<Self> {
        Ok(Self {
            axes: try_array(make)?,
        })
    }

    /// One sample in place.
    #[inline]
    pub fn step_mut(&mut self, ef: &Vector6, ex: &mut Vector6) {
        for (i, law) in self.axes.iter_mut().enumerate() {
            ex[i] = law.step(ef[i]);
        }
    }

    /// The law of one axis.
    pub fn axis(&self, axis: usize) -> crate::Result<&L> {
        Ok(&self.axes[check_axis(axis)?])
    }

    /// The law of one axis, mutably.
    pub fn axis_mut(&mut self, axis: usize) -> crate::Result<&mut L> {
        Ok(&mut self.axes[check_axis(axis)?])
    }
}

impl<L: AxisLaw + Clone> SixAxis<L> {
    /// The same law on all six axes.
    pub fn uniform(law: L) -> Self {
        Self {
            axes: core::array::from_fn(|_| law.clone()),
        }
    }
}

impl<L: AxisLaw> SixAxisLaw for SixAxis<L> {
    #[inline]
    fn step(&mut self, ef: &Vector6) -> Vector6 {
        let mut ex = Vector6::zeros();
        self.step_mut(ef, &mut ex);
        ex
    }

    fn reset(&mut self) {
        self.axes.iter_mut().for_each(AxisLaw::reset);
    }
}

#[cfg(test)]
mod tests;
