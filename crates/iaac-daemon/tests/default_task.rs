//! The embedded default task (the run configuration's default, on the virtual clock) on the
//! emulated arm: completes, holds the 5 N band the engine's own test asserts, and leaves the bus
//! in INIT.

use ecat_sim::AlState;
use iaac_daemon::RunConfig;
use iaac_daemon::run::start;
use iaac_engine::cia402::Progress;
use iaac_engine::cycle::StopReason;
use iaac_engine::engine::BusFinal;
use iaac_engine::safety::Reason;

/// The default with `changes` (TOML in the file's shape) and the virtual clock.
fn config(changes: &str) -> RunConfig {
    let table: toml::Table = format!("[cycle]\nclock = \"virtual\"\n{changes}")
        .parse()
        .unwrap();
    RunConfig::default_run().with_changes(table).unwrap()
}

#[test]
fn the_default_task_completes_in_the_5_n_band() {
    let run = start(&config("")).unwrap();
    let done = run.join().unwrap();
    let r = &done.report;
    let stop = r.stop.unwrap();
    assert_eq!(stop.reason, StopReason::Completed, "{}", stop.reason);
    assert_eq!(r.disable, Some(Progress::Done));
    assert_eq!(r.bus_final, BusFinal::Init);
    assert_eq!((r.stats.lost_frames, r.stats.wkc_errors), (0, 0));
    let [approach, _hold, mv] = r.phases[..] else {
        panic!("{:?}", r.phases)
    };
    eprintln!(
        "move: mean {:.4} N rms {:.4} N max |e| {:.4} N; approach peak {:.3} N",
        mv.mean(),
        mv.rms(),
        mv.max_abs,
        approach.max_force
    );
    assert!(mv.cycles >= 3_999, "{}", mv.cycles);
    assert!(mv.max_abs < 0.5, "move max |f - fd| {:.3} N", mv.max_abs);
    assert!(mv.rms() < 0.2, "move rms {:.3} N", mv.rms());
    assert!(mv.mean().abs() < 0.05, "move mean {:.3} N", mv.mean());
    assert!(approach.max_force < 2.0, "{}", approach.max_force);
    // The emulator reports its end: every device back in INIT, frames exchanged.
    let emu = done.emulator.as_ref().expect("emulator end state");
    assert_eq!(emu.al.len(), 8);
    assert!(emu.al.iter().all(|s| *s == AlState::Init), "{:?}", emu.al);
    assert!(emu.frames > 6_000, "{}", emu.frames);
    // Every cycle's sample is in the ring (capacity 32768 > the run's cycles).
    assert_eq!(r.telemetry_dropped, 0);
    assert_eq!(done.telemetry.len() as u64, r.stats.cycles);
}

#[test]
fn a_scheduled_sensor_fault_from_the_config_stops_the_run() {
    let c = config("[[bus.emulator.faults.event]]\nkind = \"ft_nan\"\nat = 1.5\n");
    let done = start(&c).unwrap().join().unwrap();
    let stop = done.report.stop.unwrap();
    assert!(
        matches!(
            stop.reason,
            StopReason::Safety(Reason::SensorNotFinite { .. } | Reason::SensorStatus { .. })
        ),
        "{}",
        stop.reason
    );
    assert_eq!(done.report.bus_final, BusFinal::Init);
}

#[test]
fn a_flat_surface_and_the_realtime_clock_also_run() {
    // Real time on the emulator: a short hold over a flat surface 3 mm down.
    let c = RunConfig::from_toml(
        r#"
[safety]
watchdog_timeout = 60.0   # no supervisor feeds it here
[bus.emulator.world.surface]
kind = "plane"
height = -0.003
[[task.phases]]
kind = "approach"
direction = [0, 0, -1]
speed = 0.02
contact_force = 1
timeout = 1
[[task.phases]]
kind = "hold"
duration = 0.3
fd = 3
"#,
    )
    .unwrap();
    let done = start(&c).unwrap().join().unwrap();
    let stop = done.report.stop.unwrap();
    assert_eq!(stop.reason, StopReason::Completed, "{}", stop.reason);
    let hold = done.report.phases[1];
    eprintln!(
        "realtime hold: mean {:.3} max |e| {:.3}",
        hold.mean(),
        hold.max_abs
    );
    assert!(done.report.contact_ns.is_some());
    assert!(hold.cycles >= 299);
}

/// The default task with the link down for 3 ms at 1.5 s: within the engine's tolerance of
/// lost frames, and (at the default cycle rate) a few SYNC0 edges without new outputs.
const OUTAGE: &str =
    "[[bus.emulator.faults.event]]\nkind = \"link_down\"\nat = 1.5\nduration = 0.003\n";

#[test]
fn a_small_sync_error_limit_from_the_config_stops_the_drives_with_0x002c_and_the_run_in_order() {
    // 0x10F1:02 = 6: the drives give up on the third edge in a row without new outputs (+3
    // each: 9 > 6).
    let c = config(&format!("[bus]\nsync_error_limit = 6\n{OUTAGE}"));
    assert_eq!(c.engine_config().unwrap().bus.sync_error_limit, 6);
    let done = start(&c).unwrap().join().unwrap();
    let r = &done.report;
    let stop = r.stop.unwrap();
    assert!(
        matches!(stop.reason, StopReason::Safety(Reason::DriveFault { .. })),
        "{}",
        stop.reason
    );
    let drives: Vec<_> = r.al_errors.iter().filter(|e| e.position < 7).collect();
    assert_eq!(drives.len(), 7, "{:?}", r.al_errors);
    for e in drives {
        assert_eq!(
            (e.state, e.code),
            (4, iaac_proto::ethercat::al_status::FATAL_SYNC_ERROR),
            "SAFE-OP with 0x002C: {e:?}"
        );
    }
    // The controlled stop: the drives disabled, the bus brought down to INIT.
    assert_eq!(r.bus_final, BusFinal::Init);
    let emu = done.emulator.as_ref().expect("emulator end state");
    assert!(emu.al.iter().all(|s| *s == AlState::Init), "{:?}", emu.al);
}

#[test]
fn with_the_default_sync_error_limit_the_same_outage_does_not_stop_the_drives() {
    let c = config(OUTAGE);
    assert_eq!(
        c.engine_config().unwrap().bus.sync_error_limit,
        iaac_daemon::config::DEFAULT_SYNC_ERROR_LIMIT
    );
    let done = start(&c).unwrap().join().unwrap();
    let r = &done.report;
    assert_eq!(r.stop.unwrap().reason, StopReason::Completed);
    assert!(r.al_errors.is_empty(), "{:?}", r.al_errors);
    assert!(r.stats.lost_frames > 0, "the outage happened");
}
