//! Stability of one axis' sampled force loop: the verdict, the largest pole radius, the largest
//! stable integral gain and the least damping that keeps a pole-radius margin.
//!
//! The loop is the one the engine runs (see [`SampledLoop`]): the Tustin image (13) of the
//! admittance (12), a spring contact (15), `delay` samples between command and measurement, and
//! the force filter in the feedback path ([`Feedback`]: none, an FIR, or the first-order
//! low-pass), F/Fd = L/(1 + L G). The continuous limit is (17)–(19); the Routh bound (21),
//! ki < b (k + ke)/(m ke), is what the sampled loop tightens.
//!
//! # Method: an exact sign test on the bilinear image
//!
//! Stability is decided without computing a root. The characteristic polynomial is formed in the
//! bilinear variable p = (z − 1)/(z + 1), where Tustin is the plain substitution s = p/h and each
//! sample of delay a factor (1 − p)/(1 + p); |z| < 1 iff Re p < 0, so the verdict is the
//! Routh–Hurwitz test on that polynomial: n²/4 multiply-adds for degree n, a sign per row.
//!
//! - **Why a sign test, not root finding.** Only signs are needed for a verdict. A root finder
//!   (the companion matrix's eigenvalues) iterates to convergence — O(n³), a data-dependent
//!   number of sweeps, heap storage for a size known at run time — and then the verdict still
//!   hangs on comparing a computed real part with 0. The sign test is a fixed sequence of
//!   arithmetic: deterministic, bounded, allocation-free, cheap enough to run in a bisection.
//! - **Why in p, not Schur–Cohn/Jury in z.** The two criteria are the same in exact arithmetic
//!   (the bilinear map takes the unit disc onto the left half plane), but not in float64. At
//!   small dt the loop's poles crowd around z = 1 and the z-polynomial's coefficients, of order 1,
//!   carry the loop's slow dynamics only in differences of order (dt/τ)³. Measured on a sample
//!   of random loops (delays up to 20 samples, 15- and 31-tap FIRs, 100 Hz to 100 kHz) against a
//!   60-digit evaluation of the same test, Jury's test on the float64 z-polynomial put the ki bound
//!   off by 1e-10 to 1e-6 (relative) at 1–8 kHz and called loops unstable that are stable at
//!   8–65 kHz (its bound then 0), while the test in p stayed within 7e-13 everywhere. In p the
//!   polynomial is built from m, b h, k h², ke h², ki ke h³ without cancellation (the reason
//!   `iaac.analysis` computes its poles there too). A test in this module keeps one such z-domain
//!   failure on record.
//! - **A radius margin.** "Every pole inside |z| < ρ" is the same sign test after the Möbius map
//!   p = (α + q)/(1 + α q), α = (ρ − 1)/(ρ + 1), the identity at ρ = 1
//!   ([`SampledLoop::poles_within`]); the largest pole radius is the bisection on it
//!   ([`SampledLoop::pole_radius`]).
//! - **Searches.** The characteristic polynomial is affine in every gain, so [`ki_bound`] and
//!   [`b_floor`] assemble it in O(n) per step and bisect on the sign test; ki = 0 leaves the
//!   integrator's pole exactly on z = 1, reported as not (asymptotically) stable.
//!
//! Cost (release build, criterion bench `stability`, BENCHMARKS.md): a verdict 0.12 µs for the
//! plain one-sample loop (degree 4), 0.35 µs with 20 samples of delay (degree 23), 1.05 µs with
//! 20 samples and a 31-tap FIR (degree 53); a ki bound 12 µs to 0.13 ms over the same loops (up
//! to about 190 verdicts); a pole radius about 43 verdicts, each after the Möbius map.
//!
//! Everything here works on fixed-capacity arrays on the stack (degree at most [`MAX_DEGREE`]):
//! no allocation, no panic, deterministic results.
//!
//! [`ki_bound`]: SampledLoop::ki_bound
//! [`b_floor`]: SampledLoop::b_floor

mod b_floor;
mod feedback;
mod hurwitz;
mod ki_bound;
mod poly;
mod response;
mod sampled_loop;

#[cfg(test)]
mod tests;

pub use b_floor::BFloorSearch;
pub use feedback::Feedback;
#[cfg(test)]
pub(crate) use hurwitz::sign_tests;
pub use ki_bound::KiBoundSearch;
pub use sampled_loop::SampledLoop;

use crate::error::{Error, finite};

/// Largest measurement delay, in samples (32 ms at 1 kHz).
pub const MAX_DELAY: usize = 32;

/// Largest number of FIR taps in the feedback path.
pub const MAX_TAPS: usize = 64;

/// Largest degree of the characteristic polynomial: the admittance's 3, the delay, the filter.
pub const MAX_DEGREE: usize = 3 + MAX_DELAY + MAX_TAPS - 1;

/// The default relative tolerance of the searches.
pub const DEFAULT_RTOL: f64 = 1e-9;

/// Coefficients a polynomial can hold.
pub(crate) const CAPACITY: usize = MAX_DEGREE + 1;

/// Scan ratio of the searches, 2^(1/8): eight gains per octave. A window of the other verdict
/// narrower than one step can be stepped over.
pub(crate) const SCAN_RATIO: f64 = 1.090_507_732_665_257_7;

/// Where the scans start (ki: relative to the Routh bound) or end (b: relative to the ceiling).
pub(crate) const SCAN_START: f64 = 1e-6;

/// How far the ki scan goes above its start before it calls the bound infinite.
pub(crate) const SCAN_SPAN: f64 = 1e15;

/// Width of the bisection on the Möbius parameter α at which [`SampledLoop::pole_radius`] stops
/// (about 2e-13 in radius near 1, 43 sign tests).
pub(crate) const RADIUS_TOLERANCE: f64 = 1e-13;

/// Refuses a search tolerance outside [1e-15, 0.1].
pub(crate) fn check_rtol(rtol: f64) -> crate::Result<f64> {
    let rtol = finite("rtol", rtol)?;
    if (1e-15..=0.1).contains(&rtol) {
        Ok(rtol)
    } else {
        Err(Error::OutOfRange {
            parameter: "rtol",
            value: rtol,
            allowed: "1e-15 <= rtol <= 0.1",
        })
    }
}
