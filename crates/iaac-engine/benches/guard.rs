//! The gain guard's cost in the cycle: one check of one axis as the engine makes it every
//! `guard.check_period` (crates/iaac-engine/src/cycle/guarding.rs) — the sampled loop built at the
//! estimate's upper bound ([`SampledLoop::new`]) and judged ([`judge`]) — at 20 kHz (dt = 50 µs),
//! DC-synchronous (two samples of loop delay), with the default 15-tap FIR and the longest one
//! the configuration allows (63 taps).
//!
//! - `keep`: the default gains (m 1, b 300, ki 5) on the configured 27 kN/m — one sign test;
//! - `lower_ki`: ki 2000 on 27 kN/m, past its margin while some ki is stable at b 300 — the ki
//!   bound's search;
//! - `raise_b`: the default gains on 1 MN/m, where no ki ≥ 0 is stable at b 300 — the ki bound,
//!   then the b floor's search up to the ceiling (`max_damping_ratio` 10);
//! - `worst`: the default gains on 20 MN/m, where no ki is stable at b nor at the ceiling — the
//!   ki bound at b, the b floor up to the ceiling, the ki bound at the ceiling: every search the
//!   guard has, ending in [`Verdict::Unstable`].
//!
//!
//! Then `slice_*`: the same judgements as the cycle now makes them
//! ([`iaac_core::guard::Judgement`], at most [`sign_tests_per_cycle`] = 4 sign tests per cycle at
//! 20 kHz): the cost of the first cycle's share, the most any cycle pays.
//!
//! `cargo bench -p iaac-engine --bench guard -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_core::admittance::AxisParams;
use iaac_core::filter::{FirLowPass, Window};
use iaac_core::guard::{Judgement, Verdict, judge};
use iaac_core::stability::{Feedback, SampledLoop};
use iaac_engine::cycle::sign_tests_per_cycle;
use std::hint::black_box;

/// 20 kHz.
const DT: f64 = 50e-6;
/// DC-synchronous: the measurement's sample and the drives' SYNC0 one.
const DELAY: usize = 2;
const FRACTION: f64 = 0.5;
const B_RATIO: f64 = 10.0;

fn feedback(taps: usize) -> Feedback {
    let d = FirLowPass::design(50.0, 1.0 / DT, taps, Window::Hamming).unwrap();
    Feedback::fir(d.taps()).unwrap()
}

/// One check as the cycle makes it.
fn check(ke: f64, fb: &Feedback, gains: &AxisParams) -> Verdict {
    let lp = SampledLoop::new(ke, DT, DELAY, fb).unwrap();
    judge(&lp, gains, FRACTION, B_RATIO).unwrap()
}

/// A benchmark case: name, stiffness, gains, the verdict it must reach.
type Case = (&'static str, f64, AxisParams, fn(&Verdict) -> bool);

fn guard(c: &mut Criterion) {
    let default = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
    let eager = AxisParams {
        ki: 2000.0,
        ..default
    };
    let cases: [Case; 4] = [
        ("keep", 27e3, default, |v| *v == Verdict::Keep),
        ("lower_ki", 27e3, eager, |v| {
            matches!(v, Verdict::LowerKi(_))
        }),
        ("raise_b", 1e6, default, |v| matches!(v, Verdict::RaiseB(_))),
        ("worst", 2e7, default, |v| *v == Verdict::Unstable),
    ];
    let mut g = c.benchmark_group("guard_check_20khz");
    for taps in [15, 63] {
        let fb = feedback(taps);
        for (name, ke, gains, wanted) in cases {
            let verdict = check(ke, &fb, &gains);
            assert!(wanted(&verdict), "{name} fir{taps}: {verdict:?}");
            g.bench_function(format!("{name}_fir{taps}"), |b| {
                b.iter(|| check(black_box(ke), &fb, black_box(&gains)))
            });
            let budget = sign_tests_per_cycle(DT);
            let lp = SampledLoop::new(ke, DT, DELAY, &fb).unwrap();
            let fresh = Judgement::new(&lp, &gains, FRACTION, B_RATIO).unwrap();
            g.bench_function(format!("slice_{name}_fir{taps}"), |b| {
                b.iter(|| {
                    let mut j = fresh;
                    black_box(j.step(black_box(&lp), budget))
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, guard);
criterion_main!(benches);
