//! A scenario of the loop, once for any [`Axes`]: its builder, checks and accessors. What
//! differs between one axis and six (a profile per axis, set by index) is in the impls at the
//! end.

use super::axes::Axes;
use super::filter::{FilterSpec, ResolvedFilter};
use crate::Vector6;
use crate::environment::{Contact, Spring, Spring6};
use crate::error::{Error, finite, non_negative, positive};
use crate::profile::Profile;

/// The number of samples: given directly, or a duration in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Length {
    Steps(usize),
    Duration(f64),
}

fn resolve_steps(length: Length, dt: f64) -> crate::Result<usize> {
    match length {
        Length::Steps(0) => Err(Error::OutOfRange {
            parameter: "steps",
            value: 0.0,
            allowed: "at least 1",
        }),
        Length::Steps(n) => Ok(n),
        Length::Duration(d) => {
            let d = positive("duration", d)?;
            let n = (d / dt).round();
            if !(1.0..=1e10).contains(&n) {
                return Err(Error::OutOfRange {
                    parameter: "duration",
                    value: d,
                    allowed: "between dt and 1e10 · dt",
                });
            }
            Ok(n as usize)
        }
    }
}

/// A validated single-axis scenario: build it with [`Scenario::builder`].
pub type Scenario = ScenarioOf<f64>;

/// Builds a [`Scenario`]; every setter can be left at its default.
pub type ScenarioBuilder = ScenarioBuilderOf<f64>;

/// A validated six-axis scenario: build it with [`Scenario6::builder`]. Each axis has its own
/// stiffness, profiles, noise amplitude and initial position; contact kind, filter and period
/// are shared.
pub type Scenario6 = ScenarioOf<Vector6>;

/// Builds a [`Scenario6`]; every setter can be left at its default.
pub type Scenario6Builder = ScenarioBuilderOf<Vector6>;

/// A validated scenario on the axes `A`: [`Scenario`] (one axis) or [`Scenario6`] (six).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioOf<A: Axes> {
    pub(super) dt: f64,
    pub(super) steps: usize,
    pub(super) spring: A::Spring,
    pub(super) xe: A::Profiles,
    pub(super) xd: A::Profiles,
    pub(super) fd: A::Profiles,
    pub(super) noise_amplitude: A,
    pub(super) seed: u64,
    pub(super) filter: ResolvedFilter,
    pub(super) x0: A,
}

/// Builds a [`ScenarioOf`]; every setter can be left at its default.
#[derive(Debug, Clone)]
pub struct ScenarioBuilderOf<A: Axes> {
    dt: f64,
    length: Length,
    ke: A,
    contact: Contact,
    xe: A::Profiles,
    xd: A::Profiles,
    fd: A::Profiles,
    noise_amplitude: A,
    seed: u64,
    filter: FilterSpec,
    x0: Option<A>,
    /// An axis index outside 0..6 given to a profile setter (six axes).
    bad_axis: Option<usize>,
}

impl<A: Axes> Default for ScenarioBuilderOf<A> {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            length: Length::Steps(1000),
            ke: A::splat(27_000.0),
            contact: Contact::Unilateral,
            xe: A::zero_profiles(),
            xd: A::zero_profiles(),
            fd: A::zero_profiles(),
            noise_amplitude: A::splat(0.0),
            seed: 0,
            filter: FilterSpec::None,
            x0: None,
            bad_axis: None,
        }
    }
}

impl<A: Axes> ScenarioBuilderOf<A> {
    /// The control period T in seconds (default 1 ms).
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }
    /// The number of samples N (default 1000); t runs 0, T, …, (N−1)T.
    pub fn steps(mut self, steps: usize) -> Self {
        self.length = Length::Steps(steps);
        self
    }
    /// The length as a duration in seconds: N = round(duration / dt) samples.
    pub fn duration(mut self, seconds: f64) -> Self {
        self.length = Length::Duration(seconds);
        self
    }
    /// The environment stiffness ke in N/m, per axis (default 27 000, the paper's measured
    /// value, on each; 0 for an axis in free space).
    pub fn ke(mut self, ke: A) -> Self {
        self.ke = ke;
        self
    }
    /// Unilateral (default) or bilateral contact, on every axis.
    pub fn contact(mut self, contact: Contact) -> Self {
        self.contact = contact;
        self
    }
    /// Uniform measurement noise on [−amplitude, amplitude) per axis, from `seed` (default
    /// none).
    pub fn noise(mut self, amplitude: A, seed: u64) -> Self {
        self.noise_amplitude = amplitude;
        self.seed = seed;
        self
    }
    /// The force filter, the same on each axis (default none).
    pub fn filter(mut self, filter: FilterSpec) -> Self {
        self.filter = filter;
        self
    }
    /// The position x(0) before the first command (default xd(0)).
    pub fn initial_position(mut self, x0: A) -> Self {
        self.x0 = Some(x0);
        self
    }

    /// Validates and builds the scenario.
    ///
    /// # Errors
    /// An axis index outside 0..6 given to a profile setter, `dt` not positive, no samples,
    /// `ke` or the noise amplitude negative, a non-finite value, a FIR designed for another
    /// sample rate than 1/dt, a first-order cutoff not below 1/(2 dt).
    pub fn build(self) -> crate::Result<ScenarioOf<A>> {
        if let Some(axis) = self.bad_axis {
            return Err(Error::Axis { axis });
        }
        let dt = positive("dt", self.dt)?;
        let steps = resolve_steps(self.length, dt)?;
        let x0 = match self.x0 {
            Some(x0) => {
                for &v in x0.values() {
                    finite("x0", v)?;
                }
                x0
            }
            None => A::eval(&self.xd, 0.0),
        };
        let spring = A::spring(self.ke, self.contact)?;
        let filter = ResolvedFilter::resolve(&self.filter, dt)?;
        for &a in self.noise_amplitude.values() {
            non_negative("noise_amplitude", a)?;
        }
        Ok(ScenarioOf {
            dt,
            steps,
            spring,
            filter,
            noise_amplitude: self.noise_amplitude,
            seed: self.seed,
            xe: self.xe,
            xd: self.xd,
            fd: self.fd,
            x0,
        })
    }
}

impl<A: Axes> ScenarioOf<A> {
    /// A builder with the defaults: T = 1 ms, 1000 samples, ke = 27 000 N/m unilateral on each
    /// axis, all profiles 0, no noise, no filter, x(0) = xd(0).
    pub fn builder() -> ScenarioBuilderOf<A> {
        ScenarioBuilderOf::default()
    }
    /// The control period T, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The number of samples N.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// The initial position x(0) of each axis.
    pub fn initial_position(&self) -> A {
        self.x0
    }
    /// The noise half-width of each axis, and the seed.
    pub fn noise(&self) -> (A, u64) {
        (self.noise_amplitude, self.seed)
    }
    /// The force filter (the same on each axis).
    pub fn filter(&self) -> FilterSpec {
        self.filter.spec()
    }
    /// (xe, xd, fd) at time t.
    #[inline(always)]
    pub(super) fn references(&self, t: f64) -> (A, A, A) {
        (
            A::eval(&self.xe, t),
            A::eval(&self.xd, t),
            A::eval(&self.fd, t),
        )
    }
}

impl ScenarioBuilderOf<f64> {
    /// The surface height xe(t) (default 0).
    pub fn surface(mut self, xe: Profile) -> Self {
        self.xe = xe;
        self
    }
    /// The desired position xd(t) (default 0).
    pub fn desired_position(mut self, xd: Profile) -> Self {
        self.xd = xd;
        self
    }
    /// The desired force fd(t), positive in compression (default 0).
    pub fn desired_force(mut self, fd: Profile) -> Self {
        self.fd = fd;
        self
    }
}

impl ScenarioOf<f64> {
    /// The environment spring.
    pub fn spring(&self) -> Spring {
        self.spring
    }
    /// The surface height profile xe(t).
    pub fn surface(&self) -> &Profile {
        &self.xe
    }
    /// The desired position profile xd(t).
    pub fn desired_position(&self) -> &Profile {
        &self.xd
    }
    /// The desired force profile fd(t).
    pub fn desired_force(&self) -> &Profile {
        &self.fd
    }
}

impl ScenarioBuilderOf<Vector6> {
    fn put(&mut self, which: fn(&mut Self) -> &mut [Profile; 6], axis: usize, p: Profile) {
        match crate::error::axis(axis) {
            Ok(a) => which(self)[a] = p,
            Err(_) => self.bad_axis = Some(axis),
        }
    }
    /// The surface profile of one axis (0..6; a bad index is reported by `build`).
    pub fn surface(mut self, axis: usize, xe: Profile) -> Self {
        self.put(|s| &mut s.xe, axis, xe);
        self
    }
    /// The desired-position profile of one axis.
    pub fn desired_position(mut self, axis: usize, xd: Profile) -> Self {
        self.put(|s| &mut s.xd, axis, xd);
        self
    }
    /// The desired-force profile of one axis.
    pub fn desired_force(mut self, axis: usize, fd: Profile) -> Self {
        self.put(|s| &mut s.fd, axis, fd);
        self
    }
}

impl ScenarioOf<Vector6> {
    /// The environment springs.
    pub fn spring(&self) -> Spring6 {
        self.spring
    }
    /// The surface profile of each axis.
    pub fn surface(&self) -> &[Profile; 6] {
        &self.xe
    }
    /// The desired-position profile of each axis.
    pub fn desired_position(&self) -> &[Profile; 6] {
        &self.xd
    }
    /// The desired-force profile of each axis.
    pub fn desired_force(&self) -> &[Profile; 6] {
        &self.fd
    }
}
