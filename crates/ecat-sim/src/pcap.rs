//! A pcap writer (classic format, microsecond timestamps, LINKTYPE_ETHERNET) recording every
//! frame in and out. EtherCAT-over-UDP payloads are wrapped in an Ethernet header with EtherType
//! 0x88A4 so the capture stays one link type and tshark's EtherCAT dissector decodes it.

use std::io::{self, Write};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::esc::frame::{ETH_HEADER_LEN, ETHERTYPE_ETHERCAT, MASTER_MAC};

/// LINKTYPE_ETHERNET.
pub const LINKTYPE_ETHERNET: u32 = 1;

/// Writes frames to a pcap stream.
#[derive(Debug)]
pub struct PcapWriter<W: Write> {
    out: W,
}

impl<W: Write> PcapWriter<W> {
    /// Write the global header.
    pub fn new(mut out: W) -> io::Result<Self> {
        out.write_all(&0xA1B2_C3D4u32.to_le_bytes())?;
        out.write_all(&2u16.to_le_bytes())?;
        out.write_all(&4u16.to_le_bytes())?;
        out.write_all(&0i32.to_le_bytes())?;
        out.write_all(&0u32.to_le_bytes())?;
        out.write_all(&65535u32.to_le_bytes())?;
        out.write_all(&LINKTYPE_ETHERNET.to_le_bytes())?;
        Ok(Self { out })
    }

    /// Record an Ethernet frame, time-stamped with the wall clock.
    pub fn write_ethernet(&mut self, frame: &[u8]) -> io::Result<()> {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        self.write_record(now.as_secs() as u32, now.subsec_micros(), &[], frame)
    }

    /// Record an EtherCAT payload (as carried by UDP) under a synthetic Ethernet header.
    pub fn write_ecat_payload(&mut self, payload: &[u8], reply: bool) -> io::Result<()> {
        let mut hdr = [0u8; ETH_HEADER_LEN];
        hdr[..6].fill(0xFF);
        hdr[6..12].copy_from_slice(&MASTER_MAC);
        if reply {
            hdr[6] |= 0x02;
        }
        hdr[12..14].copy_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        self.write_record(now.as_secs() as u32, now.subsec_micros(), &hdr, payload)
    }

    fn write_record(&mut self, sec: u32, usec: u32, prefix: &[u8], body: &[u8]) -> io::Result<()> {
        let len = (prefix.len() + body.len()) as u32;
        self.out.write_all(&sec.to_le_bytes())?;
        self.out.write_all(&usec.to_le_bytes())?;
        self.out.write_all(&len.to_le_bytes())?;
        self.out.write_all(&len.to_le_bytes())?;
        self.out.write_all(prefix)?;
        self.out.write_all(body)
    }

    /// Flush the underlying stream.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The underlying stream.
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_header_and_records() {
        let mut w = PcapWriter::new(Vec::new()).unwrap();
        w.write_ethernet(&[1, 2, 3]).unwrap();
        w.write_ecat_payload(&[9, 9], true).unwrap();
        let b = w.into_inner();
        assert_eq!(&b[..4], &[0xD4, 0xC3, 0xB2, 0xA1]);
        assert_eq!(u32::from_le_bytes(b[20..24].try_into().unwrap()), 1);
        // First record: 16-byte header + 3 bytes.
        assert_eq!(u32::from_le_bytes(b[32..36].try_into().unwrap()), 3);
        let second = 24 + 16 + 3;
        assert_eq!(
            u32::from_le_bytes(b[second + 8..second + 12].try_into().unwrap()),
            16
        );
        assert_eq!(b[second + 16 + 6], 0x03);
        assert_eq!(&b[second + 16 + 12..second + 16 + 14], &[0x88, 0xA4]);
    }
}
