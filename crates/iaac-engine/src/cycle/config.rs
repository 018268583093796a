//! The cycle's configuration and its checks.

use iaac_core::admittance::{AxisParams, IntegralAdmittance, Realization};
use iaac_core::filter::Window;
use iaac_core::kinematics::SrsArm;
use nalgebra::Matrix3;

use super::force::Filter;
use crate::Error;
use crate::JOINTS;
use crate::error::{finite, positive_in};
use crate::limiter::ReferenceLimits;
use crate::safety::SafetyConfig;

/// The force filter between the task-frame wrench and the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterConfig {
    /// No filter.
    None,
    /// First-order low-pass (exponential smoothing) with this cutoff, Hz.
    FirstOrder {
        /// Cutoff, Hz.
        cutoff_hz: f64,
    },
    /// Windowed-sinc FIR low-pass (linear phase, (taps − 1)/2 samples of delay).
    Fir {
        /// Cutoff, Hz.
        cutoff_hz: f64,
        /// Number of taps (≥ 3).
        taps: usize,
        /// Window.
        window: Window,
    },
}

/// The F/T sensor's mounting and calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// Orientation of the sensor frame in the flange frame (columns: sensor axes).
    pub rotation: Matrix3<f64>,
    /// +1 or −1: multiplies the reading (a sensor that reports the force the tool exerts rather
    /// than the one it receives).
    pub sign: f64,
    /// Bias subtracted from the raw reading (sensor frame, N and N·m) when no tare runs.
    pub bias: [f64; 6],
    /// Samples averaged for the tare at start (0: no tare, the configured bias stays).
    pub tare_samples: u32,
}

impl Default for SensorConfig {
    /// Sensor frame = flange frame, sign +1, no bias, tare over 200 samples.
    fn default() -> Self {
        Self {
            rotation: Matrix3::identity(),
            sign: 1.0,
            bias: [0.0; 6],
            tare_samples: 200,
        }
    }
}

/// Where the wrench of the law comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForceSource {
    /// The EtherCAT F/T SubDevice's process data, every cycle.
    #[default]
    EtherCat,
    /// A second source (a CAN sensor read on its own thread) through the engine's latest-value slot
    /// ([`crate::ring::latest_slot`]); its samples arrive at their own rate and are judged by
    /// their age against [`SafetyConfig::source_max_age_ns`], which must be set.
    External,
}

/// How stops are carried out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopConfig {
    /// Time to ramp fd to 0 in a controlled stop, s (> 0).
    pub force_ramp_s: f64,
    /// Distance to retract along the force axis, m (≥ 0).
    pub retract_distance: f64,
    /// Retract speed, m/s (> 0).
    pub retract_speed: f64,
    /// Cycles allowed for a quick stop or a disable to complete.
    pub drive_timeout_cycles: u32,
}

/// The longest a retract may take (distance over speed), s: a stop that ends, on any
/// configuration, in a time the supervisor can wait for.
pub const MAX_RETRACT_S: f64 = 60.0;

impl Default for StopConfig {
    /// 0.5 s ramp, 10 mm retract at 20 mm/s, 1000 cycles for the drives.
    fn default() -> Self {
        Self {
            force_ramp_s: 0.5,
            retract_distance: 0.01,
            retract_speed: 0.02,
            drive_timeout_cycles: 1000,
        }
    }
}

/// The cycle's configuration.
#[derive(Debug, Clone)]
pub struct CycleConfig {
    /// Cycle period, ns.
    pub period_ns: u64,
    /// The arm's kinematics (geometry, tool, joint limits).
    pub arm: SrsArm,
    /// Gains per task axis (x, y, z, rx, ry, rz); `None` keeps the axis position-controlled.
    pub axes: [Option<AxisParams>; 6],
    /// The law's realization (cascade by default, docs/design.md §2.8).
    pub realization: Realization,
    /// The force filter.
    pub filter: FilterConfig,
    /// The sensor's mounting and calibration (applies to the external source too).
    pub sensor: SensorConfig,
    /// Where the wrench comes from.
    pub force_source: ForceSource,
    /// Per-joint speed limit of the command, rad/s (> 0).
    pub joint_speed_limit: [f64; JOINTS],
    /// The bound on the reference's Cartesian speed and acceleration.
    pub reference: ReferenceLimits,
    /// Stops.
    pub stop: StopConfig,
    /// Safety limits.
    pub safety: SafetyConfig,
    /// Cycles allowed for the drives to enable.
    pub enable_timeout_cycles: u32,
    /// Consecutive inverse-kinematics failures tolerated before a controlled stop.
    pub ik_failures_tolerated: u32,
    /// Start the task as soon as the tare is done (otherwise wait for the `Start` command).
    pub autostart: bool,
    /// How long a live command takes to come into force, s (> 0): a `SetForce` moves fd from
    /// the value in force to the new one along a quintic over this time (a `SetForceProfile`
    /// is blended in over it), and a `SetGains` moves the gains the same way
    /// ([`super::ramp`]).
    pub command_ramp_s: f64,
    /// The gain guard against a surface stiffer than the gains allow ([`super::guard`]).
    pub guard: super::GuardConfig,
}

impl CycleConfig {
    /// Checks everything that can be checked before the bus is touched.
    ///
    /// # Errors
    /// The first refused parameter, by name.
    pub fn validate(&self) -> crate::Result<()> {
        crate::clock::Period::from_nanos(self.period_ns)?;
        self.validate_axes()?;
        self.reference.validate()?;
        self.sensor.validate()?;
        for v in self.joint_speed_limit {
            positive_in("joint_speed_limit", v, "a value > 0 rad/s")?;
        }
        self.stop.validate()?;
        positive_in("command_ramp_s", self.command_ramp_s, "a value > 0 s")?;
        at_least_one_cycle("enable_timeout_cycles", self.enable_timeout_cycles)?;
        self.safety.validate()?;
        self.validate_source()?;
        Filter::build(self)?;
        self.guard.validate()?;
        Ok(())
    }

    /// Each force axis's gains: valid, saturable only in the cascade, and in the range the
    /// sampled analysis describes (`AxisParams::check_sampled`).
    fn validate_axes(&self) -> crate::Result<()> {
        let dt = self.period_ns as f64 * 1e-9;
        let probe = IntegralAdmittance::uniform(
            AxisParams::new(1.0, 1.0, 0.0, 0.0)?,
            dt,
            self.realization,
        )?;
        for (i, a) in self.axes.iter().enumerate() {
            if let Some(p) = a {
                p.validate()?;
                if self.realization == Realization::Direct && p.u_max.is_some() {
                    return Err(Error::Core(iaac_core::Error::Conflict {
                        parameter: "u_max",
                        other: "realization",
                        reason: "the direct form (14) cannot saturate; use the cascade",
                    }));
                }
                probe.check_sampled(i, p)?;
            }
        }
        Ok(())
    }

    /// A sample age limit exactly when the source is external.
    fn validate_source(&self) -> crate::Result<()> {
        let reason = match (self.force_source, self.safety.source_max_age_ns) {
            (ForceSource::External, None) => "an external force source needs a maximum sample age",
            (ForceSource::EtherCat, Some(_)) => {
                "a sample age is judged only for an external force source"
            }
            _ => return Ok(()),
        };
        Err(Error::Core(iaac_core::Error::Conflict {
            parameter: "safety.source_max_age_ns",
            other: "force_source",
            reason,
        }))
    }
}

impl SensorConfig {
    /// Sign ±1, a rotation matrix, a finite bias.
    fn validate(&self) -> crate::Result<()> {
        if !(self.sign == 1.0 || self.sign == -1.0) {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "sensor.sign",
                value: self.sign,
                allowed: "1 or -1",
            }));
        }
        let r = self.rotation;
        if !r.iter().all(|v| v.is_finite())
            || (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6
            || r.determinant() < 0.0
        {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "sensor.rotation",
                value: r.determinant(),
                allowed: "a rotation matrix (orthonormal, determinant +1)",
            }));
        }
        for v in self.bias {
            finite("sensor.bias", v)?;
        }
        Ok(())
    }
}

impl StopConfig {
    /// Positive ramp time and speed, a distance ≥ 0, at least a cycle for the drives.
    fn validate(&self) -> crate::Result<()> {
        use crate::error::positive_in;
        positive_in("stop.force_ramp_s", self.force_ramp_s, "a value > 0 s")?;
        positive_in("stop.retract_speed", self.retract_speed, "a value > 0 m/s")?;
        if !(self.retract_distance.is_finite() && self.retract_distance >= 0.0) {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "stop.retract_distance",
                value: self.retract_distance,
                allowed: "a value >= 0 m",
            }));
        }
        let retract_s = self.retract_distance / self.retract_speed;
        if retract_s > MAX_RETRACT_S {
            return Err(Error::Core(iaac_core::Error::Conflict {
                parameter: "stop.retract_speed",
                other: "stop.retract_distance",
                reason: "the retract would take longer than 60 s (MAX_RETRACT_S)",
            }));
        }
        at_least_one_cycle("stop.drive_timeout_cycles", self.drive_timeout_cycles)
    }
}

/// Refuses a cycle count of 0.
fn at_least_one_cycle(parameter: &'static str, cycles: u32) -> crate::Result<()> {
    if cycles == 0 {
        return Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter,
            value: 0.0,
            allowed: "at least 1 cycle",
        }));
    }
    Ok(())
}
