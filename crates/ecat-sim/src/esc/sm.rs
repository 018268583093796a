//! SyncManagers (ETG.1000.4 §6.7; registers 0x0800 + 8·n): the mailbox handshake of SM0
//! (MainDevice → SubDevice) and SM1 (SubDevice → MainDevice), the buffered process-data
//! SyncManagers, and the SM watchdog timing (0x0400 divider, 0x0420 process-data time).
//!
//! Register layout per SyncManager: 0 physical start (u16), 2 length (u16), 4 control
//! (bits 0–1 mode: 00 buffered, 10 mailbox; bits 2–3 direction: 00 read by ECAT, 01 written by
//! ECAT; bit 6 watchdog enable), 5 status (bit 3 mailbox full), 6 activate (bit 0 enable, bit 1
//! repeat request), 7 PDI control (bit 1 repeat acknowledge).

use iaac_proto::ethercat::sync_manager;

/// Base register of SyncManager 0.
pub const SM_BASE: usize = sync_manager::BASE as usize;
/// Register bytes per SyncManager.
pub const SM_STRIDE: usize = sync_manager::STRIDE as usize;
/// SyncManagers the emulated ESC has.
pub const SM_COUNT: usize = 8;
/// Status bit: mailbox full.
pub const STATUS_MAILBOX_FULL: u8 = sync_manager::STATUS_MAILBOX_FULL;
/// Activate bit: enable.
pub const ACTIVATE_ENABLE: u8 = 0x01;
/// Activate bit: repeat request (toggled by the MainDevice).
pub const ACTIVATE_REPEAT: u8 = 0x02;
/// PDI control bit: repeat acknowledge (toggled by the SubDevice to match the request).
pub const PDI_REPEAT_ACK: u8 = 0x02;
/// Control bit: watchdog enable.
pub const CONTROL_WATCHDOG: u8 = 0x40;

/// Operation mode of a SyncManager (control bits 0–1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Buffered (three-buffer) mode: process data.
    Buffered,
    /// Mailbox (single buffer, handshake) mode.
    Mailbox,
    /// A reserved code.
    Reserved,
}

/// Direction of a SyncManager (control bits 2–3), seen from the MainDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Read by the MainDevice (written by the application): inputs, SM1.
    Read,
    /// Written by the MainDevice: outputs, SM0.
    Write,
    /// A reserved code.
    Reserved,
}

/// The configuration of one SyncManager, decoded from its 8 register bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SmConfig {
    /// Physical start address.
    pub start: u16,
    /// Length in bytes.
    pub len: u16,
    /// Control byte.
    pub control: u8,
    /// Activate byte.
    pub activate: u8,
}

impl SmConfig {
    /// Decode from the 8 register bytes.
    pub fn from_regs(r: &[u8]) -> Self {
        Self {
            start: u16::from_le_bytes([r[0], r[1]]),
            len: u16::from_le_bytes([r[2], r[3]]),
            control: r[4],
            activate: r[6],
        }
    }

    /// Whether the SyncManager is enabled with a non-empty area.
    pub fn enabled(&self) -> bool {
        self.activate & ACTIVATE_ENABLE != 0 && self.len > 0
    }

    /// Operation mode.
    pub fn mode(&self) -> Mode {
        match self.control & 0x03 {
            0 => Mode::Buffered,
            2 => Mode::Mailbox,
            _ => Mode::Reserved,
        }
    }

    /// Direction.
    pub fn direction(&self) -> Direction {
        match (self.control >> 2) & 0x03 {
            0 => Direction::Read,
            1 => Direction::Write,
            _ => Direction::Reserved,
        }
    }

    /// Whether the SM watchdog is enabled on this SyncManager.
    pub fn watchdog(&self) -> bool {
        self.control & CONTROL_WATCHDOG != 0
    }

    /// First address past the area (clamped to the 64 KiB address space).
    pub fn end(&self) -> usize {
        (usize::from(self.start) + usize::from(self.len)).min(0x1_0000)
    }

    /// Length of the area inside the address space.
    pub fn area_len(&self) -> usize {
        self.end() - usize::from(self.start)
    }

    /// Whether `[addr, addr+len)` overlaps this SyncManager's area.
    pub fn overlaps(&self, addr: usize, len: usize) -> bool {
        self.enabled() && addr < self.end() && usize::from(self.start) < addr + len
    }

    /// Whether `[addr, addr+len)` contains the area's first byte.
    pub fn touches_first(&self, addr: usize, len: usize) -> bool {
        self.enabled() && addr <= usize::from(self.start) && usize::from(self.start) < addr + len
    }

    /// Whether `[addr, addr+len)` contains the area's last byte (the buffer-complete trigger).
    pub fn touches_last(&self, addr: usize, len: usize) -> bool {
        if !self.enabled() {
            return false;
        }
        let last = self.end() - 1;
        addr <= last && last < addr + len
    }
}

/// Check the mailbox SyncManagers for INIT → PRE-OP: SM0 mailbox/write and SM1 mailbox/read,
/// enabled, at least a mailbox header long, not overlapping.
pub fn check_mailbox(sm0: &SmConfig, sm1: &SmConfig) -> bool {
    let ok0 = sm0.enabled() && sm0.mode() == Mode::Mailbox && sm0.direction() == Direction::Write;
    let ok1 = sm1.enabled() && sm1.mode() == Mode::Mailbox && sm1.direction() == Direction::Read;
    ok0 && ok1
        && sm0.len >= 8
        && sm1.len >= 8
        && !sm0.overlaps(usize::from(sm1.start), usize::from(sm1.len))
}

/// The process-data SyncManagers do not match what the application maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdMismatch;

/// Check that exactly one enabled buffered SyncManager of `direction` has `len` bytes (or none
/// is needed when `len` is 0). Returns the index of that SyncManager.
pub fn check_process_data(
    sms: &[SmConfig; SM_COUNT],
    direction: Direction,
    len: usize,
) -> Result<Option<usize>, PdMismatch> {
    let mut found = None;
    for (i, sm) in sms.iter().enumerate() {
        if sm.enabled() && sm.mode() == Mode::Buffered && sm.direction() == direction {
            if found.is_some() {
                return Err(PdMismatch);
            }
            found = Some(i);
        }
    }
    match (found, len) {
        (None, 0) => Ok(None),
        (Some(i), l) if usize::from(sms[i].len) == l => Ok(Some(i)),
        _ => Err(PdMismatch),
    }
}

/// SM watchdog period in nanoseconds from the divider (0x0400) and the process-data watchdog
/// time (0x0420): one watchdog tick is (divider + 2) cycles of the 25 MHz ESC clock (40 ns).
/// `None` when the time is 0 (watchdog disabled).
pub fn watchdog_period_ns(divider: u16, time: u16) -> Option<u64> {
    if time == 0 {
        return None;
    }
    Some((u64::from(divider) + 2) * 40 * u64::from(time))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sm(start: u16, len: u16, control: u8, activate: u8) -> SmConfig {
        SmConfig {
            start,
            len,
            control,
            activate,
        }
    }

    #[test]
    fn decodes_registers() {
        let c = SmConfig::from_regs(&[0x00, 0x10, 0x80, 0x00, 0x26, 0x00, 0x01, 0x00]);
        assert_eq!(c, sm(0x1000, 128, 0x26, 1));
        assert_eq!(c.mode(), Mode::Mailbox);
        assert_eq!(c.direction(), Direction::Write);
        assert!(c.enabled() && !c.watchdog());
        assert!(c.touches_first(0x1000, 1) && !c.touches_first(0x1001, 10));
        assert!(c.touches_last(0x107F, 1) && !c.touches_last(0x1000, 127));
        assert!(sm(0x1100, 4, 0x64, 1).watchdog());
    }

    #[test]
    fn mailbox_check() {
        assert!(check_mailbox(
            &sm(0x1000, 128, 0x26, 1),
            &sm(0x1080, 128, 0x22, 1)
        ));
        assert!(!check_mailbox(
            &sm(0x1000, 128, 0x26, 0),
            &sm(0x1080, 128, 0x22, 1)
        ));
        assert!(!check_mailbox(
            &sm(0x1000, 128, 0x22, 1),
            &sm(0x1080, 128, 0x22, 1)
        ));
        assert!(!check_mailbox(
            &sm(0x1000, 128, 0x26, 1),
            &sm(0x1040, 128, 0x22, 1)
        ));
    }

    #[test]
    fn process_data_check() {
        let mut sms = [SmConfig::default(); SM_COUNT];
        assert_eq!(check_process_data(&sms, Direction::Write, 0), Ok(None));
        assert!(check_process_data(&sms, Direction::Write, 2).is_err());
        sms[2] = sm(0x1100, 2, 0x64, 1);
        assert_eq!(check_process_data(&sms, Direction::Write, 2), Ok(Some(2)));
        assert!(check_process_data(&sms, Direction::Write, 3).is_err());
        assert_eq!(check_process_data(&sms, Direction::Read, 0), Ok(None));
    }

    #[test]
    fn watchdog_period_default_is_100_ms() {
        assert_eq!(watchdog_period_ns(2498, 1000), Some(100_000_000));
        assert_eq!(watchdog_period_ns(2498, 0), None);
    }
}
