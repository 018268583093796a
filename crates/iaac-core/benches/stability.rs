//! Cost of the sampled-loop stability analysis: one verdict, the pole radius, the ki bound and
//! the b floor, from the plain one-sample loop to 20 samples of delay with a 31-tap FIR.
use criterion::{Criterion, criterion_group, criterion_main};
use iaac_core::admittance::AxisParams;
use iaac_core::filter::{FirLowPass, Window};
use iaac_core::stability::{DEFAULT_RTOL, Feedback, SampledLoop};
use std::hint::black_box;

const KE: f64 = 27000.0;
const DT: f64 = 1e-3;

/// The loops benchmarked: name, delay, FIR taps (0: none).
const LOOPS: [(&str, usize, usize); 5] = [
    ("delay1", 1, 0),
    ("delay20", 20, 0),
    ("delay1_fir15", 1, 15),
    ("delay1_fir31", 1, 31),
    ("delay20_fir31", 20, 31),
];

fn feedback(taps: usize) -> Feedback {
    if taps == 0 {
        return Feedback::DIRECT;
    }
    let d = FirLowPass::design(50.0, 1.0 / DT, taps, Window::Hamming).unwrap();
    Feedback::fir(d.taps()).unwrap()
}

fn stability(c: &mut Criterion) {
    // python/iaac/default.toml's gains; b = 3000 keeps the longest loop stable.
    let gains = AxisParams::new(1.0, 3000.0, 0.0, 5.0).unwrap();
    let mut g = c.benchmark_group("stability");
    for (name, delay, taps) in LOOPS {
        let fb = feedback(taps);
        let l = SampledLoop::new(KE, DT, delay, &fb).unwrap();
        assert!(l.is_stable(&gains).unwrap(), "{name}");
        g.bench_function(format!("new_{name}"), |b| {
            b.iter(|| SampledLoop::new(black_box(KE), DT, delay, black_box(&fb)).unwrap())
        });
        g.bench_function(format!("is_stable_{name}"), |b| {
            b.iter(|| l.is_stable(black_box(&gains)).unwrap())
        });
        g.bench_function(format!("pole_radius_{name}"), |b| {
            b.iter(|| l.pole_radius(black_box(&gains)).unwrap())
        });
        g.bench_function(format!("ki_bound_{name}"), |b| {
            b.iter(|| {
                l.ki_bound(black_box(1.0), 3000.0, 0.0, DEFAULT_RTOL)
                    .unwrap()
            })
        });
        g.bench_function(format!("b_floor_margin_{name}"), |b| {
            b.iter(|| {
                l.b_floor(black_box(1.0), 0.0, 5.0, 0.999, 5000.0, 1e-6)
                    .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, stability);
criterion_main!(benches);
