//! SDO Information (CoE service 8, ETG.1000.6 §5.6.3): the object dictionary described to a
//! MainDevice or configuration tool — the list of objects (Get OD List), each object's code,
//! type, highest subindex and name (Get Object Description), each entry's type, bit length,
//! access rights, PDO mappability, unit and name (Get Entry Description), and the SDO Information
//! error request for what does not exist.
//!
//! A reply longer than the mailbox goes out in fragments: each carries the "incomplete" bit
//! (0x80 of the opcode) and the number of fragments still to come, the first one the start of
//! the payload. The MainDevice reads them one after the other without a new request; each is
//! queued once the mailbox is empty, so other replies (an SDO response, an emergency) are never
//! crowded out; a new request drops what is left of the previous reply. The payload buffer is sized once from the
//! dictionary: serving never allocates.

mod reply;
#[cfg(test)]
mod tests;
pub mod unit;

#[cfg(test)]
use reply::{VALUE_INFO_UNIT, list_type};
pub use reply::{max_subindex, object_data_type};

use crate::coe::od::{AbortCode, ObjectDictionary};
use crate::coe::{CoeHeader, CoeService, abort};
use reply::Writer;

/// SDO Information opcodes (ETG.1000.6 Table 43).
pub mod opcode {
    /// Get OD List request.
    pub const OD_LIST_REQ: u8 = 0x01;
    /// Get OD List response.
    pub const OD_LIST_RES: u8 = 0x02;
    /// Get Object Description request.
    pub const OBJECT_DESC_REQ: u8 = 0x03;
    /// Get Object Description response.
    pub const OBJECT_DESC_RES: u8 = 0x04;
    /// Get Entry Description request.
    pub const ENTRY_DESC_REQ: u8 = 0x05;
    /// Get Entry Description response.
    pub const ENTRY_DESC_RES: u8 = 0x06;
    /// SDO Information error request.
    pub const ERROR_REQ: u8 = 0x07;
    /// The "incomplete" flag: more fragments follow.
    pub const INCOMPLETE: u8 = 0x80;
}

/// Bytes before the payload in every SDO Information message: the CoE header, then the opcode,
/// a reserved byte and the fragments left (u16).
pub const HEADER_LEN: usize = CoeHeader::LEN + 4;

/// A request the server cannot read: the mailbox error detail to answer it with.
pub type MailboxDetail = u16;

/// The SDO Information server of one device.
#[derive(Debug, Clone)]
pub struct InfoServer {
    payload: Box<[u8]>,
    len: usize,
    sent: usize,
    opcode: u8,
    pending: bool,
}

impl InfoServer {
    /// A server for `od`, its buffer large enough for the longest reply `od` can give.
    pub fn new(od: &ObjectDictionary) -> Self {
        let list = 2 + 2 * od.objects().len().max(5);
        let longest_name = od
            .objects()
            .iter()
            .map(|o| o.name.len())
            .chain(od.entries().iter().map(|e| e.name.len()))
            .max()
            .unwrap_or(0);
        // Entry description: index, sub, value info, type, bits, access, unit, name.
        let description = 14 + longest_name;
        InfoServer {
            payload: vec![0; list.max(description).max(4)].into_boxed_slice(),
            len: 0,
            sent: 0,
            opcode: 0,
            pending: false,
        }
    }

    /// Takes a service-8 request (`body`: the CoE header and what follows) and prepares its reply
    /// (or the SDO Information error request). A request too short to read is refused with the
    /// mailbox error detail to send.
    pub fn request(&mut self, od: &ObjectDictionary, body: &[u8]) -> Result<(), MailboxDetail> {
        use crate::coe::mailbox::error_detail::SIZE_TOO_SHORT;
        self.pending = false;
        let op = body.get(CoeHeader::LEN).ok_or(SIZE_TOO_SHORT)? & !opcode::INCOMPLETE;
        let args = body.get(HEADER_LEN..).ok_or(SIZE_TOO_SHORT)?;
        let u16_at = |i: usize| -> Result<u16, MailboxDetail> {
            let b = args.get(i..i + 2).ok_or(SIZE_TOO_SHORT)?;
            Ok(u16::from_le_bytes([b[0], b[1]]))
        };
        let byte_at = |i: usize| args.get(i).copied().ok_or(SIZE_TOO_SHORT);
        let mut w = Writer::new(&mut self.payload);
        let (res, outcome) = match op {
            opcode::OD_LIST_REQ => (opcode::OD_LIST_RES, reply::od_list(od, u16_at(0)?, &mut w)),
            opcode::OBJECT_DESC_REQ => (
                opcode::OBJECT_DESC_RES,
                reply::object_description(od, u16_at(0)?, &mut w),
            ),
            opcode::ENTRY_DESC_REQ => (
                opcode::ENTRY_DESC_RES,
                reply::entry_description(od, u16_at(0)?, byte_at(2)?, byte_at(3)?, &mut w),
            ),
            _ => (opcode::ERROR_REQ, Err(abort::INVALID_COMMAND)),
        };
        self.len = w.len();
        match outcome {
            Ok(()) => self.opcode = res,
            Err(code) => self.fail(code),
        }
        self.sent = 0;
        self.pending = true;
        Ok(())
    }

    fn fail(&mut self, code: AbortCode) {
        self.payload[..4].copy_from_slice(&code.to_le_bytes());
        self.len = 4;
        self.opcode = opcode::ERROR_REQ;
    }

    /// Whether a reply (or the rest of one) waits to be sent.
    pub fn pending(&self) -> bool {
        self.pending
    }

    /// Writes the next fragment of the pending reply into `out` (a mailbox reply body, at least
    /// [`HEADER_LEN`] + 2 bytes) and returns its length; 0 when nothing is pending.
    pub fn next_fragment(&mut self, out: &mut [u8]) -> usize {
        if !self.pending {
            return 0;
        }
        let room = out.len() - HEADER_LEN;
        let chunk = (self.len - self.sent).min(room);
        let after = self.len - self.sent - chunk;
        let left = after.div_ceil(room) as u16;
        let header = CoeHeader {
            number: 0,
            service: CoeService::SdoInformation,
        };
        out[..CoeHeader::LEN].copy_from_slice(&header.to_bytes());
        let flag = if left > 0 { opcode::INCOMPLETE } else { 0 };
        out[2] = self.opcode | flag;
        out[3] = 0;
        out[4..6].copy_from_slice(&left.to_le_bytes());
        out[HEADER_LEN..HEADER_LEN + chunk]
            .copy_from_slice(&self.payload[self.sent..self.sent + chunk]);
        self.sent += chunk;
        self.pending = left > 0;
        HEADER_LEN + chunk
    }

    /// Drops what is left of a reply (the AL state went back to INIT).
    pub fn reset(&mut self) {
        self.pending = false;
    }
}
