//! What timing the cycle's stages costs: one boundary (a `CLOCK_MONOTONIC` read and an add), a
//! whole cycle's boundaries as the engine marks them (13 reads), their record into the
//! statistics, and the statistics' snapshot the engine publishes every few cycles.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::stage::{Stage, StageLaps, StageStats};

/// The boundaries of one cycle in the engine's order (crates/iaac-engine/src/engine.rs and
/// `Controller::step_timed`): the start, a mark before the exchange, and each stage's end.
fn one_cycle(laps: &mut StageLaps) {
    laps.start(monotonic_ns());
    laps.mark();
    for s in [
        Stage::Exchange,
        Stage::Decode,
        Stage::Decode,
        Stage::Kinematics,
        Stage::Filter,
        Stage::Safety,
        Stage::Setpoint,
        Stage::Safety,
        Stage::Law,
        Stage::Kinematics,
        Stage::Encode,
    ] {
        laps.lap(s);
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("stage");
    let mut laps = StageLaps::new();
    g.bench_function("lap", |b| b.iter(|| laps.lap(black_box(Stage::Law))));
    g.bench_function("cycle_13_boundaries", |b| {
        b.iter(|| one_cycle(black_box(&mut laps)))
    });
    let mut stats = StageStats::new(50_000);
    g.bench_function("record", |b| b.iter(|| stats.record(black_box(&laps))));
    g.bench_function("cycle_13_boundaries_and_record", |b| {
        b.iter(|| {
            one_cycle(&mut laps);
            stats.record(black_box(&laps));
        })
    });
    g.bench_function("snapshot_20khz", |b| b.iter(|| black_box(stats.snapshot())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
