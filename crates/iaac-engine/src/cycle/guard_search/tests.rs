//! The judgements spread over cycles give the one-shot verdicts, within the budget every cycle.

use super::*;
use iaac_core::filter::{FirLowPass, Window};
use iaac_core::guard::judge;
use iaac_core::stability::Feedback;

const FRACTION: f64 = 0.5;
const B_RATIO: f64 = 10.0;
/// DC-synchronous: two samples of loop delay.
const DELAY: usize = 2;

fn fir(taps: usize, dt: f64) -> Feedback {
    let d = FirLowPass::design(50.0, 1.0 / dt, taps, Window::Hamming).unwrap();
    Feedback::fir(d.taps()).unwrap()
}

/// The default gains on three surfaces at once (kept, b raised, nothing stable) and an eager
/// ki lowered: every path of the search.
fn cases() -> [(f64, AxisParams); 4] {
    let default = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
    let eager = AxisParams {
        ki: 2000.0,
        ..default
    };
    [
        (27e3, default),
        (27e3, eager),
        (1e6, default),
        (2e7, default),
    ]
}

#[test]
fn the_share_per_cycle_is_the_same_fraction_of_every_period() {
    assert_eq!(sign_tests_per_cycle(50e-6), 4);
    assert_eq!(sign_tests_per_cycle(1e-3), 80);
    assert_eq!(sign_tests_per_cycle(125e-6), 8);
    assert_eq!(sign_tests_per_cycle(1e-6), 4, "at least one share");
}

#[test]
fn spread_judgements_give_the_one_shot_verdicts_within_the_budget_each_cycle() {
    for (dt, taps) in [(50e-6, 15), (50e-6, 63), (1e-3, 15)] {
        let fb = fir(taps, dt);
        let build = |ke: f64| SampledLoop::new(ke, dt, DELAY, &fb);
        for budget in [1, 3, sign_tests_per_cycle(dt)] {
            for pair in cases().windows(2).chain([&cases()[..3]]) {
                let mut searches = Searches::default();
                let mut want = [None; 3];
                for (axis, &(ke, gains)) in pair.iter().enumerate() {
                    assert!(searches.start(axis, ke, gains));
                    let lp = build(ke).unwrap();
                    want[axis] = Some(judge(&lp, &gains, FRACTION, B_RATIO).unwrap());
                }
                let mut got = [None; 3];
                let mut cycles = 0;
                while (0..3).any(|a| searches.is_pending(a)) {
                    let (spent, done) = searches.advance(budget, build, FRACTION, B_RATIO);
                    assert!(spent <= budget, "{spent} sign tests in a cycle of {budget}");
                    assert!(spent > 0, "progress every cycle");
                    for (axis, d) in done.into_iter().enumerate() {
                        if let Some((_, v)) = d {
                            assert!(got[axis].is_none(), "one verdict per judgement");
                            got[axis] = Some(v.unwrap());
                        }
                    }
                    cycles += 1;
                    assert!(cycles < 2000, "finishes");
                }
                assert_eq!(got, want, "dt {dt} taps {taps} budget {budget}");
            }
        }
    }
}

#[test]
fn a_whole_search_spans_many_cycles_at_20_khz_and_a_few_at_1_khz() {
    // ki 2000 on 27 kN/m at 20 kHz with 63 taps: the ki bound's whole search.
    let (ke, gains) = cases()[1];
    for (dt, at_most) in [(50e-6, usize::MAX), (1e-3, 6)] {
        let fb = fir(63, dt);
        let build = |ke: f64| SampledLoop::new(ke, dt, DELAY, &fb);
        let mut searches = Searches::default();
        searches.start(0, ke, gains);
        let mut cycles = 0;
        let mut total = 0;
        while searches.is_pending(0) {
            total += searches
                .advance(sign_tests_per_cycle(dt), build, FRACTION, B_RATIO)
                .0;
            cycles += 1;
        }
        assert!(cycles <= at_most, "dt {dt}: {cycles} cycles");
        if dt < 1e-4 {
            assert!(
                total > 100 && cycles >= total / 8,
                "{total} tests in {cycles} cycles"
            );
        }
    }
}

#[test]
fn a_running_judgement_is_not_restarted_and_a_cancelled_one_is_gone() {
    let (ke, gains) = cases()[1];
    let mut s = Searches::default();
    assert!(s.start(1, ke, gains));
    assert!(!s.start(1, ke, gains), "the running one finishes first");
    assert!(!s.start(3, ke, gains), "only the three translational axes");
    s.cancel(1);
    assert!(!s.is_pending(1));
    let fb = Feedback::DIRECT;
    let (spent, done) = s.advance(8, |k| SampledLoop::new(k, 1e-3, 1, &fb), FRACTION, B_RATIO);
    assert_eq!((spent, done), (0, [None, None, None]));
}
