//! Criterion benchmarks of iaac-core's per-sample paths.
use criterion::{Criterion, criterion_group, criterion_main};

fn benches(_c: &mut Criterion) {}

criterion_group!(core, benches);
criterion_main!(core);
