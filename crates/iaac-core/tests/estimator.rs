//! The stiffness estimator (`iaac_core::estimator`) on the paper's surfaces in the closed-loop
//! simulator: the section 4 surface (flat, then ±10 mm at 0.1 Hz), the section 5 ridge (5 mm over
//! 0.2 m, passed at 10 mm/s) and a flat surface from 3 to 270 kN/m, each with the simulator's
//! ±0.2 N uniform noise (fixed seeds), IAAC with the section 4 gains loading 5 N smoothly.

use iaac_core::admittance::{AxisParams, Cascade};
use iaac_core::estimator::{EstimatorConfig, StiffnessEstimator};
use iaac_core::profile::Profile;
use iaac_core::sim::{Scenario, simulate};

const DT: f64 = 1e-3;

/// The estimate at the end of a run on `surface` with stiffness `ke`, and the largest relative
/// error of the confident estimates after the loading.
fn run(ke: f64, surface: Profile, seed: u64, ki: f64) -> (f64, f64, usize) {
    let scenario = Scenario::builder()
        .dt(DT)
        .duration(30.0)
        .ke(ke)
        .surface(surface)
        .desired_force(Profile::quintic(0.0, 1.0, 0.0, 5.0).unwrap())
        .noise(0.2, seed)
        .initial_position(0.0)
        .build()
        .unwrap();
    let mut law = Cascade::new(AxisParams::new(1.0, 300.0, 0.0, ki).unwrap(), DT).unwrap();
    let trace = simulate(&mut law, &scenario);
    let mut est = StiffnessEstimator::new(EstimatorConfig::new(DT)).unwrap();
    let (mut worst, mut confident) = (0.0_f64, 0);
    for n in 0..trace.len() {
        // The surface is given in time: as if passed at 10 mm/s.
        est.update(trace.x[n], trace.f_measured[n], 0.01 * trace.t[n]);
        if let Some(e) = est.estimate()
            && e.confident
            && trace.t[n] > 1.0
        {
            confident += 1;
            worst = worst.max((e.ke - ke).abs() / ke);
        }
    }
    let last = est.estimate().map_or(f64::NAN, |e| e.ke);
    (last, worst, confident)
}

#[test]
fn within_ten_percent_on_the_paper_surfaces_with_noise() {
    let flat = || Profile::constant(0.0).unwrap();
    let section4 = Profile::piecewise([
        (0.0, Profile::constant(0.0).unwrap()),
        (10.0, Profile::sinusoid(0.0, 0.01, 0.1, 0.0).unwrap()),
    ])
    .unwrap();
    // Section 5: loaded at rest, then the ridge passed at 10 mm/s (5 mm amplitude over a 0.2 m
    // wavelength: 0.05 Hz in time) from 2 s.
    let ridge = Profile::piecewise([
        (0.0, Profile::constant(0.0).unwrap()),
        (2.0, Profile::sinusoid(0.0, 0.005, 0.05, 0.0).unwrap()),
    ])
    .unwrap();
    let cases = [
        ("section 4", 27_000.0, section4, 1),
        ("section 5 ridge", 27_000.0, ridge, 2),
        ("flat 3 kN/m", 3_000.0, flat(), 3),
        ("flat 27 kN/m", 27_000.0, flat(), 4),
        ("flat 100 kN/m", 100_000.0, flat(), 5),
        ("flat 270 kN/m", 270_000.0, flat(), 6),
    ];
    for (name, ke, surface, seed) in cases {
        let (last, worst, confident) = run(ke, surface, seed, 20.0);
        eprintln!(
            "{name}: last {last:.0} N/m, worst confident error {:.2} %, {confident} confident samples",
            worst * 100.0
        );
        assert!(confident > 1000, "{name}: {confident} confident samples");
        assert!(
            worst <= 0.10,
            "{name}: a confident estimate {:.1} % off",
            worst * 100.0
        );
        assert!(
            (last - ke).abs() <= 0.10 * ke,
            "{name}: {last} N/m for {ke} N/m"
        );
    }
}
