//! The parameters of a joint drive: the joint's mechanics and electrics ([`JointParams`]) and the
//! drive's settable parameters behind its objects ([`DriveSettings`]), with the encoder
//! resolutions it accepts.
//!
//! # The emulated joint
//! - Harmonic reducer: 100:1 on the shoulder and elbow joints (0–3), 50:1 on the wrist (4–6), no
//!   backlash, efficiency 1 (friction is the viscous term below).
//! - Encoder: absolute, 2^19 = 524 288 counts per revolution of the joint *output* (12 µrad) unless
//!   [`JointParams::counts_per_rev`] says otherwise, the unit of 0x607A/0x6064, reported in 0x608F.
//!   (The paper mounts it at the motor end; the drive reports the output.)
//! - Motor: rated torque 0.64 N·m (0–3) / 0.32 N·m (4–6) at the motor shaft, peak 0x6072 = 300 %
//!   of rated, max speed 0x6080 = 3000 rpm at the motor (3.14 rad/s at 100:1, 6.28 rad/s at 50:1),
//!   rotor inertia 2.0e-5 / 0.6e-5 kg·m².
//! - Link inertia the arm presents at the output (a constant for the 9.23 kg, 800 mm arm near the
//!   paper's pose): 0.9, 0.9, 0.35, 0.35, 0.05, 0.05, 0.01 kg·m² for joints 0..6.
//! - Loop: velocity-feed-forward P position loop (125 1/s) inside a P velocity loop (628 1/s,
//!   about 100 Hz), integrated with a semi-implicit Euler step of at most 100 µs. When the drive is
//!   not enabled the holding brake holds the joint still.

use std::f64::consts::TAU;

use crate::error::{AppError, non_negative, positive};

/// Encoder counts per revolution of the joint output, by default.
pub const COUNTS_PER_REV: u32 = 1 << 19;
/// The encoder resolutions a drive accepts, counts per output revolution: from 1024 (6 mrad,
/// coarser than any servo encoder) to 2^28 (the position range, velocities and the quick-stop
/// deceleration in counts still fit their 32-bit objects).
pub const COUNTS_PER_REV_RANGE: (u32, u32) = (1 << 10, 1 << 28);

/// Checks an encoder resolution against [`COUNTS_PER_REV_RANGE`].
///
/// # Errors
/// [`AppError::OutOfRange`] naming `counts_per_rev`.
pub fn check_counts_per_rev(counts_per_rev: u32) -> Result<(), AppError> {
    let (lo, hi) = COUNTS_PER_REV_RANGE;
    if (lo..=hi).contains(&counts_per_rev) {
        Ok(())
    } else {
        Err(AppError::OutOfRange {
            parameter: "counts_per_rev",
            value: f64::from(counts_per_rev),
            allowed: "1024 to 268435456 (2^10 to 2^28)",
        })
    }
}

/// The mechanical and electrical parameters of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams {
    /// Reducer ratio N (motor turns per output turn).
    pub gear_ratio: f64,
    /// Rotor inertia at the motor shaft, kg·m².
    pub motor_inertia: f64,
    /// Inertia the arm presents at the joint output, kg·m².
    pub link_inertia: f64,
    /// Viscous friction at the output, N·m·s/rad.
    pub viscous: f64,
    /// Rated motor torque (0x6076), N·m at the motor shaft.
    pub rated_torque: f64,
    /// Position loop gain, 1/s.
    pub position_gain: f64,
    /// Velocity loop gain, 1/s (an acceleration per velocity error).
    pub velocity_gain: f64,
    /// Encoder counts per revolution of the joint output, in [`COUNTS_PER_REV_RANGE`]; the OD
    /// reports it as 0x608F:01 increments per 0x608F:02 motor revolutions (the gear ratio).
    pub counts_per_rev: u32,
}

impl JointParams {
    /// A shoulder or elbow joint (0–3): 100:1.
    pub fn shoulder_elbow(link_inertia: f64) -> Self {
        JointParams {
            gear_ratio: 100.0,
            motor_inertia: 2.0e-5,
            link_inertia,
            viscous: 2.0,
            rated_torque: 0.64,
            position_gain: 125.0,
            velocity_gain: 628.0,
            counts_per_rev: COUNTS_PER_REV,
        }
    }

    /// A wrist joint (4–6): 50:1.
    pub fn wrist(link_inertia: f64) -> Self {
        JointParams {
            gear_ratio: 50.0,
            motor_inertia: 0.6e-5,
            link_inertia,
            viscous: 0.3,
            rated_torque: 0.32,
            position_gain: 125.0,
            velocity_gain: 628.0,
            counts_per_rev: COUNTS_PER_REV,
        }
    }

    /// The documented joint `j` (0..7) of the iaac arm.
    pub fn of_joint(j: usize) -> Result<Self, AppError> {
        const LINK: [f64; 7] = [0.9, 0.9, 0.35, 0.35, 0.05, 0.05, 0.01];
        match j {
            0..=3 => Ok(Self::shoulder_elbow(LINK[j])),
            4..=6 => Ok(Self::wrist(LINK[j])),
            _ => Err(AppError::OutOfRange {
                parameter: "joint",
                value: j as f64,
                allowed: "0 to 6",
            }),
        }
    }

    /// Checks every parameter.
    pub fn validate(&self) -> Result<(), AppError> {
        positive("gear_ratio", self.gear_ratio)?;
        non_negative("motor_inertia", self.motor_inertia)?;
        non_negative("link_inertia", self.link_inertia)?;
        positive(
            "motor_inertia + link_inertia",
            self.motor_inertia + self.link_inertia,
        )?;
        non_negative("viscous", self.viscous)?;
        positive("rated_torque", self.rated_torque)?;
        positive("position_gain", self.position_gain)?;
        positive("velocity_gain", self.velocity_gain)?;
        check_counts_per_rev(self.counts_per_rev)
    }

    /// Encoder counts per radian of the joint output.
    pub fn counts_per_rad(&self) -> f64 {
        f64::from(self.counts_per_rev) / TAU
    }

    /// Inertia at the output: rotor reflected through N² plus the link.
    pub fn output_inertia(&self) -> f64 {
        self.motor_inertia * self.gear_ratio * self.gear_ratio + self.link_inertia
    }
}

/// The drive's settable parameters (the OD objects behind them in brackets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSettings {
    /// Following error window, counts (0x6065); `u32::MAX` disables the check.
    pub following_error_window: u32,
    /// Following error time-out, ms (0x6066).
    pub following_error_timeout_ms: u16,
    /// Software position limits, counts (0x607D:01 min, :02 max); inactive when min >= max.
    pub position_limits: (i32, i32),
    /// Max motor speed, rpm (0x6080).
    pub max_motor_speed_rpm: u32,
    /// Max torque, per mille of rated (0x6072).
    pub max_torque_permille: u16,
    /// Interpolation period (0x60C2:01 value, :02 index): value·10^index s.
    pub interpolation_period: (u8, i8),
    /// Quick stop option code (0x605A): 1/2 → switch on disabled after stopping, 5/6 → stay in
    /// quick stop active.
    pub quick_stop_option: i16,
    /// Quick stop deceleration, counts/s² (0x6085).
    pub quick_stop_deceleration: u32,
    /// Position window for "target reached", counts (0x6067).
    pub position_window: u32,
}

impl Default for DriveSettings {
    /// [`DriveSettings::for_encoder`] of the default encoder, [`COUNTS_PER_REV`].
    fn default() -> Self {
        Self::for_encoder(COUNTS_PER_REV)
    }
}

impl DriveSettings {
    /// The drive's power-on settings for an encoder of `counts_per_rev` (in
    /// [`COUNTS_PER_REV_RANGE`]): the same angles whatever the resolution, to the nearest whole
    /// count below — a following error window of 0.06 rad (3.4°) for 10 ms, limits at ±half a
    /// turn, a 5 rev/s² quick stop and a 1.2 mrad "target reached" window (at least one count:
    /// 6.1 mrad on the coarsest, 1024-count encoder).
    pub fn for_encoder(counts_per_rev: u32) -> Self {
        // An angle as counts of this encoder, from its count at the default one.
        let scaled = |at_default: u64| -> u32 {
            let c = at_default * u64::from(counts_per_rev) / u64::from(COUNTS_PER_REV);
            u32::try_from(c.max(1)).unwrap_or(u32::MAX)
        };
        let half = i32::try_from(counts_per_rev / 2).unwrap_or(i32::MAX);
        DriveSettings {
            following_error_window: scaled(5_000),
            following_error_timeout_ms: 10,
            position_limits: (-half, half),
            max_motor_speed_rpm: 3000,
            max_torque_permille: 3000,
            interpolation_period: (1, -3),
            quick_stop_option: 2,
            quick_stop_deceleration: counts_per_rev.saturating_mul(5),
            position_window: scaled(100),
        }
    }
}
