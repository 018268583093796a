//! The largest integral gain of a stable loop.

use super::hurwitz::is_hurwitz;
use super::sampled_loop::SampledLoop;
use super::{SCAN_RATIO, SCAN_SPAN, SCAN_START, check_rtol};
use crate::error::{non_negative, positive};

impl SampledLoop {
    /// The largest ki for which the loop with m, b, k is stable: the upper end ki* of the stable
    /// interval (0, ki*) that starts at ki = 0+ (near 0 the integrator's pole sits just inside
    /// z = 1 when the rest of the loop is stable).
    ///
    /// Located as the Python analysis (`iaac.analysis.discrete_ki_bound`) always has, so that the
    /// two agree on every loop, odd ones included:
    ///
    /// 1. a geometric scan of ratio 2^(1/8) from 1e-6 times the Routh bound (21),
    ///    b (k + ke)/(m ke) (or 1e-6/dt when that bound is 0), upwards, stopping at the first
    ///    unstable gain;
    /// 2. bisection between the last stable and the first unstable gain until they are `rtol`
    ///    (relative) apart; the stable end is returned.
    ///
    /// Each step is one Routh–Hurwitz sign test, the same arithmetic as
    /// [`SampledLoop::is_stable`], so the result is judged stable there and a gain `rtol` above it
    /// unstable. The scan visits at most 8 gains per octave up to the bound (about 160 for a
    /// bound near the Routh bound) and the bisection about log₂(1/rtol) − 3: some 190 tests, each
    /// O(n²) in the loop's degree n, nothing allocated.
    ///
    /// Without a filter, the Routh bound is an upper bound at every delay (Tustin maps the
    /// continuous loop exactly at delay 0, and delay only takes phase away; tested), but the scan
    /// does not rely on it: an unstable window below the bound is found when it is wider than a
    /// scan step, as in the Python analysis. With `delay` = 0 and no filter the result is the
    /// Routh bound (to about 1e-12).
    ///
    /// Returns 0.0 when the loop is unstable even at the scan's first gain (b = 0, or a contact
    /// too stiff for the sampled admittance), ∞ when no gain up to 1e15 times the first one
    /// destabilizes it.
    ///
    /// # Errors
    /// `m` not > 0, `b` or `k` not ≥ 0 (or not finite), `rtol` outside [1e-15, 0.1].
    pub fn ki_bound(&self, m: f64, b: f64, k: f64, rtol: f64) -> crate::Result<f64> {
        let mut search = KiBoundSearch::new(self, m, b, k, rtol)?;
        loop {
            if let Some(bound) = search.step(self) {
                return Ok(bound);
            }
        }
    }
}

/// [`SampledLoop::ki_bound`] as a resumable search: each [`KiBoundSearch::step`] makes at most
/// one sign test, so a real-time caller can spread the ~190 tests over cycles; run to its end it
/// is `ki_bound` itself (which is this loop), step for step the same arithmetic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KiBoundSearch {
    m: f64,
    b: f64,
    k: f64,
    rtol: f64,
    start: f64,
    lo: f64,
    hi: f64,
    phase: KiPhase,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KiPhase {
    /// The scan's first gain is yet to be tested.
    Start,
    /// Scanning up: `lo` stable, `hi` next.
    Scan,
    /// Bisecting between stable `lo` and unstable `hi`.
    Bisect,
}

impl KiBoundSearch {
    /// The search for the loop `lp` with m, b, k to the relative tolerance `rtol`.
    ///
    /// # Errors
    /// As [`SampledLoop::ki_bound`].
    pub fn new(lp: &SampledLoop, m: f64, b: f64, k: f64, rtol: f64) -> crate::Result<Self> {
        let m = positive("m", m)?;
        let b = non_negative("b", b)?;
        let k = non_negative("k", k)?;
        let rtol = check_rtol(rtol)?;
        let routh = b * (k + lp.ke()) / (m * lp.ke());
        let start = SCAN_START * if routh > 0.0 { routh } else { 1.0 / lp.dt() };
        Ok(Self {
            m,
            b,
            k,
            rtol,
            start,
            lo: start,
            hi: start,
            phase: KiPhase::Start,
        })
    }

    /// One sign test on `lp` (the loop the search was made for); the bound once it is found.
    pub fn step(&mut self, lp: &SampledLoop) -> Option<f64> {
        let stable = |ki: f64| is_hurwitz(lp.polynomial(self.m, self.b, self.k, ki).coefficients());
        match self.phase {
            KiPhase::Start => {
                if !stable(self.start) {
                    return Some(0.0);
                }
                self.hi = self.lo * SCAN_RATIO;
                self.phase = KiPhase::Scan;
                None
            }
            KiPhase::Scan => {
                if stable(self.hi) {
                    self.lo = self.hi;
                    self.hi = self.lo * SCAN_RATIO;
                    return (self.hi > self.start * SCAN_SPAN).then_some(f64::INFINITY);
                }
                self.phase = KiPhase::Bisect;
                self.bisected()
            }
            KiPhase::Bisect => {
                let mid = 0.5 * (self.lo + self.hi);
                if stable(mid) {
                    self.lo = mid;
                } else {
                    self.hi = mid;
                }
                self.bisected()
            }
        }
    }

    /// The bound when the bisection has closed in, without a test.
    fn bisected(&self) -> Option<f64> {
        // As `while hi - lo > rtol * hi`: anything but "greater" (NaN included) ends it.
        match (self.hi - self.lo).partial_cmp(&(self.rtol * self.hi)) {
            Some(core::cmp::Ordering::Greater) => None,
            _ => Some(self.lo),
        }
    }
}
