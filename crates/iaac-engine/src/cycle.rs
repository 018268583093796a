//! One control cycle (DESIGN §3), as a [`Controller`] that maps this cycle's decoded bus inputs
//! to the drives' outputs and a telemetry sample. The engine thread does the exchange around it.
//!
//! Per cycle: decode → safety ([`SafetyMonitor`]) → forward kinematics → wrench to the task frame
//! (`f = sign · R_flange · R_sensor · (raw − bias)`, bias from the tare) → filter → IAAC on the
//! selected axes (ef = f − fd, eq. (9)–(11)) → xr = xd(t) + ex → inverse kinematics from the
//! bound on the reference's speed and acceleration ([`crate::limiter`]; when it clips, the law
//! continues from the clipped reference) → inverse kinematics from the current joint command,
//! then joint limits and a per-joint rate limit → CSP targets. fd is clamped to the force limit
//! whatever set it (the task, a command, a profile).
//!
//! # The force source ([`ForceSource`])
//! The raw wrench comes from the EtherCAT F/T sensor's PDO, or from an external source (the CAN
//! sensor of issue 6) whose newest sample the engine reads from the latest-value slot every
//! cycle ([`CycleInputs::external`]). An external sample is new when its counter moved; only new
//! samples are tared and counted toward a stuck sensor, and the filter runs every cycle on the
//! held value (a zero-order hold at the cycle rate). Its age — the cycle's wake minus the stamp
//! of the last *new* sample, so a source repeating its counter ages too — goes to the safety
//! monitor's stale-source rule; its status and NaN/range readings to the sensor rules. The
//! calibration (rotation, sign, bias, tare) applies to both sources alike.
//!
//! The inverse kinematics is seeded with the last joint *command*, not the measured joints: the
//! measurement lags the command by the drives' interpolation and carries encoder noise (and, under
//! fault injection, glitches), while the command is the continuous path the drives follow; the
//! measured joints feed the forward kinematics (the flange rotation for the wrench) and safety.
//!
//! # Lifecycle ([`Mode`])
//! enabling (CiA 402, targets = actual positions) → taring (hold, average N raw samples) →
//! ready (hold; waits for `Start` unless autostart) → running (the [`TaskRunner`]) → stopping →
//! disabling → finished. Stops:
//! - **controlled stop**: hold xd, ramp fd to 0 over `force_ramp_s` with the law running (the
//!   tool lifts off by itself: with fd = 0 a pressing force gives a retracting ex), then disable;
//! - **retract and stop**: the law is frozen (the reading is not trusted), xr moves away from the
//!   surface along the force axis by `retract_distance` at `retract_speed`, then disable;
//! - **quick stop**: controlword quick stop to every drive, then disable.
//!
//! A finished task and a commanded stop take the controlled stop, then retract. A more severe
//! stop overrides a milder one in progress. Every stop ends with the drives disabled (or their
//! disable timed out, which the record says) and its [`StopRecord`] kept.
//!
//! Nothing in [`Controller::step`] allocates, locks, logs or panics.

use iaac_core::Vector6;
use iaac_core::admittance::{AxisParams, IntegralAdmittance, Realization};
use iaac_core::filter::{Filter6, FirFilter6, FirLowPass, FirstOrderLowPass6, Window};
use iaac_core::kinematics::{Joints, SrsArm};
use iaac_core::law::SixAxisLaw;
use iaac_core::profile::InlineProfile;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::Error;
use crate::JOINTS;
use crate::cia402::{DriveEnabler, Goal, Progress};
use crate::limiter::{ReferenceLimiter, ReferenceLimits};
use crate::pdi::{DriveInputs, Scales, SensorInputs};
use crate::ring::{Command, ForceSample, TelemetrySample};
use crate::safety::{
    BusStatus, FaultFlags, Reaction, Reason, SafetyConfig, SafetyInputs, SafetyMonitor, Verdict,
};
use crate::task::{Task, TaskFailure, TaskRunner, TaskStep};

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
    /// A second source (the CAN sensor of issue 6) through the engine's latest-value slot
    /// ([`crate::ring::latest_slot`]); its samples arrive at their own rate and are judged by
    /// their age against [`SafetyConfig::source_max_age_ns`], which must be set.
    External,
}

/// The newest sample of an external force source as the engine hands it to the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalInput {
    /// Publications so far (the slot's sequence number; 0: nothing yet).
    pub publications: u64,
    /// When the sample was measured, ns on `CLOCK_MONOTONIC`.
    pub stamp_ns: u64,
    /// When this cycle woke, ns on `CLOCK_MONOTONIC` (the sample's age is measured to it).
    pub wake_ns: u64,
    /// The sample.
    pub sample: ForceSample,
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
    /// The law's realization (cascade by default, DESIGN §2.8).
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
    /// Start the task as soon as the tare is done (otherwise wait for [`Command::Start`]).
    pub autostart: bool,
}

/// Why the cycle stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// Every phase of the task completed.
    Completed,
    /// The supervisor sent `Stop`.
    Commanded,
    /// The supervisor sent `Shutdown`.
    Shutdown,
    /// The safety monitor tripped.
    Safety(Reason),
    /// The drives did not enable in time (joint index of the first that did not).
    EnableTimeout {
        /// Joint index.
        joint: u8,
    },
    /// Inverse kinematics failed too many cycles in a row.
    IkFailed {
        /// Consecutive failures.
        cycles: u32,
    },
    /// The task could not go on.
    Task(TaskFailure),
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Completed => f.write_str("task completed"),
            Self::Commanded => f.write_str("stop commanded by the supervisor"),
            Self::Shutdown => f.write_str("shutdown commanded by the supervisor"),
            Self::Safety(r) => write!(f, "safety: {r}"),
            Self::EnableTimeout { joint } => {
                write!(f, "drive {} did not enable in time", joint + 1)
            }
            Self::IkFailed { cycles } => {
                write!(f, "inverse kinematics failed {cycles} cycles in a row")
            }
            Self::Task(TaskFailure::NoContact { phase, distance }) => {
                write!(f, "no contact in phase {phase} after {distance:.4} m")
            }
        }
    }
}

/// A stop as it was decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRecord {
    /// Why.
    pub reason: StopReason,
    /// How.
    pub reaction: Reaction,
    /// Bus time of the decision, ns.
    pub at_ns: u64,
    /// Task phase active then (the number of phases if none).
    pub phase: usize,
}

/// Where the cycle stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Enabling the drives.
    Enabling,
    /// Averaging the tare.
    Taring,
    /// Holding; waiting for `Start`.
    Ready,
    /// Running the task.
    Running,
    /// A controlled stop: fd ramping to 0.
    ControlledStop,
    /// Moving away from the surface.
    Retracting,
    /// Quick stop of all drives.
    QuickStopping,
    /// Disabling the drives.
    Disabling,
    /// Done: drives disabled (or their disable timed out).
    Finished,
}

/// Force-error statistics of one task phase (force axis, f − fd, filtered force).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseStats {
    /// Cycles in the phase.
    pub cycles: u64,
    /// Sum of the error, N (mean = sum / cycles).
    pub sum: f64,
    /// Sum of squares, N².
    pub sum_sq: f64,
    /// Largest |error|, N.
    pub max_abs: f64,
    /// Largest force (filtered), N.
    pub max_force: f64,
    /// Largest raw force on the force axis (task frame, unfiltered), N.
    pub max_force_raw: f64,
}

impl PhaseStats {
    /// Mean error, N.
    pub fn mean(&self) -> f64 {
        if self.cycles == 0 {
            0.0
        } else {
            self.sum / self.cycles as f64
        }
    }

    /// RMS error, N.
    pub fn rms(&self) -> f64 {
        if self.cycles == 0 {
            0.0
        } else {
            (self.sum_sq / self.cycles as f64).sqrt()
        }
    }

    fn add(&mut self, error: f64, force: f64, raw: f64) {
        self.cycles += 1;
        self.sum += error;
        self.sum_sq += error * error;
        self.max_abs = self.max_abs.max(error.abs());
        self.max_force = self.max_force.max(force);
        self.max_force_raw = self.max_force_raw.max(raw);
    }
}

/// Phases tracked in [`PhaseStats`].
pub const MAX_PHASES: usize = 16;

/// One cycle's bus inputs, decoded.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleInputs {
    /// What the exchange gave (on a lost frame the rest is last cycle's data).
    pub bus: BusStatus,
    /// The drives, joint order.
    pub drives: [DriveInputs; JOINTS],
    /// The F/T sensor.
    pub sensor: SensorInputs,
    /// The external force source's newest sample (read only with [`ForceSource::External`]).
    pub external: ExternalInput,
}

/// One cycle's outputs to the drives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutputs {
    /// Controlwords.
    pub controlword: [u16; JOINTS],
    /// CSP target positions, counts.
    pub target: [i32; JOINTS],
}

enum Filter {
    None,
    First(FirstOrderLowPass6),
    Fir(FirFilter6),
}

impl Filter {
    fn step(&mut self, x: &Vector6) -> Vector6 {
        match self {
            Self::None => *x,
            Self::First(f) => f.step(x),
            Self::Fir(f) => f.step(x),
        }
    }

    fn reset_to(&mut self, x: &Vector6) {
        match self {
            Self::None => {}
            Self::First(f) => f.reset_to(x),
            Self::Fir(f) => f.reset_to(x),
        }
    }
}

fn positive(parameter: &'static str, v: f64) -> crate::Result<f64> {
    if !v.is_finite() {
        Err(Error::Core(iaac_core::Error::NotFinite {
            parameter,
            value: v,
        }))
    } else if v <= 0.0 {
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter,
            value: v,
            allowed: "a value > 0",
        }))
    } else {
        Ok(v)
    }
}

impl CycleConfig {
    /// Checks everything that can be checked before the bus is touched.
    ///
    /// # Errors
    /// The first refused parameter, by name.
    pub fn validate(&self) -> crate::Result<()> {
        crate::clock::Period::from_nanos(self.period_ns)?;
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
                // Only gains the sampled analysis describes (AxisParams::check_sampled).
                probe.check_sampled(i, p)?;
            }
        }
        self.reference.validate()?;
        if !(self.sensor.sign == 1.0 || self.sensor.sign == -1.0) {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "sensor.sign",
                value: self.sensor.sign,
                allowed: "1 or -1",
            }));
        }
        let r = self.sensor.rotation;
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
        for v in self.sensor.bias {
            crate::error::finite("sensor.bias", v)?;
        }
        for v in self.joint_speed_limit {
            positive("joint_speed_limit", v)?;
        }
        positive("stop.force_ramp_s", self.stop.force_ramp_s)?;
        positive("stop.retract_speed", self.stop.retract_speed)?;
        if !(self.stop.retract_distance.is_finite() && self.stop.retract_distance >= 0.0) {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "stop.retract_distance",
                value: self.stop.retract_distance,
                allowed: "a value >= 0",
            }));
        }
        for (name, v) in [
            ("stop.drive_timeout_cycles", self.stop.drive_timeout_cycles),
            ("enable_timeout_cycles", self.enable_timeout_cycles),
        ] {
            if v == 0 {
                return Err(Error::Core(iaac_core::Error::OutOfRange {
                    parameter: name,
                    value: 0.0,
                    allowed: "at least 1 cycle",
                }));
            }
        }
        self.safety.validate()?;
        match (self.force_source, self.safety.source_max_age_ns) {
            (ForceSource::External, None) => {
                return Err(Error::Core(iaac_core::Error::Conflict {
                    parameter: "safety.source_max_age_ns",
                    other: "force_source",
                    reason: "an external force source needs a maximum sample age",
                }));
            }
            (ForceSource::EtherCat, Some(_)) => {
                return Err(Error::Core(iaac_core::Error::Conflict {
                    parameter: "safety.source_max_age_ns",
                    other: "force_source",
                    reason: "a sample age is judged only for an external force source",
                }));
            }
            _ => {}
        }
        self.build_filter()?;
        Ok(())
    }

    fn build_filter(&self) -> crate::Result<Filter> {
        let rate = 1e9 / self.period_ns as f64;
        Ok(match self.filter {
            FilterConfig::None => Filter::None,
            FilterConfig::FirstOrder { cutoff_hz } => {
                Filter::First(FirstOrderLowPass6::new(cutoff_hz, rate)?)
            }
            FilterConfig::Fir {
                cutoff_hz,
                taps,
                window,
            } => Filter::Fir(FirLowPass::design(cutoff_hz, rate, taps, window)?.filter6()),
        })
    }
}

/// The per-cycle controller. Build it after bring-up (it needs the scales read by SDO).
pub struct Controller {
    config: CycleConfig,
    scales: Scales,
    dt: f64,
    task: TaskRunner,
    law: IntegralAdmittance,
    filter: Filter,
    monitor: SafetyMonitor,
    drives: [DriveEnabler; JOINTS],
    mode: Mode,
    enabled_once: bool,
    started: bool,
    /// The telemetry's phase index (see [`TelemetrySample::phase`]).
    sample_phase: i64,
    paused: bool,
    // Pose state.
    q: Joints,
    q_cmd: Joints,
    r0: UnitQuaternion<f64>,
    xd: Vector6,
    xr: Vector6,
    ex: Vector6,
    fd: Vector6,
    fd_override: Option<[f64; 6]>,
    law_on: bool,
    // Force state.
    bias: Vector6,
    tare_sum: Vector6,
    tare_n: u32,
    wrench_raw: Vector6,
    wrench: Vector6,
    wrench_f: Vector6,
    // External source: the counter of the last sample taken and when it was measured.
    ext_counter: Option<u64>,
    ext_stamp_ns: u64,
    // Stops.
    stop: Option<StopRecord>,
    stop_t: f64,
    fd_at_stop: Vector6,
    retract_after: bool,
    retracted: f64,
    disable_result: Option<Progress>,
    ik_failures: u32,
    ik_failures_total: u64,
    last_heartbeat_ns: u64,
    now_ns: u64,
    phase_stats: [PhaseStats; MAX_PHASES],
    contact_ns: Option<u64>,
    // The bound on the reference, and what it and the fd clamp did.
    limiter: ReferenceLimiter,
    limits: LimitCounts,
    /// A profile fd(t) on one axis: (axis, profile, its time so far).
    fd_profile: Option<(usize, InlineProfile, f64)>,
    /// The EtherCAT sensor's counter of the last new sample.
    sensor_counter: Option<u16>,
}

/// What the cycle's limits did so far (each also flagged in the telemetry of its cycles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitCounts {
    /// Cycles whose reference was held to its speed or acceleration limit.
    pub reference_limited: u64,
    /// Cycles whose desired wrench was clamped to the force limit.
    pub fd_clamped: u64,
    /// Gain changes refused by the cycle (outside the range of the sampled analysis).
    pub gains_refused: u64,
}

/// What one controller step gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// The outputs to encode.
    pub outputs: CycleOutputs,
    /// The telemetry sample (the engine adds wake and busy times).
    pub sample: TelemetrySample,
}

impl Controller {
    /// A controller for `task` with the devices' `scales`.
    ///
    /// # Errors
    /// As [`CycleConfig::validate`].
    pub fn new(config: CycleConfig, scales: Scales, task: Task) -> crate::Result<Self> {
        config.validate()?;
        let dt = config.period_ns as f64 * 1e-9;
        let params = config.axes.map(|a| {
            a.unwrap_or(AxisParams {
                m: 1.0,
                b: 1.0,
                k: 0.0,
                ki: 0.0,
                u_max: None,
            })
        });
        let mut law = IntegralAdmittance::new(params, dt, config.realization)?;
        for (i, a) in config.axes.iter().enumerate() {
            law.set_enabled(i, a.is_some())?;
        }
        let filter = config.build_filter()?;
        let monitor = SafetyMonitor::new(config.safety.clone())?;
        let enabler = DriveEnabler::new(config.enable_timeout_cycles)?;
        let mut drives: [DriveEnabler; JOINTS] = core::array::from_fn(|_| enabler.clone());
        drives.iter_mut().for_each(|d| d.set_goal(Goal::Enable));
        let bias = Vector6::from_column_slice(&config.sensor.bias);
        let limiter = ReferenceLimiter::new(config.reference, dt)?;
        Ok(Self {
            dt,
            scales,
            task: TaskRunner::new(task, [0.0; 3]),
            law,
            filter,
            monitor,
            drives,
            mode: Mode::Enabling,
            enabled_once: false,
            started: config.autostart,
            sample_phase: -1,
            paused: false,
            q: Joints::zeros(),
            q_cmd: Joints::zeros(),
            r0: UnitQuaternion::identity(),
            xd: Vector6::zeros(),
            xr: Vector6::zeros(),
            ex: Vector6::zeros(),
            fd: Vector6::zeros(),
            fd_override: None,
            law_on: false,
            bias,
            tare_sum: Vector6::zeros(),
            tare_n: 0,
            wrench_raw: Vector6::zeros(),
            wrench: Vector6::zeros(),
            wrench_f: Vector6::zeros(),
            ext_counter: None,
            ext_stamp_ns: 0,
            stop: None,
            stop_t: 0.0,
            fd_at_stop: Vector6::zeros(),
            retract_after: false,
            retracted: 0.0,
            disable_result: None,
            ik_failures: 0,
            ik_failures_total: 0,
            last_heartbeat_ns: 0,
            now_ns: 0,
            phase_stats: [PhaseStats::default(); MAX_PHASES],
            contact_ns: None,
            limiter,
            limits: LimitCounts::default(),
            fd_profile: None,
            sensor_counter: None,
            config,
        })
    }

    /// The mode.
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// The stop, once decided.
    pub const fn stop_record(&self) -> Option<StopRecord> {
        self.stop
    }

    /// How the final disable went (`Done` or `TimedOut`), once finished.
    pub const fn disable_result(&self) -> Option<Progress> {
        self.disable_result
    }

    /// Force-error statistics per task phase (the first `MAX_PHASES`).
    pub fn phase_stats(&self) -> &[PhaseStats] {
        let n = self.task.task().phases().len().min(MAX_PHASES);
        &self.phase_stats[..n]
    }

    /// Bus time of the detected contact, ns.
    pub const fn contact_ns(&self) -> Option<u64> {
        self.contact_ns
    }

    /// The tare (sensor-frame bias) in use.
    pub fn bias(&self) -> [f64; 6] {
        self.bias.into()
    }

    /// The law (its gains, state and saturation flags).
    pub const fn law(&self) -> &IntegralAdmittance {
        &self.law
    }

    /// What the reference limit and the fd clamp did so far.
    pub const fn limit_counts(&self) -> LimitCounts {
        self.limits
    }

    /// Inverse-kinematics failures so far.
    pub const fn ik_failures(&self) -> u64 {
        self.ik_failures_total
    }

    /// Whether the controller has finished (drives disabled).
    pub fn finished(&self) -> bool {
        self.mode == Mode::Finished
    }

    /// Applies a supervisor command (already validated by its sender).
    pub fn command(&mut self, command: Command) {
        match command {
            Command::Heartbeat { .. } => self.last_heartbeat_ns = self.now_ns,
            Command::Start => {
                self.started = true;
                self.paused = false;
            }
            Command::Pause => self.paused = true,
            Command::Stop => self.begin_stop(StopReason::Commanded, Reaction::ControlledStop, true),
            Command::Shutdown => {
                self.begin_stop(StopReason::Shutdown, Reaction::ControlledStop, true)
            }
            Command::SetForce { fd } => {
                self.fd_override = Some(fd);
                self.fd_profile = None;
            }
            Command::SetForceProfile { axis, profile } => {
                self.fd_override.get_or_insert(self.fd.into());
                self.fd_profile = Some((usize::from(axis), profile, 0.0));
            }
            Command::SetGains { axis, gains } => {
                let params = AxisParams {
                    m: gains.m,
                    b: gains.b,
                    k: gains.k,
                    ki: gains.ki,
                    u_max: gains.u_max.is_finite().then_some(gains.u_max),
                };
                // Validated by the sender; the cycle checks again, against the range of the
                // sampled analysis, and a refusal leaves the old gains (bumpless either way).
                let axis = usize::from(axis);
                let applied = self.law.check_sampled(axis, &params).is_ok()
                    && self.law.set_params(axis, params).is_ok();
                if !applied {
                    self.limits.gains_refused += 1;
                }
            }
        }
    }

    /// Decides a stop unless a stop at least as severe is already under way.
    fn begin_stop(&mut self, reason: StopReason, reaction: Reaction, retract_after: bool) {
        if self.stop.is_some_and(|s| reaction <= s.reaction) {
            return;
        }
        if matches!(self.mode, Mode::Disabling | Mode::Finished) && reaction != Reaction::QuickStop
        {
            return;
        }
        // Keep the first reason; escalate the reaction.
        let reason = self.stop.map_or(reason, |s| s.reason);
        self.stop = Some(StopRecord {
            reason,
            reaction,
            at_ns: self.now_ns,
            phase: self.task.phase(),
        });
        self.stop_t = 0.0;
        self.fd_at_stop = self.fd;
        self.retract_after = retract_after;
        self.retracted = 0.0;
        // Before the drives are enabled there is nothing to move: disable at once.
        if matches!(self.mode, Mode::Enabling) {
            self.enter_disabling();
            return;
        }
        match reaction {
            Reaction::ControlledStop => self.mode = Mode::ControlledStop,
            Reaction::RetractAndStop => self.mode = Mode::Retracting,
            Reaction::QuickStop => {
                self.mode = Mode::QuickStopping;
                self.drives
                    .iter_mut()
                    .for_each(|d| d.set_goal(Goal::QuickStop));
            }
        }
    }

    fn enter_disabling(&mut self) {
        self.mode = Mode::Disabling;
        self.drives
            .iter_mut()
            .for_each(|d| d.set_goal(Goal::Disable));
    }

    /// The task-frame wrench of a sensor-frame reading at the flange rotation `r_flange`.
    fn to_task(&self, raw: &Vector6, r_flange: &Rotation3<f64>) -> Vector6 {
        let r = r_flange.matrix() * self.config.sensor.rotation * self.config.sensor.sign;
        let d = raw - self.bias;
        let f = r * Vector3::new(d[0], d[1], d[2]);
        let t = r * Vector3::new(d[3], d[4], d[5]);
        Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }

    fn pose_of(&self, x: &Vector6) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * self.r0;
        Isometry3::from_parts(Translation3::new(x[0], x[1], x[2]), rot)
    }

    /// One cycle at bus time `now_ns`, from `inputs` to the outputs and a telemetry sample.
    pub fn step(&mut self, now_ns: u64, cycle: u64, inputs: &CycleInputs) -> StepResult {
        self.now_ns = now_ns;
        let fresh = inputs.bus == BusStatus::Ok;
        let axis = self.task.task().force_axis();
        let statuswords: [u16; JOINTS] = core::array::from_fn(|j| inputs.drives[j].statusword);
        if fresh {
            for (j, d) in inputs.drives.iter().enumerate() {
                self.q[j] = self.scales.joint_rad(j, d.position);
            }
        }
        let reading = self.read_force(fresh, inputs);
        // Forward kinematics of the measured joints: the flange rotation for the wrench.
        let flange = self.config.arm.flange(&self.q);
        self.wrench = self.to_task(&self.wrench_raw, &flange.rotation.to_rotation_matrix());
        let wrench_ok = self.wrench.iter().all(|v| v.is_finite());
        if wrench_ok && reading.available {
            self.wrench_f = self.filter.step(&self.wrench);
        }

        // Safety.
        let enabled = matches!(
            self.mode,
            Mode::Taring | Mode::Ready | Mode::Running | Mode::ControlledStop | Mode::Retracting
        );
        let verdict = self.monitor.check(&SafetyInputs {
            bus: inputs.bus,
            statuswords,
            expect_enabled: enabled,
            resetting_faults: matches!(self.mode, Mode::Enabling),
            q: self.q.into(),
            wrench_raw: self.wrench_raw.into(),
            wrench_fresh: reading.new,
            sensor_counter: reading.counter,
            wrench: self.wrench.into(),
            sensor_status: reading.status,
            heartbeat_age_ns: now_ns.saturating_sub(self.last_heartbeat_ns),
            source_age_ns: reading.age_ns,
        });
        if let Verdict::Stop(s) = verdict {
            self.begin_stop(StopReason::Safety(s.reason), s.reaction, false);
        }

        // Drives.
        let mut progress = [Progress::Done; JOINTS];
        let mut controlword = [0u16; JOINTS];
        for j in 0..JOINTS {
            let s = self.drives[j].step(statuswords[j]);
            controlword[j] = s.controlword;
            progress[j] = s.progress;
        }
        let worst = worst(&progress);

        // A mode left in this cycle still gets this cycle's reference (the last retract step).
        let mode_before = self.mode;
        match self.mode {
            Mode::Enabling => {
                // Targets follow the actual positions until every drive is enabled.
                self.q_cmd = self.q;
                match worst {
                    Progress::Done => {
                        let tcp = self.config.arm.forward(&self.q);
                        self.r0 = tcp.rotation;
                        let p = tcp.translation.vector;
                        self.xd = Vector6::new(p.x, p.y, p.z, 0.0, 0.0, 0.0);
                        self.xr = self.xd;
                        self.limiter.reset(&self.xr);
                        self.mode = Mode::Taring;
                        self.enabled_once = true;
                        self.last_heartbeat_ns = now_ns;
                    }
                    Progress::TimedOut | Progress::Dropped => {
                        let joint = progress
                            .iter()
                            .position(|p| *p != Progress::Done)
                            .unwrap_or(0) as u8;
                        self.begin_stop(
                            StopReason::EnableTimeout { joint },
                            Reaction::ControlledStop,
                            false,
                        );
                        self.enter_disabling();
                    }
                    Progress::Pending => {}
                }
            }
            Mode::Taring => {
                if self.config.sensor.tare_samples == 0 {
                    self.finish_tare();
                } else if reading.new && self.wrench_raw.iter().all(|v| v.is_finite()) {
                    self.tare_sum += self.wrench_raw;
                    self.tare_n += 1;
                    if self.tare_n >= self.config.sensor.tare_samples {
                        self.bias = self.tare_sum / f64::from(self.tare_n);
                        self.finish_tare();
                    }
                }
            }
            Mode::Ready => {
                if self.started {
                    self.task.restart([self.xr[0], self.xr[1], self.xr[2]]);
                    self.mode = Mode::Running;
                }
            }
            Mode::Running => self.run_task(axis),
            Mode::ControlledStop => {
                self.stop_t += self.dt;
                let s = (1.0 - self.stop_t / self.config.stop.force_ramp_s).max(0.0);
                self.fd = self.fd_at_stop * s;
                if self.stop_t >= self.config.stop.force_ramp_s {
                    if self.retract_after && self.config.stop.retract_distance > 0.0 {
                        self.mode = Mode::Retracting;
                    } else {
                        self.enter_disabling();
                    }
                }
            }
            Mode::Retracting => {
                self.law_on = false;
                let step = (self.config.stop.retract_speed * self.dt)
                    .min(self.config.stop.retract_distance - self.retracted);
                self.retracted += step;
                // Away from the surface: positive along the force axis (a positive ex retracts).
                self.xd[axis] += step;
                if self.retracted >= self.config.stop.retract_distance - 1e-12 {
                    self.enter_disabling();
                }
            }
            Mode::QuickStopping => {
                self.law_on = false;
                if matches!(worst, Progress::Done | Progress::TimedOut)
                    || self
                        .drives
                        .iter()
                        .any(|d| d.elapsed_cycles() >= self.config.stop.drive_timeout_cycles)
                {
                    self.enter_disabling();
                }
            }
            Mode::Disabling => {
                self.law_on = false;
                let timed_out = self
                    .drives
                    .iter()
                    .any(|d| d.elapsed_cycles() >= self.config.stop.drive_timeout_cycles);
                if worst == Progress::Done || timed_out {
                    self.disable_result = Some(if worst == Progress::Done {
                        Progress::Done
                    } else {
                        Progress::TimedOut
                    });
                    self.mode = Mode::Finished;
                }
            }
            Mode::Finished => {}
        }

        // The law, on the selected axes, while force control is on and the reading is trusted.
        let mut warnings = self.clamp_fd();
        let law_active =
            self.law_on && wrench_ok && matches!(self.mode, Mode::Running | Mode::ControlledStop);
        let ex_before = self.ex;
        if law_active {
            let ef = self.wrench_f - self.fd;
            self.law.step_mut(&ef, &mut self.ex);
        }
        let tracking = |m: Mode| {
            matches!(
                m,
                Mode::Running
                    | Mode::ControlledStop
                    | Mode::Retracting
                    | Mode::Ready
                    | Mode::Taring
            )
        };
        if tracking(self.mode) || (tracking(mode_before) && self.mode == Mode::Disabling) {
            let (xr, clipped) = self.limiter.step(&(self.xd + self.ex));
            if clipped {
                warnings.insert(FaultFlags::REFERENCE_LIMITED);
                self.limits.reference_limited += 1;
                if law_active {
                    self.continue_law_from(&xr, &ex_before);
                }
            }
            self.xr = xr;
            self.track();
        }
        // Otherwise (quick stop, disabling, finished) the last command is held.

        let follow_actual =
            self.mode == Mode::Enabling || (self.mode == Mode::Disabling && !self.enabled_once);
        let target: [i32; JOINTS] = core::array::from_fn(|j| {
            if follow_actual {
                inputs.drives[j].position
            } else {
                self.scales.joint_counts(j, self.q_cmd[j])
            }
        });

        let mut faults = self.monitor.flags();
        faults.insert(warnings);
        if self.stop.is_some() {
            faults.insert(FaultFlags::STOPPED);
        }
        let mut sw8 = [0u16; 8];
        sw8[..JOINTS].copy_from_slice(&statuswords);
        sw8[JOINTS] = inputs.sensor.status;
        let sample = TelemetrySample {
            cycle,
            time_ns: now_ns,
            faults: faults.bits(),
            q: self.q.into(),
            q_cmd: self.q_cmd.into(),
            wrench_raw: self.wrench_raw.into(),
            wrench_filtered: self.wrench_f.into(),
            fd: self.fd.into(),
            ex: self.ex.into(),
            xd: self.xd.into(),
            xr: self.xr.into(),
            statuswords: sw8,
            force_age_ns: reading.age_ns.unwrap_or(u64::MAX),
            phase: self.sample_phase,
            ..Default::default()
        };
        StepResult {
            outputs: CycleOutputs {
                controlword,
                target,
            },
            sample,
        }
    }

    /// Takes this cycle's raw reading into `wrench_raw`: the EtherCAT sensor's PDO when the
    /// frame came back (`bus_fresh`), or the external source's sample when its counter moved
    /// (a repeated counter is old data: the wrench is kept and the age keeps growing from the
    /// last new sample's stamp, so a source that repeats itself goes stale).
    fn read_force(&mut self, bus_fresh: bool, inputs: &CycleInputs) -> Reading {
        match self.config.force_source {
            ForceSource::EtherCat => {
                // A sample is new when its counter moved (every good frame for a sensor that
                // maps none): a sensor slower than the cycle repeats its sample, which is
                // neither a new reading for the tare nor a stuck sensor.
                let counter = inputs.sensor.counter;
                let new = bus_fresh && (counter.is_none() || counter != self.sensor_counter);
                if bus_fresh {
                    let w = self.scales.wrench(&inputs.sensor.counts);
                    self.wrench_raw = Vector6::from_column_slice(&w);
                    self.sensor_counter = counter;
                }
                Reading {
                    available: bus_fresh,
                    new,
                    status: u32::from(inputs.sensor.status),
                    age_ns: None,
                    counter,
                }
            }
            ForceSource::External => {
                let e = &inputs.external;
                let new = e.publications > 0 && self.ext_counter != Some(e.sample.counter);
                if new {
                    self.ext_counter = Some(e.sample.counter);
                    self.ext_stamp_ns = e.stamp_ns;
                    self.wrench_raw = Vector6::from_column_slice(&e.sample.wrench);
                }
                let available = self.ext_counter.is_some();
                Reading {
                    // Held between samples: the filter runs at the cycle rate on a
                    // zero-order hold of the source.
                    available,
                    new,
                    // An error report is never old news: the newest sample's status counts.
                    status: if e.publications > 0 {
                        e.sample.status
                    } else {
                        0
                    },
                    age_ns: Some(if available {
                        e.wake_ns.saturating_sub(self.ext_stamp_ns)
                    } else {
                        u64::MAX
                    }),
                    counter: None,
                }
            }
        }
    }

    fn finish_tare(&mut self) {
        self.filter.reset_to(
            &self.to_task(
                &self.wrench_raw,
                &self
                    .config
                    .arm
                    .flange(&self.q)
                    .rotation
                    .to_rotation_matrix(),
            ),
        );
        self.mode = Mode::Ready;
    }

    fn run_task(&mut self, axis: usize) {
        let force = self.wrench_f[axis];
        let dt = if self.paused { 0.0 } else { self.dt };
        let step = self
            .task
            .step(dt, force, [self.xr[0], self.xr[1], self.xr[2]]);
        let setpoint = match step {
            TaskStep::Run(s) => s,
            TaskStep::Contact(s) => {
                // Contact: the law starts from rest at the pose of contact (bumpless, no windup).
                self.law.reset();
                self.ex = Vector6::zeros();
                self.contact_ns = Some(self.now_ns);
                s
            }
            TaskStep::Done => {
                self.sample_phase = self.task.task().phases().len() as i64;
                self.begin_stop(StopReason::Completed, Reaction::ControlledStop, true);
                return;
            }
            TaskStep::Failed(f) => {
                self.begin_stop(StopReason::Task(f), Reaction::ControlledStop, true);
                return;
            }
        };
        self.sample_phase = setpoint.phase as i64;
        self.xd[0] = setpoint.xd[0];
        self.xd[1] = setpoint.xd[1];
        self.xd[2] = setpoint.xd[2];
        self.fd = Vector6::zeros();
        self.fd[axis] = setpoint.fd;
        if let (Some(o), true) = (self.fd_override, setpoint.admittance) {
            for (i, a) in self.config.axes.iter().enumerate() {
                if a.is_some() {
                    self.fd[i] = o[i];
                }
            }
            if let Some((i, profile, t)) = &mut self.fd_profile {
                self.fd[*i] = profile.eval(*t);
                *t += dt;
            }
        }
        self.law_on = setpoint.admittance;
        if !setpoint.admittance {
            self.ex = Vector6::zeros();
        }
        if setpoint.phase < MAX_PHASES {
            let e = self.wrench_f[axis] - self.fd[axis];
            self.phase_stats[setpoint.phase].add(e, self.wrench_f[axis], self.wrench[axis]);
        }
    }

    /// Clamps fd to the force limit, whatever set it; the warning bit when it did.
    fn clamp_fd(&mut self) -> FaultFlags {
        let limit = &self.config.safety.force_limit;
        let mut clamped = false;
        for (i, fd) in self.fd.iter_mut().enumerate() {
            let c = fd.clamp(-limit[i], limit[i]);
            clamped |= c != *fd;
            *fd = c;
        }
        if clamped {
            self.limits.fd_clamped += 1;
            FaultFlags::FD_CLAMPED
        } else {
            FaultFlags::NONE
        }
    }

    /// Hands the limited reference back to the law on its force axes (back-calculation): ex
    /// becomes what the reference did, xr − xd, moving at what it moved this cycle.
    fn continue_law_from(&mut self, xr: &Vector6, ex_before: &Vector6) {
        for (i, a) in self.config.axes.iter().enumerate() {
            if a.is_some() {
                let ex = xr[i] - self.xd[i];
                let v = (ex - ex_before[i]) / self.dt;
                // The axis exists (0..6) and is enabled: nothing to refuse.
                let _ = self.law.continue_from(i, ex, v);
                self.ex[i] = ex;
            }
        }
    }

    /// Inverse kinematics of xr from the current command, joint limits and rate limit.
    fn track(&mut self) {
        if !self.xr.iter().all(|v| v.is_finite()) {
            return;
        }
        let target = self.pose_of(&self.xr);
        match self.config.arm.inverse(&target, &self.q_cmd) {
            Ok(q) => {
                self.ik_failures = 0;
                let limits = self.config.arm.limits();
                for j in 0..JOINTS {
                    let max_step = self.config.joint_speed_limit[j] * self.dt;
                    let lim = q[j].clamp(limits.lower()[j], limits.upper()[j]);
                    self.q_cmd[j] += (lim - self.q_cmd[j]).clamp(-max_step, max_step);
                }
            }
            Err(_) => {
                self.ik_failures += 1;
                self.ik_failures_total += 1;
                if self.ik_failures > self.config.ik_failures_tolerated {
                    let cycles = self.ik_failures;
                    self.begin_stop(
                        StopReason::IkFailed { cycles },
                        Reaction::ControlledStop,
                        false,
                    );
                }
            }
        }
    }
}

/// This cycle's raw reading, as [`Controller::read_force`] took it.
#[derive(Clone, Copy)]
struct Reading {
    /// A reading exists (the filter steps on it).
    available: bool,
    /// It is new this cycle (it counts toward the tare and the stuck check).
    new: bool,
    /// The source's status (0 valid).
    status: u32,
    /// The external sample's age, ns (`u64::MAX`: none yet); `None` for the EtherCAT sensor.
    age_ns: Option<u64>,
    /// The EtherCAT sensor's sample counter, when it maps one.
    counter: Option<u16>,
}

/// The worst progress of the drives (dropped > timed out > pending > done).
fn worst(p: &[Progress; JOINTS]) -> Progress {
    let rank = |p: &Progress| match p {
        Progress::Done => 0,
        Progress::Pending => 1,
        Progress::TimedOut => 2,
        Progress::Dropped => 3,
    };
    *p.iter().max_by_key(|p| rank(p)).unwrap_or(&Progress::Done)
}

#[cfg(test)]
mod external_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::statusword as sw;
    use iaac_core::kinematics::{JointLimits, SrsGeometry, paper_pose};

    const ENABLED: u16 = sw::READY_TO_SWITCH_ON
        | sw::SWITCHED_ON
        | sw::OPERATION_ENABLED
        | sw::VOLTAGE_ENABLED
        | sw::QUICK_STOP;

    pub(super) fn scales() -> Scales {
        Scales {
            counts_per_rad: [f64::from(1u32 << 19) / std::f64::consts::TAU; JOINTS],
            counts_per_newton: 1000.0,
            counts_per_newton_metre: 1000.0,
        }
    }

    pub(super) fn config() -> CycleConfig {
        let mut axes = [None; 6];
        axes[2] = Some(
            AxisParams::new(1.0, 300.0, 0.0, 5.0)
                .unwrap()
                .with_u_max(20.0)
                .unwrap(),
        );
        let limits = JointLimits::default();
        CycleConfig {
            period_ns: 1_000_000,
            arm: SrsArm::new(SrsGeometry::default(), limits),
            axes,
            realization: Realization::Cascade,
            filter: FilterConfig::None,
            sensor: SensorConfig {
                tare_samples: 10,
                ..SensorConfig::default()
            },
            force_source: ForceSource::EtherCat,
            joint_speed_limit: [1.0; JOINTS],
            reference: ReferenceLimits::default(),
            stop: StopConfig::default(),
            safety: SafetyConfig {
                max_lost_frames: 3,
                max_wkc_errors: 3,
                force_limit: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0],
                sensor_range: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0],
                stuck_samples: None,
                sensor_counter_timeout_cycles: None,
                joint_lower: (*limits.lower()).into(),
                joint_upper: (*limits.upper()).into(),
                watchdog_ns: None,
                source_max_age_ns: None,
            },
            enable_timeout_cycles: 100,
            ik_failures_tolerated: 5,
            autostart: true,
        }
    }

    pub(super) fn task() -> Task {
        Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap()
    }

    /// Inputs of an enabled arm at the paper pose reading `counts` on the sensor.
    pub(super) fn inputs(counts: [i32; 6]) -> CycleInputs {
        let s = scales();
        let q = paper_pose();
        CycleInputs {
            bus: BusStatus::Ok,
            drives: core::array::from_fn(|j| DriveInputs {
                statusword: ENABLED,
                position: s.joint_counts(j, q[j]),
                ..Default::default()
            }),
            sensor: SensorInputs {
                counts,
                status: 0,
                counter: None,
            },
            external: ExternalInput::default(),
        }
    }

    #[test]
    fn enabled_drives_go_through_the_tare_to_the_task() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        let bias = [120, -40, 2500, 5, 0, -7];
        let mut n = 0;
        while c.mode() != Mode::Running {
            c.step(n * 1_000_000, n, &inputs(bias));
            n += 1;
            assert!(n < 50, "stuck in {:?}", c.mode());
        }
        // One cycle to see the drives enabled, ten tare samples, one to start.
        assert_eq!(n, 12);
        let want = [0.12, -0.04, 2.5, 0.005, 0.0, -0.007];
        assert!(
            c.bias()
                .iter()
                .zip(want)
                .all(|(b, w)| (b - w).abs() < 1e-12),
            "{:?}",
            c.bias()
        );
        // After the tare the same reading is zero force, in any frame.
        let r = c.step(n * 1_000_000, n, &inputs(bias));
        assert!(
            r.sample.wrench_filtered.iter().all(|v| v.abs() < 1e-12),
            "{:?}",
            r.sample.wrench_filtered
        );
        // The approach moves the reference down at 10 mm/s with the law off (after the few
        // cycles in which the reference limit brings it up to speed at 5 m/s²).
        let mut last = r;
        for k in 1..=10 {
            last = c.step((n + k) * 1_000_000, n + k, &inputs(bias));
        }
        let z0 = last.sample.xr[2];
        for k in 11..=110 {
            last = c.step((n + k) * 1_000_000, n + k, &inputs(bias));
        }
        assert!(
            (z0 - last.sample.xr[2] - 0.001).abs() < 1e-9,
            "{}",
            z0 - last.sample.xr[2]
        );
        assert_eq!(last.sample.ex, [0.0; 6]);
        // Every drive gets enable operation and a target that follows the reference.
        assert!(
            last.outputs
                .controlword
                .iter()
                .all(|w| *w == crate::cia402::controlword::ENABLE_OPERATION)
        );
    }

    #[test]
    fn each_sample_carries_the_task_phase_of_its_cycle() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        let mut n = 0;
        while c.mode() != Mode::Running {
            assert_eq!(c.step(n * 1_000_000, n, &inputs([0; 6])).sample.phase, -1);
            n += 1;
        }
        // The approach, until the sensor reads the contact force (2 N > 1 N; pressing reads
        // negative on this sensor), then the hold from the cycle of contact on — the cycle the
        // per-phase statistics count in the hold too.
        for _ in 0..5 {
            assert_eq!(c.step(n * 1_000_000, n, &inputs([0; 6])).sample.phase, 0);
            n += 1;
        }
        let contact = inputs([0, 0, -2000, 0, 0, 0]);
        let phases: Vec<i64> = (0..5)
            .map(|k| c.step((n + k) * 1_000_000, n + k, &contact).sample.phase)
            .collect();
        assert_eq!(phases, [1; 5]);
    }

    #[test]
    fn the_wrench_is_rotated_into_the_task_frame_with_the_configured_sign() {
        let mut cfg = config();
        cfg.sensor.tare_samples = 0;
        cfg.sensor.sign = -1.0;
        // Sensor x along flange y, sensor y along −flange x.
        cfg.sensor.rotation = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let c = Controller::new(cfg, scales(), task()).unwrap();
        let flange = Rotation3::identity();
        let w = c.to_task(&Vector6::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), &flange);
        assert_eq!(w, Vector6::new(2.0, -1.0, -3.0, 0.2, -0.1, -0.3));
    }

    #[test]
    fn a_more_severe_stop_escalates_and_the_first_reason_stays() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        for n in 0..20 {
            c.step(n * 1_000_000, n, &inputs([0; 6]));
        }
        c.command(Command::Stop);
        assert_eq!(c.mode(), Mode::ControlledStop);
        c.begin_stop(
            StopReason::IkFailed { cycles: 9 },
            Reaction::QuickStop,
            false,
        );
        let s = c.stop_record().unwrap();
        assert_eq!(
            (s.reason, s.reaction),
            (StopReason::Commanded, Reaction::QuickStop)
        );
        assert_eq!(c.mode(), Mode::QuickStopping);
        // A milder one does not undo it.
        c.begin_stop(StopReason::Completed, Reaction::ControlledStop, true);
        assert_eq!(c.mode(), Mode::QuickStopping);
        let r = c.step(30_000_000, 30, &inputs([0; 6]));
        assert!(
            r.outputs
                .controlword
                .iter()
                .all(|w| *w == crate::cia402::controlword::QUICK_STOP)
        );
    }

    #[test]
    fn a_lost_frame_keeps_the_last_reading_and_is_counted_by_the_monitor() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        for n in 0..20 {
            c.step(n * 1_000_000, n, &inputs([0, 0, -1000, 0, 0, 0]));
        }
        let mut lost = inputs([0, 0, -9_000_000, 0, 0, 0]);
        lost.bus = BusStatus::FrameLost;
        for n in 20..23 {
            let r = c.step(n * 1_000_000, n, &lost);
            assert_eq!(
                r.sample.wrench_raw[2], -1.0,
                "stale data of a lost frame is not used"
            );
        }
        assert!(c.stop_record().is_none(), "three lost frames are tolerated");
        c.step(23_000_000, 23, &lost);
        assert!(matches!(
            c.stop_record().unwrap().reason,
            StopReason::Safety(Reason::FramesLost { .. })
        ));
    }

    #[test]
    fn pause_freezes_the_task_and_start_resumes_it() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        let mut n = 0;
        while c.mode() != Mode::Running || n < 40 {
            c.step(n * 1_000_000, n, &inputs([0; 6]));
            n += 1;
        }
        c.command(Command::Pause);
        let z = c.step(n * 1_000_000, n, &inputs([0; 6])).sample.xd[2];
        for k in 1..=50 {
            let r = c.step((n + k) * 1_000_000, n + k, &inputs([0; 6]));
            assert_eq!(r.sample.xd[2], z, "paused");
        }
        c.command(Command::Start);
        let r = c.step((n + 51) * 1_000_000, n + 51, &inputs([0; 6]));
        assert!(
            (z - r.sample.xd[2] - 1e-5).abs() < 1e-12,
            "resumed at 10 mm/s"
        );
    }

    #[test]
    fn gains_set_by_command_reach_the_law() {
        let mut c = Controller::new(config(), scales(), task()).unwrap();
        let gains = crate::ring::AxisGains {
            m: 2.0,
            b: 250.0,
            k: 0.0,
            ki: 3.0,
            u_max: f64::INFINITY,
        };
        c.command(Command::SetGains { axis: 2, gains });
        let p = c.law().params(2).unwrap();
        assert_eq!((p.m, p.b, p.k, p.ki, p.u_max), (2.0, 250.0, 0.0, 3.0, None));
    }

    #[test]
    fn configuration_errors_name_the_parameter() {
        let mut cfg = config();
        cfg.joint_speed_limit[4] = 0.0;
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("joint_speed_limit")
        );
        let mut cfg = config();
        cfg.sensor.rotation[(0, 0)] = 2.0;
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("sensor.rotation")
        );
        let mut cfg = config();
        cfg.realization = Realization::Direct;
        assert!(cfg.validate().unwrap_err().to_string().contains("u_max"));
        let mut cfg = config();
        cfg.filter = FilterConfig::FirstOrder { cutoff_hz: 600.0 };
        assert!(cfg.validate().is_err(), "cutoff above Nyquist");
        let mut cfg = config();
        cfg.stop.retract_distance = -1.0;
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("stop.retract_distance")
        );
    }
}
