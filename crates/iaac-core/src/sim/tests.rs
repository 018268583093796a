use proptest::prelude::*;

use super::*;
use crate::Vector6;
use crate::admittance::{AxisParams, Cascade, IntegralAdmittance, Realization};
use crate::environment::{Contact, UniformNoise};
use crate::error::Error;
use crate::filter::{Filter, FirLowPass, FirstOrderLowPass, Window};
use crate::law::{AxisLaw, SixAxisLaw};
use crate::profile::Profile;

/// The test law: a pure integrator ex(n) = ex(n−1) + T·ki·ef(n). With f = ke(xe − x) and the
/// one-sample delay, the force obeys f(n+1) − fd = (1 − T·ki·ke)(f(n) − fd).
#[derive(Debug, Clone)]
struct Integrator {
    gain: f64, // T·ki
    ex: f64,
}

impl AxisLaw for Integrator {
    fn step(&mut self, ef: f64) -> f64 {
        self.ex += self.gain * ef;
        self.ex
    }
    fn reset(&mut self) {
        self.ex = 0.0;
    }
}

/// Six independent integrators with per-axis gains.
struct Integrator6 {
    gain: Vector6,
    ex: Vector6,
}

impl SixAxisLaw for Integrator6 {
    fn step(&mut self, ef: &Vector6) -> Vector6 {
        self.ex += self.gain.component_mul(ef);
        self.ex
    }
    fn reset(&mut self) {
        self.ex = Vector6::zeros();
    }
}

/// A law whose output is its call count in mm: shows exactly which command lands where.
struct Counter(f64);

impl AxisLaw for Counter {
    fn step(&mut self, _ef: f64) -> f64 {
        self.0 += 1e-3;
        self.0
    }
    fn reset(&mut self) {
        self.0 = 0.0;
    }
}

fn c(v: f64) -> Profile {
    Profile::constant(v).unwrap()
}

#[test]
fn a_force_step_converges_to_fd_at_the_predicted_rate() {
    let (ke, dt, ki, fd) = (27_000.0, 1e-3, 0.02, 10.0);
    let s = Scenario::builder()
        .dt(dt)
        .duration(0.2)
        .ke(ke)
        .contact(Contact::Bilateral)
        .desired_force(c(fd))
        .build()
        .unwrap();
    assert_eq!(s.steps(), 200);
    let mut law = Integrator {
        gain: dt * ki,
        ex: 0.0,
    };
    let tr = simulate(&mut law, &s);
    let rho: f64 = 1.0 - dt * ki * ke; // 0.46
    for n in 0..tr.len() {
        let predicted = fd * (1.0 - rho.powi(n as i32));
        assert!(
            (tr.f[n] - predicted).abs() < 1e-9,
            "n {n}: {} vs {predicted}",
            tr.f[n]
        );
    }
    assert!((tr.f[199] - fd).abs() < 1e-12);
    assert!(tr.ef[199].abs() < 1e-12);
    // Pressing 10 N into a 27 kN/m spring takes 10/27000 m of penetration.
    assert!((tr.x[199] + fd / ke).abs() < 1e-15);
}

#[test]
fn the_delay_is_exactly_one_sample() {
    let (ke, xe, xd, x0) = (1000.0, 0.01, 0.02, 0.005);
    let s = Scenario::builder()
        .ke(ke)
        .contact(Contact::Bilateral)
        .surface(c(xe))
        .desired_position(c(xd))
        .desired_force(c(3.0))
        .initial_position(x0)
        .steps(6)
        .build()
        .unwrap();
    let tr = simulate(&mut Counter(0.0), &s);
    // n = 0: the tool is at x0, untouched by any command.
    assert_eq!(tr.x[0], x0);
    assert_eq!(tr.f[0], ke * (xe - x0));
    assert_eq!(tr.ef[0], tr.f[0] - 3.0);
    assert_eq!(tr.ex[0], 1e-3);
    assert_eq!(tr.xr[0], xd + 1e-3);
    // n ≥ 1: the tool is where the previous command sent it, not the current one.
    for n in 1..6 {
        assert_eq!(tr.x[n], tr.xr[n - 1]);
        assert_ne!(tr.x[n], tr.xr[n]);
        assert_eq!(tr.f[n], ke * (xe - tr.xr[n - 1]));
        assert_eq!(tr.t[n], n as f64 * 1e-3);
    }
    // By hand with the integrator: f0 = 0 (x0 = xe), ex0 = g(0 − fd), f1 = −ke·ex0, …
    let g = 1e-4;
    let s = Scenario::builder()
        .ke(ke)
        .contact(Contact::Bilateral)
        .desired_force(c(2.0))
        .steps(3)
        .build()
        .unwrap();
    let tr = simulate(&mut Integrator { gain: g, ex: 0.0 }, &s);
    let ex0 = g * (0.0 - 2.0);
    let f1 = ke * (0.0 - ex0);
    let ex1 = ex0 + g * (f1 - 2.0);
    let f2 = ke * (0.0 - ex1);
    assert_eq!(tr.f, vec![0.0, f1, f2]);
    assert_eq!(tr.ex[..2], [ex0, ex1]);
}

#[test]
fn unilateral_contact_never_pulls() {
    // Asking for a pulling force (fd < 0) from above the surface: the unilateral world gives
    // zero, never a negative force; the bilateral one pulls.
    let build = |contact| {
        Scenario::builder()
            .ke(27_000.0)
            .contact(contact)
            .surface(Profile::sinusoid(0.0, 0.002, 1.0, 0.0).unwrap())
            .desired_force(Profile::sinusoid(5.0, 20.0, 0.7, 0.0).unwrap())
            .noise(0.2, 3)
            .duration(3.0)
            .build()
            .unwrap()
    };
    let mut law = Integrator {
        gain: 2e-5,
        ex: 0.0,
    };
    let u = simulate(&mut law, &build(Contact::Unilateral));
    assert!(u.f.iter().all(|&f| f >= 0.0));
    assert!(
        u.f.iter().filter(|&&f| f == 0.0).count() > 100,
        "it does leave the surface"
    );
    assert!(u.f.iter().any(|&f| f > 5.0), "and presses on it");
    let b = simulate(&mut law, &build(Contact::Bilateral));
    assert!(b.f.iter().any(|&f| f < -5.0));
}

#[test]
fn an_approach_from_free_space_makes_contact_and_settles_at_fd() {
    // xd 5 mm above a unilateral surface, fd = 5 N: in free space ef = −fd, so the integrator
    // moves the tool down at T·ki·fd per sample until it touches, then the contact loop
    // (pole 1 − T·ki·ke = 0.46) settles. The force never goes negative on the way.
    let (ke, g, fd) = (27_000.0, 2e-5, 5.0);
    let s = Scenario::builder()
        .ke(ke)
        .desired_position(c(0.005))
        .desired_force(c(fd))
        .duration(0.5)
        .build()
        .unwrap();
    let tr = simulate(&mut Integrator { gain: g, ex: 0.0 }, &s);
    let contact = tr.f.iter().position(|&f| f > 0.0).unwrap();
    // −0.005 m of correction at 1e-4 m per sample: 50 samples to reach the surface.
    assert!((49..=52).contains(&contact), "{contact}");
    assert!(tr.f[..contact].iter().all(|&f| f == 0.0));
    assert!(tr.f.iter().all(|&f| f >= 0.0));
    assert!((tr.f[499] - fd).abs() < 1e-9);
    // Overshoot on impact is bounded: the integrator carries no wound-up force state.
    let peak = tr.f.iter().copied().fold(0.0, f64::max);
    assert!(peak < 2.0 * fd, "{peak}");
}

#[test]
fn the_delayed_discrete_loop_is_stable_only_below_its_pole_bound() {
    // With the one-sample delay, the integrator loop's pole is 1 − T·ki·ke: stable for
    // T·ki·ke < 2, divergent (alternating sign) above, whatever the continuous loop says.
    let ke = 27_000.0;
    let run = |loop_gain: f64| {
        let s = Scenario::builder()
            .ke(ke)
            .contact(Contact::Bilateral)
            .desired_force(c(1.0))
            .steps(400)
            .build()
            .unwrap();
        simulate(
            &mut Integrator {
                gain: loop_gain / ke,
                ex: 0.0,
            },
            &s,
        )
    };
    let stable = run(1.9);
    assert!((stable.f[399] - 1.0).abs() < 1e-6);
    let unstable = run(2.1);
    assert!(unstable.f[399].abs() > 1e6);
    assert!(unstable.ef[398] * unstable.ef[399] < 0.0); // the pole at z ≈ −1.1
}

#[test]
fn same_seed_same_trace() {
    let fir = FirLowPass::design(30.0, 1000.0, 31, Window::Hamming).unwrap();
    let build = |seed| {
        Scenario::builder()
            .desired_force(Profile::quintic(0.0, 1.0, 0.0, 5.0).unwrap())
            .noise(0.2, seed)
            .filter(FilterSpec::Fir(fir.clone()))
            .duration(2.0)
            .build()
            .unwrap()
    };
    let mut law = Integrator {
        gain: 2e-5,
        ex: 0.0,
    };
    let a = simulate(&mut law, &build(11));
    let b = simulate(&mut law, &build(11)); // the same law object: reset by simulate
    assert_eq!(a, b);
    let c = simulate(&mut law, &build(12));
    assert_ne!(a.f_measured, c.f_measured);
    // simulate_into reuses a trace and gives the same arrays.
    let mut reused = c.clone();
    simulate_into(&mut law, &build(11), &mut reused);
    assert_eq!(reused, a);
}

#[test]
fn the_measurement_and_the_filter_are_what_the_trace_says() {
    let fir = FirLowPass::design(20.0, 1000.0, 41, Window::Blackman).unwrap();
    for spec in [
        FilterSpec::None,
        FilterSpec::Fir(fir.clone()),
        FilterSpec::FirstOrder { cutoff_hz: 15.0 },
    ] {
        let s = Scenario::builder()
            .desired_force(c(4.0))
            .noise(0.2, 5)
            .filter(spec.clone())
            .steps(500)
            .build()
            .unwrap();
        let tr = simulate(
            &mut Integrator {
                gain: 2e-5,
                ex: 0.0,
            },
            &s,
        );
        let mut noise = UniformNoise::new(0.2, 5).unwrap();
        let mut fir_f = fir.filter();
        let mut lp = FirstOrderLowPass::new(15.0, 1000.0).unwrap();
        for n in 0..tr.len() {
            assert_eq!(tr.f_measured[n], tr.f[n] + noise.sample());
            let expect = match spec {
                FilterSpec::None => tr.f_measured[n],
                FilterSpec::Fir(_) => fir_f.step(tr.f_measured[n]),
                FilterSpec::FirstOrder { .. } => lp.step(tr.f_measured[n]),
            };
            assert_eq!(tr.f_filtered[n], expect);
            assert_eq!(tr.ef[n], tr.f_filtered[n] - tr.fd[n]);
            assert_eq!(tr.xr[n], tr.xd[n] + tr.ex[n]);
        }
    }
    // Filtering cuts the noise the law sees: the FIR-filtered error is quieter.
    let noisy = |spec| {
        let s = Scenario::builder()
            .contact(Contact::Bilateral)
            .desired_force(c(4.0))
            .noise(0.2, 9)
            .filter(spec)
            .duration(3.0)
            .build()
            .unwrap();
        // A low gain: the FIR's 20-sample group delay would destabilize the loop at
        // T·ki·ke = 0.54 (docs/design.md §2.4); at 0.027 it is well damped.
        let tr = simulate(
            &mut Integrator {
                gain: 1e-6,
                ex: 0.0,
            },
            &s,
        );
        assert!(tr.f.iter().all(|f| f.abs() < 10.0));
        let tail = &tr.ef[1000..];
        (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt()
    };
    let raw = noisy(FilterSpec::None);
    let filtered = noisy(FilterSpec::Fir(fir));
    assert!(filtered < 0.5 * raw, "{filtered} vs {raw}");
}

#[test]
fn invalid_scenarios_are_refused() {
    let b = Scenario::builder;
    let err = |r: crate::Result<Scenario>| r.unwrap_err();
    assert!(matches!(
        err(b().dt(0.0).build()),
        Error::OutOfRange {
            parameter: "dt",
            ..
        }
    ));
    assert!(matches!(
        err(b().dt(f64::NAN).build()),
        Error::NotFinite {
            parameter: "dt",
            ..
        }
    ));
    assert!(matches!(
        err(b().steps(0).build()),
        Error::OutOfRange {
            parameter: "steps",
            ..
        }
    ));
    assert!(matches!(
        err(b().duration(-1.0).build()),
        Error::OutOfRange {
            parameter: "duration",
            ..
        }
    ));
    assert!(matches!(
        err(b().duration(1e-5).build()),
        Error::OutOfRange {
            parameter: "duration",
            ..
        }
    ));
    assert!(matches!(
        err(b().ke(-1.0).build()),
        Error::OutOfRange {
            parameter: "ke",
            ..
        }
    ));
    assert!(matches!(
        err(b().noise(-0.2, 0).build()),
        Error::OutOfRange {
            parameter: "noise_amplitude",
            ..
        }
    ));
    assert!(matches!(
        err(b().initial_position(f64::INFINITY).build()),
        Error::NotFinite {
            parameter: "x0",
            ..
        }
    ));
    let fir = FirLowPass::design(30.0, 500.0, 31, Window::Hamming).unwrap();
    assert!(matches!(
        err(b().filter(FilterSpec::Fir(fir)).build()),
        Error::Conflict {
            parameter: "filter",
            other: "dt",
            ..
        }
    ));
    assert!(matches!(
        err(b()
            .filter(FilterSpec::FirstOrder { cutoff_hz: 500.0 })
            .build()),
        Error::OutOfRange {
            parameter: "cutoff_hz",
            ..
        }
    ));
    let e6 = Scenario6::builder().surface(6, c(0.0)).build().unwrap_err();
    assert_eq!(e6, Error::Axis { axis: 6 });
    assert!(
        Scenario6::builder()
            .ke(Vector6::repeat(-1.0))
            .build()
            .is_err()
    );
    assert!(
        Scenario6::builder()
            .noise(Vector6::repeat(-1.0), 0)
            .build()
            .is_err()
    );
    // The defaults build, and x(0) defaults to xd(0).
    let s = b().desired_position(c(0.3)).build().unwrap();
    assert_eq!(s.initial_position(), 0.3);
    assert_eq!(s.steps(), 1000);
}

#[test]
fn six_axes_match_six_single_axis_runs_and_lay_out_row_major() {
    let ke = Vector6::new(27_000.0, 10_000.0, 5_000.0, 0.0, 300.0, 100.0);
    // Loop gains T·ki·ke of 0.02 to 0.04: stable with the FIR's 10-sample delay.
    let gain = Vector6::new(1e-6, 3e-6, 6e-6, 1e-3, 1e-4, 3e-4);
    let fir = FirLowPass::design(40.0, 1000.0, 21, Window::Hann).unwrap();
    let mut b6 = Scenario6::builder()
        .ke(ke)
        .contact(Contact::Bilateral)
        .filter(FilterSpec::Fir(fir.clone()))
        .duration(0.5);
    for a in 0..6 {
        b6 = b6
            .surface(a, c(0.001 * a as f64))
            .desired_position(a, Profile::ramp(0.1, 0.0, 0.01 * a as f64).unwrap())
            .desired_force(a, Profile::step(0.05, 0.0, 1.0 + a as f64).unwrap());
    }
    let s6 = b6.build().unwrap();
    let tr6 = simulate6(
        &mut Integrator6 {
            gain,
            ex: Vector6::zeros(),
        },
        &s6,
    );
    assert_eq!(tr6.len(), 500);
    assert_eq!(tr6.f.len(), 500 * 6);
    for a in 0..6 {
        let s = Scenario::builder()
            .ke(ke[a])
            .contact(Contact::Bilateral)
            .filter(FilterSpec::Fir(fir.clone()))
            .duration(0.5)
            .surface(c(0.001 * a as f64))
            .desired_position(Profile::ramp(0.1, 0.0, 0.01 * a as f64).unwrap())
            .desired_force(Profile::step(0.05, 0.0, 1.0 + a as f64).unwrap())
            .build()
            .unwrap();
        let tr = simulate(
            &mut Integrator {
                gain: gain[a],
                ex: 0.0,
            },
            &s,
        );
        for n in 0..500 {
            assert!((tr6.f[6 * n + a] - tr.f[n]).abs() < 1e-9, "axis {a} n {n}");
            assert!(tr.f[n].abs() < 20.0);
            // The six-channel FIR sums in another order: equal to rounding, not bit for bit.
            assert!((tr6.xr[6 * n + a] - tr.xr[n]).abs() < 1e-13);
            assert_eq!(Trace6::row(&tr6.x, n)[a], tr6.x[6 * n + a]);
        }
    }
    // Per-axis noise, deterministic; the one-sample delay on every axis.
    let s6 = Scenario6::builder()
        .noise(Vector6::new(0.2, 0.0, 0.1, 0.0, 0.0, 0.3), 4)
        .steps(50)
        .build()
        .unwrap();
    let mut law = Integrator6 {
        gain,
        ex: Vector6::zeros(),
    };
    let a = simulate6(&mut law, &s6);
    let mut b = Trace6::default();
    simulate6_into(&mut law, &s6, &mut b);
    assert_eq!(a, b);
    for n in 1..50 {
        assert_eq!(Trace6::row(&a.x, n), Trace6::row(&a.xr, n - 1));
        let noise = Trace6::row(&a.f_measured, n) - Trace6::row(&a.f, n);
        assert_eq!((noise[1], noise[3]), (0.0, 0.0));
        assert!(noise[5].abs() <= 0.3);
    }
    assert!(a.f.iter().all(|&f| f >= 0.0)); // unilateral by default
}

/// Every array of axis `a` of the six-axis `six` against the single-axis `one`, bit for bit.
fn assert_axis_is_bitwise(six: &Trace6, one: &Trace, a: usize) {
    assert_eq!(six.t, one.t);
    let arrays = |t: &Trace| {
        [
            ("xe", t.xe.clone()),
            ("xd", t.xd.clone()),
            ("xr", t.xr.clone()),
            ("x", t.x.clone()),
            ("f", t.f.clone()),
            ("f_measured", t.f_measured.clone()),
            ("f_filtered", t.f_filtered.clone()),
            ("fd", t.fd.clone()),
            ("ef", t.ef.clone()),
            ("ex", t.ex.clone()),
        ]
    };
    for ((name, six), (_, one)) in arrays(six).into_iter().zip(arrays(one)) {
        for (n, v) in one.iter().enumerate() {
            assert_eq!(
                six[6 * n + a].to_bits(),
                v.to_bits(),
                "{name} axis {a} n {n}"
            );
        }
    }
}

#[test]
fn one_axis_and_six_axes_agree_bit_for_bit() {
    // Axis a of a six-axis run is the single-axis run of that axis to the bit, with or without
    // contact loss, unfiltered and first-order filtered, for the test integrators and for IAAC
    // (six-axis law against its axis's cascade). Not with noise (the six-axis run draws six
    // samples a step from the stream, the single-axis run one) nor with the FIR (its six
    // channels sum in another order).
    let ke = Vector6::new(27_000.0, 10_000.0, 5_000.0, 0.0, 300.0, 100.0);
    let gain = Vector6::new(1e-5, 3e-5, 6e-5, 1e-3, 1e-3, 3e-3);
    let x0 = Vector6::new(0.001, 0.0, -0.002, 0.01, 0.0, 0.003);
    let surface = |a: usize| Profile::sinusoid(0.0, 0.001 * (a + 1) as f64, 0.5, 0.0).unwrap();
    let xd = |a: usize| c(0.002 - 0.001 * a as f64);
    let fd = |a: usize| Profile::quintic(0.0, 0.2, 0.0, 1.0 + a as f64).unwrap();
    let iaac = AxisParams::new(1.0, 300.0, 0.0, 20.0)
        .unwrap()
        .with_u_max(15.0)
        .unwrap();
    for contact in [Contact::Unilateral, Contact::Bilateral] {
        for filter in [FilterSpec::None, FilterSpec::FirstOrder { cutoff_hz: 40.0 }] {
            let mut b6 = Scenario6::builder()
                .ke(ke)
                .contact(contact)
                .filter(filter.clone())
                .initial_position(x0)
                .duration(1.0);
            for a in 0..6 {
                b6 = b6
                    .surface(a, surface(a))
                    .desired_position(a, xd(a))
                    .desired_force(a, fd(a));
            }
            let s6 = b6.build().unwrap();
            let mut integrators = Integrator6 {
                gain,
                ex: Vector6::zeros(),
            };
            let by_integrators = simulate6(&mut integrators, &s6);
            let mut law = IntegralAdmittance::uniform(iaac, 1e-3, Realization::Cascade).unwrap();
            let by_iaac = simulate6(&mut law, &s6);
            for a in 0..6 {
                let s = Scenario::builder()
                    .ke(ke[a])
                    .contact(contact)
                    .filter(filter.clone())
                    .initial_position(x0[a])
                    .duration(1.0)
                    .surface(surface(a))
                    .desired_position(xd(a))
                    .desired_force(fd(a))
                    .build()
                    .unwrap();
                let mut integrator = Integrator {
                    gain: gain[a],
                    ex: 0.0,
                };
                assert_axis_is_bitwise(&by_integrators, &simulate(&mut integrator, &s), a);
                let mut cascade = Cascade::new(iaac, 1e-3).unwrap();
                assert_axis_is_bitwise(&by_iaac, &simulate(&mut cascade, &s), a);
            }
            assert!(by_integrators.f.iter().any(|f| *f != 0.0), "in contact");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn any_unilateral_run_never_pulls_and_keeps_the_delay(
        ke in 100.0f64..100_000.0,
        loop_gain in 0.01f64..3.0, // T·ki·ke, stable below 2 and not above
        amplitude in 0.0f64..0.02,
        frequency in 0.0f64..5.0,
        fd0 in -20.0f64..20.0,
        noise in 0.0f64..1.0,
        seed in any::<u64>(),
    ) {
        let s = Scenario::builder()
            .ke(ke)
            .surface(Profile::sinusoid(0.0, amplitude, frequency, 0.0).unwrap())
            .desired_force(Profile::sinusoid(fd0, 5.0, 0.3, 0.0).unwrap())
            .noise(noise, seed)
            .steps(300)
            .build()
            .unwrap();
        let tr = simulate(&mut Integrator { gain: loop_gain / ke, ex: 0.0 }, &s);
        prop_assert_eq!(tr.len(), 300);
        prop_assert!(tr.f.iter().all(|&f| f >= 0.0));
        for n in 1..300 {
            prop_assert_eq!(tr.x[n].to_bits(), tr.xr[n - 1].to_bits());
            prop_assert!((tr.f_measured[n] - tr.f[n]).abs() <= noise);
        }
    }
}
