//! CoE emergencies end to end on the virtual clock: a fault injected into an emulated device
//! reaches the run's report as an emergency event (device, code, register, bytes, bus time),
//! read by the engine's mailbox poll beside the cycle; the stop itself still comes from the
//! statusword or the sensor's status. An emergency queued ahead of an SDO reply in PRE-OP is
//! set aside before ethercrab takes it for the reply.

mod common;

use common::{Scheduled, Sim, config};
use ecat_sim::{AppFault, FtFault};
use iaac_engine::cycle::StopReason;
use iaac_engine::emergency::{Device, POLL_INTERVAL_NS};
use iaac_engine::engine::{BusFinal, Engine, RunReport};
use iaac_engine::safety::Reason;
use iaac_engine::task::Task;
use iaac_proto::emergency::describe;

/// Bus time of the fault: well into the 5 N hold.
const FAULT_AT: u64 = 1_500_000_000;

fn run(device: usize, fault: AppFault) -> RunReport {
    let sim = Sim {
        faults: vec![Scheduled {
            device,
            at_ns: FAULT_AT,
            fault,
        }],
        ..Sim::default()
    };
    let (transport, _end) = sim.transport();
    let task = Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap();
    let engine = Engine::start(config(task), transport).unwrap();
    engine.join().unwrap().0
}

#[test]
fn a_following_error_on_a_drive_is_an_0x8611_emergency_from_that_drive() {
    let report = run(3, AppFault::DriveFault { code: 0x8611 });
    let stop = report.stop.expect("a stop");
    assert!(
        matches!(
            stop.reason,
            StopReason::Safety(Reason::DriveFault { joint: 3, .. })
        ),
        "the statusword stops the arm: {stop}"
    );
    let first = report.emergencies.first().expect("an emergency event");
    assert_eq!((first.position, first.device), (3, Device::Joint(3)));
    assert_eq!(first.device.to_string(), "drive of joint 4");
    assert_eq!(first.emergency.code, 0x8611);
    assert_eq!(first.emergency.register, 0x01, "generic error");
    assert_eq!(first.emergency.data[4], 3, "the drive's joint number");
    assert_eq!(describe(first.emergency.code), "following error");
    // Read within one poll interval (and the visits of the devices before it) of the cycle
    // that saw the fault in the statusword.
    let lag = first.at_ns.abs_diff(stop.at_ns);
    assert!(lag <= POLL_INTERVAL_NS + 10_000_000, "{lag} ns apart");
    // No other device said anything, and the bus went down cleanly.
    assert!(report.emergencies.iter().all(|e| e.position == 3));
    assert_eq!(report.emergency_count as usize, report.emergencies.len());
    assert_eq!(report.bus_final, BusFinal::Init);
}

#[test]
fn the_sensor_overload_is_an_0x5530_emergency_and_a_quiet_run_has_none() {
    let report = run(7, AppFault::Sensor(FtFault::OverRange));
    let e = report.emergencies.first().expect("an emergency event");
    assert_eq!((e.position, e.device), (7, Device::Sensor));
    assert_eq!(e.emergency.code, 0x5530);
    assert_eq!(
        describe(e.emergency.code),
        "device hardware: sensor overload"
    );
    assert!(report.stop.is_some());
    let quiet = run(
        3,
        AppFault::EncoderGlitch {
            offset: 0,
            duration_ns: 0,
        },
    );
    assert!(quiet.emergencies.is_empty(), "{:?}", quiet.emergencies);
}

#[test]
fn an_emergency_ahead_of_an_sdo_reply_in_pre_op_is_set_aside_and_bring_up_goes_on() {
    // The sensor's overload (0x5530 decodes as an SDO download: ethercrab 0.7.1 would assert)
    // and a drive's following error (it would fail the SDO), each queued as the device's first
    // SDO request of bring-up arrives, ahead of the reply.
    let sim = Sim {
        at_first_request: vec![
            (7, AppFault::Sensor(FtFault::OverRange)),
            (2, AppFault::DriveFault { code: 0x8611 }),
        ],
        ..Sim::default()
    };
    let (transport, _end) = sim.transport();
    let mut cfg = config(Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap());
    cfg.max_cycles = Some(100);
    let report = Engine::start(cfg, transport).unwrap().join().unwrap().0;
    let at_bring_up: Vec<(usize, u16, u64)> = report
        .emergencies
        .iter()
        .filter(|e| e.emergency.code != 0)
        .map(|e| (e.position, e.emergency.code, e.at_ns))
        .collect();
    assert_eq!(at_bring_up, [(2, 0x8611, 0), (7, 0x5530, 0)]);
    assert_eq!(report.bus_final, BusFinal::Init);
}
