//! Per-stage cycle timing on the emulated arm, in-process, virtual clock: every stage counted
//! once per cycle, the stages of a cycle within its work, and the work the telemetry's
//! `busy_ns`. The times are wall-clock measurements of real work, so this checks their
//! structure and consistency, not their values.

mod common;

use common::{Sim, config, drain};
use iaac_engine::engine::Engine;
use iaac_engine::stage::{STAGES, Stage, TimingSnapshot};
use iaac_engine::task::Task;

fn ordered(t: &TimingSnapshot) -> bool {
    t.min_ns <= t.p50_ns
        && t.p50_ns <= t.p99_ns
        && t.p99_ns <= t.p999_ns
        && t.p999_ns <= t.max_ns
        && t.min_ns as f64 <= t.mean_ns
        && t.mean_ns <= t.max_ns as f64
}

#[test]
fn every_stage_is_counted_once_per_cycle_and_the_stages_fit_in_the_work() {
    // Enabling, tare, the approach, contact and 5 N held: every stage has work to do.
    let mut cfg = config(Task::paper_surface(5.0, 0.01, -0.05, 2.0).unwrap());
    cfg.max_cycles = Some(3_000);
    let (transport, _end) = Sim::default().transport();
    let (report, mut tele) = Engine::start(cfg, transport).unwrap().join().unwrap();
    let samples = drain(&mut tele);
    let stats = report.stats;
    let timing = stats.stages;
    assert!(
        stats.cycles > 3_000 && report.contact_ns.is_some(),
        "{stats:?}"
    );
    assert_eq!(timing.bin_ns, 1_000, "a thousandth of the 1 ms period");

    // Once per cycle: each stage and the work have one sample per cycle.
    for s in Stage::ALL {
        let t = timing.stage(s);
        assert_eq!(t.count, stats.cycles, "{}", s.name());
        assert!(ordered(t), "{}: {t:?}", s.name());
        assert!(t.max_ns <= timing.work.max_ns, "{}: {t:?}", s.name());
    }
    assert_eq!(timing.work.count, stats.cycles);
    assert!(ordered(&timing.work));
    // A frame goes out and comes back every cycle.
    assert!(timing.stage(Stage::Exchange).min_ns > 0);

    // The stages of each cycle sum to no more than its work, so their means and their minima
    // (each at most that stage's time in the shortest cycle) sum to no more than the work's.
    let mean_sum: f64 = timing.stages.iter().map(|t| t.mean_ns).sum();
    let min_sum: u64 = timing.stages.iter().map(|t| t.min_ns).sum();
    assert!(
        mean_sum <= timing.work.mean_ns,
        "{mean_sum} > {:?}",
        timing.work
    );
    assert!(
        min_sum <= timing.work.min_ns,
        "{min_sum} > {:?}",
        timing.work
    );

    // The work is the telemetry's busy_ns, cycle for cycle.
    assert_eq!(samples.len() as u64, stats.cycles);
    let busy: Vec<u64> = samples.iter().map(|s| s.busy_ns).collect();
    assert_eq!(busy.iter().min().copied(), Some(timing.work.min_ns));
    assert_eq!(busy.iter().max().copied(), Some(timing.work.max_ns));
    let mean = busy.iter().sum::<u64>() as f64 / busy.len() as f64;
    assert_eq!(mean, timing.work.mean_ns);
    assert_eq!(timing.stages.len(), STAGES);
}
