//! SDO Information per service: the object lists, object and entry descriptions, the error
//! request with its abort codes, and fragmentation of a reply longer than the mailbox, both in
//! the server and through a CoE endpoint's mailbox.

use super::*;
use crate::coe::endpoint::CoeEndpoint;
use crate::coe::mailbox::{MailboxHeader, MailboxType, error_detail};
use crate::coe::objects::{assignment_object, communication_objects, mapping_object};
use crate::coe::od::{Access, DataType, Entry, ObjectDictionary, PdoMapping};
use crate::coe::{CoeHeader, abort};

const RX: [(u16, u8, DataType); 1] = [(0x7000, 0, DataType::U16)];
const TX: [(u16, u8, DataType); 1] = [(0x6000, 1, DataType::I32)];

/// A dictionary with a VAR, an ARRAY, a RECORD, both PDO directions and a unit.
fn dictionary() -> ObjectDictionary {
    let mut od = ObjectDictionary::new();
    communication_objects(&mut od, 0, "test device", 7, &[1, 2, 3, 4]).unwrap();
    mapping_object(&mut od, 0x1600, "RxPDO 1 mapping", &RX).unwrap();
    mapping_object(&mut od, 0x1A00, "TxPDO 1 mapping", &TX).unwrap();
    assignment_object(&mut od, 0x1C12, 0x1600).unwrap();
    assignment_object(&mut od, 0x1C13, 0x1A00).unwrap();
    let ro = Access::ReadOnly;
    od.insert_array(
        0x6000,
        "inputs",
        ro,
        vec![Entry::new(0, 0, "input", DataType::I32, ro, 0).mappable(PdoMapping::Tx); 2],
    )
    .unwrap();
    od.insert(
        Entry::new(0x7000, 0, "output", DataType::U16, Access::ReadWrite, 0)
            .mappable(PdoMapping::Rx)
            .with_unit(unit::MILLISECOND),
    )
    .unwrap();
    od
}

fn request(op: u8, args: &[u8]) -> Vec<u8> {
    let mut b = vec![0x00, 0x80, op, 0, 0, 0];
    b.extend_from_slice(args);
    b
}

/// Serves one request through a large buffer; returns (opcode, fragments left, payload).
fn ask(od: &ObjectDictionary, op: u8, args: &[u8]) -> (u8, u16, Vec<u8>) {
    let mut s = InfoServer::new(od);
    s.request(od, &request(op, args)).unwrap();
    let mut out = [0u8; 512];
    let n = s.next_fragment(&mut out);
    assert!(!s.pending());
    assert_eq!(
        CoeHeader::parse(&out).unwrap().service,
        CoeService::SdoInformation
    );
    let left = u16::from_le_bytes([out[4], out[5]]);
    (out[2], left, out[HEADER_LEN..n].to_vec())
}

fn words(b: &[u8]) -> Vec<u16> {
    b.chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect()
}

fn abort_of(reply: &(u8, u16, Vec<u8>)) -> u32 {
    assert_eq!(reply.0, opcode::ERROR_REQ);
    u32::from_le_bytes(reply.2[..4].try_into().unwrap())
}

#[test]
fn od_list_gives_every_object_and_the_mappable_and_length_lists() {
    let od = dictionary();
    let all: Vec<u16> = od.objects().iter().map(|o| o.index).collect();
    let (op, left, p) = ask(&od, opcode::OD_LIST_REQ, &list_type::ALL.to_le_bytes());
    assert_eq!((op, left), (opcode::OD_LIST_RES, 0));
    assert_eq!(words(&p)[0], list_type::ALL);
    assert_eq!(words(&p)[1..], all[..]);
    let (_, _, rx) = ask(
        &od,
        opcode::OD_LIST_REQ,
        &list_type::RX_MAPPABLE.to_le_bytes(),
    );
    assert_eq!(words(&rx), vec![list_type::RX_MAPPABLE, 0x7000]);
    let (_, _, tx) = ask(
        &od,
        opcode::OD_LIST_REQ,
        &list_type::TX_MAPPABLE.to_le_bytes(),
    );
    assert_eq!(words(&tx), vec![list_type::TX_MAPPABLE, 0x1001, 0x6000]);
    let (_, _, n) = ask(&od, opcode::OD_LIST_REQ, &list_type::LENGTHS.to_le_bytes());
    assert_eq!(words(&n), vec![0, all.len() as u16, 1, 2, 0, 0]);
    let bad = ask(&od, opcode::OD_LIST_REQ, &6u16.to_le_bytes());
    assert_eq!(abort_of(&bad), abort::VALUE_RANGE);
}

#[test]
fn object_description_gives_code_type_max_subindex_and_name() {
    let od = dictionary();
    let describe = |index: u16| {
        let (op, _, p) = ask(&od, opcode::OBJECT_DESC_REQ, &index.to_le_bytes());
        assert_eq!(op, opcode::OBJECT_DESC_RES);
        let name = String::from_utf8(p[6..].to_vec()).unwrap();
        (words(&p[..4]), p[4], p[5], name)
    };
    assert_eq!(
        describe(0x7000),
        (vec![0x7000, 0x0006], 0, 7, "output".into())
    );
    assert_eq!(
        describe(0x6000),
        (vec![0x6000, 0x0004], 2, 8, "inputs".into())
    );
    assert_eq!(
        describe(0x1018),
        (vec![0x1018, 0x0023], 4, 9, "identity".into())
    );
    // A mapping object's highest subindex is its room (8), not the entries mapped now (1).
    assert_eq!(
        describe(0x1600),
        (vec![0x1600, 0x0021], 8, 9, "RxPDO 1 mapping".into())
    );
    let missing = ask(&od, opcode::OBJECT_DESC_REQ, &0x5555u16.to_le_bytes());
    assert_eq!(abort_of(&missing), abort::NO_OBJECT);
}

#[test]
fn entry_description_gives_type_bits_access_mapping_unit_and_name() {
    let od = dictionary();
    let describe = |index: u16, sub: u8, vi: u8| {
        let mut args = index.to_le_bytes().to_vec();
        args.extend_from_slice(&[sub, vi]);
        ask(&od, opcode::ENTRY_DESC_REQ, &args)
    };
    // SOEM asks with value info 0x07 (no unit): data type, bits, access, then the name.
    let (op, _, p) = describe(0x7000, 0, 0x07);
    assert_eq!(op, opcode::ENTRY_DESC_RES);
    assert_eq!((words(&p[..2]), p[2], p[3]), (vec![0x7000], 0, 0));
    assert_eq!(words(&p[4..10]), vec![0x0006, 16, 0x003F | 0x0040]);
    assert_eq!(&p[10..], b"output");
    let (_, _, p) = describe(0x7000, 0, VALUE_INFO_UNIT);
    assert_eq!(p[3], VALUE_INFO_UNIT);
    assert_eq!(
        u32::from_le_bytes(p[10..14].try_into().unwrap()),
        unit::MILLISECOND
    );
    assert_eq!(&p[14..], b"output");
    let (_, _, p) = describe(0x6000, 2, 0);
    assert_eq!(words(&p[4..10]), vec![0x0004, 32, 0x0007 | 0x0080]);
    let (_, _, p) = describe(0x1C12, 1, 0);
    assert_eq!(words(&p[4..10]), vec![0x0006, 16, 0x000F]);
    assert_eq!(&p[10..], b"assigned PDO");
    assert_eq!(abort_of(&describe(0x6000, 3, 0)), abort::NO_SUBINDEX);
    assert_eq!(abort_of(&describe(0x5555, 0, 0)), abort::NO_OBJECT);
}

#[test]
fn unknown_opcodes_are_refused_and_short_requests_are_mailbox_errors() {
    let od = dictionary();
    assert_eq!(abort_of(&ask(&od, 0x09, &[])), abort::INVALID_COMMAND);
    let mut s = InfoServer::new(&od);
    assert_eq!(
        s.request(&od, &[0x00, 0x80, opcode::OD_LIST_REQ]),
        Err(error_detail::SIZE_TOO_SHORT)
    );
    assert_eq!(
        s.request(&od, &request(opcode::ENTRY_DESC_REQ, &[0x00, 0x10, 0])),
        Err(error_detail::SIZE_TOO_SHORT)
    );
    assert!(!s.pending());
}

#[test]
fn a_reply_longer_than_the_mailbox_goes_out_in_counted_fragments() {
    let od = dictionary();
    let mut s = InfoServer::new(&od);
    s.request(
        &od,
        &request(opcode::OD_LIST_REQ, &list_type::ALL.to_le_bytes()),
    )
    .unwrap();
    let mut out = [0u8; HEADER_LEN + 8];
    let (mut payload, mut lefts, mut flags) = (Vec::new(), Vec::new(), Vec::new());
    while s.pending() {
        let n = s.next_fragment(&mut out);
        flags.push(out[2]);
        lefts.push(u16::from_le_bytes([out[4], out[5]]));
        payload.extend_from_slice(&out[HEADER_LEN..n]);
    }
    let all: Vec<u16> = od.objects().iter().map(|o| o.index).collect();
    let want = (2 + 2 * all.len()).div_ceil(8);
    assert_eq!(lefts, (0..want as u16).rev().collect::<Vec<_>>());
    assert!(flags[..want - 1].iter().all(|f| *f == 0x82));
    assert_eq!(flags[want - 1], opcode::OD_LIST_RES);
    assert_eq!(words(&payload)[1..], all[..]);
    // A new request drops the rest of the previous reply.
    s.request(
        &od,
        &request(opcode::OD_LIST_REQ, &list_type::ALL.to_le_bytes()),
    )
    .unwrap();
    s.next_fragment(&mut out);
    s.request(
        &od,
        &request(opcode::OBJECT_DESC_REQ, &0x7000u16.to_le_bytes()),
    )
    .unwrap();
    let n = s.next_fragment(&mut out);
    // The description itself is longer than 8 bytes: the first of its own fragments.
    assert_eq!((out[2], &out[HEADER_LEN + 6..n]), (0x84, &b"ou"[..]));
}

fn message(counter: u8, body: &[u8]) -> Vec<u8> {
    let mut msg = MailboxHeader {
        length: body.len() as u16,
        address: 0,
        channel: 0,
        priority: 0,
        kind: MailboxType::CoE,
        counter,
    }
    .to_bytes()
    .to_vec();
    msg.extend_from_slice(body);
    msg
}

#[test]
fn an_endpoint_streams_fragments_as_the_mailbox_is_read() {
    let od = dictionary();
    let all: Vec<u16> = od.objects().iter().map(|o| o.index).collect();
    // The smallest mailbox (16 bytes): 10 body bytes, 4 of payload per fragment.
    let mut ep = CoeEndpoint::new(od, Some(0x1C12), 0x1C13, 16).unwrap();
    let msg = message(
        1,
        &request(opcode::OD_LIST_REQ, &list_type::ALL.to_le_bytes()),
    );
    assert_eq!(ep.serve(&msg), None);
    let mut payload = Vec::new();
    let mut replies = 0;
    while let Some(r) = ep.mailbox.front() {
        let h = MailboxHeader::parse(r).unwrap();
        assert_eq!(h.kind, MailboxType::CoE);
        payload.extend_from_slice(&r[MailboxHeader::LEN + HEADER_LEN..]);
        replies += 1;
        ep.reply_taken();
    }
    // More fragments than the mailbox queue holds: each is queued as the previous one is read.
    assert_eq!(replies, (2 + 2 * all.len()).div_ceil(4));
    assert!(replies > crate::coe::mailbox::QUEUE_DEPTH);
    assert_eq!(words(&payload)[1..], all[..]);
}

#[test]
fn an_sdo_request_ends_the_rest_of_a_fragmented_reply() {
    let od = dictionary();
    let mut ep = CoeEndpoint::new(od, Some(0x1C12), 0x1C13, 16).unwrap();
    ep.serve(&message(
        1,
        &request(opcode::OD_LIST_REQ, &list_type::ALL.to_le_bytes()),
    ));
    // An expedited upload of 0x1000:00 while fragments wait.
    let upload = [0x00, 0x20, 0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0];
    ep.serve(&message(2, &upload));
    let mut services = Vec::new();
    while let Some(r) = ep.mailbox.front() {
        services.push(CoeHeader::parse(&r[MailboxHeader::LEN..]).unwrap().service);
        ep.reply_taken();
    }
    // The one fragment queued (fragments go one at a time), the SDO response, no more fragments.
    assert_eq!(
        services,
        [CoeService::SdoInformation, CoeService::SdoResponse]
    );
}
