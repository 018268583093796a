//! ethercrab 0.7.1 against the arm's devices (seven CiA 402 drives and the F/T sensor of
//! `ecat_sim::devices`) over the in-process link: discovery (names and identities from the SII),
//! the PDO mapping read by CoE SDO uploads, an SDO read, OP, the CiA 402 enable sequence through
//! the controlword, CSP motion of the elbow into the surface, and the F/T reading of the contact.

mod common;

use common::{MAX_SUBDEVICES, PDI_LEN, PDU_STORAGE, now_ns, run};
use ecat_sim::{
    ArmModel, Bus, DRIVE_NAME, EscConfig, FT_NAME, FtParams, Plane, Scene, SubDevice, VirtualClock,
    World, arm_devices, paper_arm,
};
use ethercrab::{MainDevice, MainDeviceConfig, Timeouts};
use iaac_proto::identity;

#[test]
fn ethercrab_brings_the_arm_to_op_enables_csp_and_reads_the_contact() {
    let mut q0 = [0.0; 7];
    for (i, d) in iaac_core::kinematics::PAPER_POSE_DEG.iter().enumerate() {
        q0[i] = d.to_radians();
    }
    let arm = paper_arm(0.05).unwrap();
    let tip = arm.tcp(&q0).translation.vector;
    let mut jac = ecat_sim::Jacobian::zeros();
    ArmModel::jacobian_mut(&arm, &q0, &mut jac);
    // The elbow move that lowers the tip by 3 mm: 2 mm into the surface.
    let dq3 = -0.003 / jac[(2, 3)];
    let counts_per_rad = f64::from(ecat_sim::COUNTS_PER_REV) / std::f64::consts::TAU;
    let scene = Scene::new(
        Box::new(arm),
        Box::new(Plane::level(tip.z - 0.001).unwrap()),
        27_000.0,
    )
    .unwrap();
    let world = World::new(scene, q0);
    let devs: Vec<SubDevice> = arm_devices(q0, FtParams::default())
        .unwrap()
        .into_iter()
        .map(|d| SubDevice::new(EscConfig::new(d.sii()), Box::new(d)))
        .collect();
    // Lock-step time: the bus moves 1 ms per cycle, whatever the host's speed.
    let clock = VirtualClock::new();
    let mut bus = Bus::new(devs, world, Box::new(clock.clone()));
    let (mut tx, mut rx, pdu_loop) = PDU_STORAGE.try_split().expect("split once");
    // ethercrab's time-outs run on the host clock: generous ones keep a loaded CI host (two
    // cores shared with builds) from timing out an EEPROM read that the emulator answers at once.
    let timeouts = Timeouts {
        eeprom: std::time::Duration::from_millis(500),
        pdu: std::time::Duration::from_millis(500),
        ..Timeouts::default()
    };
    let maindevice = MainDevice::new(pdu_loop, timeouts, MainDeviceConfig::default());
    let group = run(
        maindevice.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now_ns),
        &mut bus,
        &mut tx,
        &mut rx,
    )
    .expect("init");
    assert_eq!(group.len(), 8);
    for (i, sd) in group.iter(&maindevice).enumerate() {
        let id = sd.identity();
        let (name, product) = if i < 7 {
            (DRIVE_NAME, identity::DRIVE_PRODUCT)
        } else {
            (FT_NAME, identity::FT_PRODUCT)
        };
        assert_eq!(sd.name(), name);
        assert_eq!(
            (id.vendor_id, id.product_id, id.revision),
            (identity::VENDOR_ID, product, identity::REVISION)
        );
    }
    let sd0 = group.iter(&maindevice).next().unwrap();
    let v: u32 = run(sd0.sdo_read(0x1018, 1), &mut bus, &mut tx, &mut rx).expect("sdo");
    assert_eq!(v, identity::VENDOR_ID);
    let group = run(group.into_op(&maindevice), &mut bus, &mut tx, &mut rx).expect("into OP");
    // Per LRW: 3 for each drive (outputs and inputs), 1 for the sensor (inputs only).
    let expected_wkc = 7 * 3 + 1;
    let mut fz0 = 0;
    let mut hold = [0i32; 7];
    for cycle in 0..2000u32 {
        for (k, sd) in group.iter(&maindevice).enumerate().take(7) {
            let pos = {
                let i = sd.inputs_raw();
                i32::from_le_bytes(i[2..6].try_into().unwrap())
            };
            let mut o = sd.outputs_raw_mut();
            let word: u16 = match cycle {
                0..=9 => 0x06,
                10..=19 => 0x07,
                _ => 0x0F,
            };
            o[..2].copy_from_slice(&word.to_le_bytes());
            if cycle < 20 {
                hold[k] = pos;
            }
            let ramp =
                (f64::from(cycle.saturating_sub(100).min(500)) / 500.0) * dq3 * counts_per_rad;
            let target = hold[k] + if k == 3 { ramp.round() as i32 } else { 0 };
            o[2..6].copy_from_slice(&target.to_le_bytes());
            o[6] = 8;
        }
        clock.advance(1_000_000);
        let r = run(group.tx_rx(&maindevice), &mut bus, &mut tx, &mut rx).expect("tx_rx");
        assert_eq!(r.working_counter, expected_wkc, "cycle {cycle}");
        if cycle == 50 {
            let ft = group.iter(&maindevice).nth(7).unwrap();
            fz0 = i32::from_le_bytes(ft.inputs_raw()[8..12].try_into().unwrap());
        }
    }
    for sd in group.iter(&maindevice).take(7) {
        let sw = u16::from_le_bytes(sd.inputs_raw()[..2].try_into().unwrap());
        assert_eq!(sw & 0x6F, 0x27, "enabled: {sw:#x}");
    }
    let ft = group.iter(&maindevice).nth(7).unwrap();
    let fz = i32::from_le_bytes(ft.inputs_raw()[8..12].try_into().unwrap());
    assert!(fz0.abs() <= 200, "free space reads noise only");
    assert!(
        fz < -40_000,
        "pressing reads negative along the sensor z: {fz}"
    );
}
