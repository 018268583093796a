//! A closed-loop simulator of the paper's section 4 loop (Fig. 6), single-axis and six-axis.
//!
//! One sample n, period T, t = nT:
//!
//! ```text
//! x(n)   = xr(n−1)                 ideal position tracking, one sample late (x(0) = x0)
//! f(n)   = spring(xe(n), x(n))      ke·(xe − x), unilateral by default (DESIGN §2.7)
//! fm(n)  = f(n) + noise(n)          uniform ±a, seeded
//! ff(n)  = filter(fm)(n)            none, FIR or first-order
//! ef(n)  = ff(n) − fd(n)
//! ex(n)  = law.step(ef(n))          positive ex retracts
//! xr(n)  = xd(n) + ex(n)            the command sent at n, reached at n+1
//! ```
//!
//! The one-sample delay is the one a real loop has: the force measured at n comes from the
//! command sent at n−1 (DESIGN §2.4). The loop is generic over the law and the filter, so each
//! combination is monomorphized; the trace arrays are sized once before the loop and nothing is
//! allocated inside it.
//!
//! The paper's section 4 scenario (Fig. 7), with any [`AxisLaw`] (here a pure integrator
//! ex += T·ki·ef with T·ki·ke = 0.027, slow enough for the FIR's 15-sample delay):
//!
//! ```
//! use iaac_core::AxisLaw;
//! use iaac_core::filter::{FirLowPass, Window};
//! use iaac_core::profile::Profile;
//! use iaac_core::sim::{FilterSpec, Scenario, simulate};
//!
//! # struct Integrator(f64);
//! # impl AxisLaw for Integrator {
//! #     fn step(&mut self, ef: f64) -> f64 { self.0 += 1e-6 * ef; self.0 }
//! #     fn reset(&mut self) { self.0 = 0.0; }
//! # }
//! // The surface: fixed for 10 s, then ±10 mm at 0.2 Hz (a jump in curvature at 10 s).
//! let surface = Profile::piecewise([
//!     (0.0, Profile::constant(0.0)?),
//!     (10.0, Profile::sinusoid(0.0, 0.01, 0.2, 0.0)?),
//! ])?;
//! let scenario = Scenario::builder()
//!     .dt(1e-3)
//!     .duration(30.0)
//!     .ke(27_000.0) // unilateral by default
//!     .surface(surface)
//!     .desired_force(Profile::quintic(0.0, 5.0, 0.0, 10.0)?) // smooth loading to 10 N
//!     .noise(0.2, 1) // ±0.2 N
//!     .filter(FilterSpec::Fir(FirLowPass::design(30.0, 1000.0, 31, Window::Hamming)?))
//!     .build()?;
//! let trace = simulate(&mut Integrator(0.0), &scenario);
//! assert_eq!(trace.len(), 30_000);
//! assert!(trace.f.iter().all(|&f| f >= 0.0));
//! assert!(trace.ef[9_900].abs() < 0.2); // settled at 10 N on the flat part
//! # Ok::<(), iaac_core::Error>(())
//! ```

use crate::Vector6;
use crate::environment::{Contact, Spring, Spring6, UniformNoise, UniformNoise6};
use crate::error::{Error, finite, non_negative, positive};
use crate::filter::{
    Filter, Filter6, FirLowPass, FirstOrderLowPass, FirstOrderLowPass6, Passthrough,
};
use crate::law::{AxisLaw, SixAxisLaw};
use crate::profile::Profile;

/// The force filter of a scenario, between the noisy measurement and the law.
#[derive(Debug, Clone, PartialEq)]
pub enum FilterSpec {
    /// No filter: the law sees the noisy measurement.
    None,
    /// A designed FIR low-pass; its sample rate must be 1/dt. Design it once and clone it into
    /// many scenarios: the design (which measures its stop band) is the costly part.
    Fir(FirLowPass),
    /// A first-order low-pass of this cutoff, designed at the scenario's sample rate.
    FirstOrder {
        /// The cutoff in Hz, below the Nyquist frequency 1/(2 dt).
        cutoff_hz: f64,
    },
}

/// The filter resolved at the scenario's sample rate.
#[derive(Debug, Clone, PartialEq)]
enum ResolvedFilter {
    None,
    Fir(FirLowPass),
    FirstOrder { cutoff_hz: f64, sample_rate_hz: f64 },
}

impl ResolvedFilter {
    fn spec(&self) -> FilterSpec {
        match self {
            ResolvedFilter::None => FilterSpec::None,
            ResolvedFilter::Fir(d) => FilterSpec::Fir(d.clone()),
            ResolvedFilter::FirstOrder { cutoff_hz, .. } => FilterSpec::FirstOrder {
                cutoff_hz: *cutoff_hz,
            },
        }
    }

    fn resolve(spec: &FilterSpec, dt: f64) -> crate::Result<Self> {
        let fs = 1.0 / dt;
        Ok(match spec {
            FilterSpec::None => ResolvedFilter::None,
            FilterSpec::Fir(d) => {
                if ((d.sample_rate_hz() - fs) / fs).abs() > 1e-9 {
                    return Err(Error::Conflict {
                        parameter: "filter",
                        other: "dt",
                        reason: "the FIR design's sample rate must be 1/dt",
                    });
                }
                ResolvedFilter::Fir(d.clone())
            }
            FilterSpec::FirstOrder { cutoff_hz } => {
                FirstOrderLowPass::new(*cutoff_hz, fs)?;
                ResolvedFilter::FirstOrder {
                    cutoff_hz: *cutoff_hz,
                    sample_rate_hz: fs,
                }
            }
        })
    }
}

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
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    dt: f64,
    steps: usize,
    spring: Spring,
    xe: Profile,
    xd: Profile,
    fd: Profile,
    noise_amplitude: f64,
    seed: u64,
    filter: ResolvedFilter,
    x0: f64,
}

/// Builds a [`Scenario`]; every setter can be left at its default.
#[derive(Debug, Clone)]
pub struct ScenarioBuilder {
    dt: f64,
    length: Length,
    ke: f64,
    contact: Contact,
    xe: Profile,
    xd: Profile,
    fd: Profile,
    noise_amplitude: f64,
    seed: u64,
    filter: FilterSpec,
    x0: Option<f64>,
}

fn zero() -> Profile {
    Profile::constant(0.0).expect("0 is finite")
}

impl Default for ScenarioBuilder {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            length: Length::Steps(1000),
            ke: 27_000.0,
            contact: Contact::Unilateral,
            xe: zero(),
            xd: zero(),
            fd: zero(),
            noise_amplitude: 0.0,
            seed: 0,
            filter: FilterSpec::None,
            x0: None,
        }
    }
}

impl ScenarioBuilder {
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
    /// The environment stiffness ke in N/m (default 27 000, the paper's measured value).
    pub fn ke(mut self, ke: f64) -> Self {
        self.ke = ke;
        self
    }
    /// Unilateral (default) or bilateral contact.
    pub fn contact(mut self, contact: Contact) -> Self {
        self.contact = contact;
        self
    }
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
    /// Uniform measurement noise on [−amplitude, amplitude), from `seed` (default none).
    pub fn noise(mut self, amplitude: f64, seed: u64) -> Self {
        self.noise_amplitude = amplitude;
        self.seed = seed;
        self
    }
    /// The force filter (default none).
    pub fn filter(mut self, filter: FilterSpec) -> Self {
        self.filter = filter;
        self
    }
    /// The position x(0) before the first command (default xd(0)).
    pub fn initial_position(mut self, x0: f64) -> Self {
        self.x0 = Some(x0);
        self
    }

    /// Validates and builds the scenario.
    ///
    /// # Errors
    /// `dt` not positive, no samples, `ke` or the noise amplitude negative, a non-finite value, a
    /// FIR designed for another sample rate than 1/dt, a first-order cutoff not below 1/(2 dt).
    pub fn build(self) -> crate::Result<Scenario> {
        let dt = positive("dt", self.dt)?;
        let steps = resolve_steps(self.length, dt)?;
        let x0 = match self.x0 {
            Some(x0) => finite("x0", x0)?,
            None => self.xd.eval(0.0),
        };
        Ok(Scenario {
            dt,
            steps,
            spring: Spring::new(self.ke, self.contact)?,
            filter: ResolvedFilter::resolve(&self.filter, dt)?,
            noise_amplitude: non_negative("noise_amplitude", self.noise_amplitude)?,
            seed: self.seed,
            xe: self.xe,
            xd: self.xd,
            fd: self.fd,
            x0,
        })
    }
}

impl Scenario {
    /// A builder with the defaults: T = 1 ms, 1000 samples, ke = 27 000 N/m unilateral, all
    /// profiles 0, no noise, no filter, x(0) = xd(0).
    pub fn builder() -> ScenarioBuilder {
        ScenarioBuilder::default()
    }
    /// The control period T, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The number of samples N.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// The environment spring.
    pub fn spring(&self) -> Spring {
        self.spring
    }
    /// The initial position x(0).
    pub fn initial_position(&self) -> f64 {
        self.x0
    }
    /// The noise half-width and seed.
    pub fn noise(&self) -> (f64, u64) {
        (self.noise_amplitude, self.seed)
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
    /// The force filter.
    pub fn filter(&self) -> FilterSpec {
        self.filter.spec()
    }
}

/// The whole run, one value per sample in each array (length N), as whole arrays so they hand to
/// numpy without copying.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Time t = nT, s.
    pub t: Vec<f64>,
    /// Surface height xe(n).
    pub xe: Vec<f64>,
    /// Desired position xd(n).
    pub xd: Vec<f64>,
    /// Command xr(n) = xd(n) + ex(n), sent at n.
    pub xr: Vec<f64>,
    /// Actual position x(n) = xr(n−1).
    pub x: Vec<f64>,
    /// True contact force f(n).
    pub f: Vec<f64>,
    /// Measured force f(n) + noise(n).
    pub f_measured: Vec<f64>,
    /// Filtered measured force, what the law sees.
    pub f_filtered: Vec<f64>,
    /// Desired force fd(n).
    pub fd: Vec<f64>,
    /// Force error ef(n) = f_filtered(n) − fd(n).
    pub ef: Vec<f64>,
    /// Position correction ex(n), the law's output.
    pub ex: Vec<f64>,
}

impl Trace {
    /// The number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True for a trace of no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

impl Columns for Trace {
    fn columns_mut(&mut self) -> [&mut Vec<f64>; 11] {
        [
            &mut self.t,
            &mut self.xe,
            &mut self.xd,
            &mut self.x,
            &mut self.f,
            &mut self.f_measured,
            &mut self.f_filtered,
            &mut self.fd,
            &mut self.ef,
            &mut self.ex,
            &mut self.xr,
        ]
    }
}

/// Runs `law` through `scenario` and returns the trace. The law is [`reset`](AxisLaw::reset)
/// first, so the same law and scenario always give the same trace.
pub fn simulate<L: AxisLaw + ?Sized>(law: &mut L, scenario: &Scenario) -> Trace {
    let mut trace = Trace::default();
    simulate_into(law, scenario, &mut trace);
    trace
}

/// As [`simulate`], writing into `trace` and reusing its arrays: a sweep that runs many scenarios
/// of one length allocates once.
pub fn simulate_into<L: AxisLaw + ?Sized>(law: &mut L, scenario: &Scenario, trace: &mut Trace) {
    match &scenario.filter {
        ResolvedFilter::None => run(law, scenario, Passthrough, trace),
        ResolvedFilter::Fir(d) => run(law, scenario, d.filter(), trace),
        ResolvedFilter::FirstOrder {
            cutoff_hz,
            sample_rate_hz,
        } => {
            let f = FirstOrderLowPass::new(*cutoff_hz, *sample_rate_hz)
                .expect("validated when the scenario was built");
            run(law, scenario, f, trace)
        }
    }
}

fn run<L: AxisLaw + ?Sized, F: Filter>(law: &mut L, s: &Scenario, mut filter: F, tr: &mut Trace) {
    law.reset();
    run_loop(s, tr, |m| filter.step(*m), |e| law.step(*e));
}

/// A sample's value on every axis of the loop: one f64, or a [`Vector6`] (row-major in a
/// [`Trace6`]). Private: it only lets [`run_loop`] write both traces.
trait Row: Copy + core::ops::Add<Output = Self> + core::ops::Sub<Output = Self> {
    /// Values per sample.
    const WIDTH: usize;
    /// Appends the value to a trace array (within its reserved capacity).
    fn push_to(&self, array: &mut Vec<f64>);
}

impl Row for f64 {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn push_to(&self, array: &mut Vec<f64>) {
        array.push(*self);
    }
}

impl Row for Vector6 {
    const WIDTH: usize = 6;
    #[inline(always)]
    fn push_to(&self, array: &mut Vec<f64>) {
        array.extend_from_slice(self.as_slice());
    }
}

/// A trace's arrays, in the order [`run_loop`] writes them: t, xe, xd, x, f, f_measured,
/// f_filtered, fd, ef, ex, xr.
trait Columns {
    fn columns_mut(&mut self) -> [&mut Vec<f64>; 11];
}

/// What the loop needs from a scenario, single-axis or six-axis.
trait Plant {
    type Value: Row;
    type Noise;
    fn steps(&self) -> usize;
    fn dt(&self) -> f64;
    fn x0(&self) -> Self::Value;
    fn noise_source(&self) -> Self::Noise;
    fn sample(noise: &mut Self::Noise) -> Self::Value;
    /// (xe, xd, fd) at time t.
    fn references(&self, time: f64) -> (Self::Value, Self::Value, Self::Value);
    fn force(&self, surface: &Self::Value, position: &Self::Value) -> Self::Value;
}

impl Plant for Scenario {
    type Value = f64;
    type Noise = UniformNoise;
    fn steps(&self) -> usize {
        self.steps
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn x0(&self) -> f64 {
        self.x0
    }
    fn noise_source(&self) -> UniformNoise {
        UniformNoise::new(self.noise_amplitude, self.seed).expect("validated")
    }
    #[inline(always)]
    fn sample(noise: &mut UniformNoise) -> f64 {
        noise.sample()
    }
    #[inline(always)]
    fn references(&self, time: f64) -> (f64, f64, f64) {
        (self.xe.eval(time), self.xd.eval(time), self.fd.eval(time))
    }
    #[inline(always)]
    fn force(&self, surface: &f64, position: &f64) -> f64 {
        self.spring.force(*surface, *position)
    }
}

impl Plant for Scenario6 {
    type Value = Vector6;
    type Noise = UniformNoise6;
    fn steps(&self) -> usize {
        self.steps
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn x0(&self) -> Vector6 {
        self.x0
    }
    fn noise_source(&self) -> UniformNoise6 {
        UniformNoise6::new(self.noise_amplitude, self.seed).expect("validated")
    }
    #[inline(always)]
    fn sample(noise: &mut UniformNoise6) -> Vector6 {
        noise.sample()
    }
    #[inline(always)]
    fn references(&self, time: f64) -> (Vector6, Vector6, Vector6) {
        (
            Vector6::from_fn(|a, _| self.xe[a].eval(time)),
            Vector6::from_fn(|a, _| self.xd[a].eval(time)),
            Vector6::from_fn(|a, _| self.fd[a].eval(time)),
        )
    }
    #[inline(always)]
    fn force(&self, surface: &Vector6, position: &Vector6) -> Vector6 {
        self.spring.force(surface, position)
    }
}

/// The section 4 loop (see the module docs), once for both scenario kinds; `filter` and `law`
/// are closures over the concrete filter and law, so each combination is monomorphized and the
/// loop has no dynamic dispatch. The caller resets the law.
#[inline(always)]
fn run_loop<P: Plant, T: Columns>(
    s: &P,
    tr: &mut T,
    mut filter: impl FnMut(&P::Value) -> P::Value,
    mut law: impl FnMut(&P::Value) -> P::Value,
) {
    let n = s.steps();
    let dt = s.dt();
    let width = P::Value::WIDTH;
    let [t, xe, xd, x, f, f_measured, f_filtered, fd, ef, ex, xr] = tr.columns_mut();
    // Empty the arrays and make room for n samples (no allocation when a reused trace already
    // has the capacity); the loop pushes, so nothing is written twice.
    t.clear();
    t.reserve_exact(n);
    for a in [
        &mut *xe,
        &mut *xd,
        &mut *x,
        &mut *f,
        &mut *f_measured,
        &mut *f_filtered,
        &mut *fd,
        &mut *ef,
        &mut *ex,
        &mut *xr,
    ] {
        a.clear();
        a.reserve_exact(width * n);
    }
    let mut noise = s.noise_source();
    let mut position = s.x0();
    for i in 0..n {
        let time = i as f64 * dt;
        let (surface, desired, force_desired) = s.references(time);
        let force = s.force(&surface, &position);
        let measured = force + P::sample(&mut noise);
        let filtered = filter(&measured);
        let error = filtered - force_desired;
        let correction = law(&error);
        let command = desired + correction;
        t.push(time);
        surface.push_to(xe);
        desired.push_to(xd);
        position.push_to(x);
        force.push_to(f);
        measured.push_to(f_measured);
        filtered.push_to(f_filtered);
        force_desired.push_to(fd);
        error.push_to(ef);
        correction.push_to(ex);
        command.push_to(xr);
        // Ideal tracking, one sample late: the command sent now is where the tool is next.
        position = command;
    }
}

/// A validated six-axis scenario: build it with [`Scenario6::builder`]. Each axis has its own
/// stiffness, profiles, noise amplitude and initial position; contact kind, filter and period
/// are shared.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario6 {
    dt: f64,
    steps: usize,
    spring: Spring6,
    xe: [Profile; 6],
    xd: [Profile; 6],
    fd: [Profile; 6],
    noise_amplitude: Vector6,
    seed: u64,
    filter: ResolvedFilter,
    x0: Vector6,
}

/// Builds a [`Scenario6`]; every setter can be left at its default.
#[derive(Debug, Clone)]
pub struct Scenario6Builder {
    dt: f64,
    length: Length,
    ke: Vector6,
    contact: Contact,
    xe: [Profile; 6],
    xd: [Profile; 6],
    fd: [Profile; 6],
    noise_amplitude: Vector6,
    seed: u64,
    filter: FilterSpec,
    x0: Option<Vector6>,
    bad_axis: Option<usize>,
}

impl Default for Scenario6Builder {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            length: Length::Steps(1000),
            ke: Vector6::repeat(27_000.0),
            contact: Contact::Unilateral,
            xe: core::array::from_fn(|_| zero()),
            xd: core::array::from_fn(|_| zero()),
            fd: core::array::from_fn(|_| zero()),
            noise_amplitude: Vector6::zeros(),
            seed: 0,
            filter: FilterSpec::None,
            x0: None,
            bad_axis: None,
        }
    }
}

impl Scenario6Builder {
    fn put(&mut self, which: fn(&mut Self) -> &mut [Profile; 6], axis: usize, p: Profile) {
        match crate::error::axis(axis) {
            Ok(a) => which(self)[a] = p,
            Err(_) => self.bad_axis = Some(axis),
        }
    }
    /// The control period T in seconds (default 1 ms).
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }
    /// The number of samples N (default 1000).
    pub fn steps(mut self, steps: usize) -> Self {
        self.length = Length::Steps(steps);
        self
    }
    /// The length as a duration in seconds: N = round(duration / dt).
    pub fn duration(mut self, seconds: f64) -> Self {
        self.length = Length::Duration(seconds);
        self
    }
    /// The per-axis stiffness (default 27 000 N/m on each; 0 for an axis in free space).
    pub fn ke(mut self, ke: Vector6) -> Self {
        self.ke = ke;
        self
    }
    /// Unilateral (default) or bilateral contact, on every axis.
    pub fn contact(mut self, contact: Contact) -> Self {
        self.contact = contact;
        self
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
    /// Per-axis uniform noise half-widths, from `seed`.
    pub fn noise(mut self, amplitude: Vector6, seed: u64) -> Self {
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
    pub fn initial_position(mut self, x0: Vector6) -> Self {
        self.x0 = Some(x0);
        self
    }

    /// Validates and builds the scenario.
    ///
    /// # Errors
    /// As [`ScenarioBuilder::build`], plus an axis index outside 0..6 given to a profile setter.
    pub fn build(self) -> crate::Result<Scenario6> {
        if let Some(axis) = self.bad_axis {
            return Err(Error::Axis { axis });
        }
        let dt = positive("dt", self.dt)?;
        let steps = resolve_steps(self.length, dt)?;
        let x0 = match self.x0 {
            Some(x0) => {
                for &v in x0.iter() {
                    finite("x0", v)?;
                }
                x0
            }
            None => Vector6::from_fn(|i, _| self.xd[i].eval(0.0)),
        };
        for &a in self.noise_amplitude.iter() {
            non_negative("noise_amplitude", a)?;
        }
        Ok(Scenario6 {
            dt,
            steps,
            spring: Spring6::new(self.ke, self.contact)?,
            filter: ResolvedFilter::resolve(&self.filter, dt)?,
            noise_amplitude: self.noise_amplitude,
            seed: self.seed,
            xe: self.xe,
            xd: self.xd,
            fd: self.fd,
            x0,
        })
    }
}

impl Scenario6 {
    /// A builder with the defaults: T = 1 ms, 1000 samples, ke = 27 000 N/m unilateral on each
    /// axis, all profiles 0, no noise, no filter, x(0) = xd(0).
    pub fn builder() -> Scenario6Builder {
        Scenario6Builder::default()
    }
    /// The control period T, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// The number of samples N.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// The environment springs.
    pub fn spring(&self) -> Spring6 {
        self.spring
    }
    /// The initial positions x(0).
    pub fn initial_position(&self) -> Vector6 {
        self.x0
    }
    /// The per-axis noise half-widths and the seed.
    pub fn noise(&self) -> (Vector6, u64) {
        (self.noise_amplitude, self.seed)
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
    /// The force filter (the same on each axis).
    pub fn filter(&self) -> FilterSpec {
        self.filter.spec()
    }
}

/// The six-axis run. `t` has N values; every other array is N×6, row-major (sample n, axis i at
/// index 6n + i), so it hands to numpy as an (N, 6) array without copying.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace6 {
    /// Time t = nT, s (N values).
    pub t: Vec<f64>,
    /// Surface heights.
    pub xe: Vec<f64>,
    /// Desired positions.
    pub xd: Vec<f64>,
    /// Commands xr = xd + ex.
    pub xr: Vec<f64>,
    /// Actual positions x(n) = xr(n−1).
    pub x: Vec<f64>,
    /// True contact forces.
    pub f: Vec<f64>,
    /// Measured forces (with noise).
    pub f_measured: Vec<f64>,
    /// Filtered measured forces.
    pub f_filtered: Vec<f64>,
    /// Desired forces.
    pub fd: Vec<f64>,
    /// Force errors.
    pub ef: Vec<f64>,
    /// Position corrections.
    pub ex: Vec<f64>,
}

impl Trace6 {
    /// The number of samples N (rows).
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True for a trace of no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Row `n` of one of the N×6 arrays as a vector, e.g. `Trace6::row(&trace.f, 10)`.
    ///
    /// # Panics
    /// If the array has fewer than n + 1 rows.
    pub fn row(array: &[f64], n: usize) -> Vector6 {
        Vector6::from_column_slice(&array[6 * n..6 * n + 6])
    }
}

impl Columns for Trace6 {
    fn columns_mut(&mut self) -> [&mut Vec<f64>; 11] {
        [
            &mut self.t,
            &mut self.xe,
            &mut self.xd,
            &mut self.x,
            &mut self.f,
            &mut self.f_measured,
            &mut self.f_filtered,
            &mut self.fd,
            &mut self.ef,
            &mut self.ex,
            &mut self.xr,
        ]
    }
}

/// Runs the six-axis `law` through `scenario` (the law is reset first).
pub fn simulate6<L: SixAxisLaw + ?Sized>(law: &mut L, scenario: &Scenario6) -> Trace6 {
    let mut trace = Trace6::default();
    simulate6_into(law, scenario, &mut trace);
    trace
}

/// As [`simulate6`], writing into `trace` and reusing its arrays.
pub fn simulate6_into<L: SixAxisLaw + ?Sized>(
    law: &mut L,
    scenario: &Scenario6,
    trace: &mut Trace6,
) {
    match &scenario.filter {
        ResolvedFilter::None => run6(law, scenario, Passthrough, trace),
        ResolvedFilter::Fir(d) => run6(law, scenario, d.filter6(), trace),
        ResolvedFilter::FirstOrder {
            cutoff_hz,
            sample_rate_hz,
        } => {
            let f = FirstOrderLowPass6::new(*cutoff_hz, *sample_rate_hz)
                .expect("validated when the scenario was built");
            run6(law, scenario, f, trace)
        }
    }
}

fn run6<L: SixAxisLaw + ?Sized, F: Filter6>(
    law: &mut L,
    s: &Scenario6,
    mut filter: F,
    tr: &mut Trace6,
) {
    law.reset();
    run_loop(s, tr, |m| filter.step(m), |e| law.step(e));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Window;
    use proptest::prelude::*;

    /// The test law: a pure integrator ex(n) = ex(n−1) + T·ki·ef(n). With f = ke(xe − x) and the
    /// one-sample delay, the force obeys f(n+1) − fd = (1 − T·ki·ke)(f(n) − fd).
    #[derive(Debug, Clone)]
    struct Integrator {
        gain: f64, // T·ki
        ex: f64,
    }

    impl AxisLaw for Integrator {
        fn step(&mut self, ef: f64) -> f64 {
            self.ex += self.gain * ef;
            self.ex
        }
        fn reset(&mut self) {
            self.ex = 0.0;
        }
    }

    /// Six independent integrators with per-axis gains.
    struct Integrator6 {
        gain: Vector6,
        ex: Vector6,
    }

    impl SixAxisLaw for Integrator6 {
        fn step(&mut self, ef: &Vector6) -> Vector6 {
            self.ex += self.gain.component_mul(ef);
            self.ex
        }
        fn reset(&mut self) {
            self.ex = Vector6::zeros();
        }
    }

    /// A law whose output is its call count in mm: shows exactly which command lands where.
    struct Counter(f64);

    impl AxisLaw for Counter {
        fn step(&mut self, _ef: f64) -> f64 {
            self.0 += 1e-3;
            self.0
        }
        fn reset(&mut self) {
            self.0 = 0.0;
        }
    }

    fn c(v: f64) -> Profile {
        Profile::constant(v).unwrap()
    }

    #[test]
    fn a_force_step_converges_to_fd_at_the_predicted_rate() {
        let (ke, dt, ki, fd) = (27_000.0, 1e-3, 0.02, 10.0);
        let s = Scenario::builder()
            .dt(dt)
            .duration(0.2)
            .ke(ke)
            .contact(Contact::Bilateral)
            .desired_force(c(fd))
            .build()
            .unwrap();
        assert_eq!(s.steps(), 200);
        let mut law = Integrator {
            gain: dt * ki,
            ex: 0.0,
        };
        let tr = simulate(&mut law, &s);
        let rho: f64 = 1.0 - dt * ki * ke; // 0.46
        for n in 0..tr.len() {
            let predicted = fd * (1.0 - rho.powi(n as i32));
            assert!(
                (tr.f[n] - predicted).abs() < 1e-9,
                "n {n}: {} vs {predicted}",
                tr.f[n]
            );
        }
        assert!((tr.f[199] - fd).abs() < 1e-12);
        assert!(tr.ef[199].abs() < 1e-12);
        // Pressing 10 N into a 27 kN/m spring takes 10/27000 m of penetration.
        assert!((tr.x[199] + fd / ke).abs() < 1e-15);
    }

    #[test]
    fn the_delay_is_exactly_one_sample() {
        let (ke, xe, xd, x0) = (1000.0, 0.01, 0.02, 0.005);
        let s = Scenario::builder()
            .ke(ke)
            .contact(Contact::Bilateral)
            .surface(c(xe))
            .desired_position(c(xd))
            .desired_force(c(3.0))
            .initial_position(x0)
            .steps(6)
            .build()
            .unwrap();
        let tr = simulate(&mut Counter(0.0), &s);
        // n = 0: the tool is at x0, untouched by any command.
        assert_eq!(tr.x[0], x0);
        assert_eq!(tr.f[0], ke * (xe - x0));
        assert_eq!(tr.ef[0], tr.f[0] - 3.0);
        assert_eq!(tr.ex[0], 1e-3);
        assert_eq!(tr.xr[0], xd + 1e-3);
        // n ≥ 1: the tool is where the previous command sent it, not the current one.
        for n in 1..6 {
            assert_eq!(tr.x[n], tr.xr[n - 1]);
            assert_ne!(tr.x[n], tr.xr[n]);
            assert_eq!(tr.f[n], ke * (xe - tr.xr[n - 1]));
            assert_eq!(tr.t[n], n as f64 * 1e-3);
        }
        // By hand with the integrator: f0 = 0 (x0 = xe), ex0 = g(0 − fd), f1 = −ke·ex0, …
        let g = 1e-4;
        let s = Scenario::builder()
            .ke(ke)
            .contact(Contact::Bilateral)
            .desired_force(c(2.0))
            .steps(3)
            .build()
            .unwrap();
        let tr = simulate(&mut Integrator { gain: g, ex: 0.0 }, &s);
        let ex0 = g * (0.0 - 2.0);
        let f1 = ke * (0.0 - ex0);
        let ex1 = ex0 + g * (f1 - 2.0);
        let f2 = ke * (0.0 - ex1);
        assert_eq!(tr.f, vec![0.0, f1, f2]);
        assert_eq!(tr.ex[..2], [ex0, ex1]);
    }

    #[test]
    fn unilateral_contact_never_pulls() {
        // Asking for a pulling force (fd < 0) from above the surface: the unilateral world gives
        // zero, never a negative force; the bilateral one pulls.
        let build = |contact| {
            Scenario::builder()
                .ke(27_000.0)
                .contact(contact)
                .surface(Profile::sinusoid(0.0, 0.002, 1.0, 0.0).unwrap())
                .desired_force(Profile::sinusoid(5.0, 20.0, 0.7, 0.0).unwrap())
                .noise(0.2, 3)
                .duration(3.0)
                .build()
                .unwrap()
        };
        let mut law = Integrator {
            gain: 2e-5,
            ex: 0.0,
        };
        let u = simulate(&mut law, &build(Contact::Unilateral));
        assert!(u.f.iter().all(|&f| f >= 0.0));
        assert!(
            u.f.iter().filter(|&&f| f == 0.0).count() > 100,
            "it does leave the surface"
        );
        assert!(u.f.iter().any(|&f| f > 5.0), "and presses on it");
        let b = simulate(&mut law, &build(Contact::Bilateral));
        assert!(b.f.iter().any(|&f| f < -5.0));
    }

    #[test]
    fn an_approach_from_free_space_makes_contact_and_settles_at_fd() {
        // xd 5 mm above a unilateral surface, fd = 5 N: in free space ef = −fd, so the integrator
        // moves the tool down at T·ki·fd per sample until it touches, then the contact loop
        // (pole 1 − T·ki·ke = 0.46) settles. The force never goes negative on the way.
        let (ke, g, fd) = (27_000.0, 2e-5, 5.0);
        let s = Scenario::builder()
            .ke(ke)
            .desired_position(c(0.005))
            .desired_force(c(fd))
            .duration(0.5)
            .build()
            .unwrap();
        let tr = simulate(&mut Integrator { gain: g, ex: 0.0 }, &s);
        let contact = tr.f.iter().position(|&f| f > 0.0).unwrap();
        // −0.005 m of correction at 1e-4 m per sample: 50 samples to reach the surface.
        assert!((49..=52).contains(&contact), "{contact}");
        assert!(tr.f[..contact].iter().all(|&f| f == 0.0));
        assert!(tr.f.iter().all(|&f| f >= 0.0));
        assert!((tr.f[499] - fd).abs() < 1e-9);
        // Overshoot on impact is bounded: the integrator carries no wound-up force state.
        let peak = tr.f.iter().copied().fold(0.0, f64::max);
        assert!(peak < 2.0 * fd, "{peak}");
    }

    #[test]
    fn the_delayed_discrete_loop_is_stable_only_below_its_pole_bound() {
        // With the one-sample delay, the integrator loop's pole is 1 − T·ki·ke: stable for
        // T·ki·ke < 2, divergent (alternating sign) above, whatever the continuous loop says.
        let ke = 27_000.0;
        let run = |loop_gain: f64| {
            let s = Scenario::builder()
                .ke(ke)
                .contact(Contact::Bilateral)
                .desired_force(c(1.0))
                .steps(400)
                .build()
                .unwrap();
            simulate(
                &mut Integrator {
                    gain: loop_gain / ke,
                    ex: 0.0,
                },
                &s,
            )
        };
        let stable = run(1.9);
        assert!((stable.f[399] - 1.0).abs() < 1e-6);
        let unstable = run(2.1);
        assert!(unstable.f[399].abs() > 1e6);
        assert!(unstable.ef[398] * unstable.ef[399] < 0.0); // the pole at z ≈ −1.1
    }

    #[test]
    fn same_seed_same_trace() {
        let fir = FirLowPass::design(30.0, 1000.0, 31, Window::Hamming).unwrap();
        let build = |seed| {
            Scenario::builder()
                .desired_force(Profile::quintic(0.0, 1.0, 0.0, 5.0).unwrap())
                .noise(0.2, seed)
                .filter(FilterSpec::Fir(fir.clone()))
                .duration(2.0)
                .build()
                .unwrap()
        };
        let mut law = Integrator {
            gain: 2e-5,
            ex: 0.0,
        };
        let a = simulate(&mut law, &build(11));
        let b = simulate(&mut law, &build(11)); // the same law object: reset by simulate
        assert_eq!(a, b);
        let c = simulate(&mut law, &build(12));
        assert_ne!(a.f_measured, c.f_measured);
        // simulate_into reuses a trace and gives the same arrays.
        let mut reused = c.clone();
        simulate_into(&mut law, &build(11), &mut reused);
        assert_eq!(reused, a);
    }

    #[test]
    fn the_measurement_and_the_filter_are_what_the_trace_says() {
        let fir = FirLowPass::design(20.0, 1000.0, 41, Window::Blackman).unwrap();
        for spec in [
            FilterSpec::None,
            FilterSpec::Fir(fir.clone()),
            FilterSpec::FirstOrder { cutoff_hz: 15.0 },
        ] {
            let s = Scenario::builder()
                .desired_force(c(4.0))
                .noise(0.2, 5)
                .filter(spec.clone())
                .steps(500)
                .build()
                .unwrap();
            let tr = simulate(
                &mut Integrator {
                    gain: 2e-5,
                    ex: 0.0,
                },
                &s,
            );
            let mut noise = UniformNoise::new(0.2, 5).unwrap();
            let mut fir_f = fir.filter();
            let mut lp = FirstOrderLowPass::new(15.0, 1000.0).unwrap();
            for n in 0..tr.len() {
                assert_eq!(tr.f_measured[n], tr.f[n] + noise.sample());
                let expect = match spec {
                    FilterSpec::None => tr.f_measured[n],
                    FilterSpec::Fir(_) => fir_f.step(tr.f_measured[n]),
                    FilterSpec::FirstOrder { .. } => lp.step(tr.f_measured[n]),
                };
                assert_eq!(tr.f_filtered[n], expect);
                assert_eq!(tr.ef[n], tr.f_filtered[n] - tr.fd[n]);
                assert_eq!(tr.xr[n], tr.xd[n] + tr.ex[n]);
            }
        }
        // Filtering cuts the noise the law sees: the FIR-filtered error is quieter.
        let noisy = |spec| {
            let s = Scenario::builder()
                .contact(Contact::Bilateral)
                .desired_force(c(4.0))
                .noise(0.2, 9)
                .filter(spec)
                .duration(3.0)
                .build()
                .unwrap();
            // A low gain: the FIR's 20-sample group delay would destabilize the loop at
            // T·ki·ke = 0.54 (DESIGN §2.4); at 0.027 it is well damped.
            let tr = simulate(
                &mut Integrator {
                    gain: 1e-6,
                    ex: 0.0,
                },
                &s,
            );
            assert!(tr.f.iter().all(|f| f.abs() < 10.0));
            let tail = &tr.ef[1000..];
            (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt()
        };
        let raw = noisy(FilterSpec::None);
        let filtered = noisy(FilterSpec::Fir(fir));
        assert!(filtered < 0.5 * raw, "{filtered} vs {raw}");
    }

    #[test]
    fn invalid_scenarios_are_refused() {
        let b = Scenario::builder;
        let err = |r: crate::Result<Scenario>| r.unwrap_err();
        assert!(matches!(
            err(b().dt(0.0).build()),
            Error::OutOfRange {
                parameter: "dt",
                ..
            }
        ));
        assert!(matches!(
            err(b().dt(f64::NAN).build()),
            Error::NotFinite {
                parameter: "dt",
                ..
            }
        ));
        assert!(matches!(
            err(b().steps(0).build()),
            Error::OutOfRange {
                parameter: "steps",
                ..
            }
        ));
        assert!(matches!(
            err(b().duration(-1.0).build()),
            Error::OutOfRange {
                parameter: "duration",
                ..
            }
        ));
        assert!(matches!(
            err(b().duration(1e-5).build()),
            Error::OutOfRange {
                parameter: "duration",
                ..
            }
        ));
        assert!(matches!(
            err(b().ke(-1.0).build()),
            Error::OutOfRange {
                parameter: "ke",
                ..
            }
        ));
        assert!(matches!(
            err(b().noise(-0.2, 0).build()),
            Error::OutOfRange {
                parameter: "noise_amplitude",
                ..
            }
        ));
        assert!(matches!(
            err(b().initial_position(f64::INFINITY).build()),
            Error::NotFinite {
                parameter: "x0",
                ..
            }
        ));
        let fir = FirLowPass::design(30.0, 500.0, 31, Window::Hamming).unwrap();
        assert!(matches!(
            err(b().filter(FilterSpec::Fir(fir)).build()),
            Error::Conflict {
                parameter: "filter",
                other: "dt",
                ..
            }
        ));
        assert!(matches!(
            err(b()
                .filter(FilterSpec::FirstOrder { cutoff_hz: 500.0 })
                .build()),
            Error::OutOfRange {
                parameter: "cutoff_hz",
                ..
            }
        ));
        let e6 = Scenario6::builder().surface(6, c(0.0)).build().unwrap_err();
        assert_eq!(e6, Error::Axis { axis: 6 });
        assert!(
            Scenario6::builder()
                .ke(Vector6::repeat(-1.0))
                .build()
                .is_err()
        );
        assert!(
            Scenario6::builder()
                .noise(Vector6::repeat(-1.0), 0)
                .build()
                .is_err()
        );
        // The defaults build, and x(0) defaults to xd(0).
        let s = b().desired_position(c(0.3)).build().unwrap();
        assert_eq!(s.initial_position(), 0.3);
        assert_eq!(s.steps(), 1000);
    }

    #[test]
    fn six_axes_match_six_single_axis_runs_and_lay_out_row_major() {
        let ke = Vector6::new(27_000.0, 10_000.0, 5_000.0, 0.0, 300.0, 100.0);
        // Loop gains T·ki·ke of 0.02 to 0.04: stable with the FIR's 10-sample delay.
        let gain = Vector6::new(1e-6, 3e-6, 6e-6, 1e-3, 1e-4, 3e-4);
        let fir = FirLowPass::design(40.0, 1000.0, 21, Window::Hann).unwrap();
        let mut b6 = Scenario6::builder()
            .ke(ke)
            .contact(Contact::Bilateral)
            .filter(FilterSpec::Fir(fir.clone()))
            .duration(0.5);
        for a in 0..6 {
            b6 = b6
                .surface(a, c(0.001 * a as f64))
                .desired_position(a, Profile::ramp(0.1, 0.0, 0.01 * a as f64).unwrap())
                .desired_force(a, Profile::step(0.05, 0.0, 1.0 + a as f64).unwrap());
        }
        let s6 = b6.build().unwrap();
        let tr6 = simulate6(
            &mut Integrator6 {
                gain,
                ex: Vector6::zeros(),
            },
            &s6,
        );
        assert_eq!(tr6.len(), 500);
        assert_eq!(tr6.f.len(), 500 * 6);
        for a in 0..6 {
            let s = Scenario::builder()
                .ke(ke[a])
                .contact(Contact::Bilateral)
                .filter(FilterSpec::Fir(fir.clone()))
                .duration(0.5)
                .surface(c(0.001 * a as f64))
                .desired_position(Profile::ramp(0.1, 0.0, 0.01 * a as f64).unwrap())
                .desired_force(Profile::step(0.05, 0.0, 1.0 + a as f64).unwrap())
                .build()
                .unwrap();
            let tr = simulate(
                &mut Integrator {
                    gain: gain[a],
                    ex: 0.0,
                },
                &s,
            );
            for n in 0..500 {
                assert!((tr6.f[6 * n + a] - tr.f[n]).abs() < 1e-9, "axis {a} n {n}");
                assert!(tr.f[n].abs() < 20.0);
                // The six-channel FIR sums in another order: equal to rounding, not bit for bit.
                assert!((tr6.xr[6 * n + a] - tr.xr[n]).abs() < 1e-13);
                assert_eq!(Trace6::row(&tr6.x, n)[a], tr6.x[6 * n + a]);
            }
        }
        // Per-axis noise, deterministic; the one-sample delay on every axis.
        let s6 = Scenario6::builder()
            .noise(Vector6::new(0.2, 0.0, 0.1, 0.0, 0.0, 0.3), 4)
            .steps(50)
            .build()
            .unwrap();
        let mut law = Integrator6 {
            gain,
            ex: Vector6::zeros(),
        };
        let a = simulate6(&mut law, &s6);
        let mut b = Trace6::default();
        simulate6_into(&mut law, &s6, &mut b);
        assert_eq!(a, b);
        for n in 1..50 {
            assert_eq!(Trace6::row(&a.x, n), Trace6::row(&a.xr, n - 1));
            let noise = Trace6::row(&a.f_measured, n) - Trace6::row(&a.f, n);
            assert_eq!((noise[1], noise[3]), (0.0, 0.0));
            assert!(noise[5].abs() <= 0.3);
        }
        assert!(a.f.iter().all(|&f| f >= 0.0)); // unilateral by default
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn any_unilateral_run_never_pulls_and_keeps_the_delay(
            ke in 100.0f64..100_000.0,
            loop_gain in 0.01f64..3.0, // T·ki·ke, stable below 2 and not above
            amplitude in 0.0f64..0.02,
            frequency in 0.0f64..5.0,
            fd0 in -20.0f64..20.0,
            noise in 0.0f64..1.0,
            seed in any::<u64>(),
        ) {
            let s = Scenario::builder()
                .ke(ke)
                .surface(Profile::sinusoid(0.0, amplitude, frequency, 0.0).unwrap())
                .desired_force(Profile::sinusoid(fd0, 5.0, 0.3, 0.0).unwrap())
                .noise(noise, seed)
                .steps(300)
                .build()
                .unwrap();
            let tr = simulate(&mut Integrator { gain: loop_gain / ke, ex: 0.0 }, &s);
            prop_assert_eq!(tr.len(), 300);
            prop_assert!(tr.f.iter().all(|&f| f >= 0.0));
            for n in 1..300 {
                prop_assert_eq!(tr.x[n].to_bits(), tr.xr[n - 1].to_bits());
                prop_assert!((tr.f_measured[n] - tr.f[n]).abs() <= noise);
            }
        }
    }
}
