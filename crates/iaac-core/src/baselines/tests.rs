//! Tests of the baselines: the stated bound, the literal and continuous-limit readings in the
//! closed loop with a spring and a one-sample delay, the update order, the classical law's
//! steady-state error, refusals and the six-axis wrapper.

use super::*;
use crate::Error;
use crate::admittance::{AxisParams, Cascade};
use proptest::prelude::*;

const T: f64 = 1e-3;
const KE: f64 = 27_000.0;

fn opts(reading: Reading, order: UpdateOrder) -> AdaptiveOptions {
    AdaptiveOptions { reading, order }
}

/// The section-4 loop, one axis: the force is measured one sample after the command that
/// produced it, f(n) = ke (xe − x(n−1)), x = xd + ex with xd = 0; returns the force error of
/// every sample. Stops early (returning what it has) once |ef| passes 1e9 N.
fn closed_loop(law: &mut impl AxisLaw, xe: f64, fd: f64, samples: usize) -> Vec<f64> {
    let mut x = 0.0;
    let mut errors = Vec::with_capacity(samples);
    for _ in 0..samples {
        let ef = KE * (xe - x) - fd;
        errors.push(ef);
        if blown_up(ef) {
            break;
        }
        x = law.step(ef);
    }
    errors
}

/// A force error that has left any physical range (or is NaN).
fn blown_up(ef: f64) -> bool {
    !ef.is_finite() || ef.abs() >= 1e9
}

fn diverges(errors: &[f64]) -> bool {
    errors.last().is_none_or(|&e| blown_up(e))
}

fn tail_max(errors: &[f64], from: usize) -> f64 {
    errors[from..].iter().fold(0.0f64, |a, e| a.max(e.abs()))
}

#[test]
fn the_stated_bound_at_the_section_4_parameters_is_0_13() {
    let v = AdaptiveVelocity::new(0.4, 60.0, 0.5, T, AdaptiveOptions::default()).unwrap();
    assert!((v.eta_bound() - 0.06 / 0.46).abs() < 1e-15);
    assert!((v.eta_bound() - 0.13).abs() < 0.001, "{}", v.eta_bound());
    assert!(
        v.eta() > v.eta_bound(),
        "Fig. 8's η = 0.5 is outside the bound"
    );
    let p = AdaptivePosition::new(0.4, 60.0, 100.0, 0.5, T, AdaptiveOptions::default()).unwrap();
    assert_eq!(p.eta_bound(), v.eta_bound());
}

#[test]
fn literal_eta_0_5_diverges_and_the_continuous_limit_converges() {
    // Section 4's traditional (velocity form) set: m = 0.4, b = 60, k = 0, η = 0.5; contact
    // starts 1 mm deep (27 N) with fd = 10 N.
    for order in [UpdateOrder::BeforeUse, UpdateOrder::AfterUse] {
        let mut literal =
            AdaptiveVelocity::new(0.4, 60.0, 0.5, T, opts(Reading::Literal, order)).unwrap();
        let e = closed_loop(&mut literal, 1e-3, 10.0, 5000);
        assert!(
            diverges(&e),
            "literal η = 0.5 ({order:?}) did not diverge: last {:?}",
            e.last()
        );
        assert!(e.len() < 2000, "diverged only after {} samples", e.len());

        let mut limit =
            AdaptiveVelocity::new(0.4, 60.0, 0.5, T, opts(Reading::ContinuousLimit, order))
                .unwrap();
        // Its slow integral pole is near s = −η = −0.5/s: 20 s take it below a millinewton.
        let e = closed_loop(&mut limit, 1e-3, 10.0, 20_000);
        assert!(!diverges(&e));
        let mut fresh =
            AdaptiveVelocity::new(0.4, 60.0, 0.5, T, opts(Reading::ContinuousLimit, order))
                .unwrap();
        assert!(stable(&mut fresh, KE));
        assert!(
            tail_max(&e, 19_000) < 1e-3,
            "continuous limit ({order:?}) left {}",
            tail_max(&e, 19_000)
        );
    }
    // The position form with the Fig. 5 admittance behaves the same way.
    let mut literal =
        AdaptivePosition::new(1.0, 200.0, 1000.0, 0.5, T, AdaptiveOptions::default()).unwrap();
    assert!(diverges(&closed_loop(&mut literal, 1e-3, 10.0, 5000)));
    let options = opts(Reading::ContinuousLimit, UpdateOrder::BeforeUse);
    let mut limit = AdaptivePosition::new(1.0, 200.0, 1000.0, 0.5, T, options).unwrap();
    let e = closed_loop(&mut limit, 1e-3, 10.0, 30_000);
    assert!(tail_max(&e, 25_000) < 1e-3, "left {}", tail_max(&e, 25_000));
}

/// Whether the delayed loop with spring `ke` is asymptotically stable: the force error over
/// [10 s, 11 s) is smaller than over [5 s, 6 s) (a linear loop decays or grows geometrically),
/// or already at rounding level.
fn stable(law: &mut impl AxisLaw, ke: f64) -> bool {
    let mut x = 0.0f64;
    let (mut early, mut late) = (0.0f64, 0.0f64);
    for n in 0..11_000 {
        let ef = ke * (1e-3 - x) - 0.5 * ke * 1e-3;
        if blown_up(ef) {
            return false;
        }
        if (5000..6000).contains(&n) {
            early = early.max(ef.abs());
        } else if n >= 10_000 {
            late = late.max(ef.abs());
        }
        x = law.step(ef);
    }
    late < early || late < 1e-9
}

/// The largest literal η for which the velocity-form loop is stable, by bisection.
fn stable_limit(order: UpdateOrder, ke: f64) -> f64 {
    let stable_at = |eta: f64| {
        let mut law =
            AdaptiveVelocity::new(0.4, 60.0, eta, T, opts(Reading::Literal, order)).unwrap();
        stable(&mut law, ke)
    };
    let (mut lo, mut hi) = (1e-4, 2.0);
    assert!(stable_at(lo) && !stable_at(hi));
    for _ in 0..24 {
        let mid = 0.5 * (lo + hi);
        if stable_at(mid) { lo = mid } else { hi = mid }
    }
    lo
}

#[test]
fn the_stable_limit_depends_on_the_update_order() {
    // docs/design.md §2.5, measured in the loop with a one-sample delay (m = 0.4, b = 60).
    let mut limits = Vec::new();
    for ke in [270.0, 2_700.0, 27_000.0] {
        let before = stable_limit(UpdateOrder::BeforeUse, ke);
        let after = stable_limit(UpdateOrder::AfterUse, ke);
        eprintln!(
            "ke {ke}: stable literal η < {before:.4} (before use), {after:.4} (after use); stated 0.1304"
        );
        limits.push((before, after));
    }
    for &(before, after) in &limits {
        // One more sample of delay (update after use) always lowers the limit.
        assert!(after < before, "{before} vs {after}");
    }
    // At ke = 27000 the stated bound (3)/(6) is not sufficient: the loop delay and the stiff
    // spring put the limit below 0.13, and Fig. 8's η = 0.5 is far outside.
    let (before, after) = limits[2];
    assert!(before < 0.1304 && after < 0.1304, "{before}, {after}");
    assert!(before > 0.01 && after > 0.01);
}

proptest! {
    #[test]
    fn the_literal_reading_is_an_integral_gain_of_eta_over_t(
        eta in 0.0f64..1.0, input in prop::collection::vec(-10.0f64..10.0, 1..200),
    ) {
        for order in [UpdateOrder::BeforeUse, UpdateOrder::AfterUse] {
            let mut literal = AdaptiveVelocity::new(0.4, 60.0, eta, T, opts(Reading::Literal, order)).unwrap();
            let mut limit = AdaptiveVelocity::new(0.4, 60.0, eta / T, T, opts(Reading::ContinuousLimit, order)).unwrap();
            for &ef in &input {
                let (a, b) = (literal.step(ef), limit.step(ef));
                prop_assert!((a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-300);
            }
        }
    }
}

#[test]
fn the_continuous_limit_of_the_position_form_is_iaac_with_ki_eta() {
    // Eq. (8) first line = eq. (9) with ki = η: the two discretizations differ by O(T) only.
    let (m, b, k, eta) = (1.0, 200.0, 1000.0, 5.0);
    let options = opts(Reading::ContinuousLimit, UpdateOrder::BeforeUse);
    let mut adaptive = AdaptivePosition::new(m, b, k, eta, T, options).unwrap();
    let mut iaac = Cascade::new(AxisParams::new(m, b, k, eta).unwrap(), T).unwrap();
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for n in 0..3000 {
        let ef = 10.0 + 3.0 * (n as f64 * 0.005).sin();
        let (a, c) = (adaptive.step(ef), iaac.step(ef));
        err = err.max((a - c).abs());
        scale = scale.max(c.abs());
    }
    assert!(err < 1e-2 * scale, "err {err}, scale {scale}");
}

#[test]
fn classical_admittance_keeps_a_steady_state_error() {
    let (m, b, k, xe, fd) = (1.0, 200.0, 1000.0, 1e-3, 10.0);
    let mut law = ClassicalAdmittance::new(m, b, k, T).unwrap();
    let e = closed_loop(&mut law, xe, fd, 10_000);
    let f_end = e.last().unwrap() + fd;
    let predicted = (KE * fd + k * KE * xe) / (k + KE);
    assert!((f_end - predicted).abs() < 1e-6, "{f_end} vs {predicted}");
    assert!((f_end - fd).abs() > 0.5, "no steady-state error? {f_end}");
    // The same admittance with the integral reaches fd.
    let mut iaac = Cascade::new(AxisParams::new(m, b, k, 5.0).unwrap(), T).unwrap();
    let e = closed_loop(&mut iaac, xe, fd, 10_000);
    assert!(e.last().unwrap().abs() < 1e-6);
    assert_eq!((law.m(), law.b(), law.k(), law.dt()), (m, b, k, T));
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let name = |e: Error| match e {
        Error::NotFinite { parameter, .. } | Error::OutOfRange { parameter, .. } => parameter,
        other => panic!("unexpected {other:?}"),
    };
    let o = AdaptiveOptions::default();
    assert_eq!(
        name(ClassicalAdmittance::new(0.0, 1.0, 1.0, T).unwrap_err()),
        "m"
    );
    assert_eq!(
        name(ClassicalAdmittance::new(1.0, -1.0, 1.0, T).unwrap_err()),
        "b"
    );
    assert_eq!(
        name(ClassicalAdmittance::new(1.0, 1.0, f64::NAN, T).unwrap_err()),
        "k"
    );
    assert_eq!(
        name(ClassicalAdmittance::new(1.0, 1.0, 1.0, 0.0).unwrap_err()),
        "dt"
    );
    assert_eq!(
        name(AdaptivePosition::new(1.0, 1.0, 0.0, 0.1, T, o).unwrap_err()),
        "k"
    );
    assert_eq!(
        name(AdaptivePosition::new(1.0, 1.0, 1.0, -0.1, T, o).unwrap_err()),
        "eta"
    );
    assert_eq!(
        name(AdaptivePosition::new(-1.0, 1.0, 1.0, 0.1, T, o).unwrap_err()),
        "m"
    );
    assert_eq!(
        name(AdaptivePosition::new(1.0, 1.0, 1.0, 0.1, f64::INFINITY, o).unwrap_err()),
        "dt"
    );
    assert_eq!(
        name(AdaptiveVelocity::new(1.0, 0.0, 0.1, T, o).unwrap_err()),
        "b"
    );
    assert_eq!(
        name(AdaptiveVelocity::new(1.0, 1.0, f64::NAN, T, o).unwrap_err()),
        "eta"
    );
    assert_eq!(
        name(AdaptiveVelocity::new(0.0, 1.0, 0.1, T, o).unwrap_err()),
        "m"
    );
    assert_eq!(
        name(AdaptiveVelocity::new(1.0, 1.0, 0.1, -T, o).unwrap_err()),
        "dt"
    );
}

#[test]
fn reset_returns_every_baseline_to_rest() {
    fn check(mut law: impl AxisLaw + Clone + PartialEq + core::fmt::Debug) {
        let fresh = law.clone();
        for n in 0..100 {
            law.step((n as f64).sin());
        }
        assert_ne!(law, fresh);
        law.reset();
        assert_eq!(law, fresh);
    }
    let o = AdaptiveOptions::default();
    check(ClassicalAdmittance::new(1.0, 200.0, 1000.0, T).unwrap());
    check(AdaptivePosition::new(1.0, 200.0, 1000.0, 0.05, T, o).unwrap());
    check(AdaptiveVelocity::new(0.4, 60.0, 0.05, T, o).unwrap());
}

#[test]
fn six_axis_wrapper_runs_each_axis_independently() {
    let o = opts(Reading::ContinuousLimit, UpdateOrder::AfterUse);
    let mut six =
        SixAxis::try_from_fn(|i| AdaptiveVelocity::new(0.4, 60.0 + 10.0 * i as f64, 0.5, T, o))
            .unwrap();
    let mut singles: Vec<_> = (0..6)
        .map(|i| AdaptiveVelocity::new(0.4, 60.0 + 10.0 * i as f64, 0.5, T, o).unwrap())
        .collect();
    let fresh = six.clone();
    for n in 0..200 {
        let ef = Vector6::from_fn(|i, _| ((n + 10 * i) as f64 * 0.02).cos());
        let ex = SixAxisLaw::step(&mut six, &ef);
        for i in 0..6 {
            assert_eq!(ex[i], singles[i].step(ef[i]));
        }
    }
    assert_eq!(six.axis(2).unwrap().omega(), singles[2].omega());
    assert_eq!(six.axis(7).unwrap_err(), Error::Axis { axis: 7 });
    six.axis_mut(0).unwrap().reset();
    SixAxisLaw::reset(&mut six);
    assert_eq!(six, fresh);
    assert_eq!(six.axis(0).unwrap().options(), o);
    let uniform = SixAxis::uniform(ClassicalAdmittance::new(1.0, 1.0, 1.0, T).unwrap());
    assert_eq!(uniform.axis(5).unwrap().k(), 1.0);
    let e = SixAxis::try_from_fn(|i| ClassicalAdmittance::new(1.0, 1.0, 1.0 - i as f64, T))
        .unwrap_err();
    assert!(matches!(e, Error::OutOfRange { parameter: "k", .. }));
}
