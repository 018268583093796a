//! Tests of the sampled-loop stability analysis: the Routh bound at delay 0, the paper's Fig. 5
//! numbers, the verdict against the eigenvalues of the companion matrix, the polynomial against
//! an independent z-domain formation from eq. (13), monotonicity across the searched bounds, the
//! filters, the refusals, and why the test is not run on the z-polynomial.

use super::*;
use crate::admittance::{AxisParams, Coefficients};
use crate::filter::{FirLowPass, FirstOrderLowPass, Window};
use nalgebra::{Complex, DMatrix};
use proptest::prelude::*;

/// Fig. 5 baseline of the paper: m, b, k, ki, ke.
const FIG5: (f64, f64, f64, f64, f64) = (1.0, 200.0, 1000.0, 5.0, 27000.0);
const DT: f64 = 1e-3;

fn routh(m: f64, b: f64, k: f64, ke: f64) -> f64 {
    b * (k + ke) / (m * ke)
}

fn gains(m: f64, b: f64, k: f64, ki: f64) -> AxisParams {
    AxisParams::new(m, b, k, ki).unwrap()
}

fn plain(ke: f64, dt: f64, delay: usize) -> SampledLoop {
    SampledLoop::new(ke, dt, delay, &Feedback::DIRECT).unwrap()
}

fn fir(taps: usize, dt: f64) -> Feedback {
    let d = FirLowPass::design(50.0, 1.0 / dt, taps, Window::Hamming).unwrap();
    Feedback::fir(d.taps()).unwrap()
}

/// Eigenvalues of the companion matrix of a polynomial (ascending coefficients), balanced first
/// (nalgebra's Schur does not balance, and the loop's coefficients span many decades).
fn roots(c: &[f64]) -> Vec<Complex<f64>> {
    let n = c.len() - 1;
    let mut a = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        a[(0, i)] = -c[n - 1 - i] / c[n];
        if i + 1 < n {
            a[(i + 1, i)] = 1.0;
        }
    }
    // Parlett–Reinsch balancing by powers of 2 (exact similarity transforms).
    loop {
        let mut done = true;
        for i in 0..n {
            let col: f64 = (0..n).filter(|&j| j != i).map(|j| a[(j, i)].abs()).sum();
            let row: f64 = (0..n).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum();
            if col == 0.0 || row == 0.0 {
                continue;
            }
            let mut f = 1.0;
            let (mut cc, rr) = (col, row);
            while cc < rr / 2.0 {
                cc *= 4.0;
                f *= 2.0;
            }
            while cc > rr * 2.0 {
                cc /= 4.0;
                f /= 2.0;
            }
            if (col * f + row / f) < 0.95 * (col + row) {
                done = false;
                for j in 0..n {
                    a[(j, i)] *= f;
                    a[(i, j)] /= f;
                }
            }
        }
        if done {
            break;
        }
    }
    a.complex_eigenvalues().iter().copied().collect()
}

/// max |z| of the loop from the eigenvalues of its p-plane companion matrix, z = (1 + p)/(1 − p).
fn eigen_radius(l: &SampledLoop, g: &AxisParams) -> f64 {
    let p = l.characteristic(g).unwrap();
    roots(p.coefficients())
        .iter()
        .map(|p| ((Complex::new(1.0, 0.0) + p) / (Complex::new(1.0, 0.0) - p)).norm())
        .fold(0.0, f64::max)
}

/// The characteristic polynomial in z at `z`, formed independently from eq. (13) (H = Nh/Dh in
/// powers of z⁻¹, Dh's first coefficient 1) and G = num/den in powers of z⁻¹: 1 + L G multiplied
/// by Dh·den and by zⁿ, n = 3 + delay + the filter's order.
fn z_domain_at(
    (m, b, k, ki, ke): (f64, f64, f64, f64, f64),
    dt: f64,
    delay: usize,
    num: &[f64],
    den: &[f64],
    z: Complex<f64>,
) -> Complex<f64> {
    let c = Coefficients::tustin(m, b, k, ki, dt).unwrap();
    let zi = z.inv();
    let poly = |a: &[f64]| {
        a.iter()
            .rev()
            .fold(Complex::new(0.0, 0.0), |s, &v| s * zi + v)
    };
    let (nh, dh) = (poly(&c.num()), poly(&c.den()));
    let (gn, gd) = (poly(num), poly(den));
    let order = num.len().max(den.len()) - 1;
    let n = 3 + delay + order;
    z.powu(n as u32) * (dh * gd + ke * zi.powu(delay as u32) * nh * gn)
}

/// The p-plane polynomial at p = (z − 1)/(z + 1), times (z + 1)ⁿ: proportional to the z-domain
/// characteristic polynomial at every z if both describe the same loop.
fn p_plane_at(l: &SampledLoop, g: &AxisParams, z: Complex<f64>) -> Complex<f64> {
    let p = l.characteristic(g).unwrap();
    let x = (z - 1.0) / (z + 1.0);
    let c = p.coefficients();
    let v = c
        .iter()
        .rev()
        .fold(Complex::new(0.0, 0.0), |s, &a| s * x + a);
    v * (z + 1.0).powu(p.degree() as u32)
}

/// Checks that P(p(z)) (z + 1)ⁿ / D(z) is the same constant at several points z.
fn assert_same_loop(l: &SampledLoop, num: &[f64], den: &[f64]) {
    let (m, b, k, ki, _) = FIG5;
    let g = gains(m, b, k, ki);
    let points = [
        Complex::new(0.3, 0.4),
        Complex::new(-0.7, 0.2),
        Complex::new(1.3, -0.9),
        Complex::new(0.05, 2.0),
    ];
    let ratios: Vec<Complex<f64>> = points
        .iter()
        .map(|&z| {
            p_plane_at(l, &g, z)
                / z_domain_at((m, b, k, ki, l.ke()), l.dt(), l.delay(), num, den, z)
        })
        .collect();
    for r in &ratios[1..] {
        assert!((r / ratios[0] - 1.0).norm() < 1e-9, "{ratios:?}");
    }
}

#[test]
fn without_delay_the_ki_bound_is_the_routh_bound() {
    let (m, b, k, _, ke) = FIG5;
    for dt in [1e-5, 1e-4, 1e-3, 1e-2] {
        let bound = plain(ke, dt, 0).ki_bound(m, b, k, DEFAULT_RTOL).unwrap();
        let r = routh(m, b, k, ke);
        assert!((bound / r - 1.0).abs() < 2e-9, "dt {dt}: {bound} vs {r}");
        // The verdict itself is exact to rounding: bisected to 1e-13, the bound is the Routh
        // bound to about 1e-12.
        let fine = plain(ke, dt, 0).ki_bound(m, b, k, 1e-13).unwrap();
        assert!((fine / r - 1.0).abs() < 1e-12, "dt {dt}: {fine} vs {r}");
    }
}

#[test]
fn fig5_bounds_fall_with_delay() {
    let (m, b, k, _, ke) = FIG5;
    let bounds: Vec<f64> = (0..=3)
        .map(|d| plain(ke, DT, d).ki_bound(m, b, k, DEFAULT_RTOL).unwrap())
        .collect();
    // The Python analysis' measured 152.998 1/s at one sample of delay, against 207.407.
    assert!((bounds[1] - 152.998).abs() < 1e-3, "{bounds:?}");
    assert!(bounds.windows(2).all(|w| w[1] < w[0]), "{bounds:?}");
}

#[test]
fn the_paper_default_loop_with_its_fir() {
    // python/iaac/default.toml: m = 1, b = 300, k = 0, ki = 5, ke = 27000, 15 taps at 1 kHz.
    let l = SampledLoop::new(27000.0, DT, 1, &fir(15, DT)).unwrap();
    assert_eq!(l.degree(), 3 + 1 + 14);
    let g = gains(1.0, 300.0, 0.0, 5.0);
    assert!(l.is_stable(&g).unwrap());
    let bound = l.ki_bound(1.0, 300.0, 0.0, DEFAULT_RTOL).unwrap();
    assert!(bound > 5.0 && bound < routh(1.0, 300.0, 0.0, 27000.0));
    let radius = l.pole_radius(&g).unwrap();
    assert!((radius - eigen_radius(&l, &g)).abs() < 1e-10);
}

#[test]
fn integral_gain_zero_is_not_asymptotically_stable() {
    let (m, b, k, _, ke) = FIG5;
    for feedback in [
        Feedback::DIRECT,
        fir(15, DT),
        Feedback::first_order(0.3).unwrap(),
    ] {
        let l = SampledLoop::new(ke, DT, 1, &feedback).unwrap();
        let g = gains(m, b, k, 0.0);
        assert!(!l.is_stable(&g).unwrap());
        // The integrator's pole is exactly on z = 1.
        assert!((l.pole_radius(&g).unwrap() - 1.0).abs() < 1e-12);
        assert!((eigen_radius(&l, &g) - 1.0).abs() < 1e-9);
    }
}

#[test]
fn no_damping_and_a_too_stiff_contact_have_no_stable_ki() {
    assert_eq!(
        plain(27000.0, DT, 1)
            .ki_bound(1.0, 0.0, 1000.0, 1e-9)
            .unwrap(),
        0.0
    );
    // ke/b = 5000 rad/s crossover, beyond Nyquist (3142 rad/s).
    assert_eq!(
        plain(1e6, DT, 1)
            .ki_bound(1.0, 200.0, 1000.0, 1e-9)
            .unwrap(),
        0.0
    );
}

#[test]
fn the_polynomial_is_the_z_domain_loop_of_eq_13() {
    for delay in [0, 1, 5] {
        assert_same_loop(&plain(27000.0, DT, delay), &[1.0], &[1.0]);
        let d = FirLowPass::design(50.0, 1000.0, 15, Window::Hamming).unwrap();
        let l = SampledLoop::new(27000.0, DT, delay, &Feedback::fir(d.taps()).unwrap()).unwrap();
        assert_same_loop(&l, d.taps(), &[1.0]);
        // y(n) = y(n−1) + α (x(n) − y(n−1)): G = α / (1 − (1 − α) z⁻¹).
        let lp = FirstOrderLowPass::new(30.0, 1000.0).unwrap();
        let a = lp.alpha();
        let l = SampledLoop::new(27000.0, DT, delay, &Feedback::first_order(a).unwrap()).unwrap();
        assert_same_loop(&l, &[a], &[1.0, a - 1.0]);
    }
}

#[test]
fn trivial_filters_are_no_filter() {
    let (m, b, k, _, ke) = FIG5;
    let direct = plain(ke, DT, 2).ki_bound(m, b, k, 1e-9).unwrap();
    for feedback in [
        Feedback::fir(&[1.0]).unwrap(),
        Feedback::first_order(1.0).unwrap(),
    ] {
        let l = SampledLoop::new(ke, DT, 2, &feedback).unwrap();
        assert_eq!(l.degree(), plain(ke, DT, 2).degree() + feedback.order());
        let bound = l.ki_bound(m, b, k, 1e-9).unwrap();
        assert!((bound / direct - 1.0).abs() < 1e-9, "{bound} vs {direct}");
    }
    // A pure-delay FIR [0, 1] is one more sample of delay.
    let shifted = SampledLoop::new(ke, DT, 1, &Feedback::fir(&[0.0, 1.0]).unwrap()).unwrap();
    let bound = shifted.ki_bound(m, b, k, 1e-9).unwrap();
    assert!((bound / direct - 1.0).abs() < 1e-9, "{bound} vs {direct}");
}

#[test]
fn the_pole_radius_brackets_the_poles() {
    let (m, b, k, ki, ke) = FIG5;
    let l = plain(ke, DT, 1);
    let g = gains(m, b, k, ki);
    let r = l.pole_radius(&g).unwrap();
    // The Python analysis' figure for this loop.
    assert!((r - 0.99502).abs() < 1e-5);
    assert!((r - eigen_radius(&l, &g)).abs() < 1e-11);
    assert!(l.poles_within(&g, r * (1.0 + 1e-11)).unwrap());
    assert!(!l.poles_within(&g, r * (1.0 - 1e-11)).unwrap());
    assert_eq!(l.poles_within(&g, 1.0).unwrap(), l.is_stable(&g).unwrap());
    // Unstable: radius above 1.
    let g = gains(m, b, k, 1.2 * l.ki_bound(m, b, k, 1e-9).unwrap());
    let r = l.pole_radius(&g).unwrap();
    assert!(r > 1.0 && (r - eigen_radius(&l, &g)).abs() < 1e-11);
}

#[test]
fn the_b_floor_keeps_the_margin_it_is_asked_for() {
    let (m, _, k, ki, ke) = FIG5;
    let l = SampledLoop::new(ke, DT, 1, &fir(15, DT)).unwrap();
    let stable = l.b_floor(m, k, ki, 1.0, 5000.0, 1e-9).unwrap().unwrap();
    let margin = l.b_floor(m, k, ki, 0.999, 5000.0, 1e-9).unwrap().unwrap();
    assert!(margin > stable, "{margin} vs {stable}");
    for (floor, radius) in [(stable, 1.0), (margin, 0.999)] {
        assert!(l.poles_within(&gains(m, floor, k, ki), radius).unwrap());
        let below = gains(m, floor * (1.0 - 2e-9), k, ki);
        assert!(!l.poles_within(&below, radius).unwrap());
        let r = l.pole_radius(&gains(m, floor, k, ki)).unwrap();
        assert!(r < radius && r > radius - 1e-6, "{r}");
    }
    // ki bound and b floor are the same boundary seen from both gains.
    let bound = l.ki_bound(m, stable, k, 1e-12).unwrap();
    assert!((bound / ki - 1.0).abs() < 1e-6, "{bound}");
    // Not reachable: a margin no damping gives.
    assert_eq!(l.b_floor(m, k, ki, 0.5, 5000.0, 1e-9).unwrap(), None);
    assert_eq!(l.b_floor(m, k, 0.0, 1.0, 5000.0, 1e-9).unwrap(), None);
}

#[test]
fn the_largest_loop_fits() {
    let d = FirLowPass::design(20.0, 1000.0, MAX_TAPS, Window::Hamming).unwrap();
    let l = SampledLoop::new(27000.0, DT, MAX_DELAY, &Feedback::fir(d.taps()).unwrap()).unwrap();
    assert_eq!(l.degree(), MAX_DEGREE);
    // 64 samples of delay in all (32 + the FIR's 31.5): the damping must keep the crossover
    // ke/b well below 1/64 rad per sample.
    let bound = l.ki_bound(1.0, 3000.0, 0.0, 1e-9).unwrap();
    assert!(
        bound > 0.0 && bound < routh(1.0, 3000.0, 0.0, 27000.0),
        "{bound}"
    );
    // Far below the bound the loop is stable and the radius agrees with the eigenvalues.
    let g = gains(1.0, 3000.0, 0.0, 0.5 * bound);
    assert!(l.is_stable(&g).unwrap());
    let r = l.pole_radius(&g).unwrap();
    assert!((r - eigen_radius(&l, &g)).abs() < 1e-9, "{r}");
}

#[test]
fn refusals_name_the_parameter() {
    let e = SampledLoop::new(0.0, DT, 1, &Feedback::DIRECT).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "ke",
            ..
        }
    ));
    let e = SampledLoop::new(1.0, f64::NAN, 1, &Feedback::DIRECT).unwrap_err();
    assert!(matches!(
        e,
        Error::NotFinite {
            parameter: "dt",
            ..
        }
    ));
    let e = SampledLoop::new(1.0, DT, MAX_DELAY + 1, &Feedback::DIRECT).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "delay",
            ..
        }
    ));
    assert!(matches!(
        Feedback::fir(&[]).unwrap_err(),
        Error::Empty { parameter: "taps" }
    ));
    assert!(matches!(
        Feedback::fir(&[0.0; 3]).unwrap_err(),
        Error::OutOfRange {
            parameter: "taps",
            ..
        }
    ));
    assert!(matches!(
        Feedback::fir(&[1.0; MAX_TAPS + 1]).unwrap_err(),
        Error::OutOfRange {
            parameter: "taps",
            ..
        }
    ));
    assert!(matches!(
        Feedback::fir(&[0.5, f64::INFINITY]).unwrap_err(),
        Error::NotFinite {
            parameter: "taps",
            ..
        }
    ));
    for a in [0.0, 1.5, f64::NAN] {
        let e = Feedback::first_order(a).unwrap_err();
        assert!(e.to_string().contains("first_order_alpha"), "{e}");
    }
    let l = plain(27000.0, DT, 1);
    let bad = AxisParams {
        m: -1.0,
        b: 1.0,
        k: 0.0,
        ki: 1.0,
        u_max: None,
    };
    assert!(matches!(
        l.is_stable(&bad).unwrap_err(),
        Error::OutOfRange { parameter: "m", .. }
    ));
    let e = l.ki_bound(1.0, 1.0, 0.0, 0.5).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "rtol",
            ..
        }
    ));
    let e = l.b_floor(1.0, 0.0, 1.0, 1.5, 100.0, 1e-9).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "max_radius",
            ..
        }
    ));
    let e = l.poles_within(&gains(1.0, 1.0, 0.0, 1.0), 0.0).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "radius",
            ..
        }
    ));
}

/// Schur–Cohn (Jury) on a z-polynomial, highest power first: the test this module does not use.
fn jury(mut a: Vec<f64>) -> bool {
    while a.len() > 1 {
        let n = a.len() - 1;
        let r = a[n] / a[0];
        if r.is_nan() || r.abs() >= 1.0 {
            return false;
        }
        a = (0..n).map(|j| a[j] - r * a[n - j]).collect();
    }
    true
}

#[test]
fn jury_on_the_z_polynomial_misjudges_a_fast_loop() {
    // The paper's Fig. 5 gains at 100 kHz with one sample of delay, at the ki the bound's scan
    // starts from (1e-6 of the Routh bound): the integrator's pole sits about 2e-9 inside z = 1.
    // Rounded to float64, the z-polynomial's coefficients put it outside.
    let (m, b, k, _, ke) = FIG5;
    let (dt, delay) = (1e-5, 1);
    let ki = 1e-6 * routh(m, b, k, ke);
    let c = Coefficients::tustin(m, b, k, ki, dt).unwrap();
    // z^delay z³ Dh + ke z³ Nh, highest power first (Dh, Nh in powers of z⁻¹ as eq. (14) has them).
    let mut z_poly = vec![0.0; 4 + delay];
    for i in 0..4 {
        z_poly[i] += c.den()[i];
        z_poly[i + delay] += ke * c.num()[i];
    }
    assert!(
        !jury(z_poly),
        "the z-domain test got this one right after all"
    );
    let l = plain(ke, dt, delay);
    let g = gains(m, b, k, ki);
    assert!(l.is_stable(&g).unwrap());
    let radius = eigen_radius(&l, &g);
    assert!(radius < 1.0 && radius > 1.0 - 1e-8, "{radius}");
}

/// Loop parameters the properties draw from (the Python analysis' ranges).
fn loop_params() -> impl Strategy<Value = (f64, f64, f64, f64, f64, usize)> {
    (
        0.1..10.0f64,
        1.0..3000.0f64,
        prop_oneof![Just(0.0), 0.0..1e4f64],
        100.0..1e6f64,
        1e-4..2e-3f64,
        0usize..=20,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_verdict_flips_at_the_ki_bound((m, b, k, ke, dt, delay) in loop_params()) {
        let l = plain(ke, dt, delay);
        let bound = l.ki_bound(m, b, k, DEFAULT_RTOL).unwrap();
        prop_assume!(bound > 0.0 && bound.is_finite());
        prop_assert!(l.is_stable(&gains(m, b, k, bound)).unwrap());
        prop_assert!(!l.is_stable(&gains(m, b, k, bound * (1.0 + 2e-9))).unwrap());
        prop_assert!(l.is_stable(&gains(m, b, k, 0.5 * bound)).unwrap());
        // Without a filter the Routh bound caps the sampled one, at every delay.
        prop_assert!(bound <= routh(m, b, k, ke) * (1.0 + 1e-9));
        prop_assert!(!l.is_stable(&gains(m, b, k, routh(m, b, k, ke) * (1.0 + 1e-9))).unwrap());
    }

    #[test]
    fn the_verdict_agrees_with_the_eigenvalues(
        (m, b, k, ke, dt, delay) in loop_params(),
        frac in 0.01..3.0f64,
        taps in prop_oneof![Just(1usize), Just(15), Just(31)],
    ) {
        let feedback = if taps == 1 { Feedback::DIRECT } else { fir(taps, dt) };
        let l = SampledLoop::new(ke, dt, delay, &feedback).unwrap();
        let g = gains(m, b, k, frac * routh(m, b, k, ke));
        let radius = eigen_radius(&l, &g);
        // Away from the unit circle, where the eigenvalues' own rounding cannot decide.
        prop_assume!((radius - 1.0).abs() > 1e-8);
        prop_assert_eq!(l.is_stable(&g).unwrap(), radius < 1.0);
        let ours = l.pole_radius(&g).unwrap();
        prop_assert!((ours - radius).abs() <= 1e-9 * radius.max(1.0), "{} vs {}", ours, radius);
    }
}
