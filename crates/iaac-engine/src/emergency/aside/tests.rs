//! Setting emergencies aside in a bring-up frame: the re-read's reply takes the emergency's
//! place, an empty mailbox zeroes the working counter, other datagrams are left alone.

use super::*;

const LEN: usize = 32;

/// An Ethernet frame of one FPRD of `LEN` bytes at station `station`, answered with `data` and
/// working counter `wkc`, optionally followed by a second datagram (a BRD of 2 bytes).
fn frame(station: u16, data: &[u8], wkc: u16, second: bool) -> Vec<u8> {
    let mut f = vec![0u8; ETHERNET_HEADER];
    f[12..14].copy_from_slice(&0x88A4u16.to_be_bytes());
    let more = if second { 0x8000 } else { 0 };
    let body = DATAGRAM_HEADER + LEN + 2 + if second { DATAGRAM_HEADER + 4 } else { 0 };
    f.extend_from_slice(&((body as u16) | (1 << 12)).to_le_bytes());
    f.extend_from_slice(&[FPRD, 7]);
    f.extend_from_slice(&station.to_le_bytes());
    f.extend_from_slice(&0x1080u16.to_le_bytes());
    f.extend_from_slice(&((LEN as u16) | more).to_le_bytes());
    f.extend_from_slice(&[0, 0]);
    let mut d = data.to_vec();
    d.resize(LEN, 0);
    f.extend_from_slice(&d);
    f.extend_from_slice(&wkc.to_le_bytes());
    if second {
        f.extend_from_slice(&[0x07, 8, 0, 0, 0x30, 0x01, 2, 0, 0, 0, 0xAB, 0xCD, 8, 0]);
    }
    f
}

fn emergency(code: u16) -> Vec<u8> {
    let c = code.to_le_bytes();
    vec![
        10, 0, 0, 0, 0, 0x13, 0x00, 0x10, c[0], c[1], 0x01, 1, 2, 3, 4, 5,
    ]
}

fn sdo_reply() -> Vec<u8> {
    vec![
        10, 0, 0, 0, 0, 0x23, 0x00, 0x30, 0x4F, 0x3F, 0x60, 0, 0x11, 0x86, 0, 0,
    ]
}

/// What the device answers to each re-read, in turn: (data, working counter).
fn device(answers: Vec<(Vec<u8>, u16)>) -> impl FnMut(&mut [u8]) -> bool {
    let mut answers = answers.into_iter();
    move |f: &mut [u8]| {
        let Some((data, wkc)) = answers.next() else {
            return false;
        };
        let at = ETHERNET_HEADER + ECAT_HEADER + DATAGRAM_HEADER;
        assert_eq!(
            f[ETHERNET_HEADER + ECAT_HEADER],
            FPRD,
            "a re-read of the same area"
        );
        f[at..at + data.len()].copy_from_slice(&data);
        let n = f.len();
        f[n - 2..].copy_from_slice(&wkc.to_le_bytes());
        true
    }
}

fn data_and_wkc(f: &[u8]) -> (&[u8], u16) {
    let at = ETHERNET_HEADER + ECAT_HEADER + DATAGRAM_HEADER;
    (
        &f[at..at + LEN],
        u16::from_le_bytes([f[at + LEN], f[at + LEN + 1]]),
    )
}

#[test]
fn the_reply_behind_an_emergency_takes_its_place() {
    let mut f = frame(0x1003, &emergency(0x5530), 1, true);
    let mut scratch = [0u8; 1536];
    let mut found = Vec::new();
    let mut dev = device(vec![(sdo_reply(), 1)]);
    set_aside(&mut f, &mut scratch, &mut dev, &mut found);
    assert_eq!(found.len(), 1);
    assert_eq!((found[0].0, found[0].1.code), (0x1003, 0x5530));
    let (data, wkc) = data_and_wkc(&f);
    assert_eq!((&data[..16], wkc), (&sdo_reply()[..], 1));
    assert_eq!(
        &f[f.len() - 4..],
        &[0xAB, 0xCD, 8, 0],
        "the second datagram is untouched"
    );
}

#[test]
fn two_emergencies_then_the_reply_and_an_empty_mailbox_zeroes_the_counter() {
    let mut f = frame(0x1001, &emergency(0x8611), 1, false);
    let mut scratch = [0u8; 1536];
    let mut found = Vec::new();
    let mut dev = device(vec![(emergency(0x0000), 1), (sdo_reply(), 1)]);
    set_aside(&mut f, &mut scratch, &mut dev, &mut found);
    let codes: Vec<u16> = found.iter().map(|(_, e)| e.code).collect();
    assert_eq!(codes, [0x8611, 0x0000]);
    assert_eq!(data_and_wkc(&f).1, 1);
    // Nothing behind the emergency (the reply not there yet): the read does not count.
    let mut f = frame(0x1001, &emergency(0x7500), 1, false);
    let mut dev = device(vec![(vec![0; 16], 0)]);
    set_aside(&mut f, &mut scratch, &mut dev, &mut found);
    assert_eq!(data_and_wkc(&f).1, 0);
    assert_eq!(found.len(), 3);
}

#[test]
fn other_reads_pass_as_they_are() {
    let mut scratch = [0u8; 1536];
    let mut found = Vec::new();
    let mut never = |_: &mut [u8]| -> bool { panic!("no re-read") };
    for mut f in [
        frame(0x1001, &sdo_reply(), 1, true),
        frame(0x1001, &emergency(0x8611), 0, false), // an empty mailbox: nothing was read
    ] {
        let before = f.clone();
        set_aside(&mut f, &mut scratch, &mut never, &mut found);
        assert_eq!(f, before);
    }
    assert!(found.is_empty());
}
