//! [`judge`](super::judge) as a resumable search: the same steps in the same order, spread over
//! calls of [`Judgement::step`] that each make at most a given number of sign tests, so that a
//! real-time cycle pays a bounded share of a full search (up to some 480 sign tests when the
//! margin is lost on a stiff surface) per cycle. [`judge`](super::judge) is this run to its end.

use super::{RTOL, Verdict, check_limits};
use crate::admittance::AxisParams;
use crate::stability::{BFloorSearch, KiBoundSearch, SampledLoop};

/// A judgement of one gain set in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judgement {
    configured: AxisParams,
    fraction: f64,
    ceiling: f64,
    phase: Phase,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// The configured gains' margin is yet to be tested.
    Margin,
    /// The ki bound at the configured b.
    KiAtB(KiBoundSearch),
    /// The b floor up to the ceiling.
    Floor(BFloorSearch),
    /// The floor found: whether its margin in b holds at `margin`, else `floor`.
    Confirm { margin: f64, floor: f64 },
    /// No floor: the ki bound at the ceiling.
    KiAtCeiling(KiBoundSearch),
}

impl Judgement {
    /// The judgement of `configured` in `lp` with the margin `fraction` and the ceiling
    /// `b_ratio` × b.
    ///
    /// # Errors
    /// As [`judge`](super::judge): invalid gains, limits out of range.
    pub fn new(
        lp: &SampledLoop,
        configured: &AxisParams,
        fraction: f64,
        b_ratio: f64,
    ) -> crate::Result<Self> {
        configured.validate()?;
        check_limits(fraction, b_ratio)?;
        let (m, b) = (configured.m, configured.b);
        Ok(Self {
            configured: *configured,
            fraction,
            ceiling: (b_ratio * b).min(10.0 * m / lp.dt()).max(b),
            phase: Phase::Margin,
        })
    }

    fn with(&self, b: f64, ki: f64) -> AxisParams {
        AxisParams {
            b,
            ki,
            ..self.configured
        }
    }

    /// The gain whose stability means the margin: ki / fraction (a small probe for ki = 0, whose
    /// own integrator pole sits on z = 1).
    fn probe(&self, lp: &SampledLoop, b: f64) -> f64 {
        let AxisParams { m, k, ki, .. } = self.configured;
        let routh = b * (k + lp.ke()) / (m * lp.ke());
        (ki / self.fraction).max(1e-6 * if routh > 0.0 { routh } else { 1.0 / lp.dt() })
    }

    /// Up to `budget` sign tests on `lp` (the loop the judgement was made for): the verdict once
    /// it is reached, with the tests made. A budget of 0 makes no progress.
    ///
    /// # Errors
    /// As [`judge`](super::judge).
    pub fn step(
        &mut self,
        lp: &SampledLoop,
        budget: usize,
    ) -> (usize, Option<crate::Result<Verdict>>) {
        for used in 0..budget {
            if let Some(v) = self.one_test(lp) {
                return (used + 1, Some(v));
            }
        }
        (budget, None)
    }

    /// One sign test, and the verdict if that settles it.
    fn one_test(&mut self, lp: &SampledLoop) -> Option<crate::Result<Verdict>> {
        let AxisParams { m, b, k, ki, .. } = self.configured;
        match &mut self.phase {
            Phase::Margin => match lp.is_stable(&self.with(b, self.probe(lp, b))) {
                Err(e) => Some(Err(e)),
                Ok(true) => Some(Ok(Verdict::Keep)),
                Ok(false) => match KiBoundSearch::new(lp, m, b, k, RTOL) {
                    Err(e) => Some(Err(e)),
                    Ok(s) => {
                        self.phase = Phase::KiAtB(s);
                        None
                    }
                },
            },
            Phase::KiAtB(search) => {
                let bound = search.step(lp)?;
                if bound > 0.0 {
                    let lowered = (self.fraction * bound).min(ki);
                    return Some(Ok(Verdict::LowerKi(self.with(b, lowered))));
                }
                if self.ceiling <= b {
                    return Some(Ok(Verdict::Unstable));
                }
                let probe = self.probe(lp, self.ceiling);
                match BFloorSearch::new(m, k, probe, 1.0, self.ceiling, RTOL) {
                    Err(e) => Some(Err(e)),
                    Ok(s) => {
                        self.phase = Phase::Floor(s);
                        None
                    }
                }
            }
            Phase::Floor(search) => {
                match search.step(lp)? {
                    // The same margin in b: the loop stays stable with b down to `fraction` of it.
                    Some(floor) => {
                        let margin = (floor / self.fraction).clamp(b, self.ceiling);
                        self.phase = Phase::Confirm { margin, floor };
                    }
                    None => match KiBoundSearch::new(lp, m, self.ceiling, k, RTOL) {
                        Err(e) => return Some(Err(e)),
                        Ok(s) => self.phase = Phase::KiAtCeiling(s),
                    },
                }
                None
            }
            Phase::Confirm { margin, floor } => {
                let (margin, floor) = (*margin, *floor);
                let stable = lp.is_stable(&self.with(margin, self.probe(lp, margin)));
                let raised = match stable {
                    Err(e) => return Some(Err(e)),
                    Ok(true) => margin,
                    Ok(false) => floor.max(b),
                };
                Some(Ok(Verdict::RaiseB(self.with(raised, ki))))
            }
            Phase::KiAtCeiling(search) => {
                let bound = search.step(lp)?;
                Some(Ok(if bound > 0.0 {
                    let lowered = (self.fraction * bound).min(ki);
                    Verdict::RaiseB(self.with(self.ceiling, lowered))
                } else {
                    Verdict::Unstable
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::judge;
    use super::*;
    use crate::filter::{FirLowPass, Window};
    use crate::stability::{Feedback, sign_tests};

    /// Every path of the search (kept, ki lowered, b raised, nothing stable) at 20 kHz and
    /// 1 kHz, without a filter and with 15 and 63 taps, DC-synchronous (two samples of delay).
    fn cases() -> Vec<(SampledLoop, AxisParams)> {
        let default = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
        let eager = AxisParams {
            ki: 2000.0,
            ..default
        };
        let mut out = Vec::new();
        for dt in [50e-6, 1e-3] {
            for taps in [0, 15, 63] {
                let fb = if taps == 0 {
                    Feedback::DIRECT
                } else {
                    let d = FirLowPass::design(50.0, 1.0 / dt, taps, Window::Hamming).unwrap();
                    Feedback::fir(d.taps()).unwrap()
                };
                for ke in [27e3, 3e5, 1e6, 2e7] {
                    let lp = SampledLoop::new(ke, dt, 2, &fb).unwrap();
                    out.extend([(lp, default), (lp, eager)]);
                }
            }
        }
        out
    }

    #[test]
    fn stepped_in_any_budget_the_judgement_is_the_one_shot_verdict_and_keeps_the_budget() {
        let mut kinds = [0; 4];
        for (lp, gains) in cases() {
            let once = judge(&lp, &gains, 0.5, 10.0).unwrap();
            kinds[match once {
                Verdict::Keep => 0,
                Verdict::LowerKi(_) => 1,
                Verdict::RaiseB(_) => 2,
                Verdict::Unstable => 3,
            }] += 1;
            for budget in [1, 2, 7, 8] {
                let mut j = Judgement::new(&lp, &gains, 0.5, 10.0).unwrap();
                let mut total = 0;
                let verdict = loop {
                    let before = sign_tests::made();
                    let (used, verdict) = j.step(&lp, budget);
                    let made = sign_tests::made() - before;
                    assert_eq!(made, used, "the count is the sign tests made");
                    assert!(used <= budget && used > 0, "{used} of {budget}");
                    total += used;
                    assert!(total <= 600, "a bounded search: {total} tests");
                    if let Some(v) = verdict {
                        break v.unwrap();
                    }
                };
                assert_eq!(verdict, once, "budget {budget}: {gains:?} ke {}", lp.ke());
            }
        }
        assert!(
            kinds.iter().all(|&n| n > 0),
            "every path is covered: {kinds:?}"
        );
    }

    #[test]
    fn a_zero_budget_makes_no_progress() {
        let (lp, gains) = cases()[1];
        let mut j = Judgement::new(&lp, &gains, 0.5, 10.0).unwrap();
        let before = sign_tests::made();
        assert_eq!(j.step(&lp, 0), (0, None));
        assert_eq!(sign_tests::made(), before);
        assert!(
            Judgement::new(&lp, &gains, 0.0, 10.0).is_err(),
            "limits checked"
        );
    }
}
