//! The drive behind its ESC: its SII and dictionary as MainDevices read them, PDO mapping in
//! PRE-OP, enabling and moving by PDO, the watchdog and the fault hooks.

use iaac_proto::PowerState;
use iaac_proto::cia402::controlword::command;
use iaac_proto::cia402::error_code;
use iaac_proto::identity::{DRIVE_PRODUCT, REVISION, VENDOR_ID};

use super::*;
use crate::app::{AlState, Application};
use crate::coe::abort;
use crate::coe::mailbox::{MailboxHeader, MailboxType, error_detail};
use crate::coe::od::mapping_entry;
use crate::esc::al::code as al_code;
use crate::esc::sii::{MBX_PROTO_COE, reader};
use crate::testkit::{Client, mbx, outputs, to_op};
use crate::world::World;

fn drive_enabled(d: &Drive) -> bool {
    d.model().state() == PowerState::OperationEnabled
}

#[test]
fn drive_sii_is_identical_for_all_joints_and_parses_back() {
    let w = drive_sii();
    let p = reader::parse(&w);
    assert!(p.checksum_ok);
    assert_eq!(
        (p.vendor, p.product, p.revision, p.serial),
        (VENDOR_ID, DRIVE_PRODUCT, REVISION, 0)
    );
    assert_eq!(p.strings[0], DRIVE_NAME);
    assert_eq!(p.protocols, MBX_PROTO_COE);
    assert_eq!(
        p.sms.iter().map(|s| s.4).collect::<Vec<_>>(),
        vec![1, 2, 3, 4]
    );
    assert_eq!(p.sms[2].1, 7);
    assert_eq!(p.sms[3].1, 15);
    assert_eq!(p.rx[0].2.iter().map(|e| e.2 as u32).sum::<u32>(), 56);
    assert_eq!(p.tx[0].2.iter().map(|e| e.2 as u32).sum::<u32>(), 120);
    // The SII describes the same mapping the OD serves.
    let d = Drive::new(3, 0.0).unwrap();
    assert_eq!(d.process_data_len(), (7, 15));
    for (pdo, assign) in [(&p.rx[0], 0x1600u16), (&p.tx[0], 0x1A00u16)] {
        for (i, e) in pdo.2.iter().enumerate() {
            let raw = d.od().value(d.od().slot(assign, i as u8 + 1).unwrap());
            assert_eq!(raw, mapping_entry(e.0, e.1, e.2));
        }
    }
    // Its PDOs and their entries are named by string index as the dictionary names them.
    let od = d.od();
    let names = |pdo: &reader::PdoBack| {
        let entries = pdo.2.iter();
        let entries = entries.map(|e| od.entry(od.slot(e.0, e.1).unwrap()).name.to_owned());
        (od.object(pdo.0).unwrap().name.to_owned(), entries.collect())
    };
    assert_eq!(p.pdo_names, vec![names(&p.tx[0]), names(&p.rx[0])]);
    assert_eq!(
        p.pdo_names[1].1,
        ["controlword", "target position", "modes of operation"]
    );
    assert_eq!(drive_sii(), w);
}

#[test]
fn masters_read_identity_sm_types_and_mapping_by_expedited_sdo() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    d.request_state(AlState::Init, AlState::PreOp).unwrap();
    let mut c = Client { counter: 0 };
    let u32v = |b: Vec<u8>| u32::from_le_bytes(b.try_into().unwrap());
    assert_eq!(
        u32v(c.read(&mut d, &mut world, 0x1018, 1).unwrap()),
        VENDOR_ID
    );
    assert_eq!(
        u32v(c.read(&mut d, &mut world, 0x1018, 2).unwrap()),
        DRIVE_PRODUCT
    );
    assert_eq!(
        u32v(c.read(&mut d, &mut world, 0x1000, 0).unwrap()),
        0x0002_0192
    );
    assert_eq!(
        c.read(&mut d, &mut world, 0x1008, 0).unwrap(),
        DRIVE_NAME.as_bytes()
    );
    // SOEM: 0x1C00 first, subindex 0 > 2.
    let n = c.read(&mut d, &mut world, 0x1C00, 0).unwrap()[0];
    assert!(n > 2);
    let types: Vec<u8> = (1..=n)
        .map(|s| c.read(&mut d, &mut world, 0x1C00, s).unwrap()[0])
        .collect();
    assert_eq!(types, vec![1, 2, 3, 4]);
    // ethercrab: 0x1C12/0x1C13 then the mapping entries, all expedited.
    let mut bits = 0;
    for assign in [0x1C12u16, 0x1C13] {
        let k = c.read(&mut d, &mut world, assign, 0).unwrap();
        assert_eq!(k.len(), 1);
        for s in 1..=k[0] {
            let pdo = u16::from_le_bytes(
                c.read(&mut d, &mut world, assign, s)
                    .unwrap()
                    .try_into()
                    .unwrap(),
            );
            let m = c.read(&mut d, &mut world, pdo, 0).unwrap()[0];
            for e in 1..=m {
                bits += u32v(c.read(&mut d, &mut world, pdo, e).unwrap()) & 0xFF;
            }
        }
    }
    assert_eq!(bits, 8 * (7 + 15));
    assert_eq!(
        c.read(&mut d, &mut world, 0x6091, 1).unwrap(),
        100u32.to_le_bytes(),
        "gear ratio 100:1"
    );
    assert_eq!(
        c.read(&mut d, &mut world, 0x608F, 1).unwrap(),
        (1u32 << 19).to_le_bytes()
    );
    assert_eq!(
        c.read(&mut d, &mut world, 0x6502, 0).unwrap(),
        0x80u32.to_le_bytes()
    );
    assert_eq!(
        c.read(&mut d, &mut world, 0x60C2, 2).unwrap(),
        [0xFD],
        "1 ms = 1·10^-3 s"
    );
    assert_eq!(c.read(&mut d, &mut world, 0x1234, 0), Err(abort::NO_OBJECT));
    assert_eq!(
        c.read(&mut d, &mut world, 0x6041, 1),
        Err(abort::NO_SUBINDEX)
    );
    assert_eq!(
        c.write(&mut d, &mut world, 0x6041, 0, &[0, 0]),
        Err(abort::READ_ONLY)
    );
    assert_eq!(
        c.write(&mut d, &mut world, 0x6060, 0, &[1]),
        Err(abort::VALUE_RANGE),
        "only CSP"
    );
    let wrist = Drive::new(5, 0.0).unwrap();
    assert_eq!(
        wrist.od().value(wrist.od().slot(0x6091, 1).unwrap()),
        50,
        "wrist 50:1"
    );
}

#[test]
fn non_coe_and_non_sdo_messages_get_mailbox_errors() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    let mut m = mbx(1, &[0, 0x60, 0, 0]); // CoE TxPDO remote request
    d.mailbox_write(&m, &mut world);
    let r = d.next_mailbox_reply().unwrap();
    assert_eq!(MailboxHeader::parse(r).unwrap().kind, MailboxType::Error);
    assert_eq!(
        u16::from_le_bytes([r[8], r[9]]),
        error_detail::SERVICE_NOT_SUPPORTED
    );
    d.mailbox_reply_taken();
    m[5] = 0x24; // FoE, counter 2
    d.mailbox_write(&m, &mut world);
    let r = d.next_mailbox_reply().unwrap();
    assert_eq!(
        u16::from_le_bytes([r[8], r[9]]),
        error_detail::UNSUPPORTED_PROTOCOL
    );
}

#[test]
fn pdo_mapping_can_be_changed_in_preop_and_the_image_follows() {
    let mut world = World::default();
    let mut d = Drive::new(1, 0.0).unwrap();
    d.request_state(AlState::Init, AlState::PreOp).unwrap();
    let mut c = Client { counter: 0 };
    // Map only statusword and position actual.
    c.write(&mut d, &mut world, 0x1A00, 0, &[0]).unwrap();
    c.write(
        &mut d,
        &mut world,
        0x1A00,
        1,
        &(mapping_entry(0x6064, 0, 32) as u32).to_le_bytes(),
    )
    .unwrap();
    c.write(
        &mut d,
        &mut world,
        0x1A00,
        2,
        &(mapping_entry(0x6041, 0, 16) as u32).to_le_bytes(),
    )
    .unwrap();
    assert_eq!(
        c.write(
            &mut d,
            &mut world,
            0x1A00,
            3,
            &(mapping_entry(0x6040, 0, 16) as u32).to_le_bytes()
        ),
        Ok(())
    );
    assert_eq!(
        c.write(&mut d, &mut world, 0x1A00, 0, &[3]),
        Err(abort::CANNOT_MAP),
        "controlword is not a TxPDO object"
    );
    assert_eq!(
        d.process_data_len(),
        (7, 0),
        "nothing mapped while sub 0 is 0"
    );
    c.write(&mut d, &mut world, 0x1A00, 0, &[2]).unwrap();
    // The new length shows before SAFE-OP is asked for (the ESC checks the SMs against it).
    assert_eq!(d.process_data_len(), (7, 6));
    d.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
    assert_eq!(d.process_data_len(), (7, 6));
    let mut img = [0u8; 6];
    d.read_inputs(&mut img, &world);
    assert_eq!(i32::from_le_bytes(img[..4].try_into().unwrap()), 0);
    assert_eq!(u16::from_le_bytes([img[4], img[5]]) & 0x004F, 0x0040);
    // Writes to the mapping are refused outside PRE-OP.
    assert_eq!(
        c.write(&mut d, &mut world, 0x1A00, 0, &[0]),
        Err(abort::DEVICE_STATE)
    );
    assert_eq!(
        d.request_state(AlState::SafeOp, AlState::Bootstrap),
        Err(al_code::BOOTSTRAP_NOT_SUPPORTED)
    );
    assert_eq!(
        d.request_state(AlState::Init, AlState::Op),
        Err(al_code::INVALID_STATE_CHANGE)
    );
}

struct Inputs {
    status: u16,
    position: i32,
    velocity: i32,
    mode: i8,
    error: u16,
}

fn inputs(d: &mut Drive, world: &World) -> Inputs {
    let mut i = [0u8; 15];
    d.read_inputs(&mut i, world);
    Inputs {
        status: u16::from_le_bytes([i[0], i[1]]),
        position: i32::from_le_bytes(i[2..6].try_into().unwrap()),
        velocity: i32::from_le_bytes(i[6..10].try_into().unwrap()),
        mode: i[12] as i8,
        error: u16::from_le_bytes([i[13], i[14]]),
    }
}

#[test]
fn drive_enables_by_pdo_and_moves_in_csp_moving_the_world() {
    let mut world = World::default();
    let mut d = Drive::new(3, 0.1).unwrap();
    to_op(&mut d);
    let mut t = 0u64;
    d.advance(t, &mut world);
    let p0 = inputs(&mut d, &world).position;
    assert_eq!(
        p0,
        (0.1 * f64::from(COUNTS_PER_REV) / std::f64::consts::TAU).round() as i32
    );
    // Outputs in SAFE-OP are not obeyed.
    d.write_outputs(
        &outputs(command::SHUTDOWN, p0, 8),
        AlState::SafeOp,
        &mut world,
    );
    assert_eq!(inputs(&mut d, &world).status & 0x004F, 0x0040);
    for word in [
        command::SHUTDOWN,
        command::SWITCH_ON,
        command::ENABLE_OPERATION,
    ] {
        d.write_outputs(&outputs(word, p0, 8), AlState::Op, &mut world);
        t += 1_000_000;
        d.advance(t, &mut world);
    }
    let i = inputs(&mut d, &world);
    assert_eq!(i.status & 0x006F, 0x0027);
    assert_eq!(i.mode, 8);
    // Ramp 10 000 counts over 500 ms.
    for k in 0..1000 {
        let target = p0 + (k.min(500) * 20);
        d.write_outputs(
            &outputs(command::ENABLE_OPERATION, target, 8),
            AlState::Op,
            &mut world,
        );
        t += 1_000_000;
        d.advance(t, &mut world);
    }
    let i = inputs(&mut d, &world);
    assert!((i.position - (p0 + 10_000)).abs() <= 2, "{}", i.position);
    assert!(i.velocity.abs() < 100);
    assert_eq!(i.error, 0);
    let q = world.joint(3);
    assert!(
        (q - (0.1 + 10_000.0 * std::f64::consts::TAU / f64::from(COUNTS_PER_REV))).abs() < 1e-4
    );
    assert!(drive_enabled(&d));
}

#[test]
fn watchdog_and_fault_hooks_stop_the_drive_with_codes() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    to_op(&mut d);
    d.advance(0, &mut world);
    for word in [command::SHUTDOWN, command::ENABLE_OPERATION] {
        d.write_outputs(&outputs(word, 0, 8), AlState::Op, &mut world);
    }
    assert!(drive_enabled(&d));
    d.watchdog_expired(&mut world);
    d.advance(5_000_000, &mut world);
    let i = inputs(&mut d, &world);
    assert_eq!(i.status & 0x004F, 0x0008, "fault after the watchdog");
    assert_eq!(i.error, error_code::COMMUNICATION);
    // Fault reset through the PDO: rising edge of bit 7.
    d.write_outputs(&outputs(0, 0, 8), AlState::Op, &mut world);
    d.write_outputs(
        &outputs(command::FAULT_RESET, 0, 8),
        AlState::Op,
        &mut world,
    );
    assert_eq!(inputs(&mut d, &world).status & 0x004F, 0x0040);
    d.inject_fault(0x2310);
    let i = inputs(&mut d, &world);
    assert_eq!(i.error, 0x2310);
    assert_ne!(i.status & 0x0008, 0);
    // The reset bit is still high from before: no rising edge, no reset.
    d.write_outputs(
        &outputs(command::FAULT_RESET, 0, 8),
        AlState::Op,
        &mut world,
    );
    assert_eq!(d.model().state(), PowerState::Fault);
    // An encoder glitch shows in position actual.
    d.inject_encoder_glitch(1000, 1_000_000);
    assert_eq!(inputs(&mut d, &world).position, 1000);
    d.advance(7_000_000, &mut world);
    assert_eq!(inputs(&mut d, &world).position, 0);
    // Leaving OP makes the outputs safe.
    d.request_state(AlState::Op, AlState::PreOp).unwrap();
    assert_eq!(d.model().controlword(), 0);
}

/// A drive brought to OP in DC mode (SYNC0 every `cycle` ns, input shift `in_shift` ns).
fn dc_drive(cycle: u32, in_shift: u32) -> (Drive, World) {
    use iaac_proto::ethercat::{SM_INPUT_PARAMETER, sm_parameter};
    let mut world = World::default();
    let mut d = Drive::new(2, 0.0).unwrap();
    d.request_state(AlState::Init, AlState::PreOp).unwrap();
    let mut c = Client { counter: 0 };
    c.write(
        &mut d,
        &mut world,
        SM_INPUT_PARAMETER,
        sm_parameter::SHIFT_TIME,
        &in_shift.to_le_bytes(),
    )
    .unwrap();
    let setup = crate::app::SyncSetup {
        cyclic: true,
        sync0: true,
        sync0_cycle_ns: cycle,
        ..Default::default()
    };
    d.check_sync(&setup).unwrap();
    d.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
    d.request_state(AlState::SafeOp, AlState::Op).unwrap();
    assert!(d.sync().is_dc());
    (d, world)
}

#[test]
fn in_dc_mode_the_target_takes_effect_at_sync0_not_at_the_frame() {
    let (mut d, mut world) = dc_drive(1_000_000, 0);
    let p0 = d.model().position_actual();
    // SYNC0 at every whole millisecond; the frame arrives 400 µs before it.
    let mut t = 0u64;
    for word in [
        command::SHUTDOWN,
        command::SWITCH_ON,
        command::ENABLE_OPERATION,
    ] {
        d.advance(t + 600_000, &mut world);
        d.write_outputs(&outputs(word, p0, 8), AlState::Op, &mut world);
        t += 1_000_000;
        d.advance(t, &mut world);
        d.sync0(t, 1, 1_000_000, &mut world).unwrap();
    }
    assert!(drive_enabled(&d));
    let target = p0 + 5_000;
    d.advance(t + 600_000, &mut world);
    d.write_outputs(
        &outputs(command::ENABLE_OPERATION, target, 8),
        AlState::Op,
        &mut world,
    );
    d.advance(t + 999_999, &mut world);
    assert_eq!(d.model().target(), p0, "not at frame arrival");
    t += 1_000_000;
    d.advance(t, &mut world);
    d.sync0(t, 1, 1_000_000, &mut world).unwrap();
    assert_eq!(d.model().target(), target, "at the SYNC0 edge");
}

#[test]
fn in_dc_mode_inputs_are_the_sample_at_sync0_plus_the_input_shift() {
    let (mut d, mut world) = dc_drive(1_000_000, 250_000);
    let p0 = d.model().position_actual();
    let mut t = 0u64;
    let mut step = |d: &mut Drive, world: &mut World, word: u16, target: i32| {
        d.write_outputs(&outputs(word, target, 8), AlState::Op, world);
        t += 1_000_000;
        d.advance(t, world);
        d.sync0(t, 1, 1_000_000, world).unwrap();
        t
    };
    for word in [
        command::SHUTDOWN,
        command::SWITCH_ON,
        command::ENABLE_OPERATION,
    ] {
        step(&mut d, &mut world, word, p0);
    }
    for k in 1..=50 {
        step(&mut d, &mut world, command::ENABLE_OPERATION, p0 + 200 * k);
    }
    let edge = t;
    d.advance(edge + 250_000, &mut world);
    let at_sample = d.model().position_actual();
    d.advance(edge + 900_000, &mut world);
    assert_ne!(d.model().position_actual(), at_sample, "still moving");
    assert_eq!(
        inputs(&mut d, &world).position,
        at_sample,
        "the latched sample"
    );
}

#[test]
fn sync0_edges_without_new_outputs_are_a_fatal_sync_error_and_stop_the_drive() {
    use iaac_proto::ethercat::{SM_OUTPUT_PARAMETER, al_status, sm_parameter};
    let (mut d, mut world) = dc_drive(1_000_000, 0);
    let p0 = d.model().position_actual();
    let mut t = 0u64;
    for word in [
        command::SHUTDOWN,
        command::SWITCH_ON,
        command::ENABLE_OPERATION,
    ] {
        d.write_outputs(&outputs(word, p0, 8), AlState::Op, &mut world);
        t += 1_000_000;
        d.advance(t, &mut world);
        d.sync0(t, 1, 1_000_000, &mut world).unwrap();
    }
    assert!(drive_enabled(&d));
    let mut result = Ok(());
    let mut edges = 0;
    while result.is_ok() && edges < 10 {
        t += 1_000_000;
        d.advance(t, &mut world);
        result = d.sync0(t, 1, 1_000_000, &mut world);
        edges += 1;
    }
    assert_eq!(result, Err(al_status::FATAL_SYNC_ERROR));
    assert_eq!(edges, 6, "3 × 6 = 18 > 15");
    let mut c = Client { counter: 1 }; // the set-up's client used 1
    let missed = c
        .read(
            &mut d,
            &mut world,
            SM_OUTPUT_PARAMETER,
            sm_parameter::SM_EVENT_MISSED,
        )
        .unwrap();
    assert_eq!(missed, 6u16.to_le_bytes());
    let err = c
        .read(
            &mut d,
            &mut world,
            SM_OUTPUT_PARAMETER,
            sm_parameter::SYNC_ERROR,
        )
        .unwrap();
    assert_eq!(err, [1]);
    assert!(!drive_enabled(&d), "outputs fell to their safe values");
    assert_eq!(d.al_state(), AlState::SafeOp);
}
