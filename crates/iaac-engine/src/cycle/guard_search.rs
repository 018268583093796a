//! The gain guard's judgements spread over cycles: a judgement of an axis's gains
//! ([`iaac_core::guard::Judgement`]) can take up to some 480 sign tests when the margin is lost
//! on a stiff surface, and the ki bound's search alone took 71 µs with the default 15-tap filter
//! at 20 kHz, 254 µs with 63 taps (BENCHMARKS.md), more than a 50 µs period — so the cycle gives
//! the guard a fixed number of
//! sign tests per cycle ([`sign_tests_per_cycle`]) and the judgements resume where they stopped.
//! The verdict is the one-shot search's exactly (the same steps, tested); it arrives a few
//! cycles later at the highest rates. Nothing allocates.

use iaac_core::admittance::AxisParams;
use iaac_core::guard::{Judgement, Verdict};
use iaac_core::stability::SampledLoop;

/// Sign tests the guard may make per 50 µs of cycle period: at most about 8.5 µs with the
/// longest filter (63 taps; a b-floor test there costs 2.1 µs), under a fifth of a 20 kHz period
/// (BENCHMARKS.md).
pub const SIGN_TESTS_PER_50_US: usize = 4;

/// The guard's sign tests per cycle at period `dt`: [`SIGN_TESTS_PER_50_US`] for every whole
/// 50 µs of the period (at least one share), so it is the same fraction of every period — 4 at
/// 20 kHz, 80 at 1 kHz (where a whole search takes at most six cycles).
pub fn sign_tests_per_cycle(dt: f64) -> usize {
    let shares = (dt / 50e-6).floor();
    // Periods are at most 1/3.92 Hz (about 5100 shares): the cast cannot overflow.
    SIGN_TESTS_PER_50_US * (shares.max(1.0) as usize)
}

/// One axis's judgement: of `configured` against the stiffness `ke`, its loop built when its
/// turn first comes (the building counts as one sign test: it costs about as much).
#[derive(Debug, Clone, Copy)]
pub(super) struct Pending {
    ke: f64,
    configured: AxisParams,
    work: Option<(SampledLoop, Judgement)>,
}

/// What a finished judgement says: the stiffness it was judged against and the verdict (an
/// error: the loop or the gains could not be judged, and the guard leaves the axis alone).
pub(super) type Finished = (f64, iaac_core::Result<Verdict>);

/// The judgements in progress, one per translational axis at most.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Searches {
    pending: [Option<Pending>; 3],
}

impl Searches {
    /// Starts judging `configured` on `axis` against `ke`, unless a judgement runs there
    /// already (it finishes first; the next check starts the next one). Whether it started.
    pub(super) fn start(&mut self, axis: usize, ke: f64, configured: AxisParams) -> bool {
        match self.pending.get_mut(axis) {
            Some(slot @ None) => {
                *slot = Some(Pending {
                    ke,
                    configured,
                    work: None,
                });
                true
            }
            _ => false,
        }
    }

    /// Drops the judgement on `axis` (its configured gains changed).
    pub(super) fn cancel(&mut self, axis: usize) {
        if let Some(slot) = self.pending.get_mut(axis) {
            *slot = None;
        }
    }

    /// Whether a judgement runs on `axis`.
    #[cfg(test)]
    pub(super) fn is_pending(&self, axis: usize) -> bool {
        self.pending.get(axis).is_some_and(Option::is_some)
    }

    /// Spends at most `budget` sign tests on the judgements in progress, axis by axis, building
    /// each axis's loop with `build` when it first gets a turn; returns the sign tests spent and
    /// the judgements that finished.
    pub(super) fn advance(
        &mut self,
        budget: usize,
        build: impl Fn(f64) -> iaac_core::Result<SampledLoop>,
        fraction: f64,
        b_ratio: f64,
    ) -> (usize, [Option<Finished>; 3]) {
        let mut done: [Option<Finished>; 3] = [const { None }; 3];
        let mut spent = 0;
        for (slot, out) in self.pending.iter_mut().zip(done.iter_mut()) {
            if spent >= budget {
                break;
            }
            let Some(p) = slot.as_mut() else { continue };
            let (used, finished) = p.advance(budget - spent, &build, fraction, b_ratio);
            spent += used;
            if finished.is_some() {
                *slot = None;
                *out = finished;
            }
        }
        (spent, done)
    }
}

impl Pending {
    /// At most `budget` (> 0) sign tests of this judgement.
    fn advance(
        &mut self,
        budget: usize,
        build: &impl Fn(f64) -> iaac_core::Result<SampledLoop>,
        fraction: f64,
        b_ratio: f64,
    ) -> (usize, Option<Finished>) {
        let mut spent = 0;
        if self.work.is_none() {
            spent = 1;
            let made = build(self.ke).and_then(|lp| {
                Judgement::new(&lp, &self.configured, fraction, b_ratio).map(|j| (lp, j))
            });
            match made {
                Ok(w) => self.work = Some(w),
                Err(e) => return (spent, Some((self.ke, Err(e)))),
            }
        }
        let Some((lp, judgement)) = &mut self.work else {
            return (spent, None);
        };
        let (used, verdict) = judgement.step(lp, budget - spent);
        (spent + used, verdict.map(|v| (self.ke, v)))
    }
}

#[cfg(test)]
mod tests;
