//! The devices' emergencies (crates/ecat-sim/src/coe/emergency.rs) as the MainDevice reads
//! them out of SM1: sent on a fault and on its clearing, behind the reply to a request in
//! progress, the bounded queue, the sensor's overload.

use iaac_proto::cia402::controlword::command;
use iaac_proto::cia402::error_code;
use iaac_proto::emergency::Emergency;

use crate::app::{AlState, AppFault, Application, FtFault};
use crate::coe::mailbox::{MailboxHeader, MailboxType, QUEUE_DEPTH};
use crate::coe::sdo::client;
use crate::drive::Drive;
use crate::ft::{ForceTorqueSensor, FtParams};
use crate::testkit::{mbx, outputs, to_op};
use crate::world::World;

/// Takes every queued mailbox message out, as SM1 reads would.
fn drain(app: &mut dyn Application) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    while let Some(m) = app.next_mailbox_reply() {
        out.push(m.to_vec());
        app.mailbox_reply_taken();
    }
    out
}

/// The emergency in a mailbox message, if it is one.
fn emergency(m: &[u8]) -> Option<Emergency> {
    let h = MailboxHeader::parse(m)?;
    (h.kind == MailboxType::CoE && m[7] >> 4 == 1).then(|| Emergency::parse(&m[8..]).unwrap())
}

#[test]
fn a_fault_and_its_reset_are_each_one_emergency_framed_as_etg_1000_6_has_it() {
    let mut world = World::default();
    let mut d = Drive::new(4, 0.0).unwrap();
    to_op(&mut d);
    d.advance(0, &mut world);
    assert!(drain(&mut d).is_empty(), "a healthy drive sends nothing");
    d.inject_fault(error_code::COMMUNICATION);
    d.advance(1_000_000, &mut world);
    let got = drain(&mut d);
    assert_eq!(got.len(), 1, "one emergency per change, not per frame");
    let m = &got[0];
    // Mailbox header: 10 bytes of CoE, type 3; CoE header: number 0, service 1.
    assert_eq!(&m[..2], &[10, 0]);
    assert_eq!(m[5] & 0x0F, 3);
    assert_eq!(&m[6..8], &[0x00, 0x10]);
    assert_eq!(
        &m[8..11],
        &[0x00, 0x75, 0x11],
        "0x7500, generic + communication"
    );
    assert_eq!(m[15], 4, "the joint number");
    // The fault reset (a rising edge of bit 7) clears it: "error reset", register 0.
    d.write_outputs(&outputs(0, 0, 8), AlState::Op, &mut world);
    d.write_outputs(
        &outputs(command::FAULT_RESET, 0, 8),
        AlState::Op,
        &mut world,
    );
    let got = drain(&mut d);
    assert_eq!(got.len(), 1);
    let e = emergency(&got[0]).unwrap();
    assert_eq!((e.code, e.register), (0x0000, 0x00));
}

#[test]
fn the_emergency_comes_behind_the_reply_to_the_request_in_progress() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    to_op(&mut d);
    d.advance(0, &mut world);
    for word in [command::SHUTDOWN, command::ENABLE_OPERATION] {
        d.write_outputs(&outputs(word, 0, 8), AlState::Op, &mut world);
    }
    // An SDO write of a target far off: the drive faults with a following error while it
    // serves the request; the reply is read first, whole, then the emergency.
    let req = client::download_expedited(0x607A, 0, &1_000_000i32.to_le_bytes());
    d.mailbox_write(&mbx(1, &req), &mut world);
    for t in 1..=200u64 {
        d.advance(t * 1_000_000, &mut world);
    }
    let got = drain(&mut d);
    assert_eq!(got.len(), 2, "the SDO reply and one emergency");
    assert_eq!(got[0][7] >> 4, 3, "the SDO response first");
    assert!(client::abort_code(&got[0][6..]).is_none());
    let e = emergency(&got[1]).unwrap();
    assert_eq!(e.code, error_code::FOLLOWING_ERROR);
    let position = i32::from_le_bytes(e.data[..4].try_into().unwrap());
    assert!(
        position > 100,
        "the position actual value at the fault: {position}"
    );
    assert_eq!(e.data[4], 0, "joint 0");
}

#[test]
fn the_queue_keeps_a_place_for_a_reply_and_drops_the_newest_emergency_beyond() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    to_op(&mut d);
    // Four changes of the fault code (fault, reset, fault, reset) with no one reading.
    let reset = |d: &mut Drive, world: &mut World| {
        d.write_outputs(&outputs(0, 0, 8), AlState::Op, world);
        d.write_outputs(&outputs(command::FAULT_RESET, 0, 8), AlState::Op, world);
    };
    d.inject_fault(0x2310);
    reset(&mut d, &mut world);
    d.inject_fault(0x3210);
    reset(&mut d, &mut world);
    // An SDO request still gets its reply.
    let req = client::upload(0x603F, 0);
    d.mailbox_write(&mbx(1, &req), &mut world);
    let got = drain(&mut d);
    assert_eq!(got.len(), QUEUE_DEPTH);
    let codes: Vec<u16> = got[..QUEUE_DEPTH - 1]
        .iter()
        .map(|m| emergency(m).unwrap().code)
        .collect();
    assert_eq!(codes, [0x2310, 0x0000, 0x3210], "the oldest stay, in order");
    assert!(emergency(&got[QUEUE_DEPTH - 1]).is_none(), "the reply");
    assert_eq!(d.emergencies().dropped, 1);
    assert_eq!(d.emergencies().sent, 3);
}

#[test]
fn in_init_the_mailbox_is_off_and_nothing_is_sent() {
    let mut world = World::default();
    let mut d = Drive::new(0, 0.0).unwrap();
    d.inject_fault(error_code::GENERIC);
    d.advance(0, &mut world);
    assert!(drain(&mut d).is_empty());
    assert_eq!(d.emergencies().reported, error_code::GENERIC);
}

#[test]
fn the_sensor_reports_an_overload_and_its_end() {
    let mut world = World::default();
    let mut s = ForceTorqueSensor::new(FtParams::default()).unwrap();
    to_op(&mut s);
    assert!(s.inject_fault(AppFault::Sensor(FtFault::OverRange)));
    s.advance(5_000_000, &mut world);
    let e = emergency(&drain(&mut s)[0]).unwrap();
    assert_eq!((e.code, e.register), (0x5530, 0x01));
    assert_ne!(
        u16::from_le_bytes([e.data[0], e.data[1]]) & 1,
        0,
        "status OVER_RANGE"
    );
    s.inject_fault(AppFault::Sensor(FtFault::None));
    s.advance(10_000_000, &mut world);
    s.advance(15_000_000, &mut world);
    let got = drain(&mut s);
    assert_eq!(got.len(), 1);
    assert_eq!(emergency(&got[0]).unwrap().code, 0x0000);
}
