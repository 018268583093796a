//! FMMUs (ETG.1000.4 §6.6; registers 0x0600 + 16·n): the map from the logical address space of
//! LRD/LWR/LRW to a SubDevice's physical memory, bit-granular.
//!
//! Register layout: 0 logical start (u32), 4 length in bytes (u16), 6 logical start bit,
//! 7 logical stop bit, 8 physical start (u16), 10 physical start bit, 11 type (bit 0 read,
//! bit 1 write), 12 activate (bit 0).
//!
//! The mapping is generic: a master may place inputs before outputs (ethercrab) or after them
//! (SOEM), use one FMMU per direction, or map several SubDevices into one datagram.

/// Base register of FMMU 0.
pub const FMMU_BASE: usize = 0x0600;
/// Register bytes per FMMU.
pub const FMMU_STRIDE: usize = 16;
/// FMMUs the emulated ESC has.
pub const FMMU_COUNT: usize = 8;

/// One FMMU's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fmmu {
    /// Logical start address.
    pub logical_start: u32,
    /// Length in bytes of the logical area.
    pub len: u16,
    /// First bit (0–7) used in the first logical byte.
    pub start_bit: u8,
    /// Last bit (0–7) used in the last logical byte.
    pub stop_bit: u8,
    /// Physical start address.
    pub phys_start: u16,
    /// First bit in the first physical byte.
    pub phys_start_bit: u8,
    /// Type: bit 0 read (physical → datagram), bit 1 write (datagram → physical).
    pub kind: u8,
    /// Activate bit.
    pub active: bool,
}

/// A mapped stretch of bits: where it is in the datagram data and in physical memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Bit offset into the datagram's data.
    pub dgram_bit: usize,
    /// Absolute physical bit address (byte address × 8 + bit).
    pub phys_bit: usize,
    /// Number of bits.
    pub bits: usize,
}

impl Span {
    /// Whether the span is whole bytes at byte boundaries on both sides.
    pub fn byte_aligned(&self) -> bool {
        (self.dgram_bit | self.phys_bit | self.bits) & 7 == 0
    }

    /// The physical bytes the span touches: (first address, count).
    pub fn phys_bytes(&self) -> (usize, usize) {
        let first = self.phys_bit / 8;
        let last = (self.phys_bit + self.bits - 1) / 8;
        (first, last - first + 1)
    }
}

impl Fmmu {
    /// Decode from the 16 register bytes.
    pub fn from_regs(r: &[u8]) -> Self {
        Self {
            logical_start: u32::from_le_bytes([r[0], r[1], r[2], r[3]]),
            len: u16::from_le_bytes([r[4], r[5]]),
            start_bit: r[6] & 7,
            stop_bit: r[7] & 7,
            phys_start: u16::from_le_bytes([r[8], r[9]]),
            phys_start_bit: r[10] & 7,
            kind: r[11],
            active: r[12] & 1 != 0,
        }
    }

    /// Whether the FMMU maps reads (physical → datagram).
    pub fn reads(&self) -> bool {
        self.kind & 1 != 0
    }

    /// Whether the FMMU maps writes (datagram → physical).
    pub fn writes(&self) -> bool {
        self.kind & 2 != 0
    }

    /// The part of a logical datagram at `address` with `len` data bytes this FMMU maps.
    pub fn span(&self, address: u32, len: usize) -> Option<Span> {
        if !self.active || self.len == 0 || len == 0 {
            return None;
        }
        let lb0 = u64::from(self.logical_start) * 8 + u64::from(self.start_bit);
        let lb1 = (u64::from(self.logical_start) + u64::from(self.len) - 1) * 8
            + u64::from(self.stop_bit)
            + 1;
        if lb1 <= lb0 {
            return None;
        }
        let d0 = u64::from(address) * 8;
        let d1 = d0 + len as u64 * 8;
        let lo = lb0.max(d0);
        let hi = lb1.min(d1);
        if lo >= hi {
            return None;
        }
        let phys_bit = u64::from(self.phys_start) * 8 + u64::from(self.phys_start_bit) + (lo - lb0);
        // The physical side must stay inside the 64 KiB address space.
        let bits = (hi - lo).min((65536 * 8u64).saturating_sub(phys_bit));
        if bits == 0 {
            return None;
        }
        Some(Span {
            dgram_bit: (lo - d0) as usize,
            phys_bit: phys_bit as usize,
            bits: bits as usize,
        })
    }
}

/// Copy `bits` bits from `src` starting at bit `src_bit` to `dst` starting at bit `dst_bit`
/// (LSB-first within each byte, as EtherCAT numbers bits). Bits outside the range are kept.
pub fn copy_bits(src: &[u8], src_bit: usize, dst: &mut [u8], dst_bit: usize, bits: usize) {
    if (src_bit | dst_bit | bits) & 7 == 0 {
        let (s, d, n) = (src_bit / 8, dst_bit / 8, bits / 8);
        dst[d..d + n].copy_from_slice(&src[s..s + n]);
        return;
    }
    for k in 0..bits {
        let sb = src_bit + k;
        let db = dst_bit + k;
        let v = (src[sb / 8] >> (sb % 8)) & 1;
        let mask = 1u8 << (db % 8);
        if v != 0 {
            dst[db / 8] |= mask;
        } else {
            dst[db / 8] &= !mask;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn byte_fmmu(logical: u32, len: u16, phys: u16, kind: u8) -> Fmmu {
        Fmmu {
            logical_start: logical,
            len,
            start_bit: 0,
            stop_bit: 7,
            phys_start: phys,
            phys_start_bit: 0,
            kind,
            active: true,
        }
    }

    #[test]
    fn byte_mapping_spans() {
        let f = byte_fmmu(0x100, 4, 0x1100, 2);
        assert_eq!(
            f.span(0x100, 4),
            Some(Span {
                dgram_bit: 0,
                phys_bit: 0x1100 * 8,
                bits: 32
            })
        );
        // Datagram starting before and ending inside the area.
        assert_eq!(
            f.span(0xFE, 4),
            Some(Span {
                dgram_bit: 16,
                phys_bit: 0x1100 * 8,
                bits: 16
            })
        );
        // Datagram starting inside the area.
        assert_eq!(
            f.span(0x102, 8),
            Some(Span {
                dgram_bit: 0,
                phys_bit: 0x1102 * 8,
                bits: 16
            })
        );
        assert_eq!(f.span(0x104, 8), None);
        assert_eq!(f.span(0xF0, 0x10), None);
        let inactive = Fmmu { active: false, ..f };
        assert_eq!(inactive.span(0x100, 4), None);
    }

    #[test]
    fn bit_mapping() {
        // Logical bits 0x10.2 ..= 0x10.5 → physical 0x0F00.4 ..
        let f = Fmmu {
            logical_start: 0x10,
            len: 1,
            start_bit: 2,
            stop_bit: 5,
            phys_start: 0x0F00,
            phys_start_bit: 4,
            kind: 1,
            active: true,
        };
        let s = f.span(0x10, 1).unwrap();
        assert_eq!(
            s,
            Span {
                dgram_bit: 2,
                phys_bit: 0x0F00 * 8 + 4,
                bits: 4
            }
        );
        assert_eq!(s.phys_bytes(), (0x0F00, 1));
        let mut dst = [0xFFu8; 1];
        copy_bits(&[0b0000_0000], 0, &mut dst, 2, 4);
        assert_eq!(dst[0], 0b1100_0011);
    }

    proptest! {
        #[test]
        fn copy_bits_matches_a_bit_by_bit_reference(src in proptest::collection::vec(any::<u8>(), 4), dst0 in proptest::collection::vec(any::<u8>(), 4), sb in 0usize..8, db in 0usize..8, n in 0usize..24) {
            let mut dst = dst0.clone();
            copy_bits(&src, sb, &mut dst, db, n);
            for bit in 0..32 {
                let got = (dst[bit / 8] >> (bit % 8)) & 1;
                let want = if bit >= db && bit < db + n {
                    let s = sb + bit - db;
                    (src[s / 8] >> (s % 8)) & 1
                } else {
                    (dst0[bit / 8] >> (bit % 8)) & 1
                };
                prop_assert_eq!(got, want);
            }
        }
    }
}
