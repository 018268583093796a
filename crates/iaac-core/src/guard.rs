//! The gain guard's decision (docs/design.md §2.10): from a contact stiffness (the estimate's
//! upper confidence bound, [`crate::estimator`]) to the least change of the configured gains that
//! keeps the sampled loop ([`SampledLoop`]: the delay and the force filter included) stable with
//! margin — never a gain set more aggressive than the configured one.
//!
//! The margin is the one the configuration asks of ki: ki ≤ `fraction` × ki*(b), ki* the largest
//! stable integral gain of the sampled loop ([`SampledLoop::ki_bound`]; its continuous limit is
//! the Routh bound (21)). In order:
//!
//! 1. the configured gains have the margin: kept ([`Verdict::Keep`]);
//! 2. some ki is stable at the configured b: ki lowered to `fraction` × ki*(b)
//!    ([`Verdict::LowerKi`]);
//! 3. no ki ≥ 0 is stable at the configured b (a stiff surface behind a delayed, filtered
//!    loop): b raised, within the ceiling, to the least value at which the configured ki has the
//!    margin ([`SampledLoop::b_floor`] at ki / fraction) divided by `fraction` — the same margin
//!    in b — or, when even the ceiling does not give it, b at the ceiling and ki lowered to the
//!    margin there ([`Verdict::RaiseB`]);
//! 4. no gain set within those ranges is stable ([`Verdict::Unstable`]): the cycle stops.
//!
//! Only b rises and only ki falls; m, k and u_max stay. The ceiling is `b_ratio` × the configured
//! b, held within the range the sampled analysis describes (b T/m ≤ 10,
//! [`AxisParams::check_sampled`]). Cost: one sign test when the gains keep their margin; a ki
//! bound (about 190 sign tests) or a b floor (about 100) otherwise, up to some 480 in all —
//! nothing allocated. [`Judgement`] makes the same search in steps of a bounded number of sign
//! tests, for a real-time cycle that cannot pay a whole search at once (BENCHMARKS.md: 71 µs at
//! 20 kHz with the default filter, more than the 50 µs period).

mod judgement;

pub use judgement::Judgement;

use crate::admittance::AxisParams;
use crate::error::{Error, finite};
use crate::stability::SampledLoop;

/// The relative tolerance of the guard's searches.
const RTOL: f64 = 1e-6;

/// What the guard does with a gain set against a stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// The gains have the margin.
    Keep,
    /// ki lowered to this.
    LowerKi(AxisParams),
    /// b raised (and ki lowered where the ceiling asks it).
    RaiseB(AxisParams),
    /// No gain set within the ranges is stable.
    Unstable,
}

impl Verdict {
    /// The gains the verdict asks for (`configured` for [`Verdict::Keep`], none when unstable).
    pub fn gains(&self, configured: &AxisParams) -> Option<AxisParams> {
        match self {
            Self::Keep => Some(*configured),
            Self::LowerKi(p) | Self::RaiseB(p) => Some(*p),
            Self::Unstable => None,
        }
    }
}

/// Checks a margin `fraction` in (0, 1] and a ceiling ratio `b_ratio` ≥ 1.
///
/// # Errors
/// The one out of range, by name.
pub fn check_limits(fraction: f64, b_ratio: f64) -> crate::Result<()> {
    let fraction = finite("fraction", fraction)?;
    if !(fraction > 0.0 && fraction <= 1.0) {
        return Err(Error::OutOfRange {
            parameter: "fraction",
            value: fraction,
            allowed: "0 < fraction <= 1",
        });
    }
    if finite("b_ratio", b_ratio)? < 1.0 {
        return Err(Error::OutOfRange {
            parameter: "b_ratio",
            value: b_ratio,
            allowed: "b_ratio >= 1",
        });
    }
    Ok(())
}

/// The guard's verdict on `configured` in the loop `lp` (built at the stiffness to guard
/// against), with the margin `fraction` and the ceiling `b_ratio` × b (see the module docs).
///
/// # Errors
/// Invalid gains (as [`AxisParams::validate`]), limits out of range (as [`check_limits`]).
pub fn judge(
    lp: &SampledLoop,
    configured: &AxisParams,
    fraction: f64,
    b_ratio: f64,
) -> crate::Result<Verdict> {
    let mut judgement = Judgement::new(lp, configured, fraction, b_ratio)?;
    loop {
        if let (_, Some(verdict)) = judgement.step(lp, usize::MAX) {
            return verdict;
        }
    }
}

/// Whether `gains` are at most as aggressive as `configured`: the same m, k and saturation, ki
/// no larger, b no smaller.
pub fn no_more_aggressive(gains: &AxisParams, configured: &AxisParams) -> bool {
    gains.m == configured.m
        && gains.k == configured.k
        && gains.u_max == configured.u_max
        && gains.ki <= configured.ki
        && gains.b >= configured.b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{FirLowPass, Window};
    use crate::stability::Feedback;
    use proptest::prelude::*;

    const DT: f64 = 1e-3;

    fn fir15() -> Feedback {
        let fir = FirLowPass::design(50.0, 1000.0, 15, Window::Hamming).unwrap();
        Feedback::fir(fir.taps()).unwrap()
    }

    #[test]
    fn the_defaults_on_the_configured_surface_are_kept() {
        let lp = SampledLoop::new(27_000.0, DT, 1, &fir15()).unwrap();
        let p = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
        assert_eq!(judge(&lp, &p, 0.5, 10.0).unwrap(), Verdict::Keep);
    }

    #[test]
    fn an_integral_gain_near_the_bound_is_lowered_to_the_fraction() {
        // m = 1, b = 1000, no filter: ki at 0.9 × the bound for 27 kN/m, on 270 kN/m.
        let soft = SampledLoop::new(27_000.0, DT, 1, &Feedback::DIRECT).unwrap();
        let stiff = SampledLoop::new(270_000.0, DT, 1, &Feedback::DIRECT).unwrap();
        let ki = 0.9 * soft.ki_bound(1.0, 1000.0, 0.0, 1e-9).unwrap();
        let p = AxisParams::new(1.0, 1000.0, 0.0, ki).unwrap();
        let Verdict::LowerKi(q) = judge(&stiff, &p, 0.5, 10.0).unwrap() else {
            panic!("expected a lower ki")
        };
        let bound = stiff.ki_bound(1.0, 1000.0, 0.0, 1e-9).unwrap();
        assert!(
            (q.ki - 0.5 * bound).abs() <= 1e-5 * bound,
            "{} vs {}",
            q.ki,
            bound
        );
        assert!(stiff.is_stable(&q).unwrap());
    }

    #[test]
    fn no_stable_ki_raises_the_damping_within_the_ceiling() {
        // The default gains and 15-tap FIR on 270 kN/m: no ki >= 0 is stable at b = 300.
        let lp = SampledLoop::new(270_000.0, DT, 1, &fir15()).unwrap();
        assert_eq!(lp.ki_bound(1.0, 300.0, 0.0, 1e-9).unwrap(), 0.0);
        let p = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
        let Verdict::RaiseB(q) = judge(&lp, &p, 0.5, 10.0).unwrap() else {
            panic!("expected a higher b")
        };
        assert!(q.b > 300.0 && q.b <= 3000.0 && q.ki == 5.0, "{q:?}");
        assert!(lp.is_stable(&AxisParams { ki: 10.0, ..q }).unwrap());
        // With the ceiling at the configured b nothing is stable.
        assert_eq!(judge(&lp, &p, 0.5, 1.0).unwrap(), Verdict::Unstable);
    }

    fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
        (lo.ln()..hi.ln()).prop_map(f64::exp)
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 256,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x6a4d_0019),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Never more aggressive than configured; a configuration stable on the true surface
        /// stays stable there, along the ramp too (the guard judging at the true stiffness or
        /// above it).
        #[test]
        fn the_guard_never_adds_aggression_nor_destabilizes(
            m in log_uniform(0.2, 5.0),
            b in log_uniform(20.0, 3000.0),
            k in prop_oneof![Just(0.0), log_uniform(10.0, 1e5)],
            ki in log_uniform(0.1, 500.0),
            ke in log_uniform(3e3, 1e6),
            over in 1.0..3.0f64,
            fir in any::<bool>(),
            fraction in 0.2..1.0f64,
        ) {
            let p = AxisParams::new(m, b, k, ki).unwrap();
            prop_assume!(p.check_sampled(DT).is_ok());
            let feedback = if fir { fir15() } else { Feedback::DIRECT };
            let truth = SampledLoop::new(ke, DT, 1, &feedback).unwrap();
            let guarded = SampledLoop::new(ke * over, DT, 1, &feedback).unwrap();
            let verdict = judge(&guarded, &p, fraction, 10.0).unwrap();
            if let Some(q) = verdict.gains(&p) {
                prop_assert!(no_more_aggressive(&q, &p), "{q:?} from {p:?}");
                prop_assert!(q.check_sampled(DT).is_ok(), "{q:?}");
                prop_assert!(guarded.is_stable(&q).unwrap(), "{verdict:?} unstable at the bound");
                if truth.is_stable(&p).unwrap() {
                    // The target and the gains along the cycle's ramp to it (a straight line).
                    for s in [0.25, 0.5, 0.75, 1.0] {
                        let on = AxisParams {
                            b: p.b + s * (q.b - p.b),
                            ki: p.ki + s * (q.ki - p.ki),
                            ..p
                        };
                        prop_assert!(
                            truth.is_stable(&on).unwrap(),
                            "{verdict:?} destabilized {p:?} at {s} of the way"
                        );
                    }
                }
            }
        }
    }
}
