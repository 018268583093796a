//! Criterion benchmarks of the IAAC law: one six-axis sample in each realization, and a batch
//! of 100k six-axis samples. The `scalar_axes` cases are the baseline of the cascade bank in
//! lanes, measured in the same run: six lone `Cascade`s stepped one after the other, as the bank
//! did before (the same results bit for bit).
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use iaac_core::admittance::{AxisParams, Cascade, IntegralAdmittance, Realization};
use iaac_core::{AxisLaw, SixAxisLaw, Vector6};
use std::hint::black_box;

fn params() -> AxisParams {
    AxisParams {
        m: 1.0,
        b: 300.0,
        k: 0.0,
        ki: 20.0,
        u_max: None,
    }
}

fn input(n: usize) -> Vector6 {
    // A deterministic, non-constant signal so that nothing folds to a constant.
    Vector6::from_fn(|i, _| ((n * 7 + i * 13) % 101) as f64 * 0.01 - 0.5)
}

/// The baseline: six lone cascades, a disabled axis not stepped (as the bank was).
struct ScalarAxes {
    axes: [Cascade; 6],
    enabled: [bool; 6],
}

impl ScalarAxes {
    fn new(p: AxisParams) -> Self {
        Self {
            axes: core::array::from_fn(|_| Cascade::new(p, 1e-3).expect("valid parameters")),
            enabled: [true; 6],
        }
    }

    #[inline]
    fn step_mut(&mut self, ef: &Vector6, ex: &mut Vector6) {
        for i in 0..6 {
            ex[i] = if self.enabled[i] {
                self.axes[i].step(ef[i])
            } else {
                0.0
            };
        }
    }
}

fn step(c: &mut Criterion) {
    let sat = AxisParams {
        u_max: Some(50.0),
        ..params()
    };
    let cases = [
        ("step/cascade", params(), Realization::Cascade),
        ("step/cascade_saturating", sat, Realization::Cascade),
        ("step/direct", params(), Realization::Direct),
    ];
    for (name, p, r) in cases {
        let mut law = IntegralAdmittance::uniform(p, 1e-3, r).expect("valid parameters");
        let inputs: Vec<Vector6> = (0..64).map(input).collect();
        let mut n = 0usize;
        c.bench_function(name, |bch| {
            bch.iter(|| {
                n = (n + 1) & 63;
                black_box(law.step(black_box(&inputs[n])))
            })
        });
    }
    for (name, p) in [
        ("step/cascade_scalar_axes", params()),
        ("step/cascade_saturating_scalar_axes", sat),
    ] {
        let mut law = ScalarAxes::new(p);
        let inputs: Vec<Vector6> = (0..64).map(input).collect();
        let mut n = 0usize;
        c.bench_function(name, |bch| {
            bch.iter(|| {
                n = (n + 1) & 63;
                let mut ex = Vector6::zeros();
                law.step_mut(black_box(&inputs[n]), &mut ex);
                black_box(ex)
            })
        });
    }
}

fn batch(c: &mut Criterion) {
    let ef: Vec<Vector6> = (0..100_000).map(input).collect();
    let mut ex = vec![Vector6::zeros(); ef.len()];
    let mut group = c.benchmark_group("filter_100k");
    group.throughput(Throughput::Elements(ef.len() as u64));
    for (name, r) in [
        ("cascade", Realization::Cascade),
        ("direct", Realization::Direct),
    ] {
        let mut law = IntegralAdmittance::uniform(params(), 1e-3, r).expect("valid parameters");
        group.bench_function(name, |bch| {
            bch.iter(|| {
                law.reset();
                law.filter_mut(black_box(&ef), &mut ex)
                    .expect("equal lengths");
                black_box(ex[ef.len() - 1])
            })
        });
    }
    let mut law = ScalarAxes::new(params());
    group.bench_function("cascade_scalar_axes", |bch| {
        bch.iter(|| {
            law.axes.iter_mut().for_each(AxisLaw::reset);
            for (e, x) in black_box(&ef).iter().zip(ex.iter_mut()) {
                law.step_mut(e, x);
            }
            black_box(ex[ef.len() - 1])
        })
    });
    group.finish();
}

criterion_group!(admittance, step, batch);
criterion_main!(admittance);
