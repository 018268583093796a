//! `[safety]`: the limits the cycle's safety monitor and its bounds hold, and how a stop is
//! carried out.

use iaac_engine::cycle::MAX_RETRACT_S;
use serde::{Deserialize, Serialize};

use super::error::{
    ConfigError, ConfigResult, note, num, positive, positive_degrees, ranged, whole,
};
use super::value::AutoOr;

/// Identical readings in a row that mean a stuck sensor, with `stuck_samples = "auto"`. A live
/// sensor's noise changes some count every sample: the emulator's ±0.2 N (1 mN counts,
/// ±0.02 N·m on the torques) repeats all six channels with a probability near 1e-12 per
/// sample, so 100 in a row never happens by chance (BENCHMARKS.md: 0 trips in 10⁶ samples).
pub const STUCK_SAMPLES: u64 = 100;

/// `[safety]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Limit of |wrench| per axis, N and N·m: retract and stop above it.
    pub force_limit: [f64; 6],
    /// Measuring range of the raw reading, N and N·m (≥ the force limit).
    pub sensor_range: [f64; 6],
    /// Consecutive frames without a reply in time tolerated, lost or late alike (a late reply
    /// leaves its cycle without fresh data too).
    pub max_lost_frames: u64,
    /// Consecutive working-counter errors tolerated.
    pub max_wkc_errors: u64,
    /// Longest supervisor silence, s (real-time clock only).
    pub watchdog_timeout: f64,
    /// Margin inside the joint limits where the joint-limit stop trips, degrees.
    pub joint_limit_margin_deg: f64,
    /// Identical readings meaning a stuck sensor: `"auto"`, 0 (off) or ≥ 2.
    pub stuck_samples: AutoOr,
    /// Longest standstill of the F/T sample counter, s (0: off).
    pub sensor_counter_timeout: f64,
    /// The reference's translation speed limit, m/s.
    pub reference_speed: f64,
    /// The reference's translation acceleration limit, m/s².
    pub reference_acceleration: f64,
    /// The reference's rotation speed limit, °/s.
    pub reference_angular_speed_deg_s: f64,
    /// The reference's rotation acceleration limit, °/s².
    pub reference_angular_acceleration_deg_s2: f64,
    /// fd ramp-down time of a controlled stop, s.
    pub force_ramp_time: f64,
    /// Retract distance along the force axis, m.
    pub retract_distance: f64,
    /// Retract speed, m/s.
    pub retract_speed: f64,
    /// Time allowed for the drives to enable, s.
    pub enable_timeout: f64,
    /// Inverse-kinematics failures in a row tolerated.
    pub ik_failures_tolerated: u64,
}

impl Safety {
    /// The stuck threshold in effect: `"auto"` is [`STUCK_SAMPLES`], or off (0) for a
    /// noise-free emulated sensor, which repeats its reading legitimately.
    pub fn stuck_samples(&self, noise_free_sensor: bool) -> u64 {
        match self.stuck_samples {
            AutoOr::Auto if noise_free_sensor => 0,
            AutoOr::Auto => STUCK_SAMPLES,
            AutoOr::Count(n) => n,
        }
    }

    /// How long the retract of a stop takes, s: its distance at its speed.
    pub fn retract_time(&self) -> f64 {
        self.retract_distance / self.retract_speed
    }

    pub(super) fn check(&self) -> ConfigResult<()> {
        for i in 0..6 {
            let unit = if i < 3 { "N" } else { "N·m" };
            let limit = positive(
                &format!("safety.force_limit[{i}]"),
                self.force_limit[i],
                unit,
            )?;
            let range = positive(
                &format!("safety.sensor_range[{i}]"),
                self.sensor_range[i],
                unit,
            )?;
            if range < limit {
                return Err(ConfigError::new(
                    format!("safety.sensor_range[{i}]"),
                    num(range),
                    format!("a range >= force_limit[{i}] = {} {unit}", num(limit)),
                ));
            }
        }
        whole("safety.max_lost_frames", self.max_lost_frames, 0, 1000)?;
        whole("safety.max_wkc_errors", self.max_wkc_errors, 0, 1000)?;
        ranged(
            "safety.watchdog_timeout",
            self.watchdog_timeout,
            0.0,
            60.0,
            (true, false),
            "s",
        )?;
        ranged(
            "safety.joint_limit_margin_deg",
            self.joint_limit_margin_deg,
            0.0,
            45.0,
            (false, false),
            "deg",
        )?;
        note("safety.stuck_samples", 0.0, 1e6, (false, false), true);
        if let AutoOr::Count(n) = self.stuck_samples
            && (n == 1 || n > 1_000_000)
        {
            return Err(ConfigError::new(
                "safety.stuck_samples",
                n,
                "\"auto\", 0 (off) or an integer from 2 to 1000000",
            ));
        }
        ranged(
            "safety.sensor_counter_timeout",
            self.sensor_counter_timeout,
            0.0,
            10.0,
            (false, false),
            "s",
        )?;
        ranged(
            "safety.reference_speed",
            self.reference_speed,
            0.0,
            5.0,
            (true, false),
            "m/s",
        )?;
        ranged(
            "safety.reference_acceleration",
            self.reference_acceleration,
            0.0,
            100.0,
            (true, false),
            "m/s²",
        )?;
        positive_degrees(
            "safety.reference_angular_speed_deg_s",
            self.reference_angular_speed_deg_s,
            720.0,
            "deg/s",
        )?;
        positive_degrees(
            "safety.reference_angular_acceleration_deg_s2",
            self.reference_angular_acceleration_deg_s2,
            36_000.0,
            "deg/s²",
        )?;
        ranged(
            "safety.force_ramp_time",
            self.force_ramp_time,
            0.0,
            60.0,
            (true, false),
            "s",
        )?;
        ranged(
            "safety.retract_distance",
            self.retract_distance,
            0.0,
            0.5,
            (false, false),
            "m",
        )?;
        ranged(
            "safety.retract_speed",
            self.retract_speed,
            0.0,
            0.25,
            (true, false),
            "m/s",
        )?;
        if self.retract_time() > MAX_RETRACT_S {
            return Err(ConfigError::new(
                "safety.retract_speed",
                num(self.retract_speed),
                format!(
                    "(0, 0.25] m/s, and fast enough to retract safety.retract_distance = {} m \
                     within {} s",
                    num(self.retract_distance),
                    num(MAX_RETRACT_S)
                ),
            ));
        }
        ranged(
            "safety.enable_timeout",
            self.enable_timeout,
            0.0,
            60.0,
            (true, false),
            "s",
        )?;
        whole(
            "safety.ik_failures_tolerated",
            self.ik_failures_tolerated,
            0,
            1_000_000,
        )?;
        Ok(())
    }
}
