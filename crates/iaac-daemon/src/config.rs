//! [`RunConfig`]: one run of the daemon as JSON, and its translation into the engine's
//! [`EngineConfig`] and [`Transport`].
//!
//! The Python supervisor validates its TOML and serializes it into this shape; the schema is in
//! the crate documentation. Every section and key is optional: what is left out keeps the value
//! of [`RunConfig::paper_default`]. Unknown keys are refused (`deny_unknown_fields`), and every
//! refusal names the key path (`controller.ki[2]`, `task[1].fd.t1`).

use iaac_core::admittance::{AxisParams, Realization};
use iaac_core::filter::Window;
use iaac_core::kinematics::{JointLimits, Joints, SrsArm, SrsGeometry};
use iaac_core::profile::{PieceSpec, Profile, ProfileSpec};
use iaac_engine::bringup::BusConfig;
use iaac_engine::bus::Transport;
use iaac_engine::cycle::{CycleConfig, FilterConfig, ForceSource, SensorConfig, StopConfig};
use iaac_engine::engine::{ClockMode, EngineConfig};
use iaac_engine::limiter::ReferenceLimits;
use iaac_engine::rt::{MAX_FIFO_PRIORITY, MIN_FIFO_PRIORITY, RtOptions};
use iaac_engine::safety::SafetyConfig;
use iaac_engine::task::{Phase, Task};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion};
use std::time::Duration;

use ethercrab::Timeouts;
use serde::{Deserialize, Serialize};

use crate::emulated::{EmulatedEnd, EmulatorConfig, WorldReader};
use crate::error::{Error, Result, finite, invalid, non_negative, positive};

/// Task-frame axis names, in the order of the six-vectors.
pub const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Which clock paces the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Clock {
    /// Real time (absolute deadlines on `CLOCK_MONOTONIC`); the emulator runs on real time too.
    Realtime,
    /// Lock-step virtual time: deterministic, as fast as the machine goes.
    Virtual,
}

/// Where the bus is.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Bus {
    /// The in-process emulated arm (`"emulated"`).
    Emulated,
    /// A network interface, raw socket (`{"interface": "eth0"}`).
    Interface(String),
}

/// The arm's geometry, limits and tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmSpec {
    /// Base → shoulder, m (≥ 0).
    pub base_to_shoulder: f64,
    /// Shoulder → elbow, m (> 0).
    pub shoulder_to_elbow: f64,
    /// Elbow → wrist, m (> 0).
    pub elbow_to_wrist: f64,
    /// Wrist centre → flange, m (≥ 0).
    pub wrist_to_flange: f64,
    /// Probe length along the flange z axis, m (≥ 0).
    pub tool: f64,
    /// Lower joint limits, degrees.
    pub lower_deg: [f64; 7],
    /// Upper joint limits, degrees (each above its lower limit).
    pub upper_deg: [f64; 7],
    /// Initial joint pose of the emulated arm, degrees.
    pub initial_deg: [f64; 7],
    /// Per-joint speed limit of the command, deg/s (> 0).
    pub joint_speed_limit_deg_s: [f64; 7],
}

impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            base_to_shoulder: SrsGeometry::PAPER_BASE_TO_SHOULDER,
            shoulder_to_elbow: SrsGeometry::PAPER_SHOULDER_TO_ELBOW,
            elbow_to_wrist: SrsGeometry::PAPER_ELBOW_TO_WRIST,
            wrist_to_flange: SrsGeometry::PAPER_WRIST_TO_FLANGE,
            tool: 0.05,
            lower_deg: JointLimits::PAPER_HALF_RANGE_DEG.map(|d| -d),
            upper_deg: JointLimits::PAPER_HALF_RANGE_DEG,
            initial_deg: iaac_core::kinematics::PAPER_POSE_DEG,
            joint_speed_limit_deg_s: [57.295_779_513_082_32; 7], // 1 rad/s
        }
    }
}

impl ArmSpec {
    /// The engine's model of the arm.
    ///
    /// # Errors
    /// A refused length or limit, by key.
    pub fn build(&self) -> Result<SrsArm> {
        let g = SrsGeometry::new(
            non_negative("arm.base_to_shoulder", self.base_to_shoulder)?,
            positive("arm.shoulder_to_elbow", self.shoulder_to_elbow)?,
            positive("arm.elbow_to_wrist", self.elbow_to_wrist)?,
            non_negative("arm.wrist_to_flange", self.wrist_to_flange)?,
        )
        .map_err(|e| invalid("arm", e, "a valid SRS geometry"))?
        .with_tool(Isometry3::from_parts(
            Translation3::new(0.0, 0.0, non_negative("arm.tool", self.tool)?),
            UnitQuaternion::identity(),
        ))
        .map_err(|e| invalid("arm.tool", e, "a finite length"))?;
        let (lower, upper) = self.limits_rad()?;
        let limits = JointLimits::new(
            Joints::from_column_slice(&lower),
            Joints::from_column_slice(&upper),
        )
        .map_err(|e| invalid("arm.lower_deg", e, "limits each below the upper one"))?;
        Ok(SrsArm::new(g, limits))
    }

    fn limits_rad(&self) -> Result<([f64; 7], [f64; 7])> {
        let mut lower = [0.0; 7];
        let mut upper = [0.0; 7];
        for j in 0..7 {
            lower[j] = finite(&format!("arm.lower_deg[{j}]"), self.lower_deg[j])?.to_radians();
            upper[j] = finite(&format!("arm.upper_deg[{j}]"), self.upper_deg[j])?.to_radians();
            if upper[j] <= lower[j] {
                return Err(invalid(
                    format!("arm.upper_deg[{j}]"),
                    self.upper_deg[j],
                    "a value above arm.lower_deg of the same joint",
                ));
            }
        }
        Ok((lower, upper))
    }

    /// The initial pose, rad.
    ///
    /// # Errors
    /// A non-finite angle, or one outside the limits, by key.
    pub fn initial_rad(&self) -> Result<[f64; 7]> {
        let mut q = [0.0; 7];
        for (j, qj) in q.iter_mut().enumerate() {
            let key = format!("arm.initial_deg[{j}]");
            let d = finite(&key, self.initial_deg[j])?;
            if d < self.lower_deg[j] || d > self.upper_deg[j] {
                return Err(invalid(
                    key,
                    d,
                    "a pose within arm.lower_deg .. arm.upper_deg",
                ));
            }
            *qj = d.to_radians();
        }
        Ok(q)
    }
}

/// The F/T sensor's mounting and calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorSpec {
    /// Rotation of the sensor frame in the flange frame, row-major (its columns are the sensor
    /// axes); must be orthonormal with determinant +1.
    pub rotation: [[f64; 3]; 3],
    /// +1 or −1: multiplies the reading (−1 for a sensor that reads pressing as positive on the
    /// tool; DESIGN §2.6).
    pub sign: f64,
    /// Bias subtracted when no tare runs (sensor frame, N and N·m).
    pub bias: [f64; 6],
    /// Samples averaged for the tare at start (0: keep `bias`).
    pub tare_samples: u32,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            sign: 1.0,
            bias: [0.0; 6],
            tare_samples: 200,
        }
    }
}

/// Where the force of the law comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ForceSourceSpec {
    /// The EtherCAT F/T SubDevice's process data (the default). A struct variant without
    /// fields, so that a key given with it is refused (serde ignores keys of a unit variant).
    Ethercat {},
    /// Samples published by the supervisor (`Engine.publish_force`, e.g. from the CAN sensor
    /// thread), stamped on `CLOCK_MONOTONIC`; the `sensor` calibration applies to them as to
    /// the EtherCAT sensor. Real-time clock only.
    External {
        /// Oldest sample the cycle uses, s (> 0): an older one (or none) is a stale-source
        /// fault, retract and stop.
        max_age_s: f64,
    },
}

impl Default for ForceSourceSpec {
    fn default() -> Self {
        Self::Ethercat {}
    }
}

/// The force-control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// Integral adaptive admittance, eq. (9)–(14).
    Iaac,
    /// Classical admittance: the same cycle with ki = 0 (every `ki` must be 0).
    Classical,
}

/// The law's realization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RealizationSpec {
    /// Integrator → saturation → Tustin admittance (the default, DESIGN §2.8).
    Cascade,
    /// Eq. (14) verbatim; no saturation.
    Direct,
}

/// A FIR window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowSpec {
    /// No taper.
    Rectangular,
    /// Hann.
    Hann,
    /// Hamming.
    Hamming,
    /// Blackman.
    Blackman,
}

/// The force filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FilterSpec {
    /// No filter.
    None,
    /// First-order low-pass.
    FirstOrder {
        /// Cutoff, Hz (> 0, below Nyquist).
        cutoff_hz: f64,
    },
    /// Windowed-sinc FIR low-pass.
    Fir {
        /// Cutoff, Hz.
        cutoff_hz: f64,
        /// Taps (odd, ≥ 3).
        taps: usize,
        /// Window.
        window: WindowSpec,
    },
}

/// The controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSpec {
    /// The law.
    pub law: Law,
    /// Force-controlled task axes by name (`"x"` … `"rz"`); the others stay position-controlled.
    pub axes: Vec<String>,
    /// Virtual mass per axis, kg (> 0 on a controlled axis).
    pub m: [f64; 6],
    /// Virtual damping per axis, N·s/m (> 0).
    pub b: [f64; 6],
    /// Virtual stiffness per axis, N/m (≥ 0).
    pub k: [f64; 6],
    /// Integral gain per axis, 1/s (≥ 0).
    pub ki: [f64; 6],
    /// Saturation of ef + ki ∫ef, N (> 0); `null` for none.
    pub u_max: Option<f64>,
    /// Realization of the law.
    pub realization: RealizationSpec,
    /// The force filter.
    pub filter: FilterSpec,
}

impl Default for ControllerSpec {
    /// The paper's section 5 gains on z: m 1, b 300, k 0, ki 5; u_max 20 N; first-order 30 Hz.
    fn default() -> Self {
        Self {
            law: Law::Iaac,
            axes: vec!["z".into()],
            m: [1.0; 6],
            b: [300.0; 6],
            k: [0.0; 6],
            ki: [5.0; 6],
            u_max: Some(20.0),
            realization: RealizationSpec::Cascade,
            filter: FilterSpec::FirstOrder { cutoff_hz: 30.0 },
        }
    }
}

/// Builds a profile description, naming `key` in a refusal.
fn build_profile(spec: &ProfileSpec, key: &str) -> Result<Profile> {
    spec.build().map_err(|e| invalid(key, e, "a valid profile"))
}

/// One task phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PhaseSpec {
    /// Approach the surface with the law off until the force exceeds `contact_force`.
    Approach {
        /// Direction of motion in the task frame, toward the surface.
        direction: [f64; 3],
        /// Speed, m/s (> 0).
        speed: f64,
        /// Contact threshold, N (> 0).
        contact_force: f64,
        /// Give up (a task fault) after this long without contact, s (> 0).
        timeout: f64,
    },
    /// Hold the pose, track `fd`.
    Hold {
        /// fd(t) on the force axis, N (phase time); a bare number is a constant.
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        fd: ProfileSpec,
        /// Duration, s (> 0).
        duration: f64,
    },
    /// Move along a straight line (quintic time law) tracking `fd`.
    Move {
        /// Displacement of xd over the phase, task frame, m.
        line: [f64; 3],
        /// Duration, s (> 0).
        duration: f64,
        /// fd(t) on the force axis, N; a bare number is a constant.
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        fd: ProfileSpec,
    },
}

/// Safety limits and stop behaviour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetySpec {
    /// Consecutive lost frames tolerated, then a controlled stop.
    pub max_lost_frames: u32,
    /// Consecutive working-counter errors tolerated.
    pub max_wkc_errors: u32,
    /// Limit of the calibrated wrench, N and N·m (> 0): retract and stop above it.
    pub force_limit: [f64; 6],
    /// Measuring range of the raw reading, N and N·m (≥ the force limit).
    pub sensor_range: [f64; 6],
    /// Identical fresh raw readings meaning a stuck sensor (≥ 2), 0 for no check.
    pub stuck_samples: u32,
    /// Longest time the F/T sensor's sample counter may stand still, s (> 0), `null` for no
    /// check: then the sensor is frozen (retract and stop).
    pub sensor_counter_timeout: Option<f64>,
    /// The reference's translation speed limit, m/s (> 0).
    pub reference_speed: f64,
    /// The reference's translation acceleration limit, m/s² (> 0).
    pub reference_acceleration: f64,
    /// The reference's rotation speed limit, °/s (> 0).
    pub reference_angular_speed_deg_s: f64,
    /// The reference's rotation acceleration limit, °/s² (> 0).
    pub reference_angular_acceleration_deg_s2: f64,
    /// Margin inside the arm's joint limits where the joint-limit stop trips, degrees (≥ 0).
    pub joint_limit_margin_deg: f64,
    /// Longest supervisor silence, s (> 0), `null` for no watchdog. On the virtual clock this is
    /// virtual time (leave it `null` there unless the silence is deliberate).
    pub watchdog_timeout: Option<f64>,
    /// fd ramp-down time of a controlled stop, s (> 0).
    pub force_ramp_time: f64,
    /// Retract distance along the force axis, m (≥ 0).
    pub retract_distance: f64,
    /// Retract speed, m/s (> 0).
    pub retract_speed: f64,
    /// Time allowed for the drives to enable, s (> 0).
    pub enable_timeout: f64,
    /// Consecutive inverse-kinematics failures tolerated.
    pub ik_failures_tolerated: u32,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            max_lost_frames: 3,
            max_wkc_errors: 3,
            force_limit: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0],
            sensor_range: [500.0, 500.0, 500.0, 50.0, 50.0, 50.0],
            stuck_samples: 50,
            sensor_counter_timeout: Some(0.02),
            reference_speed: 0.25,
            reference_acceleration: 5.0,
            reference_angular_speed_deg_s: 60.0,
            reference_angular_acceleration_deg_s2: 1200.0,
            joint_limit_margin_deg: 0.0,
            watchdog_timeout: None,
            force_ramp_time: 0.5,
            retract_distance: 0.01,
            retract_speed: 0.02,
            enable_timeout: 2.0,
            ik_failures_tolerated: 10,
        }
    }
}

/// Real-time options of the cycle thread; each off when left out.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RtSpec {
    /// `SCHED_FIFO` priority of the cycle thread, 1 to 99 (`null`: the normal scheduler).
    pub fifo_priority: Option<i32>,
    /// CPUs the cycle thread is pinned to (`null`: wherever the scheduler puts it).
    pub cpus: Option<Vec<usize>>,
    /// Lock the process's memory (`mlockall`) and prefault the cycle thread's stack.
    pub lock_memory: bool,
    /// Timer slack of the cycle thread, ns (`null`: the kernel's 50 µs default).
    pub timer_slack_ns: Option<u64>,
}

/// Stack the cycle thread prefaults when memory is locked (far more than one cycle touches).
const PREFAULT_STACK: usize = 512 * 1024;

impl RtSpec {
    fn build(&self) -> Result<Option<RtOptions>> {
        if let Some(p) = self.fifo_priority
            && !(MIN_FIFO_PRIORITY..=MAX_FIFO_PRIORITY).contains(&p)
        {
            return Err(invalid("rt.fifo_priority", p, "1 to 99 (or null: off)"));
        }
        if let Some(cpus) = &self.cpus {
            if cpus.is_empty() {
                return Err(invalid(
                    "rt.cpus",
                    "[]",
                    "a non-empty list of CPU numbers (or null: off)",
                ));
            }
            if let Some((n, &cpu)) = cpus.iter().enumerate().find(|(_, c)| **c >= 1024) {
                return Err(invalid(
                    format!("rt.cpus[{n}]"),
                    cpu,
                    "a CPU number below 1024",
                ));
            }
        }
        if let Some(ns) = self.timer_slack_ns
            && !(1..=u64::from(u32::MAX)).contains(&ns)
        {
            return Err(invalid(
                "rt.timer_slack_ns",
                ns,
                "1 to 4294967295 ns (or null: off)",
            ));
        }
        if *self == Self::default() {
            return Ok(None);
        }
        Ok(Some(RtOptions {
            fifo_priority: self.fifo_priority,
            cpus: self.cpus.clone(),
            lock_memory: self.lock_memory.then_some(PREFAULT_STACK),
            timer_slack_ns: self.timer_slack_ns,
        }))
    }
}

/// One run of the daemon. See the crate documentation for the JSON schema.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Cycle rate, Hz (1 to 8000, a whole number of µs per period).
    pub rate_hz: f64,
    /// The clock.
    pub clock: Clock,
    /// The bus.
    pub bus: Bus,
    /// Arm geometry, limits, tool and initial pose.
    pub arm: ArmSpec,
    /// F/T sensor mounting and calibration.
    pub sensor: SensorSpec,
    /// Where the force comes from (the EtherCAT sensor unless `external`).
    pub force_source: ForceSourceSpec,
    /// The controller.
    pub controller: ControllerSpec,
    /// The force axis of the task (0 = x, 1 = y, 2 = z).
    pub force_axis: usize,
    /// The task's phases, in order.
    pub task: Vec<PhaseSpec>,
    /// Start the task once the tare is done (otherwise wait for a `start` command).
    pub autostart: bool,
    /// Safety limits and stops.
    pub safety: SafetySpec,
    /// The emulated arm's world (used only with `bus = "emulated"`).
    pub emulator: EmulatorConfig,
    /// Telemetry ring capacity, samples.
    pub telemetry_capacity: usize,
    /// Shut down after this many cycles (`null`: no bound).
    pub max_cycles: Option<u64>,
    /// Time-out of a frame's reply, ms (> 0, ≤ 1000), in the cycle and in bring-up; `null`: the
    /// engine's default on a network card — ¾ of the period in the cycle (a lost frame costs one
    /// cycle), ethercrab's 30 ms in bring-up.
    pub pdu_timeout_ms: Option<f64>,
    /// Real-time options of the cycle thread.
    pub rt: RtSpec,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self::paper_default()
    }
}

/// The engine's configuration, its transport, and (emulated bus only) the channel on which the
/// emulator reports its final state when the engine lets go of it, and the reading end of the
/// emulated world's contact wrench.
pub struct EngineParts {
    /// The engine's configuration.
    pub config: EngineConfig,
    /// The transport.
    pub transport: Transport,
    /// The emulator's end state (`None` on a network interface).
    pub emulator_end: Option<std::sync::mpsc::Receiver<EmulatedEnd>>,
    /// The emulated world's newest contact wrench (`None` on a network interface).
    pub world: Option<WorldReader>,
}

impl RunConfig {
    /// The paper's unknown-surface task (section 5) on the emulated arm at 1 kHz, virtual
    /// clock: approach at 10 mm/s until 1 N, load 5 N (quintic over 1 s) and hold it 1 s more,
    /// then 5 N while moving 100 mm along −x in 4 s over a curved surface (±2 mm ridge,
    /// 200 mm wavelength, crest 1 mm under the probe); m 1, b 300, k 0, ki 5 on z, u_max 20 N.
    pub fn paper_default() -> Self {
        Self {
            rate_hz: 1000.0,
            clock: Clock::Virtual,
            bus: Bus::Emulated,
            arm: ArmSpec::default(),
            sensor: SensorSpec::default(),
            force_source: ForceSourceSpec::Ethercat {},
            controller: ControllerSpec::default(),
            force_axis: 2,
            task: vec![
                PhaseSpec::Approach {
                    direction: [0.0, 0.0, -1.0],
                    speed: 0.01,
                    contact_force: 1.0,
                    timeout: 5.0,
                },
                PhaseSpec::Hold {
                    fd: ProfileSpec::Piecewise {
                        pieces: vec![
                            PieceSpec {
                                start: 0.0,
                                profile: ProfileSpec::Quintic {
                                    t0: 0.0,
                                    t1: 1.0,
                                    v0: 1.0,
                                    v1: 5.0,
                                },
                            },
                            PieceSpec {
                                start: 1.0,
                                profile: ProfileSpec::Constant { value: 5.0 },
                            },
                        ],
                    },
                    duration: 2.0,
                },
                PhaseSpec::Move {
                    line: [-0.1, 0.0, 0.0],
                    duration: 4.0,
                    fd: ProfileSpec::Constant { value: 5.0 },
                },
            ],
            autostart: true,
            safety: SafetySpec::default(),
            emulator: EmulatorConfig::default(),
            telemetry_capacity: 1 << 15,
            max_cycles: Some(20_000),
            pdu_timeout_ms: None,
            rt: RtSpec::default(),
        }
    }

    /// Parses JSON, refusing unknown keys and wrong types by key path.
    ///
    /// # Errors
    /// [`Error::Schema`] naming the key.
    pub fn from_json(json: &str) -> Result<Self> {
        let de = &mut serde_json::Deserializer::from_str(json);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let mut key = e.path().to_string();
            let message = e.into_inner().to_string();
            // Tagged enums (filters, phases, profiles, surfaces) are buffered before their
            // variant is read, so the path stops at the enum; the unknown key is in the message.
            if let Some(rest) = message.strip_prefix("unknown field `")
                && let Some(field) = rest.split('`').next()
                && !key.ends_with(field)
            {
                key = if key == "." {
                    field.to_owned()
                } else {
                    format!("{key}.{field}")
                };
            }
            Error::Schema { key, message }
        })
    }

    /// The configuration as JSON.
    pub fn to_json(&self) -> String {
        // Serializing plain data with string keys cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The engine's configuration and transport.
    ///
    /// # Errors
    /// The first refused value, naming its key path; then the engine's own validation.
    pub fn into_engine(&self) -> Result<(EngineConfig, Transport)> {
        let p = self.engine_parts()?;
        Ok((p.config, p.transport))
    }

    /// As [`RunConfig::into_engine`], with the emulator's end-state channel.
    ///
    /// # Errors
    /// As [`RunConfig::into_engine`].
    pub fn engine_parts(&self) -> Result<EngineParts> {
        let rate = positive("rate_hz", self.rate_hz)?;
        if !(1.0..=8000.0).contains(&rate) {
            return Err(invalid("rate_hz", rate, "1 to 8000 Hz"));
        }
        let period_ns = (1e9 / rate).round() as u64;
        if !period_ns.is_multiple_of(1000) {
            return Err(invalid(
                "rate_hz",
                rate,
                "a rate whose period is a whole number of microseconds",
            ));
        }
        let dt = period_ns as f64 * 1e-9;
        let arm = self.arm.build()?;
        // The initial pose within the limits (the emulator starts there).
        self.arm.initial_rad()?;
        let axes = self.axes()?;
        let filter = self.filter(rate)?;
        let sensor = self.sensor()?;
        let mut joint_speed_limit = [0.0; 7];
        for (j, v) in self.arm.joint_speed_limit_deg_s.iter().enumerate() {
            joint_speed_limit[j] =
                positive(&format!("arm.joint_speed_limit_deg_s[{j}]"), *v)?.to_radians();
        }
        let force_source = self.force_source()?;
        let s = &self.safety;
        let stop = StopConfig {
            force_ramp_s: positive("safety.force_ramp_time", s.force_ramp_time)?,
            retract_distance: non_negative("safety.retract_distance", s.retract_distance)?,
            retract_speed: positive("safety.retract_speed", s.retract_speed)?,
            drive_timeout_cycles: StopConfig::default().drive_timeout_cycles,
        };
        let mut safety = self.safety_config()?;
        if let ForceSourceSpec::External { max_age_s } = self.force_source {
            // Checked by force_source(); at least 1 ns.
            safety.source_max_age_ns = Some(((max_age_s * 1e9).round() as u64).max(1));
        }
        let enable_timeout_cycles = (positive("safety.enable_timeout", s.enable_timeout)? / dt)
            .ceil()
            .max(1.0) as u32;
        let task = self.task()?;
        if self.telemetry_capacity == 0 || self.telemetry_capacity > iaac_engine::ring::MAX_CAPACITY
        {
            return Err(invalid(
                "telemetry_capacity",
                self.telemetry_capacity,
                "1 to 4194304 samples",
            ));
        }
        if self.max_cycles == Some(0) {
            return Err(invalid("max_cycles", 0, "at least 1, or null for no bound"));
        }
        let cycle = CycleConfig {
            period_ns,
            arm,
            axes,
            realization: match self.controller.realization {
                RealizationSpec::Cascade => Realization::Cascade,
                RealizationSpec::Direct => Realization::Direct,
            },
            filter,
            sensor,
            force_source,
            joint_speed_limit,
            reference: ReferenceLimits {
                speed: positive("safety.reference_speed", s.reference_speed)?,
                acceleration: positive("safety.reference_acceleration", s.reference_acceleration)?,
                angular_speed: positive(
                    "safety.reference_angular_speed_deg_s",
                    s.reference_angular_speed_deg_s,
                )?
                .to_radians(),
                angular_acceleration: positive(
                    "safety.reference_angular_acceleration_deg_s2",
                    s.reference_angular_acceleration_deg_s2,
                )?
                .to_radians(),
            },
            stop,
            safety,
            enable_timeout_cycles,
            ik_failures_tolerated: s.ik_failures_tolerated,
            autostart: self.autostart,
        };
        let (transport, emulator_end, world) = match &self.bus {
            Bus::Emulated => {
                let (t, rx, world) = self.emulator.transport(&self.arm, self.clock)?;
                (t, Some(rx), Some(world))
            }
            Bus::Interface(name) => {
                if name.is_empty() || name.len() > 15 || name.contains(['/', ' ']) {
                    return Err(invalid(
                        "bus.interface",
                        format!("{name:?}"),
                        "a network interface name (1 to 15 characters, no '/' or space)",
                    ));
                }
                (
                    Transport::RawSocket {
                        interface: name.clone(),
                    },
                    None,
                    None,
                )
            }
        };
        let mut bus = BusConfig::default();
        if let Some(ms) = self.pdu_timeout_ms {
            let ms = positive("pdu_timeout_ms", ms)?;
            if ms > 1000.0 {
                return Err(invalid("pdu_timeout_ms", ms, "up to 1000 ms"));
            }
            bus.timeouts = Some(Timeouts {
                pdu: Duration::from_secs_f64(ms * 1e-3),
                ..bus.raw_socket_timeouts()
            });
        }
        let config = EngineConfig {
            cycle,
            task,
            bus,
            clock: match self.clock {
                Clock::Realtime => ClockMode::RealTime,
                Clock::Virtual => ClockMode::Virtual,
            },
            rt: self.rt.build()?,
            telemetry_capacity: self.telemetry_capacity,
            command_capacity: 64,
            max_cycles: self.max_cycles,
            bringup_frame_ns: 50_000,
            stats_every: (rate / 100.0).ceil().max(1.0) as u64,
        };
        config.validate()?;
        Ok(EngineParts {
            config,
            transport,
            emulator_end,
            world,
        })
    }

    fn force_source(&self) -> Result<ForceSource> {
        match self.force_source {
            ForceSourceSpec::Ethercat {} => Ok(ForceSource::EtherCat),
            ForceSourceSpec::External { max_age_s } => {
                if self.clock == Clock::Virtual {
                    return Err(invalid(
                        "force_source.kind",
                        "\"external\"",
                        "\"ethercat\" with clock = \"virtual\" (an asynchronous source \
                         cannot be judged against simulated time; use clock = \"realtime\")",
                    ));
                }
                let age = positive("force_source.max_age_s", max_age_s)?;
                if age > 10.0 {
                    return Err(invalid("force_source.max_age_s", age, "at most 10 s"));
                }
                Ok(ForceSource::External)
            }
        }
    }

    fn axes(&self) -> Result<[Option<AxisParams>; 6]> {
        let c = &self.controller;
        let mut axes = [None; 6];
        if c.axes.is_empty() {
            return Err(invalid(
                "controller.axes",
                "[]",
                "at least one of x, y, z, rx, ry, rz",
            ));
        }
        for (n, name) in c.axes.iter().enumerate() {
            let key = format!("controller.axes[{n}]");
            let Some(i) = AXIS_NAMES.iter().position(|a| a == name) else {
                return Err(invalid(
                    key,
                    format!("{name:?}"),
                    "one of x, y, z, rx, ry, rz",
                ));
            };
            if axes[i].is_some() {
                return Err(invalid(key, format!("{name:?}"), "each axis once"));
            }
            let m = positive(&format!("controller.m[{i}]"), c.m[i])?;
            let b = positive(&format!("controller.b[{i}]"), c.b[i])?;
            let k = non_negative(&format!("controller.k[{i}]"), c.k[i])?;
            let ki = non_negative(&format!("controller.ki[{i}]"), c.ki[i])?;
            if c.law == Law::Classical && ki != 0.0 {
                return Err(invalid(
                    format!("controller.ki[{i}]"),
                    ki,
                    "0 with law = \"classical\" (no integral)",
                ));
            }
            let mut p = AxisParams::new(m, b, k, ki)
                .map_err(|e| invalid(format!("controller.m[{i}]"), e, "valid gains"))?;
            if let Some(u) = c.u_max {
                p = p
                    .with_u_max(positive("controller.u_max", u)?)
                    .map_err(|e| invalid("controller.u_max", e, "a value > 0"))?;
            }
            axes[i] = Some(p);
        }
        if let Some(force) = axes.get(self.force_axis)
            && force.is_none()
        {
            return Err(invalid(
                "force_axis",
                self.force_axis,
                "an axis listed in controller.axes",
            ));
        }
        Ok(axes)
    }

    fn filter(&self, rate: f64) -> Result<FilterConfig> {
        let nyquist = rate / 2.0;
        let cutoff = |c: f64| -> Result<f64> {
            let c = positive("controller.filter.cutoff_hz", c)?;
            if c >= nyquist {
                return Err(invalid(
                    "controller.filter.cutoff_hz",
                    c,
                    "below half the cycle rate (Nyquist)",
                ));
            }
            Ok(c)
        };
        Ok(match self.controller.filter {
            FilterSpec::None => FilterConfig::None,
            FilterSpec::FirstOrder { cutoff_hz } => FilterConfig::FirstOrder {
                cutoff_hz: cutoff(cutoff_hz)?,
            },
            FilterSpec::Fir {
                cutoff_hz,
                taps,
                window,
            } => {
                if taps < 3 || taps % 2 == 0 || taps > 1023 {
                    return Err(invalid(
                        "controller.filter.taps",
                        taps,
                        "an odd number from 3 to 1023",
                    ));
                }
                FilterConfig::Fir {
                    cutoff_hz: cutoff(cutoff_hz)?,
                    taps,
                    window: match window {
                        WindowSpec::Rectangular => Window::Rectangular,
                        WindowSpec::Hann => Window::Hann,
                        WindowSpec::Hamming => Window::Hamming,
                        WindowSpec::Blackman => Window::Blackman,
                    },
                }
            }
        })
    }

    fn sensor(&self) -> Result<SensorConfig> {
        let s = &self.sensor;
        let mut r = Matrix3::zeros();
        for (i, row) in s.rotation.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                r[(i, j)] = finite(&format!("sensor.rotation[{i}][{j}]"), *v)?;
            }
        }
        let orth = (r.transpose() * r - Matrix3::identity()).abs().max();
        if orth > 1e-6 || r.determinant() < 0.0 {
            return Err(invalid(
                "sensor.rotation",
                format!("{:?}", s.rotation),
                "a rotation matrix (orthonormal, determinant +1)",
            ));
        }
        if s.sign != 1.0 && s.sign != -1.0 {
            return Err(invalid("sensor.sign", s.sign, "+1 or -1"));
        }
        let mut bias = [0.0; 6];
        for (i, b) in s.bias.iter().enumerate() {
            bias[i] = finite(&format!("sensor.bias[{i}]"), *b)?;
        }
        Ok(SensorConfig {
            rotation: r,
            sign: s.sign,
            bias,
            tare_samples: s.tare_samples,
        })
    }

    fn safety_config(&self) -> Result<SafetyConfig> {
        let s = &self.safety;
        let rate = self.rate_hz;
        let mut force_limit = [0.0; 6];
        let mut sensor_range = [0.0; 6];
        for i in 0..6 {
            force_limit[i] = positive(&format!("safety.force_limit[{i}]"), s.force_limit[i])?;
            sensor_range[i] = positive(&format!("safety.sensor_range[{i}]"), s.sensor_range[i])?;
            if sensor_range[i] < force_limit[i] {
                return Err(invalid(
                    format!("safety.sensor_range[{i}]"),
                    sensor_range[i],
                    "at least safety.force_limit of the same axis",
                ));
            }
        }
        if s.stuck_samples == 1 {
            return Err(invalid("safety.stuck_samples", 1, "0 (off) or at least 2"));
        }
        let margin = non_negative("safety.joint_limit_margin_deg", s.joint_limit_margin_deg)?;
        let (lower, upper) = self.arm.limits_rad()?;
        let m = margin.to_radians();
        let joint_lower = lower.map(|l| l + m);
        let joint_upper = upper.map(|u| u - m);
        for j in 0..7 {
            if joint_upper[j] <= joint_lower[j] {
                return Err(invalid(
                    "safety.joint_limit_margin_deg",
                    margin,
                    "less than half of every joint's range",
                ));
            }
        }
        let watchdog_ns = match s.watchdog_timeout {
            None => None,
            Some(t) => Some((positive("safety.watchdog_timeout", t)? * 1e9).round() as u64),
        };
        Ok(SafetyConfig {
            max_lost_frames: s.max_lost_frames,
            max_wkc_errors: s.max_wkc_errors,
            force_limit,
            sensor_range,
            stuck_samples: (s.stuck_samples >= 2).then_some(s.stuck_samples),
            sensor_counter_timeout_cycles: match s.sensor_counter_timeout {
                None => None,
                Some(t) => Some(
                    (positive("safety.sensor_counter_timeout", t)? * rate)
                        .ceil()
                        .clamp(1.0, f64::from(u32::MAX)) as u32,
                ),
            },
            joint_lower,
            joint_upper,
            watchdog_ns,
            source_max_age_ns: None,
        })
    }

    fn task(&self) -> Result<Task> {
        if self.task.is_empty() {
            return Err(invalid("task", "[]", "at least one phase"));
        }
        if self.force_axis > 2 {
            return Err(invalid(
                "force_axis",
                self.force_axis,
                "0, 1 or 2 (x, y, z)",
            ));
        }
        let mut phases = Vec::with_capacity(self.task.len());
        for (i, p) in self.task.iter().enumerate() {
            let key = |k: &str| format!("task[{i}].{k}");
            phases.push(match p {
                PhaseSpec::Approach {
                    direction,
                    speed,
                    contact_force,
                    timeout,
                } => {
                    for (j, d) in direction.iter().enumerate() {
                        finite(&key(&format!("direction[{j}]")), *d)?;
                    }
                    if direction.iter().all(|d| *d == 0.0) {
                        return Err(invalid(key("direction"), "[0, 0, 0]", "a non-zero vector"));
                    }
                    let speed = positive(&key("speed"), *speed)?;
                    Phase::Approach {
                        direction: *direction,
                        speed,
                        contact_force: positive(&key("contact_force"), *contact_force)?,
                        // The engine bounds the approach by distance: speed × timeout.
                        max_distance: speed * positive(&key("timeout"), *timeout)?,
                    }
                }
                PhaseSpec::Hold { fd, duration } => Phase::Hold {
                    fd: build_profile(fd, &key("fd"))?,
                    duration: positive(&key("duration"), *duration)?,
                },
                PhaseSpec::Move { line, duration, fd } => {
                    for (j, d) in line.iter().enumerate() {
                        finite(&key(&format!("line[{j}]")), *d)?;
                    }
                    Phase::Move {
                        displacement: *line,
                        fd: build_profile(fd, &key("fd"))?,
                        duration: positive(&key("duration"), *duration)?,
                    }
                }
            });
        }
        Task::new(phases, self.force_axis).map_err(Error::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key_of(json: &str) -> String {
        match RunConfig::from_json(json).and_then(|c| c.into_engine().map(|_| ())) {
            Err(Error::Schema { key, .. }) | Err(Error::Invalid { key, .. }) => key,
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn the_empty_object_is_the_paper_default_and_round_trips() {
        let c = RunConfig::from_json("{}").unwrap();
        assert_eq!(c, RunConfig::paper_default());
        let back = RunConfig::from_json(&c.to_json()).unwrap();
        assert_eq!(back, c);
        let (e, t) = c.into_engine().unwrap();
        assert!(matches!(t, Transport::InProcess(_)));
        assert_eq!(e.cycle.period_ns, 1_000_000);
        assert_eq!(e.task.phases().len(), 3);
        let z = e.cycle.axes[2].unwrap();
        assert_eq!((z.m, z.b, z.k, z.ki), (1.0, 300.0, 0.0, 5.0));
        assert!(
            e.cycle
                .axes
                .iter()
                .enumerate()
                .all(|(i, a)| a.is_some() == (i == 2))
        );
    }

    #[test]
    fn unknown_keys_are_refused_by_path() {
        assert_eq!(key_of(r#"{"rate": 1000}"#), "rate");
        assert_eq!(
            key_of(r#"{"controller": {"kii": [0,0,0,0,0,0]}}"#),
            "controller.kii"
        );
        assert_eq!(
            key_of(
                r#"{"controller": {"filter": {"kind": "fir", "cutoff_hz": 50, "taps": 15, "window": "hamming", "order": 2}}}"#
            ),
            "controller.filter.order"
        );
        assert_eq!(
            key_of(r#"{"task": [{"kind": "hold", "duration": 1, "fd": 5, "speed": 1}]}"#),
            "task[0].speed"
        );
        // Inside a tagged phase the path stops at the phase; the key is still named.
        assert_eq!(
            key_of(
                r#"{"task": [{"kind": "hold", "duration": 1, "fd": {"kind": "quintic", "t0": 0, "t1": 1, "v0": 0, "v1": 5, "v2": 1}}]}"#
            ),
            "task[0].v2"
        );
        assert_eq!(
            key_of(r#"{"emulator": {"surface": {"kind": "flat", "gap": 0.003, "tilt": 1}}}"#),
            "emulator.surface.tilt"
        );
    }

    #[test]
    fn wrong_types_and_lengths_are_refused_by_path() {
        assert_eq!(key_of(r#"{"controller": {"m": [1, 1]}}"#), "controller.m");
        assert_eq!(key_of(r#"{"clock": "fast"}"#), "clock");
        assert_eq!(key_of(r#"{"bus": {"iface": "eth0"}}"#), "bus");
        assert_eq!(key_of(r#"{"rate_hz": "1 kHz"}"#), "rate_hz");
    }

    #[test]
    fn bad_values_are_refused_by_key_with_index() {
        assert_eq!(
            key_of(r#"{"controller": {"ki": [0, 0, -1, 0, 0, 0]}}"#),
            "controller.ki[2]"
        );
        assert_eq!(
            key_of(r#"{"controller": {"b": [1, 1, 0, 1, 1, 1]}}"#),
            "controller.b[2]"
        );
        // An axis not controlled is not checked: its gains are unused.
        assert!(
            RunConfig::from_json(r#"{"controller": {"b": [0, 1, 300, 1, 1, 1]}}"#)
                .unwrap()
                .into_engine()
                .is_ok()
        );
        assert_eq!(key_of(r#"{"rate_hz": 9000}"#), "rate_hz");
        assert_eq!(key_of(r#"{"rate_hz": 3000}"#), "rate_hz"); // 333.33 µs
        assert_eq!(
            key_of(r#"{"controller": {"axes": ["w"]}}"#),
            "controller.axes[0]"
        );
        assert_eq!(key_of(r#"{"controller": {"axes": ["x"]}}"#), "force_axis");
        assert_eq!(
            key_of(r#"{"controller": {"law": "classical"}}"#),
            "controller.ki[2]"
        );
        assert_eq!(
            key_of(
                r#"{"controller": {"filter": {"kind": "fir", "cutoff_hz": 50, "taps": 14, "window": "hann"}}}"#
            ),
            "controller.filter.taps"
        );
        assert_eq!(
            key_of(r#"{"controller": {"filter": {"kind": "first_order", "cutoff_hz": 600}}}"#),
            "controller.filter.cutoff_hz"
        );
        assert_eq!(key_of(r#"{"sensor": {"sign": 2}}"#), "sensor.sign");
        assert_eq!(
            key_of(r#"{"sensor": {"rotation": [[1,0,0],[0,1,0],[0,0,-1]]}}"#),
            "sensor.rotation"
        );
        assert_eq!(
            key_of(r#"{"task": [{"kind": "move", "line": [0.1, 0, 0], "duration": -1, "fd": 5}]}"#),
            "task[0].duration"
        );
        assert_eq!(
            key_of(
                r#"{"task": [{"kind": "hold", "duration": 1, "fd": {"kind": "quintic", "t0": 1, "t1": 0, "v0": 0, "v1": 5}}]}"#
            ),
            "task[0].fd"
        );
        assert_eq!(key_of(r#"{"task": []}"#), "task");
        assert_eq!(
            key_of(r#"{"arm": {"upper_deg": [170, 120, 170, -130, 170, 120, 175]}}"#),
            "arm.upper_deg[3]"
        );
        assert_eq!(
            key_of(r#"{"arm": {"initial_deg": [0, 60, 0, 60, 0, 60, 200]}}"#),
            "arm.initial_deg[6]"
        );
        assert_eq!(
            key_of(r#"{"safety": {"sensor_range": [10, 500, 500, 50, 50, 50]}}"#),
            "safety.sensor_range[0]"
        );
        assert_eq!(
            key_of(r#"{"safety": {"watchdog_timeout": 0}}"#),
            "safety.watchdog_timeout"
        );
        assert_eq!(key_of(r#"{"bus": {"interface": "a/b"}}"#), "bus.interface");
        assert_eq!(key_of(r#"{"telemetry_capacity": 0}"#), "telemetry_capacity");
        assert_eq!(key_of(r#"{"pdu_timeout_ms": 0}"#), "pdu_timeout_ms");
        assert_eq!(key_of(r#"{"emulator": {"ke": -1}}"#), "emulator.ke");
        assert_eq!(
            key_of(r#"{"rt": {"fifo_priority": 0}}"#),
            "rt.fifo_priority"
        );
        assert_eq!(key_of(r#"{"rt": {"cpus": []}}"#), "rt.cpus");
        assert_eq!(key_of(r#"{"rt": {"cpus": [0, 4096]}}"#), "rt.cpus[1]");
        assert_eq!(
            key_of(r#"{"rt": {"timer_slack_ns": 0}}"#),
            "rt.timer_slack_ns"
        );
        assert_eq!(key_of(r#"{"rt": {"priority": 80}}"#), "rt.priority");
    }

    #[test]
    fn real_time_options_reach_the_engine_and_are_off_by_default() {
        let (c, _) = RunConfig::default().into_engine().unwrap();
        assert_eq!(c.rt, None);
        let json = r#"{"rt": {"fifo_priority": 80, "cpus": [1], "lock_memory": true, "timer_slack_ns": 1}}"#;
        let (c, _) = RunConfig::from_json(json).unwrap().into_engine().unwrap();
        let rt = c.rt.unwrap();
        assert_eq!(rt.fifo_priority, Some(80));
        assert_eq!(rt.cpus, Some(vec![1]));
        assert_eq!(rt.lock_memory, Some(PREFAULT_STACK));
        assert_eq!(rt.timer_slack_ns, Some(1));
    }

    #[test]
    fn an_external_force_source_maps_to_the_engine_and_needs_the_real_time_clock() {
        let c = RunConfig::from_json(
            r#"{"clock": "realtime", "force_source": {"kind": "external", "max_age_s": 0.02}}"#,
        )
        .unwrap();
        let (e, _) = c.into_engine().unwrap();
        assert_eq!(e.cycle.force_source, ForceSource::External);
        assert_eq!(e.cycle.safety.source_max_age_ns, Some(20_000_000));
        // It round-trips, and absent is the EtherCAT sensor.
        assert_eq!(RunConfig::from_json(&c.to_json()).unwrap(), c);
        let (e, _) = RunConfig::from_json(r#"{"force_source": {"kind": "ethercat"}}"#)
            .unwrap()
            .into_engine()
            .unwrap();
        assert_eq!(e.cycle.force_source, ForceSource::EtherCat);
        assert_eq!(e.cycle.safety.source_max_age_ns, None);
        // Refusals name the key.
        let err =
            RunConfig::from_json(r#"{"force_source": {"kind": "external", "max_age_s": 0.02}}"#)
                .unwrap()
                .into_engine()
                .err()
                .unwrap()
                .to_string();
        assert!(
            err.contains("`force_source.kind`") && err.contains("virtual"),
            "{err}"
        );
        assert_eq!(
            key_of(
                r#"{"clock": "realtime", "force_source": {"kind": "external", "max_age_s": 0}}"#
            ),
            "force_source.max_age_s"
        );
        assert_eq!(
            key_of(r#"{"clock": "realtime", "force_source": {"kind": "external"}}"#),
            "force_source"
        );
        assert_eq!(
            key_of(r#"{"force_source": {"kind": "can"}}"#),
            "force_source.kind"
        );
        assert_eq!(
            key_of(r#"{"force_source": {"kind": "ethercat", "max_age_s": 1}}"#),
            "force_source.max_age_s"
        );
    }

    #[test]
    fn a_network_interface_is_a_raw_socket_transport() {
        let c = RunConfig::from_json(r#"{"bus": {"interface": "veth0"}, "clock": "realtime"}"#)
            .unwrap();
        let (e, t) = c.into_engine().unwrap();
        assert!(matches!(t, Transport::RawSocket { ref interface } if interface == "veth0"));
        assert_eq!(e.clock, ClockMode::RealTime);
    }

    #[test]
    fn a_bare_number_is_a_constant_profile_and_the_approach_timeout_is_a_distance() {
        let c = RunConfig::from_json(
            r#"{"task": [{"kind": "approach", "direction": [0,0,-2], "speed": 0.005, "contact_force": 1, "timeout": 4},
                         {"kind": "hold", "duration": 1.5, "fd": 3}]}"#,
        )
        .unwrap();
        let (e, _) = c.into_engine().unwrap();
        match &e.task.phases()[0] {
            Phase::Approach {
                max_distance,
                direction,
                ..
            } => {
                assert!((max_distance - 0.02).abs() < 1e-12);
                assert_eq!(*direction, [0.0, 0.0, -1.0]);
            }
            p => panic!("{p:?}"),
        }
        match &e.task.phases()[1] {
            Phase::Hold { fd, duration } => {
                assert_eq!(*duration, 1.5);
                assert_eq!(fd.eval(0.7), 3.0);
            }
            p => panic!("{p:?}"),
        }
    }

    #[test]
    fn a_piecewise_profile_reads_start_and_profile_and_refuses_unknown_keys() {
        let c = RunConfig::from_json(
            r#"{"task": [{"kind": "hold", "duration": 2, "fd": {"kind": "piecewise", "pieces": [
                  {"start": 0, "profile": {"kind": "quintic", "t0": 0, "t1": 1, "v0": 0, "v1": 5}},
                  {"start": 1, "profile": 5}]}}]}"#,
        )
        .unwrap();
        let (e, _) = c.into_engine().unwrap();
        match &e.task.phases()[0] {
            Phase::Hold { fd, .. } => {
                assert_eq!(fd.eval(0.0), 0.0);
                assert!((fd.eval(0.5) - 2.5).abs() < 1e-12);
                assert_eq!(fd.eval(1.5), 5.0);
            }
            p => panic!("{p:?}"),
        }
        let err = RunConfig::from_json(
            r#"{"task": [{"kind": "hold", "duration": 2, "fd": {"kind": "step", "at": 1, "before": 0, "after": 5, "slope": 1}}]}"#,
        )
        .unwrap_err()
        .to_string();
        // The phase is an internally tagged enum (buffered by serde), so the path ends at the
        // phase; the message names the unknown key and what is allowed.
        assert!(err.contains("task[0]") && err.contains("`slope`"), "{err}");
    }
}
