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
        let alpha = circle_parameter(max_radius);
        let passes = |b: f64| is_inside_circle(self.polynomial(m, b, k, ki).coefficients(), alpha);
        if !passes(b_max) {
            return Ok(None);
        }
        let mut hi = b_max;
        let mut lo;
        loop {
            lo = hi / SCAN_RATIO;
            if lo < SCAN_START * b_max {
                if passes(0.0) {
                    return Ok(Some(0.0));
                }
                lo = 0.0;
                break;
            }
            if !passes(lo) {
                break;
            }
            hi = lo;
        }
        while hi - lo > rtol * hi {
            let mid = 0.5 * (lo + hi);
            // From lo = 0 the ends could meet in the subnormals before they are rtol apart (a pole
            // on the circle at b = 0 that moves inside for any b > 0): stop where no double is
            // left between them.
            if mid <= lo || mid >= hi {
                break;
            }
            if passes(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(Some(hi))
    }
}
