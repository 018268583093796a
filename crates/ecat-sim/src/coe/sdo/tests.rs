use super::client::*;
use super::*;
use crate::coe::od::{Access, DataType, Entry, PdoMapping};
use proptest::prelude::*;

fn od() -> ObjectDictionary {
    let mut od = ObjectDictionary::new();
    od.insert(Entry::new(
        0x1000,
        0,
        "device type",
        DataType::U32,
        Access::ReadOnly,
        0x0002_0192,
    ))
    .unwrap();
    od.insert(Entry::string(
        0x1008,
        0,
        "name",
        "IAAC-FT6 force/torque sensor with a long name for segments",
    ))
    .unwrap();
    od.insert(
        Entry::new(
            0x6040,
            0,
            "controlword",
            DataType::U16,
            Access::ReadWrite,
            0,
        )
        .mappable(PdoMapping::Rx),
    )
    .unwrap();
    od.insert(Entry::new(
        0x6060,
        0,
        "mode",
        DataType::I8,
        Access::ReadWrite,
        8,
    ))
    .unwrap();
    od.insert(Entry::new(
        0x2001,
        0,
        "cmd",
        DataType::U8,
        Access::WriteOnly,
        0,
    ))
    .unwrap();
    let mut big = Entry::string(0x2002, 0, "scratch", &"\0".repeat(200));
    big.access = Access::ReadWrite;
    od.insert(big).unwrap();
    od
}

fn run(s: &mut SdoServer, od: &mut ObjectDictionary, req: &[u8], room: usize) -> Vec<u8> {
    let mut reply = vec![0u8; room];
    match s.handle(od, AlState::PreOp, req, &mut reply) {
        Outcome::Reply(n) | Outcome::Written { len: n, .. } => reply[..n].to_vec(),
        Outcome::Silent => Vec::new(),
    }
}

/// A full upload from the client side: initiate, then segments while needed.
fn upload_all(
    s: &mut SdoServer,
    od: &mut ObjectDictionary,
    index: u16,
    sub: u8,
    room: usize,
) -> Result<Vec<u8>, u32> {
    let r = run(s, od, &upload(index, sub), room);
    if let Some(code) = abort_code(&r) {
        return Err(code);
    }
    assert_eq!(
        u16::from_le_bytes([r[0], r[1]]) >> 12,
        3,
        "SDO response service"
    );
    if r[2] & 0x02 != 0 {
        let n = usize::from((r[2] >> 2) & 3);
        return Ok(r[6..10 - n].to_vec());
    }
    let size = u32::from_le_bytes([r[6], r[7], r[8], r[9]]) as usize;
    let mut data = r[10..].to_vec();
    let mut toggle = false;
    while data.len() < size {
        let r = run(s, od, &upload_segment(toggle), room);
        if let Some(code) = abort_code(&r) {
            return Err(code);
        }
        assert_eq!(r[2] & 0x10 != 0, toggle);
        let seg = &r[3..];
        let n = if seg.len() == 7 {
            usize::from((r[2] >> 1) & 7)
        } else {
            0
        };
        data.extend_from_slice(&seg[..seg.len() - n]);
        if r[2] & 1 != 0 {
            break;
        }
        toggle = !toggle;
    }
    Ok(data)
}

#[test]
fn expedited_upload_and_download_round_trip() {
    let (mut s, mut od) = (SdoServer::new(256), od());
    assert_eq!(
        upload_all(&mut s, &mut od, 0x1000, 0, 122),
        Ok(0x0002_0192u32.to_le_bytes().to_vec())
    );
    let r = run(
        &mut s,
        &mut od,
        &download_expedited(0x6040, 0, &[0x0F, 0x00]),
        122,
    );
    assert_eq!(&r[2..6], &[0x60, 0x40, 0x60, 0x00]);
    assert_eq!(
        upload_all(&mut s, &mut od, 0x6040, 0, 122),
        Ok(vec![0x0F, 0x00])
    );
    // Expedited without a size indication takes the object's length.
    let req = vec![0x00, 0x20, 0x22, 0x60, 0x60, 0x00, 0xFF, 0, 0, 0];
    let r = run(&mut s, &mut od, &req, 122);
    assert_eq!(r[2], 0x60);
    assert_eq!(upload_all(&mut s, &mut od, 0x6060, 0, 122), Ok(vec![0xFF]));
}

#[test]
fn normal_upload_when_it_fits_and_segmented_when_it_does_not() {
    let (mut s, mut od) = (SdoServer::new(256), od());
    let name = b"IAAC-FT6 force/torque sensor with a long name for segments".to_vec();
    // 122 bytes of room (128-byte mailbox): a normal upload in one reply.
    let r = run(&mut s, &mut od, &upload(0x1008, 0), 122);
    assert_eq!(r[2], 0x41);
    assert!(!s.busy());
    assert_eq!(
        upload_all(&mut s, &mut od, 0x1008, 0, 122),
        Ok(name.clone())
    );
    // A 32-byte mailbox forces segments: 16 bytes in the first reply, 23 per segment.
    assert_eq!(upload_all(&mut s, &mut od, 0x1008, 0, 26), Ok(name.clone()));
    assert!(!s.busy());
    // And a 7-byte-segment worst case.
    assert_eq!(upload_all(&mut s, &mut od, 0x1008, 0, 10 + 1), Ok(name));
}

#[test]
fn normal_and_segmented_download_round_trip() {
    let (mut s, mut od) = (SdoServer::new(256), od());
    let value: Vec<u8> = (0..150u8).collect();
    // Normal download, all data in the initiate request.
    let r = run(
        &mut s,
        &mut od,
        &download_normal(0x2002, 0, 20, &value[..20]),
        122,
    );
    assert_eq!(r[2], 0x60);
    assert_eq!(
        upload_all(&mut s, &mut od, 0x2002, 0, 122),
        Ok(value[..20].to_vec())
    );
    // Segmented: 10 bytes in the initiate, then 7-byte segments and a short last one.
    let r = run(
        &mut s,
        &mut od,
        &download_normal(0x2002, 0, 150, &value[..10]),
        122,
    );
    assert_eq!(r[2], 0x60);
    assert!(s.busy());
    let mut at = 10;
    let mut toggle = false;
    while at < 150 {
        let n = (150 - at).min(if at < 100 { 7 } else { 30 });
        let last = at + n == 150;
        let r = run(
            &mut s,
            &mut od,
            &download_segment(toggle, last, &value[at..at + n]),
            122,
        );
        assert_eq!(
            r[2],
            0x20 | (u8::from(toggle) << 4),
            "segment response echoes the toggle"
        );
        at += n;
        toggle = !toggle;
    }
    assert!(!s.busy());
    assert_eq!(upload_all(&mut s, &mut od, 0x2002, 0, 122), Ok(value));
}

#[test]
fn aborts_go_out_as_sdo_requests() {
    let (mut s, mut od) = (SdoServer::new(256), od());
    let r = run(&mut s, &mut od, &upload(0x1234, 0), 122);
    assert_eq!(
        CoeHeader::parse(&r).unwrap().service,
        CoeService::SdoRequest
    );
    assert_eq!(&r[2..10], &[0x80, 0x34, 0x12, 0x00, 0x00, 0x00, 0x02, 0x06]);
}

#[test]
fn every_abort_code() {
    let (mut s, mut od) = (SdoServer::new(256), od());
    let code = |s: &mut SdoServer, od: &mut ObjectDictionary, req: Vec<u8>| {
        abort_code(&run(s, od, &req, 122))
    };
    assert_eq!(
        code(&mut s, &mut od, upload(0x1234, 0)),
        Some(abort::NO_OBJECT)
    );
    assert_eq!(
        code(&mut s, &mut od, upload(0x1000, 5)),
        Some(abort::NO_SUBINDEX)
    );
    assert_eq!(
        code(&mut s, &mut od, upload(0x2001, 0)),
        Some(abort::WRITE_ONLY)
    );
    assert_eq!(
        code(
            &mut s,
            &mut od,
            download_expedited(0x1000, 0, &[1, 2, 3, 4])
        ),
        Some(abort::READ_ONLY)
    );
    assert_eq!(
        code(
            &mut s,
            &mut od,
            download_expedited(0x6040, 0, &[1, 2, 3, 4])
        ),
        Some(abort::LENGTH_TOO_HIGH)
    );
    assert_eq!(
        code(&mut s, &mut od, download_expedited(0x6040, 0, &[1])),
        Some(abort::LENGTH_TOO_LOW)
    );
    assert_eq!(
        code(&mut s, &mut od, download_normal(0x2002, 0, 300, &[0; 4])),
        Some(abort::LENGTH_TOO_HIGH)
    );
    // A normal download of a numeric object with the wrong size is refused on completion.
    assert_eq!(
        code(&mut s, &mut od, download_normal(0x6040, 0, 3, &[0; 3])),
        Some(abort::LENGTH_TOO_HIGH)
    );
    // Unknown command specifier (5 = block upload, 6 = block download, 7 reserved).
    assert_eq!(
        code(
            &mut s,
            &mut od,
            vec![0x00, 0x20, 0xE0, 0, 0x10, 0, 0, 0, 0, 0]
        ),
        Some(abort::INVALID_COMMAND)
    );
    assert_eq!(
        code(
            &mut s,
            &mut od,
            vec![0x00, 0x20, 0xC0, 0, 0x10, 0, 0, 0, 0, 0]
        ),
        Some(abort::INVALID_COMMAND)
    );
    // A segment with no transfer in progress.
    assert_eq!(
        code(&mut s, &mut od, upload_segment(false)),
        Some(abort::INVALID_COMMAND)
    );
    assert_eq!(
        code(&mut s, &mut od, download_segment(false, true, &[1])),
        Some(abort::INVALID_COMMAND)
    );
    // Toggle errors on both directions.
    run(
        &mut s,
        &mut od,
        &download_normal(0x2002, 0, 30, &[1; 5]),
        122,
    );
    assert_eq!(
        code(&mut s, &mut od, download_segment(true, false, &[1; 7])),
        Some(abort::TOGGLE_BIT)
    );
    assert!(!s.busy(), "a toggle error ends the transfer");
    run(&mut s, &mut od, &upload(0x1008, 0), 26);
    assert!(s.busy());
    assert_eq!(
        code(&mut s, &mut od, upload_segment(true)),
        Some(abort::TOGGLE_BIT)
    );
    // Complete access is refused explicitly.
    assert_eq!(
        code(
            &mut s,
            &mut od,
            vec![0x00, 0x20, 0x50, 0x00, 0x10, 0, 0, 0, 0, 0]
        ),
        Some(abort::UNSUPPORTED_ACCESS)
    );
    // A client abort silently ends a transfer.
    run(&mut s, &mut od, &upload(0x1008, 0), 26);
    assert!(
        run(
            &mut s,
            &mut od,
            &[0x00, 0x20, 0x80, 0x08, 0x10, 0, 0, 0, 0, 0],
            26
        )
        .is_empty()
    );
    assert!(!s.busy());
    // Segmented downloads whose segments do not add up to the announced size: too little
    // when the last segment comes, too much in a segment.
    run(
        &mut s,
        &mut od,
        &download_normal(0x2002, 0, 30, &[1; 5]),
        122,
    );
    assert_eq!(
        code(&mut s, &mut od, download_segment(false, true, &[1; 7])),
        Some(abort::LENGTH_MISMATCH)
    );
    run(
        &mut s,
        &mut od,
        &download_normal(0x2002, 0, 8, &[1; 5]),
        122,
    );
    assert_eq!(
        code(&mut s, &mut od, download_segment(false, true, &[1; 7])),
        Some(abort::LENGTH_MISMATCH)
    );
    assert!(!s.busy());
}

proptest! {
    /// Whatever bytes arrive, the server replies within the buffer and never panics.
    #[test]
    fn arbitrary_requests_never_panic(req in proptest::collection::vec(any::<u8>(), 0..140), room in 16usize..130) {
        let (mut s, mut od) = (SdoServer::new(256), od());
        let mut reply = vec![0u8; room];
        let mut req = req;
        if req.len() >= 2 { req[1] = (req[1] & 0x0F) | 0x20; }
        match s.handle(&mut od, AlState::PreOp, &req, &mut reply) {
            Outcome::Reply(n) | Outcome::Written { len: n, .. } => prop_assert!(n <= room),
            Outcome::Silent => {}
        }
    }

    /// Any value of the scratch object survives a segmented download and upload.
    #[test]
    fn segmented_round_trip(value in proptest::collection::vec(any::<u8>(), 5..200), room in 17usize..122) {
        let (mut s, mut od) = (SdoServer::new(256), od());
        run(&mut s, &mut od, &download_normal(0x2002, 0, value.len(), &value[..5]), 122);
        let mut at = 5;
        let mut toggle = false;
        while at < value.len() {
            let n = (value.len() - at).min(13);
            let r = run(&mut s, &mut od, &download_segment(toggle, at + n == value.len(), &value[at..at + n]), 122);
            prop_assert_eq!(abort_code(&r), None);
            at += n;
            toggle = !toggle;
        }
        prop_assert_eq!(upload_all(&mut s, &mut od, 0x2002, 0, room), Ok(value));
    }
}
