//! Small reference devices for exercising the ESC without the arm: a digital-IO-like device
//! whose inputs echo its outputs (SII only, no mailbox), and a variant with a mailbox that
//! answers a CoE SDO upload of 0x1000 (and aborts anything else). Also a minimal SII image
//! builder for them. The arm's drives and F/T sensor live in their own modules.

use std::collections::VecDeque;

use crate::app::{AlState, Application};
use crate::world::World;

/// What a reference device's SII describes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IoSpec {
    /// Device name (SII string, ≤ 64 bytes).
    pub name: String,
    /// Vendor ID.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
    /// Output bytes (RxPDO, one u8 entry 0x7000:n per byte).
    pub outputs: usize,
    /// Input bytes (TxPDO, one u8 entry 0x6000:n per byte).
    pub inputs: usize,
    /// Mailbox size in bytes (0: no mailbox). With a mailbox, CoE is advertised.
    pub mailbox: u16,
}

impl IoSpec {
    /// A device with `outputs` and `inputs` bytes and no mailbox.
    pub fn new(name: &str, outputs: usize, inputs: usize) -> Self {
        Self {
            name: name.to_owned(),
            vendor_id: 0x0000_0AAC,
            product_code: 0x0000_1001,
            revision: 1,
            serial: 0,
            outputs,
            inputs,
            mailbox: 0,
        }
    }
}

/// Start of the first mailbox (or of process data without mailbox).
const SM_AREA: u16 = 0x1000;

/// CRC-8 (polynomial 0x07, initial 0xFF) over the first 14 bytes of the SII: word 7's checksum.
pub fn sii_checksum(words: &[u16]) -> u16 {
    let mut crc: u8 = 0xFF;
    for w in &words[..7] {
        for b in w.to_le_bytes() {
            crc ^= b;
            for _ in 0..8 {
                crc = if crc & 0x80 != 0 {
                    (crc << 1) ^ 0x07
                } else {
                    crc << 1
                };
            }
        }
    }
    u16::from(crc)
}

fn push_category(words: &mut Vec<u16>, kind: u16, mut bytes: Vec<u8>) {
    if bytes.len() % 2 == 1 {
        bytes.push(0);
    }
    words.push(kind);
    words.push((bytes.len() / 2) as u16);
    words.extend(bytes.chunks(2).map(|c| u16::from_le_bytes([c[0], c[1]])));
}

fn pdo(index: u16, sm: u8, entry_index: u16, n: usize) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&index.to_le_bytes());
    b.push(n as u8);
    b.push(sm);
    b.push(0); // DC sync
    b.push(0); // name string
    b.extend_from_slice(&0u16.to_le_bytes());
    for k in 0..n {
        b.extend_from_slice(&entry_index.to_le_bytes());
        b.push(k as u8 + 1);
        b.push(0); // name
        b.push(0x05); // data type UNSIGNED8
        b.push(8); // bit length
        b.extend_from_slice(&0u16.to_le_bytes());
    }
    b
}

/// Assemble the SII EEPROM image of a reference device (ETG.2010 layout: identity at words
/// 8–15, standard mailbox at 0x18–0x1C, categories from word 0x40: strings, General, FMMU,
/// SyncM, TxPDO, RxPDO).
pub fn build_sii(spec: &IoSpec) -> Vec<u16> {
    let mut w = vec![0u16; 0x40];
    w[0] = 0x0C80; // PDI control: none (ESC-only), as for a simple device
    for (i, v) in [
        spec.vendor_id,
        spec.product_code,
        spec.revision,
        spec.serial,
    ]
    .iter()
    .enumerate()
    {
        w[8 + 2 * i] = *v as u16;
        w[9 + 2 * i] = (*v >> 16) as u16;
    }
    let (mut sm_next, has_mbx) = (SM_AREA, spec.mailbox > 0);
    if has_mbx {
        w[0x18] = SM_AREA;
        w[0x19] = spec.mailbox;
        w[0x1A] = SM_AREA + spec.mailbox;
        w[0x1B] = spec.mailbox;
        w[0x1C] = 0x0004; // CoE
        sm_next = SM_AREA + 2 * spec.mailbox;
    }
    w[0x3E] = 0x000F; // EEPROM size: (15 + 1) kbit
    w[0x3F] = 0x0001; // version
    w[7] = sii_checksum(&w);
    // Strings: 1 = name.
    let name = spec.name.as_bytes();
    let name = &name[..name.len().min(64)];
    let mut s = vec![1u8, name.len() as u8];
    s.extend_from_slice(name);
    push_category(&mut w, 10, s);
    // General.
    let mut g = vec![0u8; 32];
    g[0] = 1; // group
    g[2] = 1; // order
    g[3] = 1; // name
    g[5] = if has_mbx { 0x01 } else { 0 }; // CoE: SDO only (no complete access)
    push_category(&mut w, 30, g);
    // FMMU usage: outputs, inputs.
    let mut fm = Vec::new();
    if spec.outputs > 0 {
        fm.push(1);
    }
    if spec.inputs > 0 {
        fm.push(2);
    }
    if !fm.is_empty() {
        push_category(&mut w, 40, fm);
    }
    // SyncM: mailbox out/in, then process data out/in (only those that exist).
    let mut sms = Vec::new();
    let mut sm_entry = |start: u16, len: u16, control: u8, kind: u8| {
        sms.extend_from_slice(&start.to_le_bytes());
        sms.extend_from_slice(&len.to_le_bytes());
        sms.extend_from_slice(&[control, 0, 1, kind]);
    };
    let mut sm_index = 0u8;
    if has_mbx {
        sm_entry(SM_AREA, spec.mailbox, 0x26, 1);
        sm_entry(SM_AREA + spec.mailbox, spec.mailbox, 0x22, 2);
        sm_index = 2;
    }
    let (mut out_sm, mut in_sm) = (None, None);
    if spec.outputs > 0 {
        sm_entry(sm_next, spec.outputs as u16, 0x64, 3);
        out_sm = Some(sm_index);
        sm_index += 1;
        sm_next += 0x100;
    }
    if spec.inputs > 0 {
        sm_entry(sm_next, spec.inputs as u16, 0x20, 4);
        in_sm = Some(sm_index);
    }
    push_category(&mut w, 41, sms);
    if let Some(sm) = in_sm {
        push_category(&mut w, 50, pdo(0x1A00, sm, 0x6000, spec.inputs));
    }
    if let Some(sm) = out_sm {
        push_category(&mut w, 51, pdo(0x1600, sm, 0x7000, spec.outputs));
    }
    w.push(0xFFFF);
    w
}

/// A digital-IO-like application: the first bytes of its inputs are its outputs plus one
/// (outputs are applied in OP only, and fall to zero when the SM watchdog expires); further input
/// bytes count the input reads.
#[derive(Debug, Clone)]
pub struct IoDevice {
    outputs: Vec<u8>,
    inputs: usize,
    reads: u32,
    mailbox: VecDeque<Vec<u8>>,
    has_mailbox: bool,
    /// How many times the SM watchdog expired.
    pub watchdog_expiries: u32,
}

impl IoDevice {
    /// The application for `spec`.
    pub fn new(spec: &IoSpec) -> Self {
        Self {
            outputs: vec![0; spec.outputs],
            inputs: spec.inputs,
            reads: 0,
            mailbox: VecDeque::new(),
            has_mailbox: spec.mailbox > 0,
            watchdog_expiries: 0,
        }
    }

    /// The outputs as last applied.
    pub fn outputs(&self) -> &[u8] {
        &self.outputs
    }
}

/// Answer an SDO upload request in a CoE mailbox message: 0x1000:00 → expedited u32
/// 0x0000_1389 (a "digital IO" device type), anything else → abort 0x0602_0000.
fn coe_answer(request: &[u8]) -> Option<Vec<u8>> {
    if request.len() < 16 || request[5] & 0x0F != 3 {
        return None;
    }
    let counter = request[5] & 0x70;
    let service = request[7] >> 4;
    if service != 2 || request[8] & 0xE0 != 0x40 {
        return None;
    }
    let index = u16::from_le_bytes([request[9], request[10]]);
    let sub = request[11];
    let mut r = vec![0u8; 16];
    r[0..2].copy_from_slice(&10u16.to_le_bytes());
    r[5] = 3 | counter;
    // CoE service 3 (SDO response) for the upload reply; an abort travels as service 2 (SDO
    // request), as ETG.1000.6 has it — SOEM parses a service-3 abort as a normal response.
    r[6..8].copy_from_slice(&(3u16 << 12).to_le_bytes());
    r[9..11].copy_from_slice(&index.to_le_bytes());
    r[11] = sub;
    if index == 0x1000 && sub == 0 {
        r[8] = 0x43;
        r[12..16].copy_from_slice(&0x0000_1389u32.to_le_bytes());
    } else {
        r[6..8].copy_from_slice(&(2u16 << 12).to_le_bytes());
        r[8] = 0x80;
        r[12..16].copy_from_slice(&0x0602_0000u32.to_le_bytes());
    }
    Some(r)
}

impl Application for IoDevice {
    fn process_data_len(&self) -> (usize, usize) {
        (self.outputs.len(), self.inputs)
    }

    fn mailbox_write(&mut self, message: &[u8], _world: &mut World) {
        if !self.has_mailbox {
            return;
        }
        if let Some(r) = coe_answer(message) {
            self.mailbox.push_back(r);
        }
    }

    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.mailbox.front().map(Vec::as_slice)
    }

    fn mailbox_reply_taken(&mut self) {
        self.mailbox.pop_front();
    }

    fn request_state(&mut self, _from: AlState, to: AlState) -> Result<(), u16> {
        if to == AlState::Init {
            self.mailbox.clear();
        }
        Ok(())
    }

    fn write_outputs(&mut self, outputs: &[u8], state: AlState, _world: &mut World) {
        if state == AlState::Op {
            let n = self.outputs.len().min(outputs.len());
            self.outputs[..n].copy_from_slice(&outputs[..n]);
        }
    }

    fn read_inputs(&mut self, inputs: &mut [u8], _world: &World) {
        self.reads = self.reads.wrapping_add(1);
        let count = self.reads.to_le_bytes();
        for (k, b) in inputs.iter_mut().enumerate() {
            *b = match self.outputs.get(k) {
                Some(o) => o.wrapping_add(1),
                None => count[(k - self.outputs.len()) % 4],
            };
        }
    }

    fn watchdog_expired(&mut self, _world: &mut World) {
        self.outputs.fill(0);
        self.watchdog_expiries += 1;
    }

    fn advance(&mut self, _now_ns: u64, _world: &mut World) {}

    fn power_on(&mut self) {
        self.outputs.fill(0);
        self.mailbox.clear();
        self.reads = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sii_layout() {
        let spec = IoSpec {
            serial: 0x1234_5678,
            mailbox: 128,
            ..IoSpec::new("IO 2/2", 2, 2)
        };
        let w = build_sii(&spec);
        assert_eq!((w[8], w[9]), (0x0AAC, 0));
        assert_eq!((w[14], w[15]), (0x5678, 0x1234));
        assert_eq!(
            (w[0x18], w[0x19], w[0x1A], w[0x1B], w[0x1C]),
            (0x1000, 128, 0x1080, 128, 4)
        );
        assert_eq!(w[7], sii_checksum(&w));
        assert_eq!(w[0x40], 10);
        assert_eq!(*w.last().unwrap(), 0xFFFF);
        // Strings category: count 1, len 6, "IO 2/2".
        assert_eq!(w[0x42].to_le_bytes(), [1, 6]);
    }

    #[test]
    fn checksum_depends_on_every_config_word() {
        let mut a = vec![0u16; 8];
        let c0 = sii_checksum(&a);
        for k in 0..7 {
            a[k] = 1 << k;
            assert_ne!(c0, sii_checksum(&a), "word {k}");
            a[k] = 0;
        }
    }

    #[test]
    fn coe_upload_answers() {
        let mut req = vec![0u8; 16];
        req[0] = 10;
        req[5] = 0x13;
        req[7] = 0x20;
        req[8] = 0x40;
        req[9] = 0x00;
        req[10] = 0x10;
        let r = coe_answer(&req).unwrap();
        assert_eq!(r[8], 0x43);
        assert_eq!(u32::from_le_bytes(r[12..16].try_into().unwrap()), 0x1389);
        assert_eq!(r[5], 0x13);
        req[9] = 0x01;
        let a = coe_answer(&req).unwrap();
        assert_eq!(a[8], 0x80);
        assert_eq!(a[7] >> 4, 2, "abort as SDO request service");
    }
}
