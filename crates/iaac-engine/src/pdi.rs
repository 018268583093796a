//! The process images of the arm's SubDevices: where each object sits in a device's inputs and
//! outputs, computed from the PDO mapping the SubDevice reports over CoE, and the decode/encode
//! of one cycle's data in engineering units.
//!
//! ethercrab lays each SubDevice's image out in the order of its assigned PDOs (0x1C12/0x1C13,
//! then the entries of each 0x16xx/0x1Axx object), so the same walk over the same mapping gives
//! the same byte offsets; [`DriveLayout::from_mapping`] and [`SensorLayout::from_mapping`] do that
//! walk and refuse a mapping that lacks a required object. Nothing here hard-codes an offset.
//!
//! Decoding and encoding are plain reads and writes of little-endian integers at those offsets:
//! no allocation, no panic (a short slice reads as zeros and is reported by the length check the
//! cycle does once, at bring-up).

use crate::Error;

/// One mapped object of a PDO: index, subindex and length in bits (the 0x16xx/0x1Axx entry
/// format `index << 16 | sub << 8 | bits`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoEntry {
    /// Object index.
    pub index: u16,
    /// Subindex.
    pub sub: u8,
    /// Length in bits.
    pub bits: u8,
}

impl PdoEntry {
    /// Decodes a mapping entry as read from a 0x16xx/0x1Axx subindex.
    pub const fn from_raw(raw: u32) -> Self {
        Self {
            index: (raw >> 16) as u16,
            sub: (raw >> 8) as u8,
            bits: raw as u8,
        }
    }
}

/// A device's mapping: the entries of its RxPDOs (outputs, 0x16xx) and TxPDOs (inputs, 0x1Axx),
/// each in assignment order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Mapping {
    /// Output entries, in image order.
    pub outputs: Vec<PdoEntry>,
    /// Input entries, in image order.
    pub inputs: Vec<PdoEntry>,
}

impl Mapping {
    /// Byte offset and length of object `index:sub` in `entries`, if mapped on a byte boundary.
    fn find(entries: &[PdoEntry], index: u16, sub: u8) -> Option<(usize, usize)> {
        let mut bit = 0usize;
        for e in entries {
            if e.index == index && e.sub == sub {
                return (bit.is_multiple_of(8) && e.bits.is_multiple_of(8))
                    .then_some((bit / 8, usize::from(e.bits) / 8));
            }
            bit += usize::from(e.bits);
        }
        None
    }

    /// Total length of `entries` in bytes (rounded up).
    fn bytes(entries: &[PdoEntry]) -> usize {
        entries
            .iter()
            .map(|e| usize::from(e.bits))
            .sum::<usize>()
            .div_ceil(8)
    }
}

/// Finds a required object of `width` bytes or names what is missing.
fn required(
    device: &str,
    entries: &[PdoEntry],
    index: u16,
    sub: u8,
    width: usize,
    name: &str,
) -> crate::Result<usize> {
    match Mapping::find(entries, index, sub) {
        Some((offset, w)) if w == width => Ok(offset),
        Some((_, w)) => Err(Error::BadDeviceValue {
            device: device.to_string(),
            what: format!("width of mapped {name} {index:#06x}:{sub}, bytes"),
            value: w as i64,
            allowed: "the object's standard width",
        }),
        None => Err(Error::BadDeviceValue {
            device: device.to_string(),
            what: format!("mapped {name} {index:#06x}:{sub}"),
            value: 0,
            allowed: "the object mapped on a byte boundary",
        }),
    }
}

/// Finds an optional object of `width` bytes.
fn optional(entries: &[PdoEntry], index: u16, sub: u8, width: usize) -> Option<usize> {
    Mapping::find(entries, index, sub).and_then(|(o, w)| (w == width).then_some(o))
}

/// Where a CiA 402 drive's objects sit in its images, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveLayout {
    /// 0x6041 statusword (u16), inputs.
    pub statusword: usize,
    /// 0x6064 position actual value (i32), inputs.
    pub position: usize,
    /// 0x606C velocity actual value (i32), inputs, if mapped.
    pub velocity: Option<usize>,
    /// 0x6077 torque actual value (i16), inputs, if mapped.
    pub torque: Option<usize>,
    /// 0x6040 controlword (u16), outputs.
    pub controlword: usize,
    /// 0x607A target position (i32), outputs.
    pub target: usize,
    /// 0x6060 modes of operation (i8), outputs, if mapped (then written with CSP every cycle).
    pub mode: Option<usize>,
    /// Length of the inputs, bytes.
    pub inputs_len: usize,
    /// Length of the outputs, bytes.
    pub outputs_len: usize,
}

impl DriveLayout {
    /// The layout of `mapping`, which must carry the statusword, the actual position, the
    /// controlword and the target position.
    ///
    /// # Errors
    /// [`Error::BadDeviceValue`] naming `device` and the missing object.
    pub fn from_mapping(device: &str, mapping: &Mapping) -> crate::Result<Self> {
        let (i, o) = (&mapping.inputs, &mapping.outputs);
        Ok(Self {
            statusword: required(device, i, 0x6041, 0, 2, "statusword")?,
            position: required(device, i, 0x6064, 0, 4, "position actual value")?,
            velocity: optional(i, 0x606C, 0, 4),
            torque: optional(i, 0x6077, 0, 2),
            controlword: required(device, o, 0x6040, 0, 2, "controlword")?,
            target: required(device, o, 0x607A, 0, 4, "target position")?,
            mode: optional(o, 0x6060, 0, 1),
            inputs_len: Mapping::bytes(i),
            outputs_len: Mapping::bytes(o),
        })
    }
}

/// Where the F/T sensor's objects sit in its inputs, in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorLayout {
    /// 0x6000:01..06 Fx Fy Fz Tx Ty Tz (i32 counts).
    pub counts: [usize; 6],
    /// 0x6010 status (u16), 0 when valid.
    pub status: usize,
    /// 0x6020 sample counter (u16), if mapped.
    pub counter: Option<usize>,
    /// Length of the inputs, bytes.
    pub inputs_len: usize,
}

impl SensorLayout {
    /// The layout of `mapping`, which must carry the six channels and the status.
    ///
    /// # Errors
    /// [`Error::BadDeviceValue`] naming `device` and the missing object.
    pub fn from_mapping(device: &str, mapping: &Mapping) -> crate::Result<Self> {
        let i = &mapping.inputs;
        let mut counts = [0; 6];
        for (k, c) in counts.iter_mut().enumerate() {
            *c = required(device, i, 0x6000, k as u8 + 1, 4, "wrench channel")?;
        }
        Ok(Self {
            counts,
            status: required(device, i, 0x6010, 0, 2, "status")?,
            counter: optional(i, 0x6020, 0, 2),
            inputs_len: Mapping::bytes(i),
        })
    }
}

fn read<const N: usize>(bytes: &[u8], at: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(src) = bytes.get(at..at + N) {
        out.copy_from_slice(src);
    }
    out
}

fn write(bytes: &mut [u8], at: usize, value: &[u8]) {
    if let Some(dst) = bytes.get_mut(at..at + value.len()) {
        dst.copy_from_slice(value);
    }
}

/// One drive's inputs of one cycle, raw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveInputs {
    /// 0x6041.
    pub statusword: u16,
    /// 0x6064, counts.
    pub position: i32,
    /// 0x606C, counts/s (0 when not mapped).
    pub velocity: i32,
    /// 0x6077, per mille of rated torque (0 when not mapped).
    pub torque: i16,
}

/// CSP mode of operation (0x6060 = 8).
pub use iaac_proto::cia402::MODE_CSP;

impl DriveLayout {
    /// Decodes a drive's inputs.
    pub fn decode(&self, inputs: &[u8]) -> DriveInputs {
        DriveInputs {
            statusword: u16::from_le_bytes(read(inputs, self.statusword)),
            position: i32::from_le_bytes(read(inputs, self.position)),
            velocity: self
                .velocity
                .map_or(0, |o| i32::from_le_bytes(read(inputs, o))),
            torque: self
                .torque
                .map_or(0, |o| i16::from_le_bytes(read(inputs, o))),
        }
    }

    /// Encodes a drive's outputs: controlword, target position (counts) and, when mapped, the
    /// CSP mode of operation.
    pub fn encode(&self, outputs: &mut [u8], controlword: u16, target: i32) {
        write(outputs, self.controlword, &controlword.to_le_bytes());
        write(outputs, self.target, &target.to_le_bytes());
        if let Some(o) = self.mode {
            write(outputs, o, &MODE_CSP.to_le_bytes());
        }
    }
}

/// The sensor's inputs of one cycle, raw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SensorInputs {
    /// Fx … Tz, counts.
    pub counts: [i32; 6],
    /// Status, 0 when valid.
    pub status: u16,
    /// Sample counter (`None` when the sensor does not map one): it moves with every new
    /// sample, which is how the cycle tells a new reading from a repeated one.
    pub counter: Option<u16>,
}

impl SensorLayout {
    /// Decodes the sensor's inputs.
    pub fn decode(&self, inputs: &[u8]) -> SensorInputs {
        SensorInputs {
            counts: self.counts.map(|o| i32::from_le_bytes(read(inputs, o))),
            status: u16::from_le_bytes(read(inputs, self.status)),
            counter: self.counter.map(|o| u16::from_le_bytes(read(inputs, o))),
        }
    }
}

/// The count pattern of an invalid F/T sample (0x80000000): decoded as NaN so the safety
/// monitor's not-finite check catches it.
pub const INVALID_COUNTS: i32 = i32::MIN;

/// Scales of the devices' integers, read by SDO at bring-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Position counts per radian of each joint's output shaft.
    pub counts_per_rad: [f64; crate::JOINTS],
    /// F/T counts per N (0x2001).
    pub counts_per_newton: f64,
    /// F/T counts per N·m (0x2002).
    pub counts_per_newton_metre: f64,
}

impl Scales {
    /// Joint position in rad from counts.
    pub fn joint_rad(&self, joint: usize, counts: i32) -> f64 {
        f64::from(counts) / self.counts_per_rad[joint]
    }

    /// Joint position in counts from rad (rounded, saturated to i32).
    pub fn joint_counts(&self, joint: usize, rad: f64) -> i32 {
        // `as` saturates out-of-range floats and maps NaN to 0; the cycle never sends NaN.
        (rad * self.counts_per_rad[joint]).round() as i32
    }

    /// The wrench in N and N·m from counts; the invalid pattern reads as NaN.
    pub fn wrench(&self, counts: &[i32; 6]) -> [f64; 6] {
        core::array::from_fn(|k| {
            let per = if k < 3 {
                self.counts_per_newton
            } else {
                self.counts_per_newton_metre
            };
            if counts[k] == INVALID_COUNTS {
                f64::NAN
            } else {
                f64::from(counts[k]) / per
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(index: u16, sub: u8, bits: u8) -> PdoEntry {
        PdoEntry { index, sub, bits }
    }

    fn drive_mapping() -> Mapping {
        Mapping {
            outputs: vec![e(0x6040, 0, 16), e(0x607A, 0, 32), e(0x6060, 0, 8)],
            inputs: vec![
                e(0x6041, 0, 16),
                e(0x6064, 0, 32),
                e(0x606C, 0, 32),
                e(0x6077, 0, 16),
                e(0x6061, 0, 8),
                e(0x603F, 0, 16),
            ],
        }
    }

    #[test]
    fn raw_entries_decode_as_the_standard_packs_them() {
        assert_eq!(PdoEntry::from_raw(0x6041_0010), e(0x6041, 0, 16));
        assert_eq!(PdoEntry::from_raw(0x6000_0320), e(0x6000, 3, 32));
    }

    #[test]
    fn drive_offsets_follow_the_mapping_order() {
        let l = DriveLayout::from_mapping("drive 1", &drive_mapping()).unwrap();
        assert_eq!(
            (l.statusword, l.position, l.velocity, l.torque),
            (0, 2, Some(6), Some(10))
        );
        assert_eq!((l.controlword, l.target, l.mode), (0, 2, Some(6)));
        assert_eq!((l.inputs_len, l.outputs_len), (15, 7));
        // A remapped drive (target first, padding before the statusword) moves the offsets.
        let m = Mapping {
            outputs: vec![e(0x607A, 0, 32), e(0x6040, 0, 16)],
            inputs: vec![e(0, 0, 8), e(0x6064, 0, 32), e(0x6041, 0, 16)],
        };
        let l = DriveLayout::from_mapping("drive 1", &m).unwrap();
        assert_eq!(
            (l.statusword, l.position, l.controlword, l.target, l.mode),
            (5, 1, 4, 0, None)
        );
    }

    #[test]
    fn a_missing_or_misaligned_object_is_named() {
        let mut m = drive_mapping();
        m.outputs.remove(1);
        let err = DriveLayout::from_mapping("drive 4", &m).unwrap_err();
        assert!(err.to_string().contains("drive 4"), "{err}");
        assert!(err.to_string().contains("0x607a"), "{err}");
        let m = Mapping {
            outputs: vec![e(0x6040, 0, 16), e(0x607A, 0, 32)],
            inputs: vec![e(0x2000, 1, 4), e(0x6041, 0, 16), e(0x6064, 0, 32)],
        };
        assert!(
            DriveLayout::from_mapping("d", &m).is_err(),
            "statusword off a byte boundary"
        );
    }

    #[test]
    fn drive_round_trip_in_counts() {
        let l = DriveLayout::from_mapping("d", &drive_mapping()).unwrap();
        let mut out = [0u8; 7];
        l.encode(&mut out, 0x000F, -123_456);
        assert_eq!(out, [0x0F, 0, 0xC0, 0x1D, 0xFE, 0xFF, 8]);
        let mut inp = [0u8; 15];
        inp[..2].copy_from_slice(&0x1237u16.to_le_bytes());
        inp[2..6].copy_from_slice(&(-5i32).to_le_bytes());
        inp[6..10].copy_from_slice(&77i32.to_le_bytes());
        inp[10..12].copy_from_slice(&(-3i16).to_le_bytes());
        let d = l.decode(&inp);
        assert_eq!(
            d,
            DriveInputs {
                statusword: 0x1237,
                position: -5,
                velocity: 77,
                torque: -3
            }
        );
        // A short image decodes as zeros instead of panicking.
        assert_eq!(l.decode(&inp[..4]).position, 0);
    }

    #[test]
    fn sensor_counts_scale_to_newtons_and_the_invalid_pattern_is_nan() {
        let m = Mapping {
            outputs: vec![],
            inputs: (1..=6)
                .map(|s| e(0x6000, s, 32))
                .chain([e(0x6010, 0, 16), e(0x6020, 0, 16)])
                .collect(),
        };
        let l = SensorLayout::from_mapping("ft", &m).unwrap();
        assert_eq!(l.counts, [0, 4, 8, 12, 16, 20]);
        assert_eq!((l.status, l.counter, l.inputs_len), (24, Some(26), 28));
        let mut inp = [0u8; 28];
        for (k, v) in [-5000i32, 250, 0, 10, INVALID_COUNTS, 3].iter().enumerate() {
            inp[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
        }
        inp[26..28].copy_from_slice(&9u16.to_le_bytes());
        let s = l.decode(&inp);
        assert_eq!((s.status, s.counter), (0, Some(9)));
        let scales = Scales {
            counts_per_rad: [1.0; 7],
            counts_per_newton: 1000.0,
            counts_per_newton_metre: 100.0,
        };
        let w = scales.wrench(&s.counts);
        assert_eq!(&w[..4], &[-5.0, 0.25, 0.0, 0.1]);
        assert!(w[4].is_nan());
        assert_eq!(w[5], 0.03);
    }

    use proptest::strategy::Strategy as _;

    proptest::proptest! {
        /// Whatever order the drive maps its objects in (with padding between them), the
        /// layout computed from the mapping puts each value back where it was encoded.
        #[test]
        fn any_mapping_order_round_trips(
            order in proptest::sample::subsequence((0..6usize).collect::<Vec<_>>(), 6).prop_shuffle(),
            pad in 0u8..3,
            sw in proptest::num::u16::ANY,
            pos in proptest::num::i32::ANY,
            vel in proptest::num::i32::ANY,
            cw in proptest::num::u16::ANY,
            target in proptest::num::i32::ANY,
        ) {
            let inputs_all = [e(0x6041, 0, 16), e(0x6064, 0, 32), e(0x606C, 0, 32), e(0x6077, 0, 16), e(0x6061, 0, 8), e(0x603F, 0, 16)];
            let mut inputs: Vec<PdoEntry> = Vec::new();
            for &i in &order {
                for _ in 0..pad {
                    inputs.push(e(0, 0, 8)); // a byte of padding
                }
                inputs.push(inputs_all[i]);
            }
            let outputs = if pad % 2 == 0 {
                vec![e(0x6040, 0, 16), e(0x607A, 0, 32), e(0x6060, 0, 8)]
            } else {
                vec![e(0x6060, 0, 8), e(0x607A, 0, 32), e(0x6040, 0, 16)]
            };
            let l = DriveLayout::from_mapping("d", &Mapping { outputs, inputs }).unwrap();
            // Build an input image by hand at the computed offsets and decode it.
            let mut img = vec![0u8; l.inputs_len];
            img[l.statusword..l.statusword + 2].copy_from_slice(&sw.to_le_bytes());
            img[l.position..l.position + 4].copy_from_slice(&pos.to_le_bytes());
            let v = l.velocity.unwrap();
            img[v..v + 4].copy_from_slice(&vel.to_le_bytes());
            let d = l.decode(&img);
            proptest::prop_assert_eq!((d.statusword, d.position, d.velocity), (sw, pos, vel));
            let mut out = vec![0u8; l.outputs_len];
            l.encode(&mut out, cw, target);
            proptest::prop_assert_eq!(u16::from_le_bytes([out[l.controlword], out[l.controlword + 1]]), cw);
            proptest::prop_assert_eq!(i32::from_le_bytes(out[l.target..l.target + 4].try_into().unwrap()), target);
            proptest::prop_assert_eq!(out[l.mode.unwrap()] as i8, MODE_CSP);
        }
    }

    #[test]
    fn joint_counts_round_trip() {
        let per = f64::from(1u32 << 19) / std::f64::consts::TAU;
        let s = Scales {
            counts_per_rad: [per; 7],
            counts_per_newton: 1.0,
            counts_per_newton_metre: 1.0,
        };
        let c = s.joint_counts(3, -1.234_5);
        assert_eq!(c, (-1.234_5 * per).round() as i32);
        assert!((s.joint_rad(3, c) - -1.234_5).abs() < 1.0 / per);
    }
}
