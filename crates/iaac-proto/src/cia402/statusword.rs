//! The statusword's bits (object 0x6041; CiA 402-2 Table "statusword", ETG.6010 §5.3). Bits 0–3,
//! 5 and 6 encode the power state ([`super::PowerState::from_statusword`]); the others are flags
//! beside it.

/// Bit 0, ready to switch on.
pub const READY_TO_SWITCH_ON: u16 = 1 << 0;
/// Bit 1, switched on.
pub const SWITCHED_ON: u16 = 1 << 1;
/// Bit 2, operation enabled.
pub const OPERATION_ENABLED: u16 = 1 << 2;
/// Bit 3, fault.
pub const FAULT: u16 = 1 << 3;
/// Bit 4, voltage enabled (the power stage has its supply; not part of the state).
pub const VOLTAGE_ENABLED: u16 = 1 << 4;
/// Bit 5, quick stop — active low: 0 while a quick stop is under way.
pub const QUICK_STOP: u16 = 1 << 5;
/// Bit 6, switch on disabled.
pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
/// Bit 7, warning.
pub const WARNING: u16 = 1 << 7;
/// Bit 9, remote: the controlword is in effect.
pub const REMOTE: u16 = 1 << 9;
/// Bit 10, target reached.
pub const TARGET_REACHED: u16 = 1 << 10;
/// Bit 11, internal limit active (a software position, velocity or torque limit).
pub const INTERNAL_LIMIT: u16 = 1 << 11;
/// Bit 12 in cyclic synchronous position mode: the drive follows the command value.
pub const FOLLOWS_COMMAND: u16 = 1 << 12;
/// Bit 13 in cyclic synchronous position mode: following error.
pub const FOLLOWING_ERROR: u16 = 1 << 13;
