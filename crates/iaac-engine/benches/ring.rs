//! Per-cycle costs of the engine's runtime pieces: telemetry push + pop, command send + receive,
//! latest-value publish + read, the safety check, and recording a cycle's statistics.
//!
//! Quick run: `cargo bench -p iaac-engine --bench ring -- --warm-up-time 1 --measurement-time 2`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_engine::clock::Tick;
use iaac_engine::ring::{
    Command, ForceSample, TelemetrySample, command_ring, latest_slot, telemetry_ring,
};
use iaac_engine::safety::{BusStatus, SafetyConfig, SafetyInputs, SafetyMonitor};
use iaac_engine::stats::CycleStats;

fn rings(c: &mut Criterion) {
    let (mut tx, mut rx) = telemetry_ring(1024).unwrap();
    let sample = TelemetrySample {
        cycle: 1,
        q: [0.5; 7],
        ..Default::default()
    };
    c.bench_function("telemetry push + pop (464-byte sample)", |b| {
        b.iter(|| {
            tx.push(black_box(&sample));
            black_box(rx.pop())
        })
    });

    let (mut ctx, mut crx) = command_ring(64).unwrap();
    c.bench_function("command send (validated) + try_recv", |b| {
        b.iter(|| {
            ctx.send(black_box(Command::SetForce {
                fd: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
            }))
            .unwrap();
            black_box(crx.try_recv())
        })
    });

    let (mut w, mut r) = latest_slot::<ForceSample>();
    let f = ForceSample {
        wrench: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
        counter: 0,
        status: 0,
    };
    let mut t = 0u64;
    c.bench_function("latest-value publish + read", |b| {
        b.iter(|| {
            t += 1;
            w.publish(t, black_box(f));
            black_box(r.latest())
        })
    });
}

fn safety(c: &mut Criterion) {
    let config = SafetyConfig {
        max_lost_frames: 3,
        max_wkc_errors: 3,
        force_limit: [50.0, 50.0, 50.0, 5.0, 5.0, 5.0],
        sensor_range: [500.0, 500.0, 500.0, 20.0, 20.0, 20.0],
        stuck_samples: Some(50),
        sensor_counter_timeout_cycles: None,
        joint_lower: [-2.8; 7],
        joint_upper: [2.8; 7],
        watchdog_ns: Some(200_000_000),
        source_max_age_ns: Some(5_000_000),
    };
    let mut m = SafetyMonitor::new(config).unwrap();
    let mut input = SafetyInputs {
        bus: BusStatus::Ok,
        statuswords: [0x0237; 7],
        expect_enabled: true,
        resetting_faults: false,
        q: [0.0, 1.047, 0.0, 1.047, 0.0, 1.047, 0.0],
        wrench_raw: [0.1, 0.0, -5.0, 0.0, 0.0, 0.0],
        wrench_fresh: true,
        sensor_counter: None,
        wrench: [0.1, 0.0, 5.0, 0.0, 0.0, 0.0],
        sensor_status: 0,
        heartbeat_age_ns: 1_000_000,
        source_age_ns: Some(1_000_000),
        late_replies: Default::default(),
    };
    let mut n = 0u64;
    c.bench_function("safety check per cycle (all rules, all ok)", |b| {
        b.iter(|| {
            n += 1;
            input.wrench_raw[0] = (n % 1000) as f64 * 1e-3; // a live, non-stuck reading
            black_box(m.check(black_box(&input)))
        })
    });

    let mut stats = CycleStats::new(1_000_000);
    let mut cycle = 0u64;
    c.bench_function("cycle statistics record", |b| {
        b.iter(|| {
            cycle += 1;
            let tick = Tick {
                cycle,
                deadline_ns: cycle * 1_000_000,
                wake_ns: cycle * 1_000_000 + (cycle % 50) * 1000,
                missed: 0,
            };
            stats.record(black_box(&tick));
        })
    });
    c.bench_function("cycle statistics snapshot (percentiles)", |b| {
        b.iter(|| black_box(stats.snapshot()))
    });
}

criterion_group!(benches, rings, safety);
criterion_main!(benches);
