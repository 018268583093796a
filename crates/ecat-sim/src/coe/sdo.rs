//! The SDO server (ETG.1000.6 §5.6.2): upload and download, expedited, normal and segmented, with
//! the abort codes of CiA 301 / ETG.1000.6 Table 41.
//!
//! The server works on the CoE part of a mailbox message (CoE header + SDO) and writes the CoE
//! part of the reply; [`crate::coe::mailbox`] wraps it. It holds at most one transfer in progress, as
//! an SDO server does, in buffers sized at construction.

use super::{CoeHeader, CoeService, abort};
use crate::app::AlState;
use crate::coe::od::ObjectDictionary;

/// Bytes of CoE header + SDO header (command, index, subindex, 4 data/size bytes).
const SDO_HEADER: usize = CoeHeader::LEN + 8;
/// Bytes before the data of a segment: CoE header + command byte.
const SEGMENT_HEADER: usize = CoeHeader::LEN + 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Transfer {
    Idle,
    /// A segmented download: bytes received so far in `buf[..got]`, `size` expected.
    Download {
        index: u16,
        sub: u8,
        size: usize,
        got: usize,
        toggle: bool,
    },
    /// A segmented upload: `buf[..size]` is the value, `sent` bytes are out.
    Upload {
        index: u16,
        sub: u8,
        size: usize,
        sent: usize,
        toggle: bool,
    },
}

/// What handling one request produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A reply of this many bytes (CoE header included) has been written.
    Reply(usize),
    /// A download of this object has completed (the reply is written, of the given length):
    /// the device should pick up the new value.
    Written {
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// Reply length.
        len: usize,
    },
    /// Nothing to reply (the client aborted its transfer).
    Silent,
}

/// An SDO server for one device.
#[derive(Debug, Clone)]
pub struct SdoServer {
    transfer: Transfer,
    buf: Vec<u8>,
}

impl SdoServer {
    /// A server whose segmented transfers hold up to `max_object` bytes (the largest object the
    /// dictionary has or accepts).
    pub fn new(max_object: usize) -> Self {
        SdoServer {
            transfer: Transfer::Idle,
            buf: vec![0; max_object],
        }
    }

    /// Whether a segmented transfer is in progress (no CoE Emergency may be queued then).
    #[cfg(test)]
    pub fn busy(&self) -> bool {
        self.transfer != Transfer::Idle
    }

    /// Drops any transfer in progress (mailbox reset, AL state back to INIT).
    pub fn reset(&mut self) {
        self.transfer = Transfer::Idle;
    }

    /// Handles the CoE part `req` of a request in AL state `state`, writing the CoE part of the
    /// reply into `reply` (at least 16 bytes; its length bounds how much an upload carries).
    pub fn handle(
        &mut self,
        od: &mut ObjectDictionary,
        state: AlState,
        req: &[u8],
        reply: &mut [u8],
    ) -> Outcome {
        let Some(h) = CoeHeader::parse(req) else {
            return Outcome::Silent;
        };
        if h.service != CoeService::SdoRequest {
            return Outcome::Silent;
        }
        let Some(&cmd) = req.get(2) else {
            return Outcome::Silent;
        };
        // Index and subindex, when the command carries them (segments do not).
        let (index, sub) = if req.len() >= 6 {
            (u16::from_le_bytes([req[3], req[4]]), req[5])
        } else {
            (0, 0)
        };
        match cmd >> 5 {
            1 => self.download_initiate(od, state, cmd, index, sub, req, reply),
            0 => self.download_segment(od, state, cmd, req, reply),
            2 => self.upload_initiate(od, cmd, index, sub, req, reply),
            3 => self.upload_segment(cmd, reply),
            4 => {
                self.transfer = Transfer::Idle;
                Outcome::Silent
            }
            _ => {
                self.transfer = Transfer::Idle;
                abort_reply(reply, index, sub, abort::INVALID_COMMAND)
            }
        }
    }

    // The server's state, the request's header fields and both buffers, as the other handlers
    // take them; a struct for this one handler would only rename them.
    #[allow(clippy::too_many_arguments)]
    fn download_initiate(
        &mut self,
        od: &mut ObjectDictionary,
        state: AlState,
        cmd: u8,
        index: u16,
        sub: u8,
        req: &[u8],
        reply: &mut [u8],
    ) -> Outcome {
        self.transfer = Transfer::Idle;
        if cmd & 0x10 != 0 {
            return abort_reply(reply, index, sub, abort::UNSUPPORTED_ACCESS);
        }
        if req.len() < SDO_HEADER {
            return abort_reply(reply, index, sub, abort::LENGTH_TOO_LOW);
        }
        let expedited = cmd & 0x02 != 0;
        let size_given = cmd & 0x01 != 0;
        if expedited {
            let size = if size_given {
                4 - usize::from((cmd >> 2) & 0x03)
            } else {
                // No size: the object's own length decides, up to the 4 bytes carried.
                match od.sdo_read(index, sub) {
                    Ok(b) => b.len().min(4),
                    Err(abort::WRITE_ONLY) => 4,
                    Err(code) => return abort_reply(reply, index, sub, code),
                }
            };
            return write_whole(od, index, sub, &req[6..6 + size], state, reply);
        }
        if !size_given {
            return abort_reply(reply, index, sub, abort::INVALID_COMMAND);
        }
        let size = u32::from_le_bytes([req[6], req[7], req[8], req[9]]) as usize;
        // Refuse up front what cannot succeed, before any segment is taken.
        if let Err(code) = od.sdo_read(index, sub)
            && code != abort::WRITE_ONLY
        {
            return abort_reply(reply, index, sub, code);
        }
        if size > self.buf.len() {
            return abort_reply(reply, index, sub, abort::LENGTH_TOO_HIGH);
        }
        let data = &req[SDO_HEADER..];
        if data.len() >= size {
            return write_whole(od, index, sub, &data[..size], state, reply);
        }
        self.buf[..data.len()].copy_from_slice(data);
        self.transfer = Transfer::Download {
            index,
            sub,
            size,
            got: data.len(),
            toggle: false,
        };
        let len = initiate_download_response(reply, index, sub);
        Outcome::Reply(len)
    }

    fn download_segment(
        &mut self,
        od: &mut ObjectDictionary,
        state: AlState,
        cmd: u8,
        req: &[u8],
        reply: &mut [u8],
    ) -> Outcome {
        let Transfer::Download {
            index,
            sub,
            size,
            got,
            toggle,
        } = self.transfer
        else {
            return abort_reply(reply, 0, 0, abort::INVALID_COMMAND);
        };
        let t = match self.check_toggle(cmd, toggle, index, sub, reply) {
            Ok(t) => t,
            Err(aborted) => return aborted,
        };
        let payload = req.len().saturating_sub(SEGMENT_HEADER);
        // A minimal 7-byte segment says in `n` how many of its bytes are unused; a longer one is
        // all data (the mailbox length bounds it).
        let n = if payload == 7 {
            usize::from((cmd >> 1) & 0x07)
        } else {
            0
        };
        let seg = &req[SEGMENT_HEADER..SEGMENT_HEADER + payload - n.min(payload)];
        let last = cmd & 0x01 != 0;
        if got + seg.len() > size {
            // More data than the initiate request announced.
            self.transfer = Transfer::Idle;
            return abort_reply(reply, index, sub, abort::LENGTH_MISMATCH);
        }
        self.buf[got..got + seg.len()].copy_from_slice(seg);
        let got = got + seg.len();
        reply[..2].copy_from_slice(&sdo_response_header());
        reply[2] = 0x20 | if t { 0x10 } else { 0 };
        reply[3..10].fill(0);
        if !last {
            self.transfer = Transfer::Download {
                index,
                sub,
                size,
                got,
                toggle: !toggle,
            };
            return Outcome::Reply(10);
        }
        self.transfer = Transfer::Idle;
        if got != size {
            // The last segment came before the announced size was reached.
            return abort_reply(reply, index, sub, abort::LENGTH_MISMATCH);
        }
        match od.sdo_write(index, sub, &self.buf[..size], state) {
            Ok(()) => Outcome::Written {
                index,
                sub,
                len: 10,
            },
            Err(code) => abort_reply(reply, index, sub, code),
        }
    }

    fn upload_initiate(
        &mut self,
        od: &ObjectDictionary,
        cmd: u8,
        index: u16,
        sub: u8,
        req: &[u8],
        reply: &mut [u8],
    ) -> Outcome {
        self.transfer = Transfer::Idle;
        if req.len() < 6 {
            return abort_reply(reply, index, sub, abort::LENGTH_TOO_LOW);
        }
        if cmd & 0x10 != 0 {
            return abort_reply(reply, index, sub, abort::UNSUPPORTED_ACCESS);
        }
        let data = match od.sdo_read(index, sub) {
            Ok(d) => d,
            Err(code) => return abort_reply(reply, index, sub, code),
        };
        reply[..2].copy_from_slice(&sdo_response_header());
        reply[3..5].copy_from_slice(&index.to_le_bytes());
        reply[5] = sub;
        if !data.is_empty() && data.len() <= 4 {
            // Expedited: size indicated, n = unused bytes of the 4.
            reply[2] = 0x43 | (((4 - data.len()) as u8) << 2);
            reply[6..10].fill(0);
            reply[6..6 + data.len()].copy_from_slice(data);
            return Outcome::Reply(10);
        }
        reply[2] = 0x41;
        reply[6..10].copy_from_slice(&(data.len() as u32).to_le_bytes());
        let room = reply.len() - SDO_HEADER;
        if data.len() <= room {
            reply[SDO_HEADER..SDO_HEADER + data.len()].copy_from_slice(data);
            return Outcome::Reply(SDO_HEADER + data.len());
        }
        if data.len() > self.buf.len() {
            return abort_reply(reply, index, sub, abort::OUT_OF_MEMORY);
        }
        // Normal upload of what fits, the rest by upload segments.
        reply[SDO_HEADER..].copy_from_slice(&data[..room]);
        self.buf[..data.len()].copy_from_slice(data);
        self.transfer = Transfer::Upload {
            index,
            sub,
            size: data.len(),
            sent: room,
            toggle: false,
        };
        Outcome::Reply(reply.len())
    }

    /// The toggle bit of a segment request (bit 4 of `cmd`) if it is the one the transfer
    /// expects; otherwise the transfer ends and the abort reply is the error.
    fn check_toggle(
        &mut self,
        cmd: u8,
        expected: bool,
        index: u16,
        sub: u8,
        reply: &mut [u8],
    ) -> Result<bool, Outcome> {
        let t = cmd & 0x10 != 0;
        if t != expected {
            self.transfer = Transfer::Idle;
            return Err(abort_reply(reply, index, sub, abort::TOGGLE_BIT));
        }
        Ok(t)
    }

    fn upload_segment(&mut self, cmd: u8, reply: &mut [u8]) -> Outcome {
        let Transfer::Upload {
            index,
            sub,
            size,
            sent,
            toggle,
        } = self.transfer
        else {
            return abort_reply(reply, 0, 0, abort::INVALID_COMMAND);
        };
        let t = match self.check_toggle(cmd, toggle, index, sub, reply) {
            Ok(t) => t,
            Err(aborted) => return aborted,
        };
        let room = reply.len() - SEGMENT_HEADER;
        let chunk = (size - sent).min(room);
        let last = sent + chunk == size;
        reply[..2].copy_from_slice(&sdo_response_header());
        reply[SEGMENT_HEADER..SEGMENT_HEADER + chunk]
            .copy_from_slice(&self.buf[sent..sent + chunk]);
        // Segments are at least 7 data bytes; `n` counts the padding of a short last one.
        let (padded, n) = if chunk < 7 {
            (7, 7 - chunk)
        } else {
            (chunk, 0)
        };
        reply[SEGMENT_HEADER + chunk..SEGMENT_HEADER + padded].fill(0);
        reply[2] = (if t { 0x10 } else { 0 }) | ((n as u8) << 1) | u8::from(last);
        self.transfer = if last {
            Transfer::Idle
        } else {
            Transfer::Upload {
                index,
                sub,
                size,
                sent: sent + chunk,
                toggle: !toggle,
            }
        };
        Outcome::Reply(SEGMENT_HEADER + padded)
    }
}

fn sdo_response_header() -> [u8; 2] {
    CoeHeader {
        number: 0,
        service: CoeService::SdoResponse,
    }
    .to_bytes()
}

fn initiate_download_response(reply: &mut [u8], index: u16, sub: u8) -> usize {
    reply[..2].copy_from_slice(&sdo_response_header());
    reply[2] = 0x60;
    reply[3..5].copy_from_slice(&index.to_le_bytes());
    reply[5] = sub;
    reply[6..10].fill(0);
    10
}

/// Writes a download carried whole by its initiate request: the initiate response, or the
/// object dictionary's abort.
fn write_whole(
    od: &mut ObjectDictionary,
    index: u16,
    sub: u8,
    data: &[u8],
    state: AlState,
    reply: &mut [u8],
) -> Outcome {
    match od.sdo_write(index, sub, data, state) {
        Ok(()) => download_ok(reply, index, sub),
        Err(code) => abort_reply(reply, index, sub, code),
    }
}

fn download_ok(reply: &mut [u8], index: u16, sub: u8) -> Outcome {
    let len = initiate_download_response(reply, index, sub);
    Outcome::Written { index, sub, len }
}

/// Writes an SDO abort transfer. ETG.1000.6 §5.6.2.7 defines "Abort SDO Transfer" as an SDO
/// *request* in either direction, so it goes out with CoE service 2, not 3: SOEM recognises an
/// abort only that way (with service 3 it parses it as an upload response and fails), and
/// ethercrab looks at the command specifier 0x80 whatever the service.
pub fn abort_reply(reply: &mut [u8], index: u16, sub: u8, code: u32) -> Outcome {
    reply[..2].copy_from_slice(
        &CoeHeader {
            number: 0,
            service: CoeService::SdoRequest,
        }
        .to_bytes(),
    );
    reply[2] = 0x80;
    reply[3..5].copy_from_slice(&index.to_le_bytes());
    reply[5] = sub;
    reply[6..10].copy_from_slice(&code.to_le_bytes());
    Outcome::Reply(10)
}

#[cfg(test)]
pub(crate) mod client {
    //! A minimal SDO client for the tests, written from the specification independently of the
    //! server: it builds requests and decodes replies.

    /// An upload initiate request.
    pub fn upload(index: u16, sub: u8) -> Vec<u8> {
        let i = index.to_le_bytes();
        vec![0x00, 0x20, 0x40, i[0], i[1], sub, 0, 0, 0, 0]
    }

    /// An expedited download with size indicated.
    pub fn download_expedited(index: u16, sub: u8, data: &[u8]) -> Vec<u8> {
        assert!(data.len() <= 4 && !data.is_empty());
        let i = index.to_le_bytes();
        let mut v = vec![
            0x00,
            0x20,
            0x23 | (((4 - data.len()) as u8) << 2),
            i[0],
            i[1],
            sub,
            0,
            0,
            0,
            0,
        ];
        v[6..6 + data.len()].copy_from_slice(data);
        v
    }

    /// A normal download initiate carrying `first` of `size` bytes.
    pub fn download_normal(index: u16, sub: u8, size: usize, first: &[u8]) -> Vec<u8> {
        let i = index.to_le_bytes();
        let s = (size as u32).to_le_bytes();
        let mut v = vec![0x00, 0x20, 0x21, i[0], i[1], sub, s[0], s[1], s[2], s[3]];
        v.extend_from_slice(first);
        v
    }

    /// A download segment.
    pub fn download_segment(toggle: bool, last: bool, data: &[u8]) -> Vec<u8> {
        let mut d = data.to_vec();
        let n = if d.len() < 7 { 7 - d.len() } else { 0 };
        d.resize(d.len().max(7), 0);
        let mut v = vec![
            0x00,
            0x20,
            (u8::from(toggle) << 4) | ((n as u8) << 1) | u8::from(last),
        ];
        v.extend_from_slice(&d);
        v
    }

    /// An upload segment request.
    pub fn upload_segment(toggle: bool) -> Vec<u8> {
        vec![
            0x00,
            0x20,
            0x60 | (u8::from(toggle) << 4),
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        ]
    }

    /// The abort code of a reply, if it is an abort.
    pub fn abort_code(r: &[u8]) -> Option<u32> {
        (r[2] == 0x80).then(|| u32::from_le_bytes([r[6], r[7], r[8], r[9]]))
    }
}

#[cfg(test)]
mod tests;
