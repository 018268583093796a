use iaac_core::Vector6;
use iaac_core::admittance::{AxisParams, Realization};
use iaac_core::kinematics::{JointLimits, SrsArm, SrsGeometry, paper_pose};
use nalgebra::{Matrix3, Rotation3};

use super::*;
use crate::JOINTS;
use crate::cia402::statusword as sw;
use crate::limiter::ReferenceLimits;
use crate::pdi::{DriveInputs, Scales, SensorInputs};
use crate::ring::Command;
use crate::safety::{BusStatus, Reaction, Reason, SafetyConfig};
use crate::task::Task;

const ENABLED: u16 = sw::READY_TO_SWITCH_ON
    | sw::SWITCHED_ON
    | sw::OPERATION_ENABLED
    | sw::VOLTAGE_ENABLED
    | sw::QUICK_STOP;

pub(super) fn scales() -> Scales {
    Scales {
        counts_per_rad: [f64::from(1u32 << 19) / std::f64::consts::TAU; JOINTS],
        counts_per_newton: 1000.0,
        counts_per_newton_metre: 1000.0,
    }
}

pub(super) fn config() -> CycleConfig {
    let mut axes = [None; 6];
    axes[2] = Some(
        AxisParams::new(1.0, 300.0, 0.0, 5.0)
            .unwrap()
            .with_u_max(20.0)
            .unwrap(),
    );
    let limits = JointLimits::default();
    CycleConfig {
        period_ns: 1_000_000,
        arm: SrsArm::new(SrsGeometry::default(), limits),
        axes,
        realization: Realization::Cascade,
        filter: FilterConfig::None,
        sensor: SensorConfig {
            tare_samples: 10,
            ..SensorConfig::default()
        },
        force_source: ForceSource::EtherCat,
        joint_speed_limit: [1.0; JOINTS],
        reference: ReferenceLimits::default(),
        stop: StopConfig::default(),
        safety: SafetyConfig {
            max_lost_frames: 3,
            max_wkc_errors: 3,
            force_limit: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0],
            sensor_range: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0],
            stuck_samples: None,
            sensor_counter_timeout_cycles: None,
            joint_lower: (*limits.lower()).into(),
            joint_upper: (*limits.upper()).into(),
            watchdog_ns: None,
            source_max_age_ns: None,
        },
        enable_timeout_cycles: 100,
        ik_failures_tolerated: 5,
        autostart: true,
        command_ramp_s: 0.5,
    }
}

pub(super) fn task() -> Task {
    Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap()
}

/// Inputs of an enabled arm at the paper pose reading `counts` on the sensor.
pub(super) fn inputs(counts: [i32; 6]) -> CycleInputs {
    let s = scales();
    let q = paper_pose();
    CycleInputs {
        bus: BusStatus::Ok,
        drives: core::array::from_fn(|j| DriveInputs {
            statusword: ENABLED,
            position: s.joint_counts(j, q[j]),
            ..Default::default()
        }),
        sensor: SensorInputs {
            counts,
            status: 0,
            counter: None,
        },
        external: ExternalInput::default(),
        late_replies: Default::default(),
    }
}

#[test]
fn enabled_drives_go_through_the_tare_to_the_task() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    let bias = [120, -40, 2500, 5, 0, -7];
    let mut n = 0;
    while c.mode() != Mode::Running {
        c.step(n * 1_000_000, n, &inputs(bias));
        n += 1;
        assert!(n < 50, "stuck in {:?}", c.mode());
    }
    // One cycle to see the drives enabled, ten tare samples, one to start.
    assert_eq!(n, 12);
    let want = [0.12, -0.04, 2.5, 0.005, 0.0, -0.007];
    assert!(
        c.bias()
            .iter()
            .zip(want)
            .all(|(b, w)| (b - w).abs() < 1e-12),
        "{:?}",
        c.bias()
    );
    // After the tare the same reading is zero force, in any frame.
    let r = c.step(n * 1_000_000, n, &inputs(bias));
    assert!(
        r.sample.wrench_filtered.iter().all(|v| v.abs() < 1e-12),
        "{:?}",
        r.sample.wrench_filtered
    );
    // The approach moves the reference down at 10 mm/s with the law off (after the few
    // cycles in which the reference limit brings it up to speed at 5 m/s²).
    let mut last = r;
    for k in 1..=10 {
        last = c.step((n + k) * 1_000_000, n + k, &inputs(bias));
    }
    let z0 = last.sample.xr[2];
    for k in 11..=110 {
        last = c.step((n + k) * 1_000_000, n + k, &inputs(bias));
    }
    assert!(
        (z0 - last.sample.xr[2] - 0.001).abs() < 1e-9,
        "{}",
        z0 - last.sample.xr[2]
    );
    assert_eq!(last.sample.ex, [0.0; 6]);
    // Every drive gets enable operation and a target that follows the reference.
    assert!(
        last.outputs
            .controlword
            .iter()
            .all(|w| *w == iaac_proto::cia402::controlword::command::ENABLE_OPERATION)
    );
}

#[test]
fn each_sample_carries_the_task_phase_of_its_cycle() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    let mut n = 0;
    while c.mode() != Mode::Running {
        assert_eq!(c.step(n * 1_000_000, n, &inputs([0; 6])).sample.phase, -1);
        n += 1;
    }
    // The approach, until the sensor reads the contact force (2 N > 1 N; pressing reads
    // negative on this sensor), then the hold from the cycle of contact on — the cycle the
    // per-phase statistics count in the hold too.
    for _ in 0..5 {
        assert_eq!(c.step(n * 1_000_000, n, &inputs([0; 6])).sample.phase, 0);
        n += 1;
    }
    let contact = inputs([0, 0, -2000, 0, 0, 0]);
    let phases: Vec<i64> = (0..5)
        .map(|k| c.step((n + k) * 1_000_000, n + k, &contact).sample.phase)
        .collect();
    assert_eq!(phases, [1; 5]);
}

#[test]
fn the_wrench_is_rotated_into_the_task_frame_with_the_configured_sign() {
    let mut cfg = config();
    cfg.sensor.tare_samples = 0;
    cfg.sensor.sign = -1.0;
    // Sensor x along flange y, sensor y along −flange x.
    cfg.sensor.rotation = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let c = Controller::new(cfg, scales(), task()).unwrap();
    let flange = Rotation3::identity();
    let w = c.to_task(&Vector6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), &flange);
    assert_eq!(w, Vector6::new(2.0, -1.0, -3.0, 0.2, -0.1, -0.3));
}

#[test]
fn a_more_severe_stop_escalates_and_the_first_reason_stays() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    for n in 0..20 {
        c.step(n * 1_000_000, n, &inputs([0; 6]));
    }
    c.command(Command::Stop);
    assert_eq!(c.mode(), Mode::ControlledStop);
    c.begin_stop(
        StopReason::IkFailed { cycles: 9 },
        Reaction::QuickStop,
        false,
    );
    let s = c.stop_record().unwrap();
    assert_eq!(
        (s.reason, s.reaction),
        (StopReason::Commanded, Reaction::QuickStop)
    );
    assert_eq!(c.mode(), Mode::QuickStopping);
    // A milder one does not undo it.
    c.begin_stop(StopReason::Completed, Reaction::ControlledStop, true);
    assert_eq!(c.mode(), Mode::QuickStopping);
    let r = c.step(30_000_000, 30, &inputs([0; 6]));
    assert!(
        r.outputs
            .controlword
            .iter()
            .all(|w| *w == iaac_proto::cia402::controlword::command::QUICK_STOP)
    );
}

#[test]
fn a_lost_frame_keeps_the_last_reading_and_is_counted_by_the_monitor() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    for n in 0..20 {
        c.step(n * 1_000_000, n, &inputs([0, 0, -1000, 0, 0, 0]));
    }
    let mut lost = inputs([0, 0, -9_000_000, 0, 0, 0]);
    lost.bus = BusStatus::FrameLost;
    for n in 20..23 {
        let r = c.step(n * 1_000_000, n, &lost);
        assert_eq!(
            r.sample.wrench_raw[2], -1.0,
            "stale data of a lost frame is not used"
        );
    }
    assert!(c.stop_record().is_none(), "three lost frames are tolerated");
    c.step(23_000_000, 23, &lost);
    assert!(matches!(
        c.stop_record().unwrap().reason,
        StopReason::Safety(Reason::FramesLost { .. })
    ));
}

#[test]
fn pause_freezes_the_task_and_start_resumes_it() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    let mut n = 0;
    while c.mode() != Mode::Running || n < 40 {
        c.step(n * 1_000_000, n, &inputs([0; 6]));
        n += 1;
    }
    c.command(Command::Pause);
    let z = c.step(n * 1_000_000, n, &inputs([0; 6])).sample.xd[2];
    for k in 1..=50 {
        let r = c.step((n + k) * 1_000_000, n + k, &inputs([0; 6]));
        assert_eq!(r.sample.xd[2], z, "paused");
    }
    c.command(Command::Start);
    let r = c.step((n + 51) * 1_000_000, n + 51, &inputs([0; 6]));
    assert!(
        (z - r.sample.xd[2] - 1e-5).abs() < 1e-12,
        "resumed at 10 mm/s"
    );
}

#[test]
fn gains_set_by_command_reach_the_law() {
    let mut c = Controller::new(config(), scales(), task()).unwrap();
    let gains = crate::ring::AxisGains {
        m: 2.0,
        b: 250.0,
        k: 0.0,
        ki: 3.0,
        u_max: f64::INFINITY,
    };
    let before = c.law().params(2).unwrap();
    c.command(Command::SetGains { axis: 2, gains });
    // Along a transition over command_ramp_s (0.5 s: 500 cycles), never a step.
    assert_eq!(c.law().params(2).unwrap(), before, "not at once");
    let cycles = (c.config.command_ramp_s / c.dt).round() as u64;
    for n in 0..cycles {
        c.step(n * 1_000_000, n, &inputs([0; 6]));
        let p = c.law().params(2).unwrap();
        if n == cycles / 2 - 1 {
            // Halfway in time, halfway on the line (the quintic is symmetric).
            assert!(
                (p.m - 1.5).abs() < 1e-9 && (p.b - 275.0).abs() < 1e-6,
                "{p:?}"
            );
            assert!(
                p.u_max.is_some_and(|u| (u - 40.0).abs() < 1e-6),
                "1/u halfway: {p:?}"
            );
        }
        if n + 1 < cycles {
            assert!(c.state().ramp_remaining_s > 0.0);
        }
    }
    let p = c.law().params(2).unwrap();
    assert_eq!((p.m, p.b, p.k, p.ki, p.u_max), (2.0, 250.0, 0.0, 3.0, None));
    assert_eq!(c.state().ramp_remaining_s, 0.0);
}

#[test]
fn configuration_errors_name_the_parameter() {
    let mut cfg = config();
    cfg.joint_speed_limit[4] = 0.0;
    assert_eq!(
        cfg.validate().unwrap_err().to_string(),
        "parameter `joint_speed_limit` = 0 is out of range; allowed: a value > 0 rad/s"
    );
    let mut cfg = config();
    cfg.stop.retract_speed = -0.01;
    assert!(
        cfg.validate()
            .unwrap_err()
            .to_string()
            .ends_with("allowed: a value > 0 m/s")
    );
    let mut cfg = config();
    cfg.sensor.rotation[(0, 0)] = 2.0;
    assert!(
        cfg.validate()
            .unwrap_err()
            .to_string()
            .contains("sensor.rotation")
    );
    let mut cfg = config();
    cfg.realization = Realization::Direct;
    assert!(cfg.validate().unwrap_err().to_string().contains("u_max"));
    let mut cfg = config();
    cfg.filter = FilterConfig::FirstOrder { cutoff_hz: 600.0 };
    assert!(cfg.validate().is_err(), "cutoff above Nyquist");
    let mut cfg = config();
    cfg.stop.retract_distance = -1.0;
    assert!(
        cfg.validate()
            .unwrap_err()
            .to_string()
            .contains("stop.retract_distance")
    );
}
