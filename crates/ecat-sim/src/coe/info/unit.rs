//! Unit codes of SDO Information's unit type (ETG.1000.6 §5.6.3.5), encoded as CiA 303-2 does:
//! byte 3 the decimal prefix (a signed power of ten), byte 2 the SI unit, byte 1 a denominator
//! unit (0: none), byte 0 reserved.

/// The SI unit code of the second (CiA 303-2).
const SECOND: u32 = 0x03;
/// The SI unit code of the newton (CiA 303-2).
const NEWTON_CODE: u32 = 0x21;

/// A unit word: `prefix` a power of ten, `unit` the CiA 303-2 code.
const fn code(prefix: i8, unit: u32) -> u32 {
    ((prefix as u8 as u32) << 24) | (unit << 16)
}

/// Nanoseconds (10⁻⁹ s).
pub const NANOSECOND: u32 = code(-9, SECOND);
/// Milliseconds (10⁻³ s).
pub const MILLISECOND: u32 = code(-3, SECOND);
/// Newtons.
pub const NEWTON: u32 = code(0, NEWTON_CODE);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_two_s_complement_powers_of_ten_in_the_top_byte() {
        assert_eq!(NANOSECOND, 0xF703_0000);
        assert_eq!(MILLISECOND, 0xFD03_0000);
        assert_eq!(NEWTON, 0x0021_0000);
    }
}
