//! The reference bound's cost per cycle: one step of the limiter while the target moves within
//! the limits (the usual cycle) and while it is held back (a jump of 38 mm).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_core::Vector6;
use iaac_engine::limiter::{ReferenceLimiter, ReferenceLimits};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("limiter");
    let mut following = ReferenceLimiter::new(ReferenceLimits::default(), 1e-3).unwrap();
    following.reset(&Vector6::zeros());
    let mut n = 0u64;
    g.bench_function("step_following", |b| {
        b.iter(|| {
            n += 1;
            let x = n as f64 * 1e-5; // 10 mm/s
            black_box(following.step(black_box(&Vector6::new(x, 0.0, -x, 0.0, 0.0, 0.0))))
        })
    });
    let mut held = ReferenceLimiter::new(ReferenceLimits::default(), 1e-3).unwrap();
    held.reset(&Vector6::zeros());
    let far = Vector6::new(0.0, 0.0, -0.038, 0.0, 0.0, 0.0);
    g.bench_function("step_held_back", |b| {
        b.iter(|| {
            held.reset(&Vector6::zeros());
            black_box(held.step(black_box(&far)))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
