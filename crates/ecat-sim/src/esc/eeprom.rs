//! The SII EEPROM interface (ETG.1000.4 §6.4, registers 0x0500–0x050F): the MainDevice writes a
//! command and a word address into 0x0502/0x0504 and reads 4 or 8 bytes of data from 0x0508.
//! The content is plain 16-bit words given at construction (the SII image).
//!
//! 0x0502 control/status: bit 0 write enable (only valid in the same frame as a write command),
//! bit 6 read size (1 = 8 bytes), bits 8–10 command (1 read, 2 write, 4 reload), bit 13 command
//! error, bit 14 write-enable error, bit 15 busy. Commands complete immediately.

/// Offset of the EEPROM interface in the register space.
pub const EEPROM_BASE: usize = 0x0500;
/// Bytes of the EEPROM interface.
pub const EEPROM_REGS: usize = 16;
const CMD_READ: u16 = 0x0100;
const CMD_WRITE: u16 = 0x0200;
const CMD_RELOAD: u16 = 0x0400;
const READ_8_BYTES: u16 = 0x0040;
const ERR_COMMAND: u16 = 0x2000;
const ERR_WRITE_ENABLE: u16 = 0x4000;

/// The SII EEPROM behind the interface.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Eeprom {
    words: Vec<u16>,
    read_8: bool,
    errors: u16,
}

impl Eeprom {
    /// An EEPROM holding `words`, delivering 8 bytes per read when `read_8` (else 4).
    pub fn new(words: Vec<u16>, read_8: bool) -> Self {
        Self {
            words,
            read_8,
            errors: 0,
        }
    }

    /// The content.
    pub fn words(&self) -> &[u16] {
        &self.words
    }

    /// The word at `address`; reads past the end return 0xFFFF like an erased EEPROM.
    pub fn word(&self, address: usize) -> u16 {
        self.words.get(address).copied().unwrap_or(0xFFFF)
    }

    /// The status word shown in 0x0502 when idle.
    pub fn status(&self) -> u16 {
        (if self.read_8 { READ_8_BYTES } else { 0 }) | self.errors
    }

    /// Initialise the register window at power-on.
    pub fn reset_regs(&mut self, regs: &mut [u8]) {
        self.errors = 0;
        regs[..EEPROM_REGS].fill(0);
        regs[2..4].copy_from_slice(&self.status().to_le_bytes());
    }

    /// The MainDevice wrote into the control word: run the command it holds. `regs` is the
    /// 16-byte window at 0x0500 with the bytes just written.
    pub fn control_written(&mut self, regs: &mut [u8]) {
        let control = u16::from_le_bytes([regs[2], regs[3]]);
        let command = control & 0x0700;
        let address = u32::from_le_bytes([regs[4], regs[5], regs[6], regs[7]]) as usize;
        match command {
            0 => {
                // Writing zeros acknowledges errors (ETG: error bits clear on a new command).
                self.errors = 0;
            }
            CMD_READ => {
                self.errors = 0;
                let n = if self.read_8 { 4 } else { 2 };
                for k in 0..n {
                    let w = self.word(address + k);
                    regs[8 + 2 * k..10 + 2 * k].copy_from_slice(&w.to_le_bytes());
                }
            }
            CMD_WRITE => {
                if control & 1 == 0 {
                    self.errors = ERR_WRITE_ENABLE;
                } else if address < self.words.len() {
                    self.errors = 0;
                    self.words[address] = u16::from_le_bytes([regs[8], regs[9]]);
                } else {
                    self.errors = ERR_COMMAND;
                }
            }
            CMD_RELOAD => self.errors = 0,
            _ => self.errors = ERR_COMMAND,
        }
        regs[2..4].copy_from_slice(&self.status().to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn regs_with(control: u16, address: u32) -> [u8; 16] {
        let mut r = [0u8; 16];
        r[2..4].copy_from_slice(&control.to_le_bytes());
        r[4..8].copy_from_slice(&address.to_le_bytes());
        r
    }

    #[test]
    fn reads_eight_or_four_bytes() {
        let mut e = Eeprom::new((0..10).map(|i| 0x1100 + i).collect(), true);
        let mut r = regs_with(0x0100, 3);
        e.control_written(&mut r);
        assert_eq!(&r[8..16], &[0x03, 0x11, 0x04, 0x11, 0x05, 0x11, 0x06, 0x11]);
        assert_eq!(u16::from_le_bytes([r[2], r[3]]), 0x0040);
        let mut e4 = Eeprom::new(vec![1, 2, 3], false);
        let mut r = regs_with(0x0100, 2);
        e4.control_written(&mut r);
        assert_eq!(&r[8..12], &[3, 0, 0xFF, 0xFF]);
        assert_eq!(&r[12..16], &[0, 0, 0, 0]);
        assert_eq!(u16::from_le_bytes([r[2], r[3]]), 0);
    }

    #[test]
    fn write_is_refused_unless_enabled() {
        let mut e = Eeprom::new(vec![0; 4], true);
        let mut r = regs_with(0x0200, 1);
        r[8] = 0x34;
        r[9] = 0x12;
        e.control_written(&mut r);
        assert_eq!(e.words()[1], 0);
        assert_eq!(
            u16::from_le_bytes([r[2], r[3]]) & ERR_WRITE_ENABLE,
            ERR_WRITE_ENABLE
        );
        let mut r = regs_with(0x0201, 1);
        r[8] = 0x34;
        r[9] = 0x12;
        e.control_written(&mut r);
        assert_eq!(e.words()[1], 0x1234);
        assert_eq!(u16::from_le_bytes([r[2], r[3]]), 0x0040);
        let mut r = regs_with(0x0700, 1);
        e.control_written(&mut r);
        assert_eq!(u16::from_le_bytes([r[2], r[3]]) & ERR_COMMAND, ERR_COMMAND);
    }
}
