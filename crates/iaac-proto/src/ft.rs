//! The iaac six-axis force/torque sensor's own objects (vendor-specific, outside any device
//! profile) and its status bits: what the emulated sensor serves and the engine reads.

/// Object indices.
pub mod object {
    /// 0x2000 calibration matrix (record of 36 REAL32, row-major), applied to the wrench before
    /// scaling.
    pub const CALIBRATION: u16 = 0x2000;
    /// 0x2001 counts per N of the force channels (u32).
    pub const COUNTS_PER_NEWTON: u16 = 0x2001;
    /// 0x2002 counts per N·m of the torque channels (u32).
    pub const COUNTS_PER_NEWTON_METRE: u16 = 0x2002;
    /// 0x2010 bias command (u8, write only): 1 tares, 0 clears the tare.
    pub const BIAS_COMMAND: u16 = 0x2010;
    /// 0x2011 tare value (record of 6 REAL32, N and N·m).
    pub const TARE_VALUE: u16 = 0x2011;
    /// 0x2012 tare active (u8).
    pub const TARE_ACTIVE: u16 = 0x2012;
    /// 0x2020 rated force range (REAL32), N.
    pub const FORCE_RANGE: u16 = 0x2020;
    /// 0x2021 rated torque range (REAL32), N·m.
    pub const TORQUE_RANGE: u16 = 0x2021;
    /// 0x6000 wrench (record): :01 … :06 Fx Fy Fz Tx Ty Tz (i32 counts), TxPDO.
    pub const WRENCH: u16 = 0x6000;
    /// 0x6010 status (u16), TxPDO: 0 when valid, else [`super::status`] bits.
    pub const STATUS: u16 = 0x6010;
    /// 0x6020 sample counter (u16), TxPDO: moves with every new sample (wraps).
    pub const SAMPLE_COUNTER: u16 = 0x6020;
}

/// Bits of the status word 0x6010. A healthy sensor reports 0, so the status carries faults only.
pub mod status {
    /// A channel is beyond the rated range (the reading is clamped to full scale).
    pub const OVER_RANGE: u16 = 1 << 0;
    /// The data are invalid (the NaN-like pattern [`super::INVALID_COUNTS`] on every channel).
    pub const INVALID: u16 = 1 << 1;
    /// The gauges are saturated (every channel pinned at ±0x7FFFFFFF).
    pub const SATURATED: u16 = 1 << 2;
    /// Summary: any fault bit above is set.
    pub const ERROR: u16 = 1 << 15;
}

/// The NaN-like count pattern of an invalid sample (0x80000000).
pub const INVALID_COUNTS: i32 = i32::MIN;

/// The CiA 301 emergency error codes the sensor sends ([`crate::emergency`]).
pub mod error_code {
    /// Device hardware, sensor overload: a channel beyond its rated range (its status shows
    /// [`super::status::OVER_RANGE`]).
    pub const OVERLOAD: u16 = 0x5530;
    /// Generic error: another fault bit of the status (invalid data, saturated gauges).
    pub const GENERIC: u16 = 0x1000;
}
