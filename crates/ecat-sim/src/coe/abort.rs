//! SDO abort codes (ETG.1000.6 Table 41) the server sends, and the neighbours it does not.

// The whole table stays, the codes the server never sends beside those it does.
#![allow(dead_code)]

/// Toggle bit not changed.
pub const TOGGLE_BIT: u32 = 0x0503_0000;
/// SDO protocol timeout.
pub const TIMEOUT: u32 = 0x0504_0000;
/// Client/server command specifier not valid or unknown.
pub const INVALID_COMMAND: u32 = 0x0504_0001;
/// Out of memory.
pub const OUT_OF_MEMORY: u32 = 0x0504_0005;
/// Unsupported access to an object (e.g. complete access).
pub const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
/// Attempt to read a write-only object.
pub const WRITE_ONLY: u32 = 0x0601_0001;
/// Attempt to write a read-only object.
pub const READ_ONLY: u32 = 0x0601_0002;
/// Subindex cannot be written, subindex 0 must be 0 for write access.
pub const SUB0_MUST_BE_ZERO: u32 = 0x0601_0003;
/// The object does not exist in the object dictionary.
pub const NO_OBJECT: u32 = 0x0602_0000;
/// The object cannot be mapped into the PDO.
pub const CANNOT_MAP: u32 = 0x0604_0041;
/// The number and length of the objects to be mapped would exceed the PDO length.
pub const PDO_TOO_LONG: u32 = 0x0604_0042;
/// Data type does not match, length of service parameter does not match.
pub const LENGTH_MISMATCH: u32 = 0x0607_0010;
/// Data type does not match, length of service parameter too high.
pub const LENGTH_TOO_HIGH: u32 = 0x0607_0012;
/// Data type does not match, length of service parameter too low.
pub const LENGTH_TOO_LOW: u32 = 0x0607_0013;
/// Subindex does not exist.
pub const NO_SUBINDEX: u32 = 0x0609_0011;
/// Value range of parameter exceeded (only for write access).
pub const VALUE_RANGE: u32 = 0x0609_0030;
/// General error.
pub const GENERAL: u32 = 0x0800_0000;
/// Data cannot be transferred or stored because of the present device state.
pub const DEVICE_STATE: u32 = 0x0800_0022;
