//! A closed-loop simulator of the paper's section 4 loop (Fig. 6), single-axis and six-axis.
//!
//! One sample n, period T, t = nT:
//!
//! ```text
//! x(n)   = xr(n−1)                 ideal position tracking, one sample late (x(0) = x0)
//! f(n)   = spring(xe(n), x(n))      ke·(xe − x), unilateral by default (docs/design.md §2.7)
//! fm(n)  = f(n) + noise(n)          uniform ±a, seeded
//! ff(n)  = filter(fm)(n)            none, FIR or first-order
//! ef(n)  = ff(n) − fd(n)
//! ex(n)  = law.step(ef(n))          positive ex retracts
//! xr(n)  = xd(n) + ex(n)            the command sent at n, reached at n+1
//! ```
//!
//! The one-sample delay is the one a real loop has: the force measured at n comes from the
//! command sent at n−1 (docs/design.md §2.4). The loop, the scenario and its builder are written once,
//! generic over the axes ([`Axes`]: one `f64` for [`Scenario`], a [`crate::Vector6`] for
//! [`Scenario6`]); the loop is generic over the law and the filter too, so each combination is
//! monomorphized. The trace arrays are sized once before the loop and nothing is allocated
//! inside it.
//!
//! The paper's section 4 scenario (Fig. 7), with any [`crate::AxisLaw`] (here a pure integrator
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

mod axes;
mod filter;
pub(crate) mod lanes;
mod run;
mod scenario;
mod trace;

pub use axes::Axes;
pub use filter::FilterSpec;
pub use run::{simulate, simulate_into, simulate6, simulate6_into};
pub use scenario::{
    Scenario, Scenario6, Scenario6Builder, ScenarioBuilder, ScenarioBuilderOf, ScenarioOf,
};
pub use trace::{Trace, Trace6};

#[cfg(test)]
mod tests;
