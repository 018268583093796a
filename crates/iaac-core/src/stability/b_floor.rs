//! The least damping that keeps the loop's poles within a radius: the floor an online gain guard
//! holds b to.

use super::hurwitz::{circle_parameter, is_inside_circle};
use super::sampled_loop::SampledLoop;
use super::{SCAN_RATIO, SCAN_START, check_rtol};
use crate::error::{Error, finite, non_negative, positive};

impl SampledLoop {
    /// The smallest damping b ≤ `b_max` at which every pole of the loop with m, k, ki lies
    /// strictly inside |z| < `max_radius` (1 for plain stability, below 1 for a margin), or
    /// `None` when `b_max` itself does not achieve it.
    ///
    /// The result is the lower end of the interval of such b that reaches down from `b_max`,
    /// located like [`SampledLoop::ki_bound`] but downwards: a geometric scan of ratio 2^(1/8)
    /// from `b_max` to 1e-6 `b_max` (then b = 0), stopping at the first b that fails, then
    /// bisection until the two ends are `rtol` (relative) apart. The passing end is returned, so
    /// the result itself passes [`SampledLoop::poles_within`] (the same arithmetic). A failing
    /// window narrower than a scan step would go unseen. Each step is one sign test after the
    /// Möbius map of the circle (O(n²)); nothing is allocated.
    ///
    /// # Errors
    /// `m` not > 0, `k` or `ki` not ≥ 0, `max_radius` not in (0, 1], `b_max` not finite and > 0,
    /// `rtol` outside [1e-15, 0.1].
    pub fn b_floor(
        &self,
        m: f64,
        k: f64,
        ki: f64,
        max_radius: f64,
        b_max: f64,
        rtol: f64,
    ) -> crate::Result<Option<f64>> {
        let mut search = BFloorSearch::new(m, k, ki, max_radius, b_max, rtol)?;
        loop {
            if let Some(floor) = search.step(self) {
                return Ok(floor);
            }
        }
    }
}

/// [`SampledLoop::b_floor`] as a resumable search: each [`BFloorSearch::step`] makes at most one
/// sign test, so a real-time caller can spread the ~100 tests over cycles; run to its end it is
/// `b_floor` itself (which is this loop), step for step the same arithmetic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BFloorSearch {
    m: f64,
    k: f64,
    ki: f64,
    alpha: f64,
    b_max: f64,
    rtol: f64,
    lo: f64,
    hi: f64,
    phase: BPhase,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BPhase {
    /// `b_max` is yet to be tested.
    Ceiling,
    /// Scanning down: `hi` passes, `hi / ratio` next.
    Scan,
    /// The scan reached its end: b = 0 next.
    Zero,
    /// Bisecting between failing `lo` and passing `hi`.
    Bisect,
}

impl BFloorSearch {
    /// The search for the loop with m, k, ki, the radius `max_radius`, from `b_max` down, to the
    /// relative tolerance `rtol`.
    ///
    /// # Errors
    /// As [`SampledLoop::b_floor`].
    pub fn new(
        m: f64,
        k: f64,
        ki: f64,
        max_radius: f64,
        b_max: f64,
        rtol: f64,
    ) -> crate::Result<Self> {
        let m = positive("m", m)?;
        let k = non_negative("k", k)?;
        let ki = non_negative("ki", ki)?;
        let max_radius = finite("max_radius", max_radius)?;
        if !(max_radius > 0.0 && max_radius <= 1.0) {
            return Err(Error::OutOfRange {
                parameter: "max_radius",
                value: max_radius,
                allowed: "0 < max_radius <= 1",
            });
        }
        let b_max = positive("b_max", b_max)?;
        let rtol = check_rtol(rtol)?;
        Ok(Self {
            m,
            k,
            ki,
            alpha: circle_parameter(max_radius),
            b_max,
            rtol,
            lo: 0.0,
            hi: b_max,
            phase: BPhase::Ceiling,
        })
    }

    /// One sign test on `lp` (the loop the search was made for); the floor (or `None`: not even
    /// `b_max`) once it is found.
    pub fn step(&mut self, lp: &SampledLoop) -> Option<Option<f64>> {
        let passes = |b: f64| {
            is_inside_circle(
                lp.polynomial(self.m, b, self.k, self.ki).coefficients(),
                self.alpha,
            )
        };
        match self.phase {
            BPhase::Ceiling => {
                if !passes(self.b_max) {
                    return Some(None);
                }
                self.phase = BPhase::Scan;
                self.scan_next()
            }
            BPhase::Scan => {
                if passes(self.lo) {
                    self.hi = self.lo;
                    return self.scan_next();
                }
                self.phase = BPhase::Bisect;
                self.bisected()
            }
            BPhase::Zero => {
                if passes(0.0) {
                    return Some(Some(0.0));
                }
                self.lo = 0.0;
                self.phase = BPhase::Bisect;
                self.bisected()
            }
            BPhase::Bisect => {
                let mid = 0.5 * (self.lo + self.hi);
                if passes(mid) {
                    self.hi = mid;
                } else {
                    self.lo = mid;
                }
                self.bisected()
            }
        }
    }

    /// The scan's next b below `hi`, or b = 0 once it is below its end; no test.
    fn scan_next(&mut self) -> Option<Option<f64>> {
        self.lo = self.hi / SCAN_RATIO;
        if self.lo < SCAN_START * self.b_max {
            self.phase = BPhase::Zero;
        }
        None
    }

    /// The floor when the bisection has closed in (or can split no further), without a test.
    fn bisected(&self) -> Option<Option<f64>> {
        let (lo, hi) = (self.lo, self.hi);
        let mid = 0.5 * (lo + hi);
        // As `while hi - lo > rtol * hi { if mid <= lo || mid >= hi { break } ... }`.
        let open = matches!(
            (hi - lo).partial_cmp(&(self.rtol * hi)),
            Some(core::cmp::Ordering::Greater)
        );
        (!open || mid <= lo || mid >= hi).then_some(Some(hi))
    }
}
