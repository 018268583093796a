//! Tests of the admittance module: coefficients, agreement and accuracy of the realizations,
//! saturation and anti-windup, bumpless changes, reset, enable, refusals.

use super::*;
use crate::accuracy::{CascadeRef, DirectRef, RelErr, WhiteNoise};
use crate::{AxisLaw, Error, SixAxisLaw, Vector6};
use proptest::prelude::*;

fn p(m: f64, b: f64, k: f64, ki: f64) -> AxisParams {
    AxisParams {
        m,
        b,
        k,
        ki,
        u_max: None,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

// ---------------------------------------------------------------- coefficients (13)

/// ((m, b, k, ki, dt), numerator, denominator) of one law's discrete transfer function.
type CoefficientCase = ((f64, f64, f64, f64, f64), [f64; 4], [f64; 4]);

#[test]
fn coefficients_match_scipy_cont2discrete_bilinear() {
    // scipy 1.17.1: cont2discrete(([1, ki], [m, b, k, 0]), dt, method="bilinear").
    let cases: [CoefficientCase; 4] = [
        (
            (1.0, 200.0, 1000.0, 5.0, 1e-3),
            [
                2.277891388846598e-07,
                2.2892524453865803e-07,
                -2.2551692957506475e-07,
                -2.2665303278657234e-07,
            ],
            [
                1.0,
                -2.8173142467620993,
                2.635537377868666,
                -0.8182231311065666,
            ],
        ),
        (
            (1.0, 300.0, 0.0, 20.0, 1e-3),
            [
                2.1956521734090018e-07,
                2.2391304277391555e-07,
                -2.1086956403237878e-07,
                -2.152173920189071e-07,
            ],
            [
                1.0,
                -2.739130434782609,
                2.4782608695652177,
                -0.7391304347826088,
            ],
        ),
        (
            (0.4, 60.0, 0.0, 0.5, 1e-3),
            [
                5.815406977083271e-07,
                5.818313946193143e-07,
                -5.80959301110795e-07,
                -5.812500004642729e-07,
            ],
            [
                1.0,
                -2.8604651162790695,
                2.7209302325581395,
                -0.8604651162790697,
            ],
        ),
        (
            (2.5, 37.0, 410.0, 3.3, 4e-3),
            [
                1.563261946557759e-06,
                1.5837617062253173e-06,
                -1.522262428110821e-06,
                -1.5427621868902008e-06,
            ],
            [
                1.0,
                -2.9399916137348385,
                2.882530167259399,
                -0.9425385535245607,
            ],
        ),
    ];
    for ((m, b, k, ki, dt), num, den) in cases {
        let c = Coefficients::tustin(m, b, k, ki, dt).unwrap();
        for i in 0..4 {
            // scipy's own numerator is only ~1e-8 relative accurate (it goes through a state
            // space and back), hence the absolute comparison; the exact test is below.
            assert!(
                (c.num()[i] - num[i]).abs() < 1e-12,
                "num[{i}] {} vs {}",
                c.num()[i],
                num[i]
            );
            assert!(
                (c.den()[i] - den[i]).abs() < 1e-12,
                "den[{i}] {} vs {}",
                c.den()[i],
                den[i]
            );
        }
        assert_eq!(c.den()[0], 1.0);
        assert_eq!(c.dt(), dt);
    }
}

#[test]
fn coefficients_are_the_exact_rational_values_rounded() {
    // (13) evaluated in exact rational arithmetic (Python fractions) from the float64 inputs.
    let cases: [CoefficientCase; 4] = [
        (
            (1.0, 200.0, 1000.0, 5.0, 1e-3),
            [
                2.2778913883208364e-07,
                2.289252442626676e-07,
                -2.2551692797091572e-07,
                -2.2665303340149968e-07,
            ],
            [
                1.0,
                -2.8173142467620997,
                2.6355373778686664,
                -0.8182231311065666,
            ],
        ),
        (
            (1.0, 300.0, 0.0, 20.0, 1e-3),
            [
                2.1956521739130435e-07,
                2.2391304347826087e-07,
                -2.1086956521739132e-07,
                -2.1521739130434783e-07,
            ],
            [
                1.0,
                -2.739130434782609,
                2.4782608695652173,
                -0.7391304347826086,
            ],
        ),
        (
            (0.4, 60.0, 0.0, 0.5, 1e-3),
            [
                5.815406976744186e-07,
                5.818313953488372e-07,
                -5.809593023255814e-07,
                -5.812499999999999e-07,
            ],
            [
                1.0,
                -2.86046511627907,
                2.7209302325581395,
                -0.8604651162790697,
            ],
        ),
        (
            (2.5, 37.0, 410.0, 3.3, 4e-3),
            [
                1.5632619465453246e-06,
                1.5837617058284544e-06,
                -1.5222624279790655e-06,
                -1.542762187262195e-06,
            ],
            [
                1.0,
                -2.9399916137348385,
                2.8825301672593997,
                -0.9425385535245608,
            ],
        ),
    ];
    for ((m, b, k, ki, dt), num, den) in cases {
        let c = Coefficients::tustin(m, b, k, ki, dt).unwrap();
        for i in 0..4 {
            assert!(
                rel(c.num()[i], num[i]) < 1e-15,
                "num[{i}] {} vs {}",
                c.num()[i],
                num[i]
            );
            assert!(
                rel(c.den()[i], den[i]) < 1e-15,
                "den[{i}] {} vs {}",
                c.den()[i],
                den[i]
            );
        }
    }
}

#[test]
fn raw_coefficients_are_the_printed_closed_form() {
    // m = 1, b = 200, k = 1000, ki = 5, T = 1 ms by hand from (13).
    let c = Coefficients::tustin(1.0, 200.0, 1000.0, 5.0, 1e-3).unwrap();
    let b = [2.005, 2.015, -1.985, -1.995];
    let a = [
        4.0 + 0.4 + 0.001,
        -12.0 - 0.4 + 0.001,
        12.0 - 0.4 - 0.001,
        -4.0 + 0.4 - 0.001,
    ];
    for i in 0..4 {
        assert!((c.b()[i] - b[i]).abs() < 1e-14, "b{i}");
        assert!((c.a()[i] - a[i]).abs() < 1e-13, "a{i}");
        assert!(rel(c.num()[i], 1e-6 / (2.0 * a[0]) * b[i]) < 1e-14);
    }
}

/// H(z) from the coefficients at z = e^{jωT} against H(s) of (12) at the Tustin image
/// s = (2/T)(z − 1)/(z + 1): an independent check of (13).
fn tustin_frequency_error(m: f64, b: f64, k: f64, ki: f64, dt: f64, w: f64) -> f64 {
    use nalgebra::Complex;
    let c = Coefficients::tustin(m, b, k, ki, dt).unwrap();
    let zi = Complex::from_polar(1.0, -w * dt); // z⁻¹
    let poly = |q: [f64; 4]| q[0] + zi * (q[1] + zi * (q[2] + zi * q[3]));
    let hz = poly(c.num()) / poly(c.den());
    let z = zi.inv();
    let s = (z - 1.0) / (z + 1.0) * (2.0 / dt);
    let hs = (s + ki) / (s * (s * s * m + s * b + k));
    (hz - hs).norm() / hs.norm()
}

proptest! {
    #[test]
    fn coefficients_are_the_tustin_image_of_eq_12(
        m in 0.1f64..10.0, b in 0.0f64..1000.0, k in 0.0f64..1e4, ki in 0.0f64..50.0,
        dt in 1e-4f64..1e-2, frac in 0.01f64..0.9,
    ) {
        let w = frac * core::f64::consts::PI / dt;
        let e = tustin_frequency_error(m, b, k, ki, dt, w);
        prop_assert!(e < 1e-8, "relative error {e}");
    }
}

// ---------------------------------------------------------------- realizations agree

fn run_both(params: AxisParams, dt: f64, input: &[f64]) -> (f64, f64) {
    let mut d = DirectForm::new(params, dt).unwrap();
    let mut c = Cascade::new(params, dt).unwrap();
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for &ef in input {
        let (xd, xc) = (d.step(ef), c.step(ef));
        err = err.max((xd - xc).abs());
        scale = scale.max(xc.abs());
    }
    (err, scale)
}

proptest! {
    #[test]
    fn direct_and_cascade_agree_without_saturation(
        m in 0.2f64..5.0, b in 20.0f64..1000.0, k in 0.0f64..5000.0, ki in 0.0f64..50.0,
        dt in 2.5e-4f64..4e-3, input in prop::collection::vec(-100.0f64..100.0, 1..400),
    ) {
        let (err, scale) = run_both(p(m, b, k, ki), dt, &input);
        prop_assert!(err <= 1e-9 * scale + 1e-300, "err {err}, scale {scale}");
    }
}

#[test]
fn cascade_matches_extended_precision_over_30_s_where_direct_form_drifts() {
    // docs/design.md §2.8: k = 0 puts a double pole at z = 1; the section-4 parameters, 1 kHz.
    let (m, b, k, ki, dt) = (1.0, 300.0, 0.0, 20.0, 1e-3);
    let mut direct = DirectForm::new(p(m, b, k, ki), dt).unwrap();
    let mut cascade = Cascade::new(p(m, b, k, ki), dt).unwrap();
    let mut reference = DirectRef::new(p(m, b, k, ki), dt).unwrap();
    let mut cross = CascadeRef::new(p(m, b, k, ki), dt).unwrap();
    let mut noise = WhiteNoise::new(0x1AAC);
    let (mut ed, mut ec, mut er) = (RelErr::default(), RelErr::default(), RelErr::default());
    for _ in 0..30_000 {
        let ef = noise.sample();
        let r = reference.step(ef);
        ed.add(direct.step(ef), r);
        ec.add(cascade.step(ef), r);
        er.add_wide(cross.step(ef), r);
    }
    // The two extended-precision evaluations agree far below float64 rounding.
    assert!(er.get() < 1e-20, "references disagree: {:e}", er.get());
    assert!(ec.get() < 1e-10, "cascade relative error {:e}", ec.get());
    // The fused direct form is visibly worse (measured 6.1e-8): the trap is real.
    assert!(
        ed.get() > 1e3 * ec.get(),
        "direct {:e}, cascade {:e}",
        ed.get(),
        ec.get()
    );
}

// ---------------------------------------------------------------- saturation, anti-windup

proptest! {
    #[test]
    fn u_and_the_integral_never_exceed_u_max(
        m in 0.2f64..5.0, b in 0.0f64..1000.0, k in 0.0f64..5000.0, ki in 0.0f64..100.0,
        u_max in 0.1f64..50.0, dt in 2.5e-4f64..4e-3,
        input in prop::collection::vec(-200.0f64..200.0, 1..400),
    ) {
        let params = p(m, b, k, ki).with_u_max(u_max).unwrap();
        let mut c = Cascade::new(params, dt).unwrap();
        for ef in input {
            let x = c.step(ef);
            prop_assert!(x.is_finite());
            prop_assert!(c.u().abs() <= u_max);
            prop_assert!(c.integral().abs() <= u_max);
            if !c.saturated() {
                // Not limited: u is the linear PI output.
                prop_assert_eq!(c.u(), ef + c.integral());
            }
        }
    }

    #[test]
    fn saturation_never_binding_is_the_linear_law(
        ki in 0.0f64..50.0, input in prop::collection::vec(-1.0f64..1.0, 1..300),
    ) {
        // |u| stays far below the bound: the saturated cascade equals the unsaturated one.
        let lin = p(1.0, 300.0, 0.0, ki);
        let mut a = Cascade::new(lin, 1e-3).unwrap();
        let mut s = Cascade::new(lin.with_u_max(1e3).unwrap(), 1e-3).unwrap();
        for ef in input {
            prop_assert_eq!(a.step(ef), s.step(ef));
        }
    }
}

#[test]
fn recovers_at_once_after_a_windup_episode() {
    // Free-space approach (docs/design.md §2.3): constant ef for 10 s with k = 0 and a bound, then ef
    // reverses. Without anti-windup z would hold ki·c·10 s = 1000 N and the command would keep
    // pushing for tens of seconds; with it, z ≤ u_max − c and u reverses in the first sample.
    let (c, u_max, dt) = (5.0, 8.0, 1e-3);
    let params = p(1.0, 300.0, 0.0, 20.0).with_u_max(u_max).unwrap();
    let mut law = Cascade::new(params, dt).unwrap();
    for _ in 0..10_000 {
        law.step(c);
    }
    assert!(law.saturated());
    // The integral holds exactly what keeps u on the bound.
    assert!(
        (law.integral() - (u_max - c)).abs() < 1e-12,
        "z = {}",
        law.integral()
    );
    assert!((law.u() - u_max).abs() < 1e-12);
    law.step(-c);
    assert!(law.u() < 0.0, "u = {} after reversal", law.u());
    // The admittance velocity reverses within a bounded time (its own time constant m/b ≈ 3 ms).
    let mut reversed_at = None;
    for n in 0..100 {
        law.step(-c);
        if law.velocity() < 0.0 {
            reversed_at = Some(n);
            break;
        }
    }
    let n = reversed_at.expect("ėx reversed within 100 ms");
    assert!(n < 10, "ėx reversed only after {n} samples");

    // The same episode without saturation: the integral holds 1000 N and keeps pushing.
    let mut free = Cascade::new(p(1.0, 300.0, 0.0, 20.0), dt).unwrap();
    for _ in 0..10_000 {
        free.step(c);
    }
    for _ in 0..100 {
        free.step(-c);
    }
    assert!(free.u() > 900.0 && free.velocity() > 0.0);
}

/// Samples until u < 0 after `episode` samples of ef = +c and then ef = −c.
fn samples_to_reverse(params: AxisParams, c: f64, episode: usize) -> usize {
    let mut law = Cascade::new(params, 1e-3).unwrap();
    for _ in 0..episode {
        law.step(c);
    }
    (1..=200_000)
        .find(|_| {
            law.step(-c);
            law.u() < 0.0
        })
        .unwrap_or(usize::MAX)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn recovery_after_windup_is_bounded_and_independent_of_its_length(
        u_max in 1.0f64..50.0, frac in 0.1f64..2.0, ki in 2.0f64..50.0, k in 0.0f64..1000.0,
    ) {
        let c = frac * u_max;
        let params = p(1.0, 300.0, k, ki).with_u_max(u_max).unwrap();
        // Both episodes last beyond the time the integral needs to reach the bound.
        let to_bound = ((u_max - c).max(0.0) / (ki * c) / 1e-3).ceil() as usize;
        let short = samples_to_reverse(params, c, to_bound + 500);
        let long = samples_to_reverse(params, c, 5 * to_bound + 5_000);
        // The integral stores at most u_max − c, which −c unwinds at ki·c per second.
        let bound = ((u_max - 2.0 * c).max(0.0) / (ki * c) / 1e-3).ceil() as usize + 2;
        prop_assert!(long <= bound, "{long} samples, bound {bound}");
        prop_assert_eq!(short, long);
    }
}

#[test]
fn a_lower_u_max_clamps_the_stored_integral() {
    let mut law = Cascade::new(p(1.0, 300.0, 0.0, 20.0), 1e-3).unwrap();
    for _ in 0..1000 {
        law.step(1.0);
    }
    assert!(law.integral() > 19.0);
    let x = law.step(1.0);
    let mut unchanged = law.clone();
    law.set_params(law.params().with_u_max(5.0).unwrap())
        .unwrap();
    assert!(law.integral() <= 5.0);
    let x2 = law.step(1.0);
    assert!(law.u() <= 5.0 && law.saturated());
    // u drops from ~21 to 5: ex slows down, it does not jump.
    let free_step = unchanged.step(1.0) - x;
    assert!((x2 - x).abs() <= free_step.abs(), "ex jumped: {x} → {x2}");
}

// ---------------------------------------------------------------- six axes

fn six_params() -> [AxisParams; 6] {
    [
        p(1.0, 300.0, 0.0, 20.0),
        p(1.0, 200.0, 1000.0, 5.0),
        p(2.0, 150.0, 0.0, 10.0),
        p(0.05, 5.0, 0.0, 2.0),
        p(0.05, 8.0, 10.0, 1.0),
        p(0.1, 3.0, 0.0, 0.0),
    ]
}

fn signal(n: usize) -> Vector6 {
    Vector6::from_fn(|i, _| ((n as f64) * 0.013 * (i as f64 + 1.0)).sin() * 10.0 + i as f64 - 2.0)
}

#[test]
fn six_axes_are_the_single_axis_laws_side_by_side() {
    for r in [Realization::Cascade, Realization::Direct] {
        let params = six_params();
        let mut six = IntegralAdmittance::new(params, 1e-3, r).unwrap();
        let mut six_mut = six.clone();
        assert_eq!(six.realization(), r);
        let mut single: Vec<Box<dyn AxisLaw>> = params
            .iter()
            .map(|&q| -> Box<dyn AxisLaw> {
                match r {
                    Realization::Cascade => Box::new(Cascade::new(q, 1e-3).unwrap()),
                    Realization::Direct => Box::new(DirectForm::new(q, 1e-3).unwrap()),
                }
            })
            .collect();
        let ef: Vec<Vector6> = (0..500).map(signal).collect();
        let mut batch = vec![Vector6::zeros(); ef.len()];
        six.clone().filter_mut(&ef, &mut batch).unwrap();
        let mut ex_mut = Vector6::zeros();
        for (n, e) in ef.iter().enumerate() {
            let ex = six.step(e);
            six_mut.step_mut(e, &mut ex_mut);
            assert_eq!(ex, ex_mut);
            assert_eq!(ex, batch[n]);
            for i in 0..6 {
                assert_eq!(ex[i], single[i].step(e[i]), "axis {i}, sample {n}");
            }
        }
    }
}

#[test]
fn uniform_puts_one_parameter_set_on_every_axis() {
    let q = p(1.0, 300.0, 0.0, 20.0).with_u_max(30.0).unwrap();
    let law = IntegralAdmittance::uniform(q, 1e-3, Realization::default()).unwrap();
    assert_eq!(law.realization(), Realization::Cascade);
    assert_eq!(law.dt(), 1e-3);
    for i in 0..6 {
        assert_eq!(law.params(i).unwrap(), q);
        assert_eq!(
            law.coefficients(i).unwrap(),
            Coefficients::tustin(1.0, 300.0, 0.0, 20.0, 1e-3).unwrap()
        );
    }
}

#[test]
fn reset_returns_to_rest() {
    for r in [Realization::Cascade, Realization::Direct] {
        let mut law = IntegralAdmittance::new(six_params(), 1e-3, r).unwrap();
        let fresh = law.clone();
        for n in 0..300 {
            law.step(&signal(n));
        }
        law.reset();
        assert_eq!(law, fresh);
        let mut fresh = fresh;
        for n in 0..50 {
            assert_eq!(law.step(&signal(n)), fresh.step(&signal(n)));
        }
    }
}

#[test]
fn a_disabled_axis_outputs_zero_at_rest_and_restarts_from_rest() {
    let mut law = IntegralAdmittance::new(six_params(), 1e-3, Realization::Cascade).unwrap();
    let mut reference = law.clone();
    for n in 0..200 {
        law.step(&signal(n));
        reference.step(&signal(n));
    }
    law.set_enabled(2, false).unwrap();
    assert_eq!(law.enabled(), [true, true, false, true, true, true]);
    let mut restarted = Cascade::new(six_params()[2], 1e-3).unwrap();
    for n in 200..400 {
        let ex = law.step(&signal(n));
        let ex_ref = reference.step(&signal(n));
        assert_eq!(ex[2], 0.0);
        assert_eq!(law.u().unwrap()[2], 0.0);
        assert_eq!(law.integral().unwrap()[2], 0.0);
        for i in [0, 1, 3, 4, 5] {
            assert_eq!(ex[i], ex_ref[i], "axis {i} disturbed by disabling axis 2");
        }
    }
    law.set_enabled(2, true).unwrap();
    for n in 400..500 {
        let ex = law.step(&signal(n));
        assert_eq!(ex[2], restarted.step(signal(n)[2]));
    }
    assert!(law.set_enabled(6, true).is_err());
}

/// |ex(n+1) − ex(n)| after a parameter change at n, and the same without the change.
fn jump_across_change(
    r: Realization,
    before: AxisParams,
    after: AxisParams,
    ef: impl Fn(usize) -> f64,
) -> (f64, f64) {
    let mut law = IntegralAdmittance::uniform(before, 1e-3, r).unwrap();
    let mut last = Vector6::zeros();
    for n in 0..2000 {
        last = law.step(&Vector6::repeat(ef(n)));
    }
    let mut unchanged = law.clone();
    law.set_params(3, after).unwrap();
    let e = Vector6::repeat(ef(2000));
    let changed = law.step(&e);
    let kept = unchanged.step(&e);
    ((changed[3] - last[3]).abs(), (kept[3] - last[3]).abs())
}

/// Increments |ex(n+1) − ex(n)| at the two samples before a change of axis 3 at sample 2000,
/// the sample across it, and two after it.
fn increments_around_change(
    law: &mut IntegralAdmittance,
    after: AxisParams,
    ef: impl Fn(usize) -> f64,
) -> [f64; 5] {
    let mut ex = Vec::new();
    for n in 0..2003 {
        if n == 2000 {
            law.set_params(3, after).unwrap();
        }
        ex.push(law.step(&Vector6::repeat(ef(n)))[3]);
    }
    core::array::from_fn(|i| (ex[1997 + i] - ex[1996 + i]).abs())
}

proptest! {
    #[test]
    fn parameter_changes_are_bumpless(
        m in 0.2f64..5.0, b in 20.0f64..1000.0, k in 0.0f64..5000.0, ki in 0.0f64..50.0,
        m2 in 0.2f64..5.0, b2 in 20.0f64..1000.0, k2 in 0.0f64..5000.0, ki2 in 0.0f64..50.0,
        f0 in -20.0f64..20.0, w in 0.1f64..20.0,
    ) {
        // A change of m, b, k alters the acceleration at once, so the increment of ex moves by
        // O(T²/m · force), but ex and ėx carry over: the increment across the change is never a
        // spike above its neighbours. (A law rebuilt from rest fails this by orders of
        // magnitude; see `rebuilding_the_law_is_not_bumpless`.)
        let ef = |n: usize| f0 + 5.0 * (w * n as f64 * 1e-3).sin();
        let mut law = IntegralAdmittance::uniform(p(m, b, k, ki), 1e-3, Realization::Cascade).unwrap();
        let d = increments_around_change(&mut law, p(m2, b2, k2, ki2), ef);
        let neighbours = d[2].max(d[4]);
        prop_assert!(d[3] <= 3.0 * neighbours + 1e-15, "increments {d:?}");
    }
}

#[test]
fn rebuilding_the_law_is_not_bumpless() {
    // The counterexample the criterion above must catch: new parameters by a fresh law.
    let ef = |n: usize| 2.0 + (n as f64 * 0.01).sin();
    let mut law =
        IntegralAdmittance::uniform(p(1.0, 200.0, 1000.0, 5.0), 1e-3, Realization::Cascade)
            .unwrap();
    let mut ex = Vec::new();
    for n in 0..2003 {
        if n == 2000 {
            law = IntegralAdmittance::uniform(p(1.0, 300.0, 0.0, 20.0), 1e-3, Realization::Cascade)
                .unwrap();
        }
        ex.push(law.step(&Vector6::repeat(ef(n)))[3]);
    }
    let d: [f64; 5] = core::array::from_fn(|i| (ex[1997 + i] - ex[1996 + i]).abs());
    assert!(d[3] > 100.0 * d[2].max(d[4]), "{d:?}");
}

#[test]
fn a_change_of_ki_moves_neither_ex_nor_u() {
    let before = p(1.0, 300.0, 0.0, 20.0);
    let after = p(1.0, 300.0, 0.0, 2.0);
    let (changed, kept) = jump_across_change(Realization::Cascade, before, after, |_| 3.0);
    assert!(changed <= kept, "changed {changed:e}, unchanged {kept:e}");
    let mut law = Cascade::new(before, 1e-3).unwrap();
    for _ in 0..2000 {
        law.step(3.0);
    }
    let (z, u) = (law.integral(), law.u());
    law.set_params(after).unwrap();
    assert_eq!(law.integral(), z);
    law.step(3.0);
    // z moves by T/2·(2·3 + 20·3) only, as integrating ki·ef prescribes.
    assert!((law.integral() - z - 0.5e-3 * (2.0 * 3.0 + 20.0 * 3.0)).abs() < 1e-12);
    assert!((law.u() - u).abs() < 0.05);
}

#[test]
fn the_paper_parameter_switch_is_bumpless() {
    // Switching from the Fig. 5 set (k = 1000, ki = 5) to the force-tracking set (k = 0,
    // b = 300, ki = 20) mid-contact, and back. The direct form continues from its ex history,
    // so it shows no spike either (its implied integral and velocity are reinterpreted).
    let ef = |n: usize| 2.0 + (n as f64 * 0.01).sin();
    let (fig5, track) = (p(1.0, 200.0, 1000.0, 5.0), p(1.0, 300.0, 0.0, 20.0));
    for r in [Realization::Cascade, Realization::Direct] {
        for (before, after) in [(fig5, track), (track, fig5)] {
            let mut law = IntegralAdmittance::uniform(before, 1e-3, r).unwrap();
            let d = increments_around_change(&mut law, after, ef);
            // The increment across the change continues the trend of its neighbours: its own
            // change is no spike against theirs (the cascade keeps even the acceleration).
            let trend = (d[2] - d[1]).abs().max((d[4] - d[3]).abs());
            assert!((d[3] - d[2]).abs() <= 2.0 * trend + 1e-15, "{r:?}: {d:?}");
        }
    }
    // More damping alone: the increment across the change is no larger than without it.
    let (changed, kept) = jump_across_change(
        Realization::Cascade,
        p(1.0, 200.0, 1000.0, 5.0),
        p(1.5, 400.0, 1000.0, 5.0),
        ef,
    );
    assert!(changed <= kept, "changed {changed:e}, unchanged {kept:e}");
}

// ---------------------------------------------------------------- refusals

#[test]
fn every_bad_parameter_is_refused_by_name() {
    let good = p(1.0, 300.0, 0.0, 20.0);
    let bad: [(AxisParams, &str); 12] = [
        (AxisParams { m: 0.0, ..good }, "m"),
        (AxisParams { m: -1.0, ..good }, "m"),
        (
            AxisParams {
                m: f64::NAN,
                ..good
            },
            "m",
        ),
        (AxisParams { b: -1e-9, ..good }, "b"),
        (
            AxisParams {
                b: f64::INFINITY,
                ..good
            },
            "b",
        ),
        (AxisParams { k: -1.0, ..good }, "k"),
        (
            AxisParams {
                k: f64::NAN,
                ..good
            },
            "k",
        ),
        (AxisParams { ki: -0.5, ..good }, "ki"),
        (
            AxisParams {
                ki: f64::NEG_INFINITY,
                ..good
            },
            "ki",
        ),
        (
            AxisParams {
                u_max: Some(0.0),
                ..good
            },
            "u_max",
        ),
        (
            AxisParams {
                u_max: Some(-3.0),
                ..good
            },
            "u_max",
        ),
        (
            AxisParams {
                u_max: Some(f64::NAN),
                ..good
            },
            "u_max",
        ),
    ];
    let name_of = |e: &Error| match e {
        Error::NotFinite { parameter, .. } | Error::OutOfRange { parameter, .. } => *parameter,
        other => panic!("unexpected error {other:?}"),
    };
    for (q, name) in bad {
        assert_eq!(name_of(&q.validate().unwrap_err()), name);
        assert_eq!(name_of(&Cascade::new(q, 1e-3).unwrap_err()), name);
        if name != "u_max" {
            assert_eq!(name_of(&DirectForm::new(q, 1e-3).unwrap_err()), name);
            assert_eq!(
                name_of(&Coefficients::from_params(&q, 1e-3).unwrap_err()),
                name
            );
            assert_eq!(
                name_of(&Coefficients::tustin(q.m, q.b, q.k, q.ki, 1e-3).unwrap_err()),
                name
            );
        }
        // Six axes: the error names the axis.
        let mut six = [good; 6];
        six[4] = q;
        let e = IntegralAdmittance::new(six, 1e-3, Realization::Cascade).unwrap_err();
        assert_eq!(name_of(&e), format!("ry.{name}"));
        // set_params refuses and leaves everything as it was.
        let mut law = IntegralAdmittance::uniform(good, 1e-3, Realization::Cascade).unwrap();
        law.step(&Vector6::repeat(1.0));
        let before = law.clone();
        let e = law.set_params(5, q).unwrap_err();
        assert_eq!(name_of(&e), format!("rz.{name}"));
        assert_eq!(law, before);
    }
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let e = Cascade::new(good, dt).unwrap_err();
        assert_eq!(name_of(&e), "dt");
        assert_eq!(name_of(&DirectForm::new(good, dt).unwrap_err()), "dt");
        assert_eq!(
            name_of(&Coefficients::tustin(1.0, 300.0, 0.0, 20.0, dt).unwrap_err()),
            "dt"
        );
        let e = IntegralAdmittance::uniform(good, dt, Realization::Cascade).unwrap_err();
        assert_eq!(name_of(&e), "dt");
    }
    let e = Cascade::new(AxisParams { m: -2.0, ..good }, 1e-3).unwrap_err();
    assert_eq!(
        e.to_string(),
        "parameter `m` = -2 is out of range; allowed: a value > 0"
    );
    assert!(AxisParams::new(1.0, -1.0, 0.0, 0.0).is_err());
    assert!(good.with_u_max(-1.0).is_err());
}

#[test]
fn saturation_with_the_direct_form_is_a_conflict() {
    let q = p(1.0, 300.0, 0.0, 20.0).with_u_max(10.0).unwrap();
    let conflict = |e: Error, name: &str| match e {
        Error::Conflict {
            parameter, other, ..
        } => {
            assert_eq!(parameter, name);
            assert_eq!(other, "realization");
        }
        other => panic!("expected a conflict, got {other:?}"),
    };
    conflict(DirectForm::new(q, 1e-3).unwrap_err(), "u_max");
    let mut six = [p(1.0, 300.0, 0.0, 20.0); 6];
    six[1] = q;
    conflict(
        IntegralAdmittance::new(six, 1e-3, Realization::Direct).unwrap_err(),
        "y.u_max",
    );
    let mut law = IntegralAdmittance::uniform(six[0], 1e-3, Realization::Direct).unwrap();
    conflict(law.set_params(0, q).unwrap_err(), "x.u_max");
    let mut single = DirectForm::new(six[0], 1e-3).unwrap();
    conflict(single.set_params(q).unwrap_err(), "u_max");
    // The cascade takes it.
    assert!(IntegralAdmittance::new(six, 1e-3, Realization::Cascade).is_ok());
    let msg = DirectForm::new(q, 1e-3).unwrap_err().to_string();
    assert!(
        msg.starts_with("parameter `u_max` conflicts with `realization`"),
        "{msg}"
    );
}

#[test]
fn bad_axes_and_buffer_lengths_are_refused() {
    let mut law =
        IntegralAdmittance::uniform(p(1.0, 300.0, 0.0, 20.0), 1e-3, Realization::Cascade).unwrap();
    assert_eq!(law.params(6), Err(Error::Axis { axis: 6 }));
    assert_eq!(law.coefficients(9).unwrap_err(), Error::Axis { axis: 9 });
    assert!(law.set_params(6, p(1.0, 1.0, 1.0, 1.0)).is_err());
    let ef = vec![Vector6::zeros(); 10];
    let mut ex = vec![Vector6::zeros(); 9];
    let e = law.filter_mut(&ef, &mut ex).unwrap_err();
    assert_eq!(
        e,
        Error::Length {
            parameter: "ex",
            expected: 10,
            got: 9
        }
    );
    assert_eq!(e.to_string(), "buffer `ex` has length 9; expected 10");
}

// ---------------------------------------------------------------- telemetry and closed loop

#[test]
fn telemetry_reports_u_integral_and_saturation() {
    let sat = p(1.0, 300.0, 0.0, 20.0).with_u_max(4.0).unwrap();
    let mut six = [p(1.0, 300.0, 0.0, 20.0); 6];
    six[0] = sat;
    let mut law = IntegralAdmittance::new(six, 1e-3, Realization::Cascade).unwrap();
    law.step(&Vector6::repeat(5.0));
    assert_eq!(law.saturated(), [true, false, false, false, false, false]);
    let u = law.u().unwrap();
    assert_eq!(u[0], 4.0);
    assert!((u[1] - (5.0 + 0.5e-3 * 20.0 * 5.0)).abs() < 1e-12);
    assert!(law.integral().unwrap()[1] > 0.0);
    let direct = IntegralAdmittance::uniform(six[1], 1e-3, Realization::Direct).unwrap();
    assert_eq!(direct.u(), None);
    assert_eq!(direct.integral(), None);
    assert_eq!(direct.saturated(), [false; 6]);
}

#[test]
fn the_integral_removes_the_steady_force_error_with_stiffness() {
    // Fig. 5 set against a spring, measured one sample late (docs/design.md §2.4): F → Fd even with
    // k = 1000 > 0, which the classical law cannot do.
    let (ke, xe, fd) = (27_000.0, 0.01, 10.0);
    let mut law = Cascade::new(p(1.0, 200.0, 1000.0, 5.0), 1e-3).unwrap();
    let mut x = 0.0;
    let mut f = 0.0;
    for _ in 0..10_000 {
        f = ke * (xe - x);
        x = law.step(f - fd);
    }
    assert!((f - fd).abs() < 1e-6, "f = {f}");
}

#[test]
fn the_sampled_range_refuses_gains_the_analysis_cannot_describe() {
    let ok = p(1.0, 300.0, 0.0, 5.0);
    assert!(ok.check_sampled(1e-3).is_ok());
    assert!(ok.check_sampled(1.0 / 250.0).is_ok());
    // A resonance above the sampling (sqrt(k/m) T = 1000): the attack's k = 1e12.
    let e = p(1.0, 300.0, 1e12, 5.0).check_sampled(1e-3).unwrap_err();
    assert!(matches!(e, Error::OutOfRange { parameter: "k", .. }), "{e}");
    // At the limit itself, accepted; just past it, refused.
    assert!(p(2.0, 300.0, 2e6, 5.0).check_sampled(1e-3).is_ok());
    assert!(p(2.0, 300.0, 2.0001e6, 5.0).check_sampled(1e-3).is_err());
    let e = p(1.0, 1e9, 0.0, 5.0).check_sampled(1e-3).unwrap_err();
    assert!(matches!(e, Error::OutOfRange { parameter: "b", .. }), "{e}");
    let e = p(1.0, 300.0, 0.0, 1e308).check_sampled(1e-3).unwrap_err();
    assert!(
        matches!(
            e,
            Error::OutOfRange {
                parameter: "ki",
                ..
            }
        ),
        "{e}"
    );
    let e = p(1e-300, 0.0, 0.0, 0.0).check_sampled(1e-3).unwrap_err();
    assert!(matches!(e, Error::OutOfRange { parameter: "m", .. }), "{e}");
    // Per axis, by the axis' name, without touching the law.
    let law = IntegralAdmittance::uniform(ok, 1e-3, Realization::Cascade).unwrap();
    let e = law.check_sampled(2, &p(1.0, 300.0, 1e12, 5.0)).unwrap_err();
    assert!(
        matches!(
            e,
            Error::OutOfRange {
                parameter: "z.k",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(law.params(2).unwrap(), ok);
}

#[test]
fn a_gain_switch_at_equilibrium_starts_no_transient() {
    // At rest in contact: a constant integral holds ex against a spring k. Changing k and b
    // there moves the equilibrium only through the integral, so ex does not move at the switch.
    let ef = |_n: usize| 0.0;
    let mut law = Cascade::new(p(1.0, 300.0, 1000.0, 5.0), 1e-3).unwrap();
    for _ in 0..20_000 {
        law.step(2.0);
    }
    // ef = 2 for 20 s: the integral has grown; hold ef = 0 until ex and ėx settle at z / k.
    let mut x0 = 0.0;
    for n in 0..20_000 {
        x0 = law.step(ef(n));
    }
    assert!(law.velocity().abs() < 1e-9);
    law.set_params(p(1.0, 500.0, 3000.0, 5.0)).unwrap();
    for n in 0..1000 {
        let x = law.step(ef(n));
        assert!((x - x0).abs() < 1e-9, "ex moved by {} at {n}", x - x0);
    }
}

#[test]
fn continuing_from_a_limited_output_forgets_the_velocity_the_arm_did_not_have() {
    for r in [Realization::Cascade, Realization::Direct] {
        // Without integral, pushed at -30 N for 0.5 s: about 0.1 m/s, 1e-4 m per sample.
        let mut law = IntegralAdmittance::uniform(p(1.0, 300.0, 0.0, 0.0), 1e-3, r).unwrap();
        let mut ex = Vector6::zeros();
        for _ in 0..500 {
            law.step_mut(&Vector6::repeat(-30.0), &mut ex);
        }
        let before = ex;
        // The output of axis 3 was held at 1 mm, at rest; the others went where the law said.
        law.continue_from(3, 1e-3, 0.0).unwrap();
        law.step_mut(&Vector6::repeat(-30.0), &mut ex);
        let moved = (ex[3] - 1e-3).abs();
        let free = (ex[2] - before[2]).abs();
        assert!(free > 9e-5, "{r:?}: {free}");
        assert!(moved < 0.2 * free, "{r:?}: moved {moved} vs {free}");
    }
}

// ---------------------------------------------------------------- the six axes in lanes

/// The reference of the six-axis cascade: six lone cascades side by side, a disabled axis reset
/// and not stepped (what the bank did before its axes were put in lanes).
struct SixScalar {
    axes: Vec<Cascade>,
    enabled: [bool; 6],
}

impl SixScalar {
    fn step(&mut self, ef: &Vector6) -> Vector6 {
        Vector6::from_fn(|i, _| {
            if self.enabled[i] {
                self.axes[i].step(ef[i])
            } else {
                0.0
            }
        })
    }
}

/// One operation of a random session of the six-axis law.
#[derive(Debug, Clone)]
enum Op {
    Step([f64; 6]),
    Params(usize, AxisParams),
    Enable(usize, bool),
    Continue(usize, f64, f64),
    Reset,
}

fn axis_params_strategy() -> impl Strategy<Value = AxisParams> {
    (
        0.01..5.0f64,
        0.0..400.0f64,
        prop_oneof![Just(0.0), 0.0..2000.0f64],
        prop_oneof![Just(0.0), 0.0..200.0f64],
        prop_oneof![Just(None), (0.5..30.0f64).prop_map(Some)],
    )
        .prop_map(|(m, b, k, ki, u_max)| AxisParams { m, b, k, ki, u_max })
}

fn op_strategy() -> impl Strategy<Value = Op> {
    let big = -60.0..60.0f64;
    prop_oneof![
        12 => proptest::array::uniform6(big).prop_map(Op::Step),
        1 => (0..6usize, axis_params_strategy()).prop_map(|(i, p)| Op::Params(i, p)),
        1 => (0..6usize, proptest::bool::ANY).prop_map(|(i, e)| Op::Enable(i, e)),
        1 => (0..6usize, -0.01..0.01f64, -0.1..0.1f64).prop_map(|(i, x, v)| Op::Continue(i, x, v)),
        1 => Just(Op::Reset),
    ]
}

fn assert_same(law: &IntegralAdmittance, reference: &SixScalar, ex: &Vector6, want: &Vector6) {
    for i in 0..6 {
        assert_eq!(ex[i].to_bits(), want[i].to_bits(), "ex, axis {i}");
        let c = &reference.axes[i];
        assert_eq!(
            law.u().unwrap()[i].to_bits(),
            c.u().to_bits(),
            "u, axis {i}"
        );
        assert_eq!(
            law.integral().unwrap()[i].to_bits(),
            c.integral().to_bits(),
            "integral, axis {i}"
        );
        assert_eq!(law.saturated()[i], c.saturated(), "saturated, axis {i}");
        assert_eq!(law.params(i).unwrap(), c.params());
    }
}

/// A fixed seed and no persisted failures: the same cases on every run.
fn lanes_config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x1a4e_5006),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(lanes_config())]
    /// The cascade bank in lanes is, bit for bit, six lone cascades: outputs, u, the integral
    /// and the saturation flags, through saturation, parameter changes (refused ones too),
    /// disabled axes, continuing from a limited output and resets; `step`, `step_mut` and
    /// `filter_mut` alike.
    #[test]
    fn the_lanes_are_six_scalar_cascades_bit_for_bit(
        params in proptest::array::uniform6(axis_params_strategy()),
        ops in proptest::collection::vec(op_strategy(), 1..400),
    ) {
        let mut law = IntegralAdmittance::new(params, 1e-3, Realization::Cascade).unwrap();
        let mut reference = SixScalar {
            axes: params.iter().map(|&q| Cascade::new(q, 1e-3).unwrap()).collect(),
            enabled: [true; 6],
        };
        for op in ops {
            match op {
                Op::Step(e) => {
                    let ef = Vector6::from(e);
                    let want = reference.step(&ef);
                    // filter_mut on a copy gives the same sample as step.
                    let mut copy = law.clone();
                    let mut out = [Vector6::zeros()];
                    copy.filter_mut(&[ef], &mut out).unwrap();
                    let ex = law.step(&ef);
                    prop_assert_eq!(copy, law.clone());
                    prop_assert_eq!(out[0], ex);
                    assert_same(&law, &reference, &ex, &want);
                }
                Op::Params(i, q) => {
                    let a = law.set_params(i, q).is_ok();
                    let b = reference.axes[i].set_params(q).is_ok();
                    prop_assert_eq!(a, b);
                }
                Op::Enable(i, on) => {
                    law.set_enabled(i, on).unwrap();
                    if !on {
                        reference.axes[i].reset();
                    }
                    reference.enabled[i] = on;
                }
                Op::Continue(i, x, v) => {
                    law.continue_from(i, x, v).unwrap();
                    if reference.enabled[i] {
                        reference.axes[i].continue_from(x, v);
                    }
                }
                Op::Reset => {
                    law.reset();
                    reference.axes.iter_mut().for_each(AxisLaw::reset);
                }
            }
        }
    }
}

#[test]
fn the_lanes_pass_nan_and_infinity_as_the_scalar_cascade_does() {
    let mut params = six_params();
    params[1].u_max = Some(5.0);
    params[4].u_max = Some(0.5);
    let mut law = IntegralAdmittance::new(params, 1e-3, Realization::Cascade).unwrap();
    let mut reference = SixScalar {
        axes: params
            .iter()
            .map(|&q| Cascade::new(q, 1e-3).unwrap())
            .collect(),
        enabled: [true; 6],
    };
    for n in 0..50 {
        let mut ef = signal(n);
        if n % 7 == 3 {
            ef[1] = f64::NAN;
            ef[2] = f64::INFINITY;
        }
        if n % 11 == 5 {
            ef[4] = f64::NEG_INFINITY;
            ef[0] = f64::NAN;
        }
        let want = reference.step(&ef);
        let ex = law.step(&ef);
        assert_same(&law, &reference, &ex, &want);
    }
}
