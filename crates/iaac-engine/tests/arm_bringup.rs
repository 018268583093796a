//! Bring-up of the emulated arm to OP through ethercrab, in-process, on the virtual clock.

mod common;

use common::{Sim, config, drain};
use ecat_sim::AlState;
use iaac_core::profile::Profile;
use iaac_engine::Error;
use iaac_engine::cia402::Progress;
use iaac_engine::cycle::{ForceSource, StopReason};
use iaac_engine::engine::{BusFinal, ClockMode, Engine};
use iaac_engine::ring::{ForceSample, latest_slot};
use iaac_engine::safety::Reaction;
use iaac_engine::task::{Phase, Task};

fn hold_task() -> Task {
    Task::new(
        vec![Phase::Hold {
            fd: Profile::constant(0.0).unwrap(),
            duration: 10.0,
        }],
        2,
    )
    .unwrap()
}

#[test]
fn the_arm_reaches_op_enables_tares_and_comes_down_to_init() {
    let mut cfg = config(hold_task());
    cfg.cycle.autostart = false; // enable, tare, then wait for Start that never comes
    cfg.max_cycles = Some(600);
    let (transport, end) = Sim::default().transport();
    let engine = Engine::start(cfg, transport).unwrap();
    let (report, mut tele) = engine.join().unwrap();
    let samples = drain(&mut tele);
    let end = end.recv().unwrap();

    // Seven drives with inputs and outputs (3 each) and the sensor with inputs only (1).
    assert_eq!(report.expected_wkc, 7 * 3 + 1);
    assert_eq!(
        report.interpolation,
        (1, -3),
        "1 ms = 1 × 10^-3 s in 0x60C2"
    );
    assert_eq!(report.stats.lost_frames, 0);
    assert_eq!(report.stats.wkc_errors, 0);
    // The cycle bound ends the run as a shutdown: controlled stop, drives disabled, bus in INIT.
    let stop = report.stop.expect("a stop is recorded");
    assert_eq!(stop.reason, StopReason::Duration);
    assert_eq!(stop.reaction, Reaction::ControlledStop);
    assert_eq!(report.disable, Some(Progress::Done));
    assert_eq!(report.bus_final, BusFinal::Init);
    assert!(end.al.iter().all(|s| *s == AlState::Init), "{:?}", end.al);
    // Every drive was in operation enabled at some point, and ends disabled.
    let enabled_at = samples
        .iter()
        .position(|s| s.statuswords[..7].iter().all(|w| w & 0x6F == 0x27))
        .expect("all drives enabled");
    assert!(enabled_at < 100, "enabled after {enabled_at} cycles");
    let last = samples.last().unwrap();
    assert!(
        last.statuswords[..7].iter().all(|w| w & 0x4F == 0x40),
        "{:x?}",
        last.statuswords
    );
    // The arm held still until the stop: commands equal the start pose. (The stop then
    // retracts 10 mm, which moves the joints.)
    let q0 = common::q0();
    let stopped = iaac_engine::safety::FaultFlags::STOPPED.bits();
    let stop_at = samples
        .iter()
        .position(|s| s.faults & stopped != 0)
        .expect("stop flagged");
    assert!(stop_at > enabled_at);
    for s in &samples[enabled_at..stop_at] {
        for (j, (q, q0)) in s.q_cmd.iter().zip(q0).enumerate() {
            assert!((q - q0).abs() < 1e-4, "joint {j} moved: {q}");
        }
    }
    // The tare averaged the free-space reading: no bias configured, noise ±0.2 N → |mean| small.
    // The retract went up: the reference's z rose by the retract distance.
    let dz = last.xr[2] - samples[stop_at].xr[2];
    assert!((dz - 0.01).abs() < 1e-6, "retracted {dz} m");
    assert!(
        report.bias[..3].iter().all(|b| b.abs() < 0.05),
        "{:?}",
        report.bias
    );
}

#[test]
fn a_bus_without_the_sensor_is_refused_by_count() {
    let (transport, _end) = Sim {
        without_sensor: true,
        ..Sim::default()
    }
    .transport();
    let engine = Engine::start(config(hold_task()), transport).unwrap();
    let err = engine.join().unwrap_err();
    assert_eq!(
        err,
        Error::DeviceCount {
            found: 7,
            expected: 8
        }
    );
}

#[test]
fn a_sensor_where_a_drive_belongs_is_refused_by_identity() {
    let (transport, _end) = Sim {
        sensor_first: true,
        ..Sim::default()
    }
    .transport();
    let engine = Engine::start(config(hold_task()), transport).unwrap();
    match engine.join().unwrap_err() {
        Error::WrongIdentity {
            position,
            product,
            expected_product,
            role,
            ..
        } => {
            assert_eq!((position, product, expected_product), (0, 0x6, 0x402));
            assert_eq!(role, "drive of joint 1");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn configuration_is_refused_before_the_bus_is_touched() {
    let mut cfg = config(hold_task());
    cfg.cycle.period_ns = 333_333; // not expressible in 0x60C2
    let (transport, end) = Sim::default().transport();
    let err = Engine::start(cfg, transport).err().expect("refused");
    assert!(err.to_string().contains("period_ns"), "{err}");
    assert!(end.try_recv().is_err(), "the emulator was never built");
    let mut cfg = config(hold_task());
    cfg.cycle.sensor.sign = 0.5;
    let (transport, _) = Sim::default().transport();
    let err = Engine::start(cfg, transport).err().expect("refused");
    assert!(err.to_string().contains("sensor.sign"), "{err}");
}

#[test]
fn an_external_force_source_needs_its_slot_and_the_real_time_clock() {
    let external = || {
        let mut cfg = config(hold_task());
        cfg.clock = ClockMode::RealTime;
        cfg.cycle.force_source = ForceSource::External;
        cfg.cycle.safety.source_max_age_ns = Some(20_000_000);
        cfg
    };
    let refused = |r: iaac_engine::Result<Engine>, what: &str| {
        let err = r.err().expect("refused").to_string();
        assert!(err.contains("force_source"), "{what}: {err}");
    };
    let (transport, _) = Sim::default().transport();
    refused(Engine::start(external(), transport), "no slot");
    let (transport, _) = Sim::default().transport();
    let (_w, r) = latest_slot::<ForceSample>();
    refused(
        Engine::start_with_source(config(hold_task()), transport, r),
        "a slot for the EtherCAT sensor",
    );
    let mut cfg = external();
    cfg.clock = ClockMode::Virtual;
    let (transport, end) = Sim::default().transport();
    let (_w, r) = latest_slot::<ForceSample>();
    refused(
        Engine::start_with_source(cfg, transport, r),
        "virtual clock",
    );
    assert!(end.try_recv().is_err(), "the emulator was never built");
}

#[test]
fn runs_on_the_monotonic_clock_at_1_khz() {
    let mut cfg = config(hold_task());
    cfg.clock = iaac_engine::engine::ClockMode::RealTime;
    cfg.cycle.autostart = false;
    cfg.cycle.stop.force_ramp_s = 0.05;
    cfg.cycle.stop.retract_distance = 0.001;
    cfg.cycle.sensor.tare_samples = 20;
    cfg.max_cycles = Some(300);
    let (transport, _end) = Sim::default().transport();
    let t0 = std::time::Instant::now();
    let (report, mut tele) = Engine::start(cfg, transport).unwrap().join().unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let samples = drain(&mut tele);
    let s = report.stats;
    eprintln!("{s:?} wall {wall:.3} s");
    assert_eq!(report.stop.unwrap().reason, StopReason::Duration);
    assert_eq!(report.bus_final, BusFinal::Init);
    // 300 cycles, 50 ms ramp, 50 ms retract and the disable: about 400 cycles.
    assert!(s.cycles >= 400 && s.cycles < 500, "{}", s.cycles);
    // Absolute deadlines on the 1 ms grid: a late wake skips deadlines (counted) and never
    // shifts the grid; each cycle woke at or after its deadline.
    for w in samples.windows(2) {
        assert_eq!(
            w[1].time_ns - w[0].time_ns,
            1_000_000 * (1 + u64::from(w[1].missed))
        );
    }
    assert!(samples.iter().all(|x| x.wake_ns >= x.time_ns));
    let span = (samples.last().unwrap().time_ns - samples[0].time_ns) as f64 * 1e-9;
    assert!(
        wall >= span,
        "real time passed: wall {wall} s, cycles spanned {span} s"
    );
    assert_eq!(
        s.cycles,
        samples.len() as u64,
        "one telemetry sample per cycle"
    );
}

#[test]
fn brings_up_and_holds_at_8_khz() {
    let mut cfg = config(hold_task());
    cfg.cycle.period_ns = 125_000;
    cfg.cycle.autostart = false;
    cfg.cycle.sensor.tare_samples = 400;
    cfg.max_cycles = Some(2000);
    let (transport, _end) = Sim::default().transport();
    let (report, _) = Engine::start(cfg.clone(), transport)
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(
        report.interpolation,
        (125, -6),
        "125 µs = 125 × 10^-6 s in 0x60C2"
    );
    assert_eq!(report.stop.unwrap().reason, StopReason::Duration);
    assert_eq!((report.stats.lost_frames, report.stats.wkc_errors), (0, 0));
    assert_eq!(report.bus_final, BusFinal::Init);
    // Above the engine's 20 kHz is refused.
    cfg.cycle.period_ns = 40_000;
    let (transport, _) = Sim::default().transport();
    let err = Engine::start(cfg, transport).err().unwrap();
    assert!(err.to_string().contains("period_ns"), "{err}");
}

#[test]
fn a_missing_network_interface_is_a_named_bus_error() {
    let transport = iaac_engine::bus::Transport::RawSocket {
        interface: "iaac-none0".into(),
    };
    match Engine::start(config(hold_task()), transport)
        .unwrap()
        .join()
        .unwrap_err()
    {
        Error::Bus { during, detail } => {
            assert_eq!(during, "opening the network interface");
            assert!(detail.starts_with("iaac-none0: "), "{detail}");
        }
        other => panic!("{other}"),
    }
}

/// A line that answers nothing (a cable out): the first lost bring-up frame ends the bring-up
/// at once with a named bus error, not after the step's 10 s budget (ethercrab times no PDU
/// itself; the link reports the loss).
#[test]
fn a_line_that_answers_nothing_fails_at_the_first_lost_frame() {
    struct Silent;
    impl iaac_engine::bus::FrameLink for Silent {
        fn exchange(&mut self, _frame: &mut [u8]) -> bool {
            false
        }
    }
    let transport = iaac_engine::bus::Transport::InProcess(Box::new(|| Box::new(Silent)));
    let cfg = config(hold_task());
    assert_eq!(cfg.bus.step_timeout_ms, 10_000);
    let started = std::time::Instant::now();
    let err = Engine::start(cfg, transport).unwrap().join().unwrap_err();
    assert!(
        started.elapsed() < std::time::Duration::from_secs(5),
        "took {:?}",
        started.elapsed()
    );
    match err {
        Error::Bus { during, detail } => {
            assert_eq!(during, "discovery");
            assert_eq!(detail, "a frame got no reply within the PDU time-out");
        }
        other => panic!("{other}"),
    }
}
