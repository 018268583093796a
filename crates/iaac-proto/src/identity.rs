//! The identities (object 0x1018, and the SII header) of the iaac arm's devices: what the
//! emulator's devices carry and what the engine's bring-up expects at each line position.

/// Vendor id of every iaac device ("iaac").
pub const VENDOR_ID: u32 = 0x000A_1AAC;
/// Product code of the joint drive (seven on the line, joints 0 … 6).
pub const DRIVE_PRODUCT: u32 = 0x0000_0402;
/// Product code of the six-axis force/torque sensor (last on the line).
pub const FT_PRODUCT: u32 = 0x0000_0006;
/// Revision number of both.
pub const REVISION: u32 = 1;
