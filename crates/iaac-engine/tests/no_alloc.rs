//! Every per-cycle operation of the engine's pieces runs without touching the heap.
//!
//! A counting global allocator tallies allocations of the calling thread only, so other test
//! threads cannot disturb the count; each check sets everything up first (that may allocate),
//! then runs the per-cycle operation many times and asserts the count did not move.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use iaac_engine::cia402::{DriveEnabler, Goal};
use iaac_engine::clock::{CycleClock, MonotonicClock, Period, VirtualClock};
use iaac_engine::ring::{
    AxisGains, Command, ForceSample, TelemetrySample, command_ring, latest_slot, telemetry_ring,
};
use iaac_engine::safety::{BusStatus, SafetyConfig, SafetyInputs, SafetyMonitor};
use iaac_engine::stats::{CycleStats, StatsSnapshot};

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

struct Counting;

// SAFETY: defers every operation to the system allocator; only counts on the side.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // try_with: the thread-local may already be gone while a thread shuts down.
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn rings_and_slot_do_not_allocate_per_cycle() {
    let (mut tx, mut rx) = telemetry_ring(64).unwrap();
    let (mut ctx, mut crx) = command_ring(64).unwrap();
    let (mut w, mut r) = latest_slot::<ForceSample>();
    let (mut sw, mut sr) = latest_slot::<StatsSnapshot>();
    let gains = AxisGains {
        m: 1.0,
        b: 300.0,
        k: 0.0,
        ki: 20.0,
        u_max: 100.0,
    };
    let n = allocations(|| {
        for i in 0..10_000u64 {
            // Cycle side: telemetry in (overflowing on purpose: the drop path too), commands
            // out, the newest force sample and a stats snapshot.
            tx.push(&TelemetrySample {
                cycle: i,
                ..Default::default()
            });
            if i % 3 == 0 {
                rx.pop();
            }
            ctx.send(Command::SetGains { axis: 2, gains }).unwrap();
            ctx.send(Command::Heartbeat { seq: i }).unwrap();
            while crx.try_recv().is_some() {}
            w.publish(i, ForceSample::default());
            std::hint::black_box(r.latest());
            sw.publish(i, StatsSnapshot::default());
            std::hint::black_box(sr.latest());
        }
    });
    assert!(tx.dropped() > 0, "the overflow path was exercised");
    assert_eq!(n, 0);
}

#[test]
fn clocks_stats_safety_and_enabling_do_not_allocate_per_cycle() {
    let period = Period::from_hz(8000.0).unwrap();
    let mut virt = VirtualClock::new(period);
    let mut real = MonotonicClock::new(period).unwrap();
    let mut stats = CycleStats::new(period.as_nanos());
    let mut monitor = SafetyMonitor::new(SafetyConfig {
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
    })
    .unwrap();
    let mut input = SafetyInputs {
        bus: BusStatus::Ok,
        statuswords: [0x0237; 7],
        expect_enabled: true,
        resetting_faults: false,
        q: [0.0; 7],
        wrench_raw: [0.0; 6],
        wrench_fresh: true,
        sensor_counter: None,
        wrench: [0.0; 6],
        sensor_status: 0,
        heartbeat_age_ns: 0,
        source_age_ns: Some(0),
        late_replies: Default::default(),
    };
    let mut drives: [DriveEnabler; 7] = std::array::from_fn(|_| DriveEnabler::new(100).unwrap());
    for d in &mut drives {
        d.set_goal(Goal::Enable);
    }
    let n = allocations(|| {
        for i in 0..5_000u64 {
            let tick = virt.wait();
            stats.record(&tick);
            if i % 100 == 0 {
                stats.record_lost_frame();
                std::hint::black_box(stats.snapshot());
            }
            input.wrench_raw[2] = (i % 7) as f64;
            // Some cycles trip a stop: the stop path must not allocate either.
            input.q[0] = if i == 4_000 { 3.0 } else { 0.0 };
            std::hint::black_box(monitor.check(&input));
            for (d, sw) in drives
                .iter_mut()
                .zip([0x40u16, 0x21, 0x23, 0x27, 0x08, 0x0F, 0x07])
            {
                std::hint::black_box(d.step(sw));
            }
        }
        // A few real-time cycles at 8 kHz.
        for _ in 0..40 {
            stats.record(&real.wait());
        }
    });
    assert!(
        !monitor.check(&input).is_ok(),
        "the stop path was exercised"
    );
    assert_eq!(n, 0);
}

#[test]
fn the_counter_does_count() {
    // Without this, a broken counter would make the tests above pass vacuously.
    let n = allocations(|| {
        std::hint::black_box(Vec::<u8>::with_capacity(8));
    });
    assert_eq!(n, 1);
}
