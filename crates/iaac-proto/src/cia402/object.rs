//! Indices of the CiA 402 objects the project uses (ETG.6010 Table 6 names them; CiA 402-2
//! defines them). Subindex 0 unless a constant says otherwise.

/// 0x603F error code (u16): the last fault's code, 0 when none ([`super::error_code`]).
pub const ERROR_CODE: u16 = 0x603F;
/// 0x6040 controlword (u16), RxPDO: the MainDevice's command ([`super::controlword`]).
pub const CONTROLWORD: u16 = 0x6040;
/// 0x6041 statusword (u16), TxPDO: the drive's power state and flags ([`super::statusword`]).
pub const STATUSWORD: u16 = 0x6041;
/// 0x605A quick stop option code (i16).
pub const QUICK_STOP_OPTION_CODE: u16 = 0x605A;
/// 0x6060 modes of operation (i8), RxPDO: the mode asked for ([`super::MODE_CSP`]).
pub const MODES_OF_OPERATION: u16 = 0x6060;
/// 0x6061 modes of operation display (i8), TxPDO: the mode in effect.
pub const MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
/// 0x6062 position demand value (i32), counts.
pub const POSITION_DEMAND_VALUE: u16 = 0x6062;
/// 0x6064 position actual value (i32), TxPDO, counts.
pub const POSITION_ACTUAL_VALUE: u16 = 0x6064;
/// 0x6065 following error window (u32), counts.
pub const FOLLOWING_ERROR_WINDOW: u16 = 0x6065;
/// 0x6066 following error time out (u16), ms.
pub const FOLLOWING_ERROR_TIME_OUT: u16 = 0x6066;
/// 0x6067 position window (u32), counts: "target reached" within it.
pub const POSITION_WINDOW: u16 = 0x6067;
/// 0x606C velocity actual value (i32), TxPDO, counts/s.
pub const VELOCITY_ACTUAL_VALUE: u16 = 0x606C;
/// 0x6072 max torque (u16), per mille of the rated torque.
pub const MAX_TORQUE: u16 = 0x6072;
/// 0x6076 motor rated torque (u32), mN·m.
pub const MOTOR_RATED_TORQUE: u16 = 0x6076;
/// 0x6077 torque actual value (i16), TxPDO, per mille of the rated torque.
pub const TORQUE_ACTUAL_VALUE: u16 = 0x6077;
/// 0x607A target position (i32), RxPDO, counts: the CSP setpoint.
pub const TARGET_POSITION: u16 = 0x607A;
/// 0x607D software position limit (record): :01 min, :02 max position limit (i32), counts.
pub const SOFTWARE_POSITION_LIMIT: u16 = 0x607D;
/// 0x6080 max motor speed (u32), rpm.
pub const MAX_MOTOR_SPEED: u16 = 0x6080;
/// 0x6085 quick stop deceleration (u32), counts/s².
pub const QUICK_STOP_DECELERATION: u16 = 0x6085;
/// 0x608F position encoder resolution (record): :01 encoder increments per :02 motor
/// revolutions (u32 each).
pub const POSITION_ENCODER_RESOLUTION: u16 = 0x608F;
/// 0x6091 gear ratio (record): :01 motor revolutions per :02 shaft revolutions (u32 each).
pub const GEAR_RATIO: u16 = 0x6091;
/// 0x60C2 interpolation time period (record): :01 value (u8), :02 index (i8); the period is
/// value · 10^index s.
pub const INTERPOLATION_TIME_PERIOD: u16 = 0x60C2;
/// 0x60F4 following error actual value (i32), counts.
pub const FOLLOWING_ERROR_ACTUAL_VALUE: u16 = 0x60F4;
/// 0x6502 supported drive modes (u32): bit `mode − 1` set for each supported mode (bit 7 for
/// CSP).
pub const SUPPORTED_DRIVE_MODES: u16 = 0x6502;
