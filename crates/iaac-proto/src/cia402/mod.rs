//! The CiA 402 drive profile (IEC 61800-7-201; ETG.6010 for EtherCAT) as the project uses it:
//! the objects, cyclic synchronous position mode, the controlword and its commands, the
//! statusword and the power state it encodes, and the error codes the emulated drive reports.

pub mod controlword;
pub mod object;
mod state;
pub mod statusword;

#[cfg(test)]
mod tests;

pub use state::PowerState;

/// 0x6060 mode of operation: cyclic synchronous position (CSP).
pub const MODE_CSP: i8 = 8;

/// The 0x6502 "supported drive modes" word of a drive that supports only CSP.
pub const SUPPORTED_MODES_CSP: u32 = 1 << (MODE_CSP as u32 - 1);

/// Error codes of 0x603F (CiA 402-2 Annex "error codes", the ones the project uses).
pub mod error_code {
    /// Generic error: a fault without a more specific code.
    pub const GENERIC: u16 = 0x1000;
    /// Communication (CiA 402-2's 0x7500): the SM watchdog expired, or a fatal sync error
    /// took the drive out of OP, while it produced torque.
    pub const COMMUNICATION: u16 = 0x7500;
    /// Following error.
    pub const FOLLOWING_ERROR: u16 = 0x8611;
}
