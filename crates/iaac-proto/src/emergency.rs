//! The CoE emergency (ETG.1000.6 §5.6.4): the mailbox message a SubDevice sends on its own when
//! a fault appears, and again with the code 0x0000 when the fault is cleared ("error reset or
//! no error", CiA 301 §7.2.7.3.2). Its eight data bytes follow the CoE header: the CiA 301
//! error code (u16), the error register 0x1001 (u8, CiA 301 §7.5.2.2) and five manufacturer
//! bytes. The devices of the arm send the codes of [`crate::cia402::error_code`] (drives) and
//! [`crate::ft::error_code`] (the F/T sensor); [`describe`] gives the CiA 301 meaning of any.

use crate::cia402::error_code as drive;
use crate::ft::error_code as sensor;

/// The CoE service number of an emergency (the top nibble of the CoE header).
pub const COE_SERVICE: u8 = 1;

/// "Error reset or no error": the fault that was reported is gone.
pub const NO_ERROR: u16 = 0x0000;

/// Bits of the error register 0x1001 (CiA 301 §7.5.2.2).
pub mod register {
    /// Generic error: set whenever any error is present.
    pub const GENERIC: u8 = 1 << 0;
    /// Current.
    pub const CURRENT: u8 = 1 << 1;
    /// Voltage.
    pub const VOLTAGE: u8 = 1 << 2;
    /// Temperature.
    pub const TEMPERATURE: u8 = 1 << 3;
    /// Communication error (overrun, error state).
    pub const COMMUNICATION: u8 = 1 << 4;
    /// Device profile specific.
    pub const PROFILE: u8 = 1 << 5;
    /// Manufacturer specific.
    pub const MANUFACTURER: u8 = 1 << 7;
}

/// The error register a device shows with `code` in force: nothing without an error, the
/// generic bit with any, plus the class bit of the code's class (communication for 0x75xx and
/// 0x81xx, current 0x2xxx, voltage 0x3xxx, temperature 0x4xxx).
pub const fn error_register(code: u16) -> u8 {
    if code == NO_ERROR {
        return 0;
    }
    let class = match code >> 12 {
        0x2 => register::CURRENT,
        0x3 => register::VOLTAGE,
        0x4 => register::TEMPERATURE,
        _ if code >> 8 == 0x75 || code >> 8 == 0x81 => register::COMMUNICATION,
        _ => 0,
    };
    register::GENERIC | class
}

/// One emergency: what follows the 2-byte CoE header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Emergency {
    /// The CiA 301 error code (0x0000: the error is reset).
    pub code: u16,
    /// The error register 0x1001 as it stood when the emergency was sent.
    pub register: u8,
    /// The five manufacturer-specific bytes (each device's meaning: crates/ecat-sim/DEVICES.md).
    pub data: [u8; 5],
}

impl Emergency {
    /// Length of the data after the CoE header.
    pub const LEN: usize = 8;

    /// The eight bytes on the wire (little-endian code first).
    pub fn to_bytes(self) -> [u8; 8] {
        let c = self.code.to_le_bytes();
        let d = self.data;
        [c[0], c[1], self.register, d[0], d[1], d[2], d[3], d[4]]
    }

    /// The emergency in `bytes` (the data after the CoE header); `None` if fewer than eight.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        let b = bytes.get(..Self::LEN)?;
        Some(Emergency {
            code: u16::from_le_bytes([b[0], b[1]]),
            register: b[2],
            data: [b[3], b[4], b[5], b[6], b[7]],
        })
    }

    /// The CiA 301 meaning of the code ([`describe`]).
    pub fn meaning(&self) -> &'static str {
        describe(self.code)
    }
}

/// The meaning of an emergency error code: the codes the arm's devices send by their name,
/// any other by its CiA 301 class (§7.2.7.3.2, the table of emergency error codes).
pub fn describe(code: u16) -> &'static str {
    match code {
        NO_ERROR => "error reset or no error",
        drive::GENERIC => "generic error",
        drive::FOLLOWING_ERROR => "following error",
        drive::COMMUNICATION => "communication",
        sensor::OVERLOAD => "device hardware: sensor overload",
        _ => describe_class(code),
    }
}

/// The CiA 301 class of a code, from its top digits.
fn describe_class(code: u16) -> &'static str {
    match code >> 8 {
        0x10 => "generic error",
        0x20..=0x2F => "current",
        0x30..=0x3F => "voltage",
        0x40..=0x4F => "temperature",
        0x50..=0x5F => "device hardware",
        0x60..=0x6F => "device software",
        0x70..=0x7F => "additional modules",
        0x81 => "monitoring: communication",
        0x82 => "monitoring: protocol error",
        0x80..=0x8F => "monitoring",
        0x90..=0x9F => "external error",
        0xF0..=0xFE => "additional functions",
        0xFF => "device specific",
        _ => "unknown",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_emergency_is_code_register_and_five_bytes_little_endian() {
        let e = Emergency {
            code: 0x8611,
            register: 0x01,
            data: [1, 2, 3, 4, 5],
        };
        assert_eq!(e.to_bytes(), [0x11, 0x86, 0x01, 1, 2, 3, 4, 5]);
        assert_eq!(Emergency::parse(&e.to_bytes()), Some(e));
        assert_eq!(Emergency::parse(&[0; 7]), None);
    }

    #[test]
    fn the_codes_are_cia_402s_and_cia_301s() {
        // Written out as CiA 402-2's and CiA 301's tables print them, not from the constants.
        assert_eq!(drive::FOLLOWING_ERROR, 0x8611);
        assert_eq!(drive::COMMUNICATION, 0x7500);
        assert_eq!(sensor::OVERLOAD, 0x5530);
        assert_eq!(describe(0x0000), "error reset or no error");
        assert_eq!(describe(0x8611), "following error");
        assert_eq!(describe(0x7500), "communication");
        assert_eq!(describe(0x5530), "device hardware: sensor overload");
        assert_eq!(describe(0x2310), "current");
        assert_eq!(describe(0x8130), "monitoring: communication");
        assert_eq!(describe(0x0042), "unknown");
    }

    #[test]
    fn the_register_has_the_generic_bit_with_any_error() {
        assert_eq!(error_register(NO_ERROR), 0);
        assert_eq!(error_register(0x8611), register::GENERIC);
        assert_eq!(error_register(0x7500), 0x11);
        assert_eq!(error_register(0x8130), 0x11);
        assert_eq!(error_register(0x2310), 0x03);
        assert_eq!(error_register(0x5530), register::GENERIC);
    }
}
