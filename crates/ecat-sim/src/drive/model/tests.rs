//! The drive model alone: the power state machine under every command, CSP motion, limits,
//! quick stop, faults and their reset, the encoder and the clock it runs on.

use iaac_proto::cia402::controlword::command;

use super::*;
use crate::drive::COUNTS_PER_REV;

const MS: u64 = 1_000_000;

fn drive(j: usize) -> Cia402Drive {
    Cia402Drive::new(
        JointParams::of_joint(j).unwrap(),
        DriveSettings::default(),
        0.0,
    )
    .unwrap()
}

fn enable(d: &mut Cia402Drive) {
    d.set_mode(MODE_CSP);
    d.set_controlword(command::SHUTDOWN);
    d.set_controlword(command::SWITCH_ON);
    d.set_controlword(command::ENABLE_OPERATION);
    assert_eq!(d.state(), PowerState::OperationEnabled);
}

/// Runs `ms` cycles of 1 ms, with `target(t_ms)` written at the start of each.
fn run(d: &mut Cia402Drive, t0: &mut u64, ms: u64, target: impl Fn(u64) -> i32) {
    for _ in 0..ms {
        d.set_target(target(*t0 / MS));
        *t0 += MS;
        d.advance(*t0);
    }
}

#[test]
fn a_finer_encoder_moves_the_joint_the_same_angle_in_more_counts() {
    let angle = 0.1; // rad at the output
    let mut moved = Vec::new();
    for counts in [COUNTS_PER_REV, 1 << 24] {
        let params = JointParams {
            counts_per_rev: counts,
            ..JointParams::of_joint(2).unwrap()
        };
        let mut d = Cia402Drive::new(params, DriveSettings::for_encoder(counts), 0.0).unwrap();
        enable(&mut d);
        let goal = (angle * params.counts_per_rad()).round() as i32;
        let mut t = 0;
        // A ramp well inside the speed limit, then a hold.
        run(&mut d, &mut t, 1500, |ms| {
            (goal as f64 * (ms as f64 / 1000.0).min(1.0)) as i32
        });
        assert_eq!(
            d.error_code(),
            0,
            "no following error at {counts} counts/rev"
        );
        let reading = f64::from(d.position_actual()) / params.counts_per_rad();
        assert!((reading - angle).abs() < 1e-4, "{counts}: {reading} rad");
        moved.push(d.joint_position());
    }
    assert!((moved[0] - moved[1]).abs() < 1e-4, "{moved:?}");
    // The windows are the same angles at any resolution (exactly, on powers of two).
    let (a, b) = (
        DriveSettings::default(),
        DriveSettings::for_encoder(1 << 24),
    );
    assert_eq!(b.following_error_window, 32 * a.following_error_window);
    assert_eq!(b.position_window, 32 * a.position_window);
    assert_eq!(b.position_limits, (-(1 << 23), 1 << 23));
    let coarse = JointParams {
        counts_per_rev: 1000,
        ..JointParams::of_joint(0).unwrap()
    };
    let e = Cia402Drive::new(coarse, DriveSettings::for_encoder(1000), 0.0).unwrap_err();
    assert!(e.to_string().contains("counts_per_rev"), "{e}");
}

#[test]
fn statusword_over_the_full_controlword_sequence() {
    let mut d = drive(0);
    let s = |d: &Cia402Drive| d.statusword() & 0x006F;
    assert_eq!(s(&d), 0x0040, "switch on disabled");
    d.set_controlword(command::SHUTDOWN);
    assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
    assert_eq!(s(&d), 0x0021);
    d.set_controlword(command::SWITCH_ON);
    assert_eq!(s(&d), 0x0023);
    d.set_controlword(command::ENABLE_OPERATION);
    assert_eq!(s(&d), 0x0027);
    assert_ne!(d.statusword() & sw::REMOTE, 0);
    d.set_controlword(command::SWITCH_ON); // disable operation (5)
    assert_eq!(d.state(), PowerState::SwitchedOn);
    d.set_controlword(command::SHUTDOWN); // (6)
    assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
    d.set_controlword(command::DISABLE_VOLTAGE); // (7)
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    // Enable operation is ignored in switch on disabled: a shutdown must come first.
    d.set_controlword(command::ENABLE_OPERATION);
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    // From ready to switch on, "enable operation" takes transitions 3 and 4.
    d.set_controlword(command::SHUTDOWN);
    d.set_controlword(command::ENABLE_OPERATION);
    assert_eq!(d.state(), PowerState::OperationEnabled);
    d.set_controlword(command::SHUTDOWN); // (8)
    assert_eq!(d.state(), PowerState::ReadyToSwitchOn);
    d.set_controlword(command::ENABLE_OPERATION);
    d.set_controlword(command::DISABLE_VOLTAGE); // (9)
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    d.set_controlword(command::SHUTDOWN);
    d.set_controlword(command::SWITCH_ON);
    d.set_controlword(command::QUICK_STOP); // (10)
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
}

#[test]
fn quick_stop_decelerates_then_follows_the_option_code() {
    for (option, end) in [
        (2, PowerState::SwitchOnDisabled),
        (6, PowerState::QuickStopActive),
    ] {
        let mut d = drive(2);
        d.set_settings(DriveSettings {
            quick_stop_option: option,
            ..DriveSettings::default()
        });
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        // Move at a steady speed, then quick stop.
        run(&mut d, &mut t, 200, |ms| (ms * 100) as i32);
        assert!(d.velocity_actual() > 50_000);
        d.set_controlword(command::QUICK_STOP | bit::SWITCH_ON | bit::ENABLE_OPERATION);
        assert_eq!(d.state(), PowerState::QuickStopActive);
        assert_eq!(
            d.statusword() & 0x006F,
            0x0007,
            "quick stop active: bit 5 clear"
        );
        let p0 = d.position_actual();
        run(&mut d, &mut t, 100, |_| 0);
        assert_eq!(d.state(), end, "option {option}");
        assert!(d.velocity_actual().abs() < 200);
        // It stopped by ramping, not by jumping back to the (ignored) target 0.
        assert!(d.position_actual() > p0);
        if option == 6 {
            d.set_controlword(command::ENABLE_OPERATION); // (16)
            assert_eq!(d.state(), PowerState::OperationEnabled);
        }
    }
}

#[test]
fn fault_reaction_then_fault_then_reset_on_the_rising_edge_only() {
    let mut d = drive(1);
    let mut t = 0;
    d.advance(t);
    enable(&mut d);
    d.inject_fault(0x2310);
    assert_eq!(d.state(), PowerState::FaultReactionActive);
    assert_eq!(d.statusword() & 0x004F, 0x000F);
    run(&mut d, &mut t, 5, |_| 0);
    assert_eq!(d.state(), PowerState::Fault);
    assert_eq!(d.statusword() & 0x004F, 0x0008);
    assert_eq!(d.error_code(), 0x2310);
    // Commands are ignored in fault.
    d.set_controlword(command::ENABLE_OPERATION);
    assert_eq!(d.state(), PowerState::Fault);
    // Bit 7 goes 0 → 1 here (0x0F → 0x8F): a rising edge.
    d.set_controlword(bit::FAULT_RESET | command::ENABLE_OPERATION);
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
    assert_eq!(d.error_code(), 0);
    // Fault again while the reset bit stays high: no edge, no reset.
    d.inject_fault(0);
    assert_eq!(
        d.state(),
        PowerState::Fault,
        "not enabled: straight to fault"
    );
    assert_eq!(d.error_code(), ERROR_GENERIC);
    d.set_controlword(command::FAULT_RESET);
    assert_eq!(d.state(), PowerState::Fault);
    d.set_controlword(0);
    d.set_controlword(command::FAULT_RESET);
    assert_eq!(d.state(), PowerState::SwitchOnDisabled);
}

#[test]
fn csp_tracks_a_smooth_trajectory_closely() {
    for j in [0, 5] {
        let mut d = drive(j);
        let mut t = 0;
        d.advance(t);
        enable(&mut d);
        // 0.2 rad amplitude, 0.5 Hz: 0.63 rad/s peak, below either joint's speed limit.
        let amp = 0.2 * f64::from(COUNTS_PER_REV) / TAU;
        let traj = move |ms: u64| (amp * (TAU * 0.5 * ms as f64 * 1e-3).sin()).round() as i32;
        let mut worst = 0i64;
        for _ in 0..3000 {
            run(&mut d, &mut t, 1, traj);
            if t > 100 * MS {
                let want = traj(t / MS - 1);
                worst = worst.max(i64::from(d.position_actual() - want).abs());
            }
        }
        // Measured 44 counts (0.5 mrad) for both joints: velocity feed-forward keeps the lag
        // well inside one interpolation period's motion (330 counts at peak speed).
        assert!(
            worst < 100,
            "joint {j}: worst tracking error {worst} counts"
        );
        assert_eq!(d.state(), PowerState::OperationEnabled);
        assert_ne!(d.statusword() & sw::FOLLOWS_COMMAND, 0);
    }
}

#[test]
fn velocity_and_torque_limits_bound_a_large_step() {
    let mut d = drive(0);
    d.set_settings(DriveSettings {
        following_error_window: u32::MAX,
        ..DriveSettings::default()
    });
    let mut t = 0;
    d.advance(t);
    enable(&mut d);
    let step = (COUNTS_PER_REV / 8) as i32; // 45°
    let mut peak_v = 0i32;
    let mut peak_tq = 0i16;
    for _ in 0..1500 {
        run(&mut d, &mut t, 1, |_| step);
        peak_v = peak_v.max(d.velocity_actual().abs());
        peak_tq = peak_tq.max(d.torque_actual().abs());
    }
    let v_max = 3000.0 / 60.0 / 100.0 * f64::from(COUNTS_PER_REV); // counts/s at the output
    assert!(
        f64::from(peak_v) <= v_max * 1.02,
        "peak {peak_v} vs limit {v_max}"
    );
    assert!(
        f64::from(peak_v) > v_max * 0.9,
        "the move runs at the limit"
    );
    assert!(
        peak_tq <= 3000,
        "torque limited to 300 % of rated: {peak_tq}"
    );
    assert_eq!(peak_tq, 3000, "the step saturates the torque");
    assert!((d.position_actual() - step).abs() < 5);
    assert_ne!(d.statusword() & sw::TARGET_REACHED, 0);
}

#[test]
fn software_limits_clamp_the_target() {
    let mut d = drive(3);
    d.set_settings(DriveSettings {
        position_limits: (-1000, 20_000),
        ..DriveSettings::default()
    });
    let mut t = 0;
    d.advance(t);
    enable(&mut d);
    run(&mut d, &mut t, 300, |ms| (ms as i32 * 200).min(40_000));
    assert!(
        (d.position_actual() - 20_000).abs() < 5,
        "{}",
        d.position_actual()
    );
    assert_ne!(d.statusword() & sw::INTERNAL_LIMIT, 0);
    assert_eq!(
        d.state(),
        PowerState::OperationEnabled,
        "a clamped target is no following error"
    );
}

#[test]
fn following_error_faults_with_0x8611() {
    let mut d = drive(0);
    let mut t = 0;
    d.advance(t);
    enable(&mut d);
    // A jump the speed limit cannot follow: the error exceeds the window past the timeout.
    run(&mut d, &mut t, 50, |_| 200_000);
    assert_eq!(d.error_code(), ERROR_FOLLOWING);
    assert!(matches!(
        d.state(),
        PowerState::Fault | PowerState::FaultReactionActive
    ));
    assert_ne!(d.statusword() & sw::FOLLOWING_ERROR, 0);
    run(&mut d, &mut t, 50, |_| 0);
    assert_eq!(d.state(), PowerState::Fault);
    d.set_controlword(command::FAULT_RESET);
    assert_eq!(d.statusword() & sw::FOLLOWING_ERROR, 0);
}

#[test]
fn encoder_glitch_shows_in_the_reading_and_trips_the_loop() {
    let mut d = drive(4);
    let mut t = 0;
    d.advance(t);
    enable(&mut d);
    run(&mut d, &mut t, 10, |_| 0);
    d.inject_encoder_glitch(50_000, 30 * MS);
    assert!(d.position_actual() >= 49_990);
    run(&mut d, &mut t, 40, |_| 0);
    assert_eq!(
        d.error_code(),
        ERROR_FOLLOWING,
        "the loop chased the false reading"
    );
}

#[test]
fn the_trajectory_does_not_depend_on_how_often_advance_is_called() {
    let mut a = drive(1);
    let mut b = drive(1);
    for d in [&mut a, &mut b] {
        d.advance(0);
        enable(d);
    }
    for ms in 0..200u64 {
        let target = (ms * 150) as i32;
        a.set_target(target);
        b.set_target(target);
        a.advance((ms + 1) * MS);
        // b is polled every 7 µs, as a busy in-process link would.
        let mut t = ms * MS;
        while t < (ms + 1) * MS {
            t = (t + 7_000).min((ms + 1) * MS);
            b.advance(t);
        }
        assert_eq!(
            a.joint_position().to_bits(),
            b.joint_position().to_bits(),
            "ms {ms}"
        );
    }
    // A leap of the clock is bounded, and the drive keeps working after it.
    a.advance(3_600_000_000_000);
    a.advance(3_600_001_000_000);
    assert_eq!(a.state(), PowerState::OperationEnabled);
}

#[test]
fn unsupported_modes_are_not_displayed_and_nothing_moves_outside_csp() {
    let mut d = drive(0);
    assert!(!d.set_mode(1));
    assert_eq!(d.mode_display(), 0);
    let mut t = 0;
    d.advance(t);
    d.set_controlword(command::SHUTDOWN);
    d.set_controlword(command::ENABLE_OPERATION);
    run(&mut d, &mut t, 100, |_| 50_000);
    assert!(d.position_actual().abs() < 3, "mode 0 holds position");
    assert!(
        Cia402Drive::new(
            JointParams {
                gear_ratio: 0.0,
                ..JointParams::of_joint(0).unwrap()
            },
            DriveSettings::default(),
            0.0
        )
        .is_err()
    );
    assert!(JointParams::of_joint(7).is_err());
}
