//! Safety reactions of the engine under ecat-sim's fault injection (link faults in the bus's
//! fault plan, application faults scheduled in bus time), and the supervisor's commands.

mod common;

use common::{Scheduled, Sim, config, drain};
use ecat_sim::{AppFault, FaultEvent, FaultKind, FaultPlan, FtFault};
use iaac_core::profile::Profile;
use iaac_engine::bus::{FrameLink, Transport};
use iaac_engine::cia402::Progress;
use iaac_engine::cycle::StopReason;
use iaac_engine::engine::{BusFinal, Engine, EngineConfig, RunReport};
use iaac_engine::ring::TelemetrySample;
use iaac_engine::safety::{Reaction, Reason};
use iaac_engine::task::Task;
use iaac_proto::{Command, FaultFlags};

/// Bus time at which faults strike: well after contact (bring-up ≈ 0.1–0.2 s of bus time,
/// approach 0.3 s) and while the 5 N hold is on.
const FAULT_AT: u64 = 1_500_000_000;

/// Approach, ramp to 5 N, hold, a short move.
fn task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap()
}

fn run_with(cfg: EngineConfig, sim: Sim) -> (RunReport, Vec<TelemetrySample>) {
    let (transport, _end) = sim.transport();
    let engine = Engine::start(cfg, transport).unwrap();
    let (report, mut tele) = engine.join().unwrap();
    (report, drain(&mut tele))
}

fn run(sim: Sim) -> (RunReport, Vec<TelemetrySample>) {
    run_with(config(task()), sim)
}

fn link_fault(kind: FaultKind, duration_ns: u64) -> Sim {
    Sim {
        plan: Some(FaultPlan {
            events: vec![FaultEvent {
                at_ns: FAULT_AT,
                duration_ns,
                kind,
            }],
            ..FaultPlan::default()
        }),
        ..Sim::default()
    }
}

fn app_fault(device: usize, fault: AppFault) -> Sim {
    Sim {
        faults: vec![Scheduled {
            device,
            at_ns: FAULT_AT,
            fault,
        }],
        ..Sim::default()
    }
}

/// Index of the first sample with the stop flag.
fn stop_index(samples: &[TelemetrySample]) -> usize {
    samples
        .iter()
        .position(|s| s.faults & FaultFlags::STOPPED.bits() != 0)
        .expect("a stop is flagged")
}

/// The tool moved away from the surface after the stop: the reference rose by the retract
/// distance and the force is gone.
fn assert_retracted(samples: &[TelemetrySample]) {
    let i = stop_index(samples);
    let last = samples.last().unwrap();
    let rise = last.xr[2] - samples[i].xr[2];
    assert!((rise - 0.01).abs() < 1e-4, "retracted {rise} m");
    assert!(
        last.wrench_filtered[2].abs() < 0.3,
        "force left {}",
        last.wrench_filtered[2]
    );
    // The law was frozen: ex did not move after the stop.
    assert_eq!(last.ex, samples[i].ex);
}

#[test]
fn frames_lost_beyond_the_tolerated_count_give_a_controlled_stop() {
    let (report, samples) = run(link_fault(FaultKind::LinkDown, 20_000_000));
    let stop = report.stop.unwrap();
    assert_eq!(
        stop.reason,
        StopReason::Safety(Reason::FramesLost {
            consecutive: 4,
            tolerated: 3,
            late: 0,
            last_late_ns: 0,
        })
    );
    // An in-process link has no lateness: the frames were lost, and the stop says so.
    assert_eq!(
        stop.to_string(),
        "safety: 4 frames lost in a row (tolerated: 3)"
    );
    assert_eq!((report.stats.late_replies, stop.stall_ns), (0, None));
    assert_eq!(stop.reaction, Reaction::ControlledStop);
    assert!(
        report.stats.lost_frames >= 4,
        "{}",
        report.stats.lost_frames
    );
    // The link came back: the stop ramped fd down, lifted off, disabled, and the bus went down.
    assert_eq!(report.disable, Some(Progress::Done));
    assert_eq!(report.bus_final, BusFinal::Init);
    // fd ramped linearly from the value at the stop to 0 in 0.5 s, the force following it; then
    // the drives were disabled.
    let i = stop_index(&samples);
    let ramp_end = samples[i..].iter().position(|s| s.fd[2] == 0.0).unwrap();
    assert!((499..=501).contains(&ramp_end), "{ramp_end}");
    let last = samples.last().unwrap();
    assert_eq!(last.fd[2], 0.0);
    assert!(
        last.wrench_filtered[2].abs() < 0.5,
        "{}",
        last.wrench_filtered[2]
    );
}

#[test]
fn frames_lost_within_the_tolerated_count_are_ridden_through() {
    let (report, _) = run(link_fault(FaultKind::LinkDown, 2_500_000));
    assert_eq!(report.stop.unwrap().reason, StopReason::Completed);
    assert!(
        (2..=3).contains(&report.stats.lost_frames),
        "{}",
        report.stats.lost_frames
    );
}

#[test]
fn working_counter_errors_beyond_the_tolerated_count_give_a_controlled_stop() {
    let (report, _) = run(link_fault(FaultKind::WkcError, 10_000_000));
    let stop = report.stop.unwrap();
    match stop.reason {
        StopReason::Safety(Reason::WorkingCounter {
            consecutive: 4,
            tolerated: 3,
            expected: 22,
            wkc,
        }) => {
            assert_ne!(wkc, 22)
        }
        other => panic!("{other}"),
    }
    assert_eq!(stop.reaction, Reaction::ControlledStop);
    assert!(report.stats.wkc_errors >= 4);
    assert_eq!(report.bus_final, BusFinal::Init);
}

#[test]
fn a_drive_fault_quick_stops_the_others() {
    let (report, samples) = run(app_fault(3, AppFault::DriveFault { code: 0x1000 }));
    let stop = report.stop.unwrap();
    match stop.reason {
        StopReason::Safety(Reason::DriveFault {
            joint: 3,
            statusword,
        }) => assert_ne!(statusword & 0x08, 0),
        other => panic!("{other}"),
    }
    assert_eq!(stop.reaction, Reaction::QuickStop);
    let message = stop.to_string();
    assert!(
        message.starts_with("safety: drive of joint 4 in fault (statusword 0x"),
        "{message}"
    );
    assert_eq!(stop.stall_ns, None, "no stall on a virtual clock");
    // The other six went through quick stop active (0x07 under mask 0x6F) and ended without
    // torque; none is left in operation enabled.
    let i = stop_index(&samples);
    for j in (0..7).filter(|j| *j != 3) {
        assert!(
            samples[i..].iter().any(|s| s.statuswords[j] & 0x6F == 0x07),
            "drive {j} never showed quick stop active"
        );
        let last = samples.last().unwrap().statuswords[j];
        assert_ne!(last & 0x6F, 0x27, "drive {j} still enabled: {last:#06x}");
    }
    assert_eq!(report.disable, Some(Progress::Done));
    assert_eq!(report.bus_final, BusFinal::Init);
}

#[test]
fn a_drive_in_fault_at_start_is_reset_and_the_task_runs() {
    let mut sim = app_fault(3, AppFault::DriveFault { code: 0x1000 });
    sim.faults[0].at_ns = 0; // faulted before the engine enables it
    let (report, samples) = run(sim);
    let stop = report.stop.unwrap();
    assert!(
        matches!(stop.reason, StopReason::Completed),
        "{}",
        stop.reason
    );
    let faulted = samples
        .iter()
        .position(|s| s.statuswords[3] & 0x4F == 0x08)
        .expect("drive 4 is seen in fault");
    assert!(
        samples[faulted..]
            .iter()
            .any(|s| s.statuswords[3] & 0x6F == 0x27),
        "drive 4 reaches operation enabled after its fault reset"
    );
}

#[test]
fn force_over_its_limit_retracts_and_stops() {
    let mut cfg = config(task());
    cfg.cycle.safety.force_limit[2] = 4.0; // the task asks for 5 N
    let (report, samples) = run_with(cfg, Sim::default());
    let stop = report.stop.unwrap();
    match stop.reason {
        StopReason::Safety(Reason::ForceLimit {
            axis: 2,
            value,
            limit,
        }) => {
            assert!(value > 4.0 && limit == 4.0, "{value}")
        }
        other => panic!("{other}"),
    }
    assert_eq!(stop.reaction, Reaction::RetractAndStop);
    assert_retracted(&samples);
    assert_eq!(report.disable, Some(Progress::Done));
}

#[test]
fn a_nan_reading_retracts_and_stops() {
    let (report, samples) = run(app_fault(7, AppFault::Sensor(FtFault::NanLike)));
    let stop = report.stop.unwrap();
    assert!(
        matches!(
            stop.reason,
            StopReason::Safety(Reason::SensorStatus { .. } | Reason::SensorNotFinite { .. })
        ),
        "{}",
        stop.reason
    );
    assert_eq!(stop.reaction, Reaction::RetractAndStop);
    let i = stop_index(&samples);
    assert!(
        samples[i].wrench_raw.iter().any(|v| v.is_nan()),
        "the invalid pattern decodes as NaN"
    );
    // The law never saw the NaN.
    assert!(samples.iter().all(|s| s.ex.iter().all(|v| v.is_finite())));
    assert!(samples.iter().all(|s| s.xr.iter().all(|v| v.is_finite())));
    let last = samples.last().unwrap();
    assert!((last.xr[2] - samples[i].xr[2] - 0.01).abs() < 1e-4);
}

#[test]
fn a_stuck_sensor_retracts_and_stops() {
    let (report, samples) = run(app_fault(
        7,
        AppFault::Sensor(FtFault::Stuck {
            counter_frozen: false,
        }),
    ));
    let stop = report.stop.unwrap();
    assert_eq!(
        stop.reason,
        StopReason::Safety(Reason::SensorStuck { samples: 50 })
    );
    assert_eq!(stop.reaction, Reaction::RetractAndStop);
    // The stuck reading still says "in contact", so the force cannot show the retract; the
    // reference does.
    let i = stop_index(&samples);
    let last = samples.last().unwrap();
    assert!((last.xr[2] - samples[i].xr[2] - 0.01).abs() < 1e-4);
    assert_eq!(last.ex, samples[i].ex);
}

#[test]
fn a_sensor_over_range_retracts_and_stops() {
    let (report, samples) = run(app_fault(7, AppFault::Sensor(FtFault::OverRange)));
    let stop = report.stop.unwrap();
    assert!(
        matches!(
            stop.reason,
            StopReason::Safety(
                Reason::SensorStatus { .. }
                    | Reason::SensorRange { .. }
                    | Reason::ForceLimit { .. }
            )
        ),
        "{}",
        stop.reason
    );
    assert_eq!(stop.reaction, Reaction::RetractAndStop);
    let i = stop_index(&samples);
    assert!((samples.last().unwrap().xr[2] - samples[i].xr[2] - 0.01).abs() < 1e-4);
}

#[test]
fn a_silent_supervisor_gives_a_controlled_stop() {
    let mut cfg = config(task());
    cfg.cycle.safety.watchdog_ns = Some(300_000_000);
    let (report, samples) = run_with(cfg, Sim::default());
    let stop = report.stop.unwrap();
    match stop.reason {
        StopReason::Safety(Reason::Watchdog { age_ns, limit_ns }) => {
            assert_eq!(limit_ns, 300_000_000);
            assert!(
                age_ns > limit_ns && age_ns <= limit_ns + 1_000_000,
                "{age_ns}"
            );
        }
        other => panic!("{other}"),
    }
    assert_eq!(stop.reaction, Reaction::ControlledStop);
    // The watchdog runs from the moment the drives are enabled.
    let enabled = samples
        .iter()
        .position(|s| s.statuswords[..7].iter().all(|w| w & 0x6F == 0x27))
        .unwrap();
    let stopped = stop_index(&samples);
    let waited = samples[stopped].time_ns - samples[enabled].time_ns;
    assert!((300_000_000..=303_000_000).contains(&waited), "{waited}");
    assert_eq!(report.disable, Some(Progress::Done));
}

#[test]
fn a_stop_command_before_enabling_disables_at_once() {
    let (transport, _end) = Sim::default().transport();
    let mut engine = Engine::start(config(task()), transport).unwrap();
    engine.send(Command::Stop).unwrap();
    let (report, _) = engine.join().unwrap();
    assert_eq!(report.stop.unwrap().reason, StopReason::Commanded);
    assert_eq!(report.disable, Some(Progress::Done));
    assert_eq!(report.bus_final, BusFinal::Init);
}

#[test]
fn a_force_set_by_the_supervisor_replaces_the_profile() {
    let hold = Task::new(
        vec![
            iaac_engine::task::Phase::Approach {
                direction: [0.0, 0.0, -1.0],
                speed: 0.01,
                contact_force: 1.0,
                max_distance: 0.05,
            },
            iaac_engine::task::Phase::Hold {
                fd: Profile::constant(5.0).unwrap(),
                duration: 1.5,
            },
        ],
        2,
    )
    .unwrap();
    let (transport, _end) = Sim::default().transport();
    let mut engine = Engine::start(config(hold), transport).unwrap();
    engine
        .send(Command::SetForce {
            fd: [0.0, 0.0, 3.0, 0.0, 0.0, 0.0],
        })
        .unwrap();
    // A malformed command is refused on the sending side and never reaches the cycle.
    assert!(
        engine
            .send(Command::SetForce { fd: [f64::NAN; 6] })
            .is_err()
    );
    let (report, mut tele) = engine.join().unwrap();
    let samples = drain(&mut tele);
    assert_eq!(report.stop.unwrap().reason, StopReason::Completed);
    let i = stop_index(&samples);
    let f: f64 = samples[i - 200..i]
        .iter()
        .map(|s| s.wrench_filtered[2])
        .sum::<f64>()
        / 200.0;
    assert!((f - 3.0).abs() < 0.15, "held {f} N");
    assert!(samples[i - 1].fd[2] == 3.0);
}

#[test]
fn a_joint_past_its_limit_gives_a_controlled_stop() {
    // The approach flexes joint 2 (index 1) beyond the paper pose; put its limit just ahead.
    let mut cfg = config(task());
    let q1 = common::q0()[1];
    cfg.cycle.safety.joint_upper[1] = q1 + 0.001;
    cfg.cycle.safety.joint_lower[1] = q1 - 0.001;
    let (report, _) = run_with(cfg, Sim::default());
    match report.stop.unwrap().reason {
        StopReason::Safety(Reason::JointLimit {
            joint: 1,
            value,
            lower,
            upper,
        }) => {
            assert!(value > upper || value < lower, "{value}")
        }
        other => panic!("{other}"),
    }
    let stop = report.stop.unwrap();
    assert_eq!(stop.reaction, Reaction::ControlledStop);
    // As the configuration writes it: joint 2, degrees (60° ± 0.057°).
    let message = stop.to_string();
    assert!(
        message.starts_with("safety: joint 2 at ")
            && message.ends_with(" deg, outside its limits [59.94, 60.06] deg"),
        "{message}"
    );
    assert_eq!(report.bus_final, BusFinal::Init);
}

/// The emulated link with a host stall: the exchange once bus time reaches `at_ns` takes
/// `stall` of real time, as if the host had not run the cycle thread meanwhile.
struct Stalling {
    inner: Box<dyn FrameLink>,
    now_ns: u64,
    at_ns: u64,
    stall: std::time::Duration,
    stalled: bool,
}

impl FrameLink for Stalling {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        if !self.stalled && self.now_ns >= self.at_ns {
            self.stalled = true;
            std::thread::sleep(self.stall);
        }
        self.inner.exchange(frame)
    }
    fn advance(&mut self, ns: u64) {
        self.now_ns += ns;
        self.inner.advance(ns);
    }
}

#[test]
fn a_fault_after_a_host_stall_says_the_cycle_thread_stalled() {
    // On real time, the cycle thread stands still for 114 ms in one exchange: the clock skips
    // the deadlines it missed and the emulated bus's time moves on with them, so the drives go
    // 115 ms without a frame — past their SM watchdog (100 ms), which faults them.
    let mut cfg = config(task());
    cfg.clock = iaac_engine::engine::ClockMode::RealTime;
    let (transport, _end) = Sim::default().transport();
    let Transport::InProcess(make) = transport else {
        unreachable!()
    };
    let stalling = move || -> Box<dyn FrameLink> {
        Box::new(Stalling {
            inner: make(),
            now_ns: 0,
            at_ns: FAULT_AT,
            stall: std::time::Duration::from_millis(114),
            stalled: false,
        })
    };
    let engine = Engine::start(cfg, Transport::InProcess(Box::new(stalling))).unwrap();
    let (report, _) = engine.join().unwrap();
    let stop = report.stop.unwrap();
    let stall = stop.stall_ns.expect("the stall is recorded with the stop");
    assert!(
        (113_000_000..1_000_000_000).contains(&stall),
        "stall of {stall} ns"
    );
    // Measured: "safety: drive of joint 1 in fault (statusword 0x021f): the cycle thread
    // stalled 114 ms before the drive faulted" (the field's 0x0208 once the fault reaction ends).
    let message = stop.to_string();
    assert!(
        matches!(stop.reason, StopReason::Safety(Reason::DriveFault { .. })),
        "{message}"
    );
    assert!(
        message.ends_with(&format!(
            ": the cycle thread stalled {} ms before the drive faulted",
            (stall as f64 / 1e6).round()
        )),
        "{message}"
    );
    assert_eq!(stop.reaction, Reaction::QuickStop);
    assert!(report.stats.stall_max_ns >= stall, "{:?}", report.stats);
}

#[test]
fn a_dropped_supervisor_handle_shuts_the_engine_down_cleanly() {
    let hold = Task::new(
        vec![iaac_engine::task::Phase::Hold {
            fd: Profile::constant(0.0).unwrap(),
            duration: 1e6,
        }],
        2,
    )
    .unwrap();
    let mut cfg = config(hold);
    cfg.max_cycles = None;
    let (transport, end) = Sim::default().transport();
    let engine = Engine::start(cfg, transport).unwrap();
    drop(engine);
    // The emulator is handed back only after the engine took the bus down.
    let end = end
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("engine ended");
    assert!(
        end.al.iter().all(|s| *s == ecat_sim::AlState::Init),
        "{:?}",
        end.al
    );
}

#[test]
fn sync0_edges_without_new_data_past_the_drives_limit_stop_the_run_with_their_fatal_sync_error() {
    // DC-synchronous, the drives told to give up on the third SYNC0 edge without new outputs
    // (0x10F1:02 = 6: +3 each): the link goes down for 3 ms, within the engine's own tolerance
    // of lost frames, but past the drives'. They drop to SAFE-OP with AL status 0x002C, their
    // outputs safe (an enabled drive faults), and the engine stops on the drive fault; the
    // devices' AL errors are read back after the cycle.
    let mut cfg = config(task());
    cfg.bus.sync_error_limit = 6;
    let (report, samples) = run_with(cfg, link_fault(FaultKind::LinkDown, 3_000_000));
    assert_eq!(report.sync, iaac_engine::bringup::SyncMode::Dc);
    let stop = report.stop.unwrap();
    assert!(
        matches!(stop.reason, StopReason::Safety(Reason::DriveFault { .. })),
        "{}",
        stop.reason
    );
    eprintln!("{stop}; AL errors {:?}", report.al_errors);
    let drives: Vec<_> = report.al_errors.iter().filter(|e| e.position < 7).collect();
    assert_eq!(drives.len(), 7, "{:?}", report.al_errors);
    for e in drives {
        assert_eq!(
            (e.state, e.code),
            (4, iaac_proto::ethercat::al_status::FATAL_SYNC_ERROR),
            "{e:?}"
        );
    }
    assert!(
        report.al_errors.iter().all(|e| e.position < 7),
        "the sensor runs free: {:?}",
        report.al_errors
    );
    assert!(
        samples
            .iter()
            .all(|s| s.dc_offset_ns.abs() < 1_000 || s.time_ns < 100_000_000)
    );
    assert_eq!(report.bus_final, BusFinal::Init);
}
