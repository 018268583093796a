//! ethercrab 0.7.1's distributed-clock path against the arm over the in-process link, on the
//! virtual clock: the static drift compensation, SYNC0 on every drive (`set_dc_sync`,
//! `configure_dc_sync`), `tx_rx_dc` with the cycle woken at ethercrab's `next_cycle_wait`, the
//! drives reporting DC mode in 0x1C32:01, their system time difference (0x092C) bounded, the
//! enable sequence and a CSP move followed, no SYNC0 passing without new outputs — and when the
//! MainDevice stops, the drives' fatal sync error (AL status 0x002C).

mod common;

use std::time::Duration;

use common::{MAX_SUBDEVICES, PDI_LEN, PDU_STORAGE, now_ns, run};
use ecat_sim::{
    ArmModel, Bus, FtParams, Plane, Scene, SubDevice, VirtualClock, World, arm_devices,
    arm_esc_config, paper_arm,
};
use ethercrab::subdevice_group::{CycleInfo, DcConfiguration};
use ethercrab::{DcSync, MainDevice, MainDeviceConfig, RegisterAddress, Timeouts, TxRxResponse};
use iaac_proto::ethercat::{SM_OUTPUT_PARAMETER, al_status, sm_parameter, sync_type};

const CYCLE: Duration = Duration::from_millis(1);

fn difference_ns(raw: u32) -> i64 {
    let mag = i64::from(raw & 0x7FFF_FFFF);
    if raw & 0x8000_0000 != 0 { -mag } else { mag }
}

#[test]
fn ethercrab_runs_the_arm_dc_synchronous_and_the_drives_follow_a_csp_move() {
    let mut q0 = [0.0; 7];
    for (i, d) in iaac_core::kinematics::PAPER_POSE_DEG.iter().enumerate() {
        q0[i] = d.to_radians();
    }
    let arm = paper_arm(0.05).unwrap();
    let tip = arm.tcp(&q0).translation.vector;
    let scene = Scene::new(
        Box::new(arm),
        Box::new(Plane::level(tip.z - 0.05).unwrap()),
        27_000.0,
    )
    .unwrap();
    let devs: Vec<SubDevice> = arm_devices(q0, FtParams::default())
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(i, d)| SubDevice::new(arm_esc_config(d.sii(), i as u64), Box::new(d)))
        .collect();
    let clock = VirtualClock::new();
    let mut bus = Bus::new(devs, World::new(scene, q0), Box::new(clock.clone()));
    let (mut tx, mut rx, pdu_loop) = PDU_STORAGE.try_split().expect("split once");
    let timeouts = Timeouts {
        eeprom: Duration::from_millis(500),
        pdu: Duration::from_millis(500),
        ..Timeouts::default()
    };
    let config = MainDeviceConfig {
        dc_static_sync_iterations: 1_000,
        ..MainDeviceConfig::default()
    };
    let maindevice = MainDevice::new(pdu_loop, timeouts, config);
    let mut group = run(
        maindevice.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now_ns),
        &mut bus,
        &mut tx,
        &mut rx,
    )
    .expect("init");
    for (i, mut sd) in group.iter_mut(&maindevice).enumerate() {
        assert!(sd.dc_support().any(), "device {i} has DC");
        if i < 7 {
            sd.set_dc_sync(DcSync::Sync0);
        }
    }
    let group = run(
        group.into_pre_op_pdi(&maindevice),
        &mut bus,
        &mut tx,
        &mut rx,
    )
    .unwrap();
    let group = run(
        group.configure_dc_sync(
            &maindevice,
            DcConfiguration {
                start_delay: Duration::from_millis(10),
                sync0_period: CYCLE,
                sync0_shift: CYCLE / 4,
            },
        ),
        &mut bus,
        &mut tx,
        &mut rx,
    )
    .expect("configure DC");
    let group = run(group.into_safe_op(&maindevice), &mut bus, &mut tx, &mut rx).unwrap();
    for sd in group.iter(&maindevice).take(7) {
        let t: u16 = run(
            sd.sdo_read(SM_OUTPUT_PARAMETER, sm_parameter::SYNC_TYPE),
            &mut bus,
            &mut tx,
            &mut rx,
        )
        .unwrap();
        assert_eq!(t, sync_type::DC_SYNC0, "{} in DC mode", sd.name());
        let c: u32 = run(
            sd.sdo_read(SM_OUTPUT_PARAMETER, sm_parameter::CYCLE_TIME),
            &mut bus,
            &mut tx,
            &mut rx,
        )
        .unwrap();
        assert_eq!(c, 1_000_000);
    }
    let group = run(
        group.request_into_op(&maindevice),
        &mut bus,
        &mut tx,
        &mut rx,
    )
    .unwrap();
    let counts_per_rad = f64::from(ecat_sim::COUNTS_PER_REV) / std::f64::consts::TAU;
    let mut hold = [0i32; 7];
    let mut all_op_at = None;
    let mut worst_late = 0u64;
    for cycle in 0..1500u32 {
        for (k, sd) in group.iter(&maindevice).enumerate().take(7) {
            let pos = i32::from_le_bytes(sd.inputs_raw()[2..6].try_into().unwrap());
            let mut o = sd.outputs_raw_mut();
            let word: u16 = match cycle {
                0..=29 => 0x06,
                30..=39 => 0x07,
                _ => 0x0F,
            };
            o[..2].copy_from_slice(&word.to_le_bytes());
            if cycle < 40 {
                hold[k] = pos;
            }
            // Joint 1: 0.05 rad over 0.5 s from cycle 100.
            let ramp = f64::from(cycle.saturating_sub(100).min(500)) / 500.0 * 0.05;
            let target = hold[k]
                + if k == 1 {
                    (ramp * counts_per_rad) as i32
                } else {
                    0
                };
            o[2..6].copy_from_slice(&target.to_le_bytes());
            o[6] = 8;
        }
        let response @ TxRxResponse {
            extra:
                CycleInfo {
                    next_cycle_wait,
                    cycle_start_offset,
                    ..
                },
            ..
        } = run(group.tx_rx_dc(&maindevice), &mut bus, &mut tx, &mut rx).expect("tx_rx_dc");
        if all_op_at.is_none() && response.all_op() {
            all_op_at = Some(cycle);
        }
        if cycle > 100 {
            let off = cycle_start_offset.as_nanos() as i64 - (CYCLE / 4).as_nanos() as i64;
            worst_late = worst_late.max(off.unsigned_abs());
        }
        clock.advance(next_cycle_wait.as_nanos() as u64);
    }
    assert!(all_op_at.is_some_and(|c| c < 30), "OP at {all_op_at:?}");
    assert!(
        worst_late <= 1_000,
        "frames reach the reference a quarter period after SYNC0: off by {worst_late} ns"
    );
    for (i, sd) in group.iter(&maindevice).enumerate() {
        let raw: u32 = run(
            sd.register_read(RegisterAddress::DcSystemTimeDifference),
            &mut bus,
            &mut tx,
            &mut rx,
        )
        .unwrap();
        assert!(
            difference_ns(raw).abs() < 1_000,
            "device {i}: {} ns",
            difference_ns(raw)
        );
    }
    for sd in group.iter(&maindevice).take(7) {
        let sw = u16::from_le_bytes(sd.inputs_raw()[..2].try_into().unwrap());
        assert_eq!(sw & 0x6F, 0x27, "{}: enabled, {sw:#x}", sd.name());
        let missed: u16 = run(
            sd.sdo_read(SM_OUTPUT_PARAMETER, sm_parameter::SM_EVENT_MISSED),
            &mut bus,
            &mut tx,
            &mut rx,
        )
        .unwrap();
        assert_eq!(missed, 0, "{}: no SYNC0 without new outputs", sd.name());
    }
    let q1 = bus.world().joint(1);
    assert!(
        (q1 - q0[1] - 0.05).abs() < 0.002,
        "joint 1 followed: {}",
        q1 - q0[1]
    );
    // The MainDevice stops: SYNC0 edges pass without new outputs; past the sync error counter
    // limit every drive drops to SAFE-OP with a fatal sync error, the sensor (free run) stays.
    for _ in 0..10 {
        clock.advance(1_000_000);
        bus.tick();
    }
    for (i, d) in bus.devices().iter().enumerate() {
        if i < 7 {
            assert_eq!(d.al_state(), ecat_sim::AlState::SafeOp, "drive {i}");
            assert_eq!(d.esc().al().status_code, al_status::FATAL_SYNC_ERROR);
        } else {
            assert_eq!(d.al_state(), ecat_sim::AlState::Op, "the sensor runs free");
        }
    }
}
