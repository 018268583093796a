//! What timing the cycle's stages costs: one boundary (a `CLOCK_MONOTONIC` read and an add), a
//! whole cycle's boundaries as the engine marks them (18 reads) with their record into the
//! statistics, and the statistics' snapshot the engine publishes every few cycles.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::stage::{Stage, StageLaps, StageStats};

/// The boundaries of one cycle in the engine's order (crates/iaac-engine/src/engine.rs and
/// `Controller::step_timed`): a mark before the exchange, before the decode and at the
/// controller's start, and each stage's end.
fn one_cycle(laps: &mut StageLaps) {
    laps.start(monotonic_ns());
    laps.mark();
    laps.lap(Stage::Exchange);
    laps.mark();
    laps.lap(Stage::Decode);
    laps.mark();
    for s in [
        Stage::Decode,
        Stage::Kinematics,
        Stage::Filter,
        Stage::Safety,
        Stage::Setpoint,
        Stage::Safety,
        Stage::Setpoint,
        Stage::Law,
        Stage::Setpoint,
        Stage::Kinematics,
        Stage::Encode,
        Stage::Encode,
    ] {
        laps.lap(s);
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("stage");
    let mut laps = StageLaps::new();
    g.bench_function("lap", |b| b.iter(|| laps.lap(black_box(Stage::Law))));
    let mut stats = StageStats::new(50_000);
    g.bench_function("cycle_18_boundaries_and_record", |b| {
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
