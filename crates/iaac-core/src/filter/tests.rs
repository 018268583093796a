//! Tests of the filters: exact unit DC gain, measured stop-band attenuation, Kaiser designs,
//! linear phase and group delay, streaming against the naive convolution and against batch
//! processing, six channels, the first-order filter's closed form, reset, refusals.

use super::window::bessel_i0;
use super::*;
use crate::{Error, Vector6};
use proptest::prelude::*;

const WINDOWS: [Window; 6] = [
    Window::Rectangular,
    Window::Hann,
    Window::Hamming,
    Window::Blackman,
    Window::Kaiser {
        attenuation_db: 40.0,
    },
    Window::Kaiser {
        attenuation_db: 90.0,
    },
];

/// The textbook convolution, zero before the first sample.
fn naive(taps: &[f64], x: &[f64]) -> Vec<f64> {
    (0..x.len())
        .map(|n| {
            (0..taps.len())
                .filter(|&k| k <= n)
                .map(|k| taps[k] * x[n - k])
                .sum()
        })
        .collect()
}

#[test]
fn taps_sum_to_exactly_one() {
    for w in WINDOWS {
        for taps in [3, 4, 11, 30, 31, 64, 101, 255] {
            for fc in [1.0, 7.5, 20.0, 100.0, 333.0, 480.0] {
                let d = match FirLowPass::design(fc, 1000.0, taps, w) {
                    Ok(d) => d,
                    // No stop band left below Nyquist: refused, as documented.
                    Err(Error::Conflict {
                        parameter: "taps", ..
                    }) => continue,
                    Err(e) => panic!("{e}"),
                };
                let s: f64 = d.taps().iter().sum();
                assert_eq!(s, 1.0, "{w:?} taps {taps} fc {fc}");
                assert!((d.gain_at(0.0) - 1.0).abs() < 1e-14);
            }
        }
    }
}

#[test]
fn a_constant_passes_unchanged_after_the_filter_fills() {
    let d = FirLowPass::design(20.0, 1000.0, 31, Window::Hamming).unwrap();
    let mut f = d.filter();
    let mut y = 0.0;
    for _ in 0..31 {
        y = f.step(-7.25);
    }
    assert!((y + 7.25).abs() < 1e-13, "{y}");
}

/// The worst gain (in dB) on a dense grid from `from_hz` up to Nyquist.
fn worst_db(d: &FirLowPass, from_hz: f64) -> f64 {
    let nyq = 0.5 * d.sample_rate_hz();
    let points = 3_000;
    (0..=points)
        .map(|i| from_hz + (nyq - from_hz) * i as f64 / points as f64)
        .map(|f| 20.0 * d.gain_at(f).log10())
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn measured_attenuation_meets_the_reported_figure_past_the_stop_edge() {
    let mut checked = 0;
    for w in WINDOWS {
        for taps in [7, 15, 31, 51, 101, 201] {
            for fc in [10.0, 25.0, 50.0, 100.0, 200.0, 300.0, 400.0] {
                let Ok(d) = FirLowPass::design(fc, 1000.0, taps, w) else {
                    continue;
                };
                // An independent, finer evaluation (the direct complex sum) from the stop-band
                // edge, cutoff + half the transition width: stricter than from cutoff + width.
                let worst = worst_db(&d, d.stopband_edge_hz());
                assert!(
                    worst <= -d.stopband_attenuation_db() + 0.05,
                    "{w:?} taps {taps} fc {fc}: {worst:.2} dB vs {:.2}",
                    d.stopband_attenuation_db()
                );
                let past_width = d.cutoff_hz() + d.transition_width_hz();
                if past_width < 500.0 {
                    assert!(worst_db(&d, past_width) <= -d.stopband_attenuation_db() + 0.05);
                }
                checked += 1;
                // Long, well-posed designs come close to the textbook figure of their window.
                if taps >= 101 && fc >= d.transition_width_hz() {
                    let nominal = w.nominal_attenuation_db();
                    let got = d.stopband_attenuation_db();
                    assert!(
                        got >= nominal - 2.0,
                        "{w:?} {taps} {fc}: {got:.2} vs {nominal}"
                    );
                }
            }
        }
    }
    assert!(checked > 150, "{checked}");
}

#[test]
fn passband_and_cutoff_gains() {
    // Inside the pass band (below cutoff − half the transition) the gain stays near 1, and at
    // the cutoff itself a windowed sinc is at about −6 dB (gain 1/2).
    let d = FirLowPass::design(50.0, 1000.0, 101, Window::Hamming).unwrap();
    let pass_edge = d.cutoff_hz() - 0.5 * d.transition_width_hz();
    for i in 0..=100 {
        let g = d.gain_at(pass_edge * i as f64 / 100.0);
        assert!((g - 1.0).abs() < 0.01, "{g}");
    }
    assert!((d.gain_at(50.0) - 0.5).abs() < 0.02);
}

#[test]
fn linear_phase_symmetric_taps_and_group_delay() {
    for w in WINDOWS {
        for taps in [10, 31, 64] {
            let d = FirLowPass::design(40.0, 1000.0, taps, w).unwrap();
            let h = d.taps();
            for k in 0..taps {
                assert_eq!(h[k], h[taps - 1 - k]);
            }
            assert_eq!(d.group_delay_samples(), (taps - 1) as f64 / 2.0);
            // H(e^jω) e^(jω(taps−1)/2) is real at every ω: the phase is −ω·(taps−1)/2.
            let c = d.group_delay_samples();
            for i in 1..50 {
                let wn = core::f64::consts::PI * i as f64 / 50.0;
                let im: f64 = h
                    .iter()
                    .enumerate()
                    .map(|(n, h)| h * (wn * (c - n as f64)).sin())
                    .sum();
                assert!(im.abs() < 1e-14, "{im}");
            }
        }
    }
}

#[test]
fn a_slow_sinusoid_comes_out_delayed_by_the_group_delay() {
    let d = FirLowPass::design(50.0, 1000.0, 41, Window::Blackman).unwrap();
    let mut f = d.filter();
    let x = |n: usize| (2.0 * core::f64::consts::PI * 2.0 * n as f64 / 1000.0).sin();
    let delay = d.group_delay_samples() as usize; // 20 samples
    for n in 0..2000 {
        let y = f.step(x(n));
        if n >= 40 {
            assert!((y - x(n - delay)).abs() < 1e-3, "n {n}");
        }
    }
}

#[test]
fn kaiser_reaches_the_requested_attenuation_and_estimates_its_length() {
    for a in [30.0, 60.0, 100.0] {
        let taps = FirLowPass::kaiser_taps(a, 40.0, 1000.0).unwrap();
        let d =
            FirLowPass::design(100.0, 1000.0, taps, Window::Kaiser { attenuation_db: a }).unwrap();
        assert!(d.transition_width_hz() <= 40.0);
        let worst = worst_db(&d, 100.0 + d.transition_width_hz());
        assert!(worst <= -a, "{a}: {worst}");
    }
    assert!((kaiser_beta(60.0) - 5.65326).abs() < 1e-5);
    assert_eq!(kaiser_beta(20.0), 0.0);
    // Kaiser's β = 0 window is the rectangular one.
    let k = FirLowPass::design(
        100.0,
        1000.0,
        21,
        Window::Kaiser {
            attenuation_db: 21.0,
        },
    )
    .unwrap();
    let r = FirLowPass::design(100.0, 1000.0, 21, Window::Rectangular).unwrap();
    for (a, b) in k.taps().iter().zip(r.taps()) {
        assert!((a - b).abs() < 1e-15);
    }
}

#[test]
fn bessel_i0_matches_known_values() {
    assert_eq!(bessel_i0(0.0), 1.0);
    assert!((bessel_i0(1.0) - 1.266_065_877_752_008_4).abs() < 1e-15);
    assert!((bessel_i0(10.0) / 2_815.716_628_466_254 - 1.0).abs() < 1e-14);
}

#[test]
fn design_refuses_bad_parameters_by_name() {
    let e = |r: crate::Result<FirLowPass>| r.unwrap_err();
    assert!(matches!(
        e(FirLowPass::design(10.0, 1000.0, 0, Window::Hamming)),
        Error::OutOfRange {
            parameter: "taps",
            ..
        }
    ));
    assert!(matches!(
        e(FirLowPass::design(0.0, 1000.0, 31, Window::Hamming)),
        Error::OutOfRange {
            parameter: "cutoff_hz",
            ..
        }
    ));
    assert!(matches!(
        e(FirLowPass::design(-1.0, 1000.0, 31, Window::Hamming)),
        Error::OutOfRange {
            parameter: "cutoff_hz",
            ..
        }
    ));
    let nyquist = e(FirLowPass::design(500.0, 1000.0, 31, Window::Hamming));
    assert_eq!(
        nyquist.to_string(),
        "parameter `cutoff_hz` = 500 is out of range; allowed: 0 < cutoff_hz < sample_rate_hz / 2 (the Nyquist frequency)"
    );
    assert!(matches!(
        e(FirLowPass::design(f64::NAN, 1000.0, 31, Window::Hamming)),
        Error::NotFinite {
            parameter: "cutoff_hz",
            ..
        }
    ));
    assert!(matches!(
        e(FirLowPass::design(10.0, 0.0, 31, Window::Hamming)),
        Error::OutOfRange {
            parameter: "sample_rate_hz",
            ..
        }
    ));
    assert!(matches!(
        e(FirLowPass::design(10.0, f64::INFINITY, 31, Window::Hamming)),
        Error::NotFinite {
            parameter: "sample_rate_hz",
            ..
        }
    ));
    assert!(matches!(
        e(FirLowPass::design(
            10.0,
            1000.0,
            31,
            Window::Kaiser {
                attenuation_db: 10.0
            }
        )),
        Error::OutOfRange {
            parameter: "attenuation_db",
            ..
        }
    ));
    assert!(matches!(
        FirFilter::from_taps(&[]).unwrap_err(),
        Error::OutOfRange {
            parameter: "taps",
            ..
        }
    ));
    assert!(matches!(
        FirFilter6::from_taps(&[1.0, f64::NAN]).unwrap_err(),
        Error::NotFinite {
            parameter: "taps",
            ..
        }
    ));
    assert!(matches!(
        FirstOrderLowPass::new(600.0, 1000.0).unwrap_err(),
        Error::OutOfRange {
            parameter: "cutoff_hz",
            ..
        }
    ));
    assert!(matches!(
        FirstOrderLowPass6::new(10.0, -1.0).unwrap_err(),
        Error::OutOfRange {
            parameter: "sample_rate_hz",
            ..
        }
    ));
    let mut f = FirFilter::from_taps(&[1.0]).unwrap();
    assert!(matches!(
        f.process(&[1.0, 2.0], &mut [0.0]).unwrap_err(),
        Error::Conflict {
            parameter: "output",
            ..
        }
    ));
}

#[test]
fn reset_and_reset_to() {
    let d = FirLowPass::design(30.0, 1000.0, 21, Window::Hann).unwrap();
    let mut f = d.filter();
    let first: Vec<f64> = (0..30).map(|n| f.step(n as f64)).collect();
    f.reset();
    let again: Vec<f64> = (0..30).map(|n| f.step(n as f64)).collect();
    assert_eq!(first, again);
    f.reset_to(3.0);
    assert!((f.step(3.0) - 3.0).abs() < 1e-14);
    let mut f6 = d.filter6();
    f6.reset_to(&Vector6::repeat(-2.0));
    assert!((f6.step(&Vector6::repeat(-2.0)) - Vector6::repeat(-2.0)).norm() < 1e-13);
}

#[test]
fn first_order_matches_its_closed_form() {
    let mut f = FirstOrderLowPass::new(5.0, 1000.0).unwrap();
    let a = f.alpha();
    assert!((a - (1.0 - (-2.0 * core::f64::consts::PI * 5.0 / 1000.0).exp())).abs() < 1e-16);
    // Step response: 1 − (1 − α)^(n+1).
    for n in 0..2000 {
        let y = f.step(1.0);
        let exact = 1.0 - (1.0 - a).powi(n + 1);
        assert!((y - exact).abs() < 1e-12);
    }
    // After 2 s (≈ 63 time constants) it has settled at the input: unit DC gain.
    assert!((f.step(1.0) - 1.0).abs() < 1e-12);
    let mut f6 = FirstOrderLowPass6::new(5.0, 1000.0).unwrap();
    let x = Vector6::new(1.0, -2.0, 3.0, 0.0, 0.5, -0.25);
    let mut g = FirstOrderLowPass::new(5.0, 1000.0).unwrap();
    for _ in 0..50 {
        let y6 = f6.step(&x);
        let y = g.step(-2.0);
        assert_eq!(y6[1], y);
    }
    f6.reset();
    assert_eq!(f6.step(&Vector6::zeros()), Vector6::zeros());
}

#[test]
fn slice_processing_of_the_six_channel_and_first_order_filters_continues_the_stream() {
    let d = FirLowPass::design(60.0, 1000.0, 17, Window::Blackman).unwrap();
    let x: Vec<Vector6> = (0..100)
        .map(|n| Vector6::from_fn(|i, _| ((n * 7 + i * 3) % 11) as f64))
        .collect();
    let mut streamed = d.filter6();
    let expect: Vec<Vector6> = x.iter().map(|v| streamed.step(v)).collect();
    let mut batch = d.filter6();
    let mut got = vec![Vector6::zeros(); 100];
    batch.process(&x[..37], &mut got[..37]).unwrap();
    batch.process(&x[37..], &mut got[37..]).unwrap();
    assert_eq!(got, expect);
    assert!(batch.process(&x, &mut got[1..]).is_err());

    let mut lp = FirstOrderLowPass::new(10.0, 1000.0).unwrap();
    let xs: Vec<f64> = (0..50).map(|n| n as f64).collect();
    let expect: Vec<f64> = xs.iter().map(|&v| lp.step(v)).collect();
    let mut lp2 = FirstOrderLowPass::new(10.0, 1000.0).unwrap();
    let mut out = vec![0.0; 50];
    lp2.process(&xs[..20], &mut out[..20]).unwrap();
    lp2.process(&xs[20..], &mut out[20..]).unwrap();
    assert_eq!(out, expect);
}

#[test]
fn six_channels_are_independent_and_match_the_single_channel() {
    let d = FirLowPass::design(60.0, 1000.0, 33, Window::Hamming).unwrap();
    let mut f6 = d.filter6();
    let mut singles: Vec<FirFilter> = (0..6).map(|_| d.filter()).collect();
    for n in 0..500 {
        let x = Vector6::from_fn(|i, _| ((n * (i + 3)) % 17) as f64 - 8.0 + i as f64 * 0.1);
        let y6 = f6.step(&x);
        for i in 0..6 {
            let y = singles[i].step(x[i]);
            assert!((y6[i] - y).abs() < 1e-12, "{n} {i}");
        }
    }
}

proptest! {
    #[test]
    fn streaming_equals_naive_convolution(
        taps in prop::collection::vec(-1.0f64..1.0, 1..40),
        x in prop::collection::vec(-100.0f64..100.0, 0..200),
    ) {
        let reference = naive(&taps, &x);
        let mut f = FirFilter::from_taps(&taps).unwrap();
        let mut f6 = FirFilter6::from_taps(&taps).unwrap();
        for (n, &xn) in x.iter().enumerate() {
            let y = f.step(xn);
            let y6 = f6.step(&Vector6::from_fn(|i, _| xn * i as f64));
            prop_assert!((y - reference[n]).abs() <= 1e-12 * (1.0 + reference[n].abs()) * 100.0);
            for i in 0..6 {
                let r = reference[n] * i as f64;
                prop_assert!((y6[i] - r).abs() <= 1e-10 * (1.0 + r.abs()));
            }
        }
    }

    #[test]
    fn streaming_equals_batch_bit_for_bit_in_any_chunking(
        taps in prop::collection::vec(-1.0f64..1.0, 1..40),
        x in prop::collection::vec(-100.0f64..100.0, 0..300),
        cuts in prop::collection::vec(0usize..300, 0..5),
    ) {
        let mut streamed = FirFilter::from_taps(&taps).unwrap();
        let expect: Vec<f64> = x.iter().map(|&v| streamed.step(v)).collect();
        let mut batch = FirFilter::from_taps(&taps).unwrap();
        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(x.len())).collect();
        cuts.push(0);
        cuts.push(x.len());
        cuts.sort_unstable();
        let mut got = vec![0.0; x.len()];
        for w in cuts.windows(2) {
            batch.process(&x[w[0]..w[1]], &mut got[w[0]..w[1]]).unwrap();
        }
        prop_assert_eq!(&got, &expect);
        // The state after batch processing is the streamed state.
        prop_assert_eq!(batch.step(1.5), streamed.step(1.5));
    }
}
