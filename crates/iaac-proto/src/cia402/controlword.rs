//! The controlword (object 0x6040): its [`bit`]s, and the [`command`]s of the power state
//! machine made of them.
//!
//! The two are kept apart on purpose: `bit::SWITCH_ON` is bit 0 (0x0001), `command::SWITCH_ON`
//! is the whole word 0x0007 that makes a drive take transition 3. A drive decodes the bits; a
//! MainDevice sends commands.

/// The controlword's bits (CiA 402-2 Table "controlword", ETG.6010 §5.2).
pub mod bit {
    /// Bit 0, switch on.
    pub const SWITCH_ON: u16 = 1 << 0;
    /// Bit 1, enable voltage.
    pub const ENABLE_VOLTAGE: u16 = 1 << 1;
    /// Bit 2, quick stop — active low: 0 asks for a quick stop.
    pub const QUICK_STOP: u16 = 1 << 2;
    /// Bit 3, enable operation.
    pub const ENABLE_OPERATION: u16 = 1 << 3;
    /// Bit 7, fault reset: acts on its rising edge.
    pub const FAULT_RESET: u16 = 1 << 7;
    /// Bit 8, halt.
    pub const HALT: u16 = 1 << 8;
}

/// The power state machine's commands as the words a MainDevice writes (CiA 402-2 Table
/// "command coding"; the transitions are those of the power state machine, numbered as there).
pub mod command {
    /// Shutdown (transitions 2, 6, 8): → ready to switch on.
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on (transition 3): ready to switch on → switched on.
    pub const SWITCH_ON: u16 = 0x0007;
    /// Disable operation (transition 5): operation enabled → switched on. The same word as
    /// [`SWITCH_ON`]; which one it is depends on the state it reaches.
    pub const DISABLE_OPERATION: u16 = 0x0007;
    /// Enable operation (transitions 4, 16): switched on → operation enabled.
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage (transitions 7, 9, 10, 12): → switch on disabled.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop (transitions 7, 10, 11): operation enabled → quick stop active; ready to
    /// switch on or switched on → switch on disabled.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset (transition 15): fault → switch on disabled, on the rising edge of bit 7.
    pub const FAULT_RESET: u16 = 0x0080;
}
