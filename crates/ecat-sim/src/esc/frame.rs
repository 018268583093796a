//! EtherCAT frames on the wire: the Ethernet II header, the EtherCAT header (EtherType 0x88A4 or
//! the payload of a UDP datagram to port 34980) and the chain of datagrams inside it.
//!
//! Layout (ETG.1000.4 §5): EtherCAT header = 2 bytes LE, bits 0–10 length of the datagrams,
//! bit 11 reserved, bits 12–15 type (1 = DLPDU). Each datagram = 10-byte header (command, index,
//! 4-byte address, 2-byte length word: bits 0–10 data length, bit 14 circulating, bit 15 "more
//! datagrams follow", 2-byte IRQ), then the data, then a 2-byte working counter.
//!
//! Parsing never panics and never allocates; the emitter ([`FrameBuilder`]) is for tests, benches
//! and tools and does allocate.

/// EtherType of EtherCAT frames carried directly in Ethernet.
pub use iaac_proto::ETHERTYPE_ETHERCAT;
/// EtherType of an IEEE 802.1Q VLAN tag (tolerated in front of the EtherCAT EtherType).
pub const ETHERTYPE_VLAN: u16 = 0x8100;
/// UDP port of EtherCAT over UDP.
pub const UDP_PORT: u16 = 34980;
use iaac_proto::ethercat::command as code;
pub use iaac_proto::ethercat::frame::{
    DATAGRAM_HEADER_LEN, ECAT_HEADER_LEN, ECAT_TYPE_DLPDU, ETH_HEADER_LEN, MAX_DATAGRAM_DATA,
    WKC_LEN,
};
/// Largest Ethernet frame without FCS (1500-byte payload).
pub const MAX_FRAME_LEN: usize = 1514;
/// Largest Ethernet frame without FCS carrying one VLAN tag (tolerated in front of the
/// EtherType): [`MAX_FRAME_LEN`] + 4.
pub const MAX_TAGGED_FRAME_LEN: usize = MAX_FRAME_LEN + 4;

/// The EtherCAT datagram commands (ETG.1000.4 Table 13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Command {
    /// No operation.
    Nop = code::NOP,
    /// Auto-increment physical read.
    Aprd = code::APRD,
    /// Auto-increment physical write.
    Apwr = code::APWR,
    /// Auto-increment physical read-write.
    Aprw = code::APRW,
    /// Configured-address physical read.
    Fprd = code::FPRD,
    /// Configured-address physical write.
    Fpwr = code::FPWR,
    /// Configured-address physical read-write.
    Fprw = code::FPRW,
    /// Broadcast read.
    Brd = code::BRD,
    /// Broadcast write.
    Bwr = code::BWR,
    /// Broadcast read-write.
    Brw = code::BRW,
    /// Logical read.
    Lrd = code::LRD,
    /// Logical write.
    Lwr = code::LWR,
    /// Logical read-write.
    Lrw = code::LRW,
    /// Auto-increment read, multiple write.
    Armw = code::ARMW,
    /// Configured-address read, multiple write.
    Frmw = code::FRMW,
}

impl Command {
    /// The command for a wire code, `None` for codes the standard does not define.
    pub fn from_u8(code: u8) -> Option<Self> {
        use Command::*;
        Some(match code {
            code::NOP => Nop,
            code::APRD => Aprd,
            code::APWR => Apwr,
            code::APRW => Aprw,
            code::FPRD => Fprd,
            code::FPWR => Fpwr,
            code::FPRW => Fprw,
            code::BRD => Brd,
            code::BWR => Bwr,
            code::BRW => Brw,
            code::LRD => Lrd,
            code::LWR => Lwr,
            code::LRW => Lrw,
            code::ARMW => Armw,
            code::FRMW => Frmw,
            _ => return None,
        })
    }

    /// Whether the address field is a 32-bit logical address (LRD/LWR/LRW).
    pub fn is_logical(self) -> bool {
        matches!(self, Command::Lrd | Command::Lwr | Command::Lrw)
    }
}

/// Why a frame was not accepted. The emulator drops such frames, as an ESC would discard a frame
/// whose length fields disagree (the master sees a lost frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer bytes than the headers need.
    #[error("frame too short: {len} bytes, need at least {need}")]
    TooShort {
        /// Bytes present.
        len: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Longer than an Ethernet frame may be.
    #[error("frame too long: {len} bytes, at most {max}")]
    TooLong {
        /// Bytes present.
        len: usize,
        /// Largest accepted length.
        max: usize,
    },
    /// Not an EtherCAT frame.
    #[error("ethertype {ethertype:#06x} is not EtherCAT (0x88a4)")]
    NotEtherCat {
        /// The EtherType found.
        ethertype: u16,
    },
    /// The EtherCAT header type is not 1 (DLPDU).
    #[error("ethercat header type {kind} is not 1 (dlpdu)")]
    UnsupportedType {
        /// The type found.
        kind: u8,
    },
    /// The EtherCAT header length exceeds the bytes present.
    #[error("ethercat header length {declared} exceeds the {available} bytes present")]
    LengthMismatch {
        /// Length declared in the EtherCAT header.
        declared: usize,
        /// Bytes after the EtherCAT header.
        available: usize,
    },
    /// A datagram runs past the EtherCAT header's length.
    #[error("datagram at offset {offset} runs past the frame length")]
    DatagramOverrun {
        /// Offset of the datagram from the start of the EtherCAT payload.
        offset: usize,
    },
    /// No datagram in the frame.
    #[error("frame holds no datagram")]
    Empty,
}

/// The EtherCAT payload (EtherCAT header onwards) of an Ethernet frame: its offset in `frame`.
/// A single VLAN tag in front of the EtherType is tolerated.
pub fn ethercat_offset(frame: &[u8]) -> Result<usize, FrameError> {
    if frame.len() > MAX_TAGGED_FRAME_LEN {
        return Err(FrameError::TooLong {
            len: frame.len(),
            max: MAX_TAGGED_FRAME_LEN,
        });
    }
    if frame.len() < ETH_HEADER_LEN + ECAT_HEADER_LEN {
        return Err(FrameError::TooShort {
            len: frame.len(),
            need: ETH_HEADER_LEN + ECAT_HEADER_LEN,
        });
    }
    let mut ethertype = u16::from_be_bytes([frame[12], frame[13]]);
    let mut offset = ETH_HEADER_LEN;
    if ethertype == ETHERTYPE_VLAN {
        if frame.len() < ETH_HEADER_LEN + 4 + ECAT_HEADER_LEN {
            return Err(FrameError::TooShort {
                len: frame.len(),
                need: ETH_HEADER_LEN + 4 + ECAT_HEADER_LEN,
            });
        }
        ethertype = u16::from_be_bytes([frame[16], frame[17]]);
        offset += 4;
    }
    if ethertype != ETHERTYPE_ETHERCAT {
        return Err(FrameError::NotEtherCat { ethertype });
    }
    Ok(offset)
}

/// Mark a frame as returned by the segment the way an ESC does on its way back: set the
/// locally-administered bit (bit 1 of the first byte) of the source MAC. Masters rely on the
/// reply differing from what they sent (ethercrab ignores frames from its own 10:10:10:10:10:10).
pub fn mark_source_mac(frame: &mut [u8]) {
    if frame.len() >= 12 {
        frame[6] |= 0x02;
    }
}

/// Validate the EtherCAT payload (starting at the EtherCAT header) and return the length of
/// the datagram chain (the EtherCAT header's length field). Every datagram must lie within it.
pub fn validate(payload: &[u8]) -> Result<usize, FrameError> {
    if payload.len() < ECAT_HEADER_LEN {
        return Err(FrameError::TooShort {
            len: payload.len(),
            need: ECAT_HEADER_LEN,
        });
    }
    let header = u16::from_le_bytes([payload[0], payload[1]]);
    let declared = usize::from(header & 0x07FF);
    let kind = (header >> 12) as u8;
    if kind != ECAT_TYPE_DLPDU {
        return Err(FrameError::UnsupportedType { kind });
    }
    let available = payload.len() - ECAT_HEADER_LEN;
    if declared > available {
        return Err(FrameError::LengthMismatch {
            declared,
            available,
        });
    }
    let body = &payload[ECAT_HEADER_LEN..ECAT_HEADER_LEN + declared];
    let mut offset = 0;
    let mut count = 0;
    loop {
        if offset + DATAGRAM_HEADER_LEN + WKC_LEN > body.len() {
            if count == 0 && offset == 0 {
                return Err(FrameError::Empty);
            }
            return Err(FrameError::DatagramOverrun {
                offset: offset + ECAT_HEADER_LEN,
            });
        }
        let word = u16::from_le_bytes([body[offset + 6], body[offset + 7]]);
        let len = usize::from(word & 0x07FF);
        let end = offset + DATAGRAM_HEADER_LEN + len + WKC_LEN;
        if end > body.len() {
            return Err(FrameError::DatagramOverrun {
                offset: offset + ECAT_HEADER_LEN,
            });
        }
        count += 1;
        offset = end;
        if word & 0x8000 == 0 {
            break;
        }
    }
    Ok(declared)
}

/// A read-only view of one datagram.
#[derive(Debug, Clone, Copy)]
pub struct Datagram<'a> {
    /// The raw command code (see [`Command::from_u8`]).
    pub command: u8,
    /// The index the master uses to match replies.
    pub index: u8,
    /// The 32-bit address field: ADP in the low half and ADO in the high half for physical
    /// commands, the logical address for LRD/LWR/LRW.
    pub address: u32,
    /// The data.
    pub data: &'a [u8],
    /// The working counter.
    pub wkc: u16,
    /// The circulating-frame bit.
    pub circulating: bool,
}

impl Datagram<'_> {
    /// Position / station address (low 16 bits of the address field).
    pub fn adp(&self) -> u16 {
        self.address as u16
    }
    /// Register offset (high 16 bits of the address field).
    pub fn ado(&self) -> u16 {
        (self.address >> 16) as u16
    }
}

/// Iterate over the datagrams of a valid EtherCAT payload. Stops at the first inconsistency, so
/// it is safe on any input; call [`validate`] first to know whether the frame is whole.
pub fn datagrams(payload: &[u8]) -> Datagrams<'_> {
    let body: &[u8] = match validate(payload) {
        Ok(len) => &payload[ECAT_HEADER_LEN..ECAT_HEADER_LEN + len],
        Err(_) => &[],
    };
    Datagrams {
        body,
        offset: 0,
        done: body.is_empty(),
    }
}

/// Iterator returned by [`datagrams`].
#[derive(Debug, Clone)]
pub struct Datagrams<'a> {
    body: &'a [u8],
    offset: usize,
    done: bool,
}

impl<'a> Iterator for Datagrams<'a> {
    type Item = Datagram<'a>;
    fn next(&mut self) -> Option<Datagram<'a>> {
        if self.done {
            return None;
        }
        let b = self.body.get(self.offset..)?;
        if b.len() < DATAGRAM_HEADER_LEN + WKC_LEN {
            self.done = true;
            return None;
        }
        let word = u16::from_le_bytes([b[6], b[7]]);
        let len = usize::from(word & 0x07FF);
        if b.len() < DATAGRAM_HEADER_LEN + len + WKC_LEN {
            self.done = true;
            return None;
        }
        let data = &b[DATAGRAM_HEADER_LEN..DATAGRAM_HEADER_LEN + len];
        let wkc_at = DATAGRAM_HEADER_LEN + len;
        let dg = Datagram {
            command: b[0],
            index: b[1],
            address: u32::from_le_bytes([b[2], b[3], b[4], b[5]]),
            data,
            wkc: u16::from_le_bytes([b[wkc_at], b[wkc_at + 1]]),
            circulating: word & 0x4000 != 0,
        };
        self.offset += DATAGRAM_HEADER_LEN + len + WKC_LEN;
        if word & 0x8000 == 0 {
            self.done = true;
        }
        Some(dg)
    }
}

/// Builds EtherCAT frames (for tests, benches and tools; allocates).
#[derive(Debug, Clone)]
pub struct FrameBuilder {
    buf: Vec<u8>,
    last_len_word: Option<usize>,
    ethernet: bool,
}

/// Source MAC SOEM uses; a convenient default for built frames.
pub const MASTER_MAC: [u8; 6] = [0x01, 0x01, 0x01, 0x01, 0x01, 0x01];

impl FrameBuilder {
    /// A frame with an Ethernet II header (broadcast destination, source [`MASTER_MAC`]).
    pub fn ethernet() -> Self {
        let mut buf = Vec::with_capacity(MAX_FRAME_LEN);
        buf.extend_from_slice(&[0xFF; 6]);
        buf.extend_from_slice(&MASTER_MAC);
        buf.extend_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        buf.extend_from_slice(&[0, 0]);
        Self {
            buf,
            last_len_word: None,
            ethernet: true,
        }
    }

    /// A bare EtherCAT payload (as carried by UDP).
    pub fn udp() -> Self {
        Self {
            buf: vec![0, 0],
            last_len_word: None,
            ethernet: false,
        }
    }

    /// Append a physical-address datagram (`adp`, `ado`) with `data` and working counter 0.
    pub fn physical(self, command: Command, index: u8, adp: u16, ado: u16, data: &[u8]) -> Self {
        self.raw(
            command as u8,
            index,
            u32::from(adp) | (u32::from(ado) << 16),
            data,
        )
    }

    /// Append a logical-address datagram.
    pub fn logical(self, command: Command, index: u8, address: u32, data: &[u8]) -> Self {
        self.raw(command as u8, index, address, data)
    }

    /// Append a datagram with a raw command code (also undefined ones, for robustness tests).
    /// Data longer than [`MAX_DATAGRAM_DATA`] is truncated.
    pub fn raw(mut self, command: u8, index: u8, address: u32, data: &[u8]) -> Self {
        let data = &data[..data.len().min(MAX_DATAGRAM_DATA)];
        if let Some(at) = self.last_len_word {
            self.buf[at + 1] |= 0x80;
        }
        self.buf.push(command);
        self.buf.push(index);
        self.buf.extend_from_slice(&address.to_le_bytes());
        self.last_len_word = Some(self.buf.len());
        self.buf
            .extend_from_slice(&(data.len() as u16).to_le_bytes());
        self.buf.extend_from_slice(&[0, 0]);
        self.buf.extend_from_slice(data);
        self.buf.extend_from_slice(&[0, 0]);
        self
    }

    /// The finished frame: EtherCAT length set; Ethernet frames padded to the 60-byte minimum.
    pub fn build(mut self) -> Vec<u8> {
        let start = if self.ethernet { ETH_HEADER_LEN } else { 0 };
        let len = (self.buf.len() - start - ECAT_HEADER_LEN) as u16;
        let header = (len & 0x07FF) | (u16::from(ECAT_TYPE_DLPDU) << 12);
        self.buf[start..start + 2].copy_from_slice(&header.to_le_bytes());
        if self.ethernet && self.buf.len() < 60 {
            self.buf.resize(60, 0);
        }
        self.buf
    }
}

/// The EtherCAT payload of a built or received frame: the whole buffer for UDP payloads, the
/// part after the Ethernet header otherwise (empty if the frame is not EtherCAT).
pub fn payload_of(frame: &[u8], ethernet: bool) -> &[u8] {
    if !ethernet {
        return frame;
    }
    match ethercat_offset(frame) {
        Ok(off) => &frame[off..],
        Err(_) => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builder_round_trips_through_the_parser() {
        let f = FrameBuilder::ethernet()
            .physical(Command::Aprd, 7, 0xFFFF, 0x0130, &[0, 0])
            .logical(Command::Lrw, 8, 0x0001_0000, &[1, 2, 3])
            .build();
        assert_eq!(f.len(), 60);
        let off = ethercat_offset(&f).unwrap();
        assert_eq!(off, ETH_HEADER_LEN);
        let p = &f[off..];
        assert_eq!(
            validate(p).unwrap(),
            2 * (DATAGRAM_HEADER_LEN + WKC_LEN) + 5
        );
        let d: Vec<_> = datagrams(p).collect();
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].command, Command::Aprd as u8);
        assert_eq!((d[0].adp(), d[0].ado(), d[0].index), (0xFFFF, 0x0130, 7));
        assert_eq!(d[1].address, 0x0001_0000);
        assert_eq!(d[1].data, &[1, 2, 3]);
    }

    #[test]
    fn validation_rejects_inconsistent_lengths() {
        let mut f = FrameBuilder::udp()
            .physical(Command::Brd, 0, 0, 0, &[0; 4])
            .build();
        assert!(validate(&f).is_ok());
        // Data length larger than the frame.
        f[2 + 6] = 0x40;
        assert!(matches!(
            validate(&f),
            Err(FrameError::DatagramOverrun { .. })
        ));
        let mut g = FrameBuilder::udp()
            .physical(Command::Brd, 0, 0, 0, &[0; 4])
            .build();
        g[0] = 0xFF; // declared length past the end
        assert!(matches!(
            validate(&g),
            Err(FrameError::LengthMismatch { .. })
        ));
        let mut h = FrameBuilder::udp()
            .physical(Command::Brd, 0, 0, 0, &[0; 4])
            .build();
        h[1] = 0x20; // type 2
        assert!(matches!(
            validate(&h),
            Err(FrameError::UnsupportedType { kind: 2 })
        ));
        // "More" bit set on the last datagram: the next one is missing.
        let mut m = FrameBuilder::udp()
            .physical(Command::Brd, 0, 0, 0, &[0; 4])
            .build();
        m[2 + 7] |= 0x80;
        assert!(matches!(
            validate(&m),
            Err(FrameError::DatagramOverrun { .. })
        ));
        assert!(matches!(validate(&[0x00, 0x10]), Err(FrameError::Empty)));
    }

    #[test]
    fn ethernet_header_checks() {
        let mut f = FrameBuilder::ethernet()
            .physical(Command::Brd, 0, 0, 0, &[0; 2])
            .build();
        f[12] = 0x08;
        f[13] = 0x00;
        assert_eq!(
            ethercat_offset(&f),
            Err(FrameError::NotEtherCat { ethertype: 0x0800 })
        );
        assert!(matches!(
            ethercat_offset(&f[..10]),
            Err(FrameError::TooShort { .. })
        ));
        assert!(matches!(
            ethercat_offset(&[0u8; 2000]),
            Err(FrameError::TooLong { .. })
        ));
        let mut g = FrameBuilder::ethernet().build();
        mark_source_mac(&mut g);
        assert_eq!(g[6], 0x03);
    }
}
