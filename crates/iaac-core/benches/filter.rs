//! Per-sample cost of the force filters: FIR streaming at 31 and 101 taps, the six-channel FIR,
//! batch FIR over a slice, and the first-order low-pass.
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use iaac_core::Vector6;
use iaac_core::filter::{Filter, Filter6, FirLowPass, FirstOrderLowPass, Window};
use std::hint::black_box;

fn fir(c: &mut Criterion) {
    let mut g = c.benchmark_group("filter");
    g.throughput(Throughput::Elements(1));
    for taps in [31, 101] {
        let d = FirLowPass::design(30.0, 1000.0, taps, Window::Hamming).unwrap();
        let mut f = d.filter();
        let mut x = 0.0;
        g.bench_function(format!("fir{taps}_step"), |b| {
            b.iter(|| {
                x += 0.001;
                black_box(f.step(black_box(x)))
            })
        });
        let mut f6 = d.filter6();
        let mut v = Vector6::zeros();
        g.bench_function(format!("fir{taps}x6_step"), |b| {
            b.iter(|| {
                v.add_scalar_mut(0.001);
                black_box(f6.step(black_box(&v)))
            })
        });
    }
    let mut lp = FirstOrderLowPass::new(30.0, 1000.0).unwrap();
    let mut x = 0.0;
    g.bench_function("first_order_step", |b| {
        b.iter(|| {
            x += 0.001;
            black_box(lp.step(black_box(x)))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("filter_batch");
    let n = 30_000;
    g.throughput(Throughput::Elements(n as u64));
    let input: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
    let mut output = vec![0.0; n];
    for taps in [31, 101] {
        let d = FirLowPass::design(30.0, 1000.0, taps, Window::Hamming).unwrap();
        let mut f = d.filter();
        g.bench_function(format!("fir{taps}_process_30k"), |b| {
            b.iter(|| f.process(black_box(&input), &mut output).unwrap())
        });
    }
    g.finish();
}

criterion_group!(filter, fir);
criterion_main!(filter);
