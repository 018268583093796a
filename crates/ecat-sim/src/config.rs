//! Emulator configuration in TOML, validated, with errors that name the offending key.
//!
//! Every key is optional; an empty file (or no file) is the arm of the paper: seven CiA 402
//! drives and the F/T sensor at the paper's pose, over a level surface 1 mm under the probe.
//! The full reference of the keys, with units, is `docs/ecat-sim.md` at the repository root.
//!
//! ```toml
//! clock = "realtime"          # "realtime" or "virtual"
//! eeprom_read_bytes = 8       # 4 or 8
//!
//! [[device]]                  # in line order; default: one `kind = "arm"`
//! kind = "arm"                # the seven drives + the F/T sensor (8 SubDevices), at most once
//!
//! [[device]]
//! kind = "io"                 # reference digital-IO device (crate::testdev)
//! name = "IO 2/2"
//! outputs = 2
//! inputs = 2
//!
//! [world]                     # used by the arm
//! initial_deg = [0, 60, 0, 60, 0, 60, 0]
//! tool = 0.05                 # probe length along the flange z, m
//! ke = 27000.0                # contact stiffness, N/m
//! [world.surface]             # heights relative to the probe tip at the initial pose
//! kind = "plane"              # or "ridge" {height, amplitude, wavelength}, or "profile"
//! height = -0.001
//!
//! [sensor]                    # the F/T sensor (ft_sensor::FtParams)
//! force_noise = 0.2
//! seed = 1
//!
//! [drives]                    # the arm's seven drives
//! encoder_counts_per_rev = 524288   # at the joint output, 2^10 to 2^28 (0x608F)
//!
//! [faults]
//! seed = 1
//! drop_rate = 0.0
//! [[faults.event]]
//! kind = "drive_fault"        # see EventKind
//! at = 1.0                    # s of bus time
//! device = 3
//! ```

use iaac_core::Vector6;
use iaac_core::kinematics::PAPER_POSE_DEG;
use iaac_core::profile::ProfileSpec;
use serde::Deserialize;

use crate::app::AppFault;
use crate::arm::{arm_devices_with_encoder, arm_esc_config};
use crate::bus::Bus;
use crate::clock::{Clock, RealClock, VirtualClock};
use crate::drive::{COUNTS_PER_REV, check_counts_per_rev};
use crate::error::AppError;
use crate::esc::EscConfig;
use crate::fault::{FaultEvent, FaultKind, FaultPlan};
use crate::ft::{FtFault, FtParams};
use crate::subdevice::SubDevice;
use crate::testdev::{IoDevice, IoSpec, build_sii};
use crate::world::{Plane, ProfileSurface, Scene, SurfaceModel, World, paper_arm};

/// A configuration error naming the key, the value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file is not valid TOML or does not match the schema (the message names the key).
    #[error("config: {0}")]
    Parse(String),
    /// A value is out of its valid range.
    #[error("config key `{key}` = {value}: expected {expected}")]
    Invalid {
        /// Dotted key, e.g. `device[2].outputs`.
        key: String,
        /// The value found.
        value: String,
        /// The valid range.
        expected: &'static str,
    },
    /// A model (arm, surface, sensor) refused the values under this key.
    #[error("config key `{key}`: {message}")]
    Model {
        /// Dotted key, e.g. `world.surface.profile`.
        key: String,
        /// The model's own error, naming its parameter.
        message: String,
    },
    /// The file could not be read.
    #[error("config file {path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
}

impl ConfigError {
    /// The dotted key the error is about, when it names one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Invalid { key, .. } | ConfigError::Model { key, .. } => Some(key),
            ConfigError::Parse(_) | ConfigError::Io { .. } => None,
        }
    }
}

/// Which clock the bus runs on (the names `iaac run`'s `cycle.clock` uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Real time.
    #[default]
    Realtime,
    /// Virtual lock-step time (advanced by the caller).
    Virtual,
}

/// Kinds of devices the configuration can place on the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceKind {
    /// The arm: the seven CiA 402 joint drives (joints 0..6) then the F/T sensor, eight
    /// SubDevices sharing the `[world]`.
    Arm,
    /// The reference digital-IO device of [`crate::testdev`].
    Io,
}

fn default_read_bytes() -> u8 {
    8
}

/// One `[[device]]` entry. The identity and size keys belong to `kind = "io"`; the arm's
/// devices have fixed identities (DEVICES.md) and refuse them.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    /// Device kind.
    pub kind: DeviceKind,
    /// Name in the SII (io; default `IO {outputs}/{inputs}`).
    #[serde(default)]
    pub name: Option<String>,
    /// Vendor ID (io; default 0xAAC).
    #[serde(default)]
    pub vendor_id: Option<u32>,
    /// Product code (io; default 0x1001).
    #[serde(default)]
    pub product_code: Option<u32>,
    /// Revision (io; default 1).
    #[serde(default)]
    pub revision: Option<u32>,
    /// Serial number of the first of `count` devices (io; default 0).
    #[serde(default)]
    pub serial: Option<u32>,
    /// Output bytes (io; default 0).
    #[serde(default)]
    pub outputs: Option<usize>,
    /// Input bytes (io; default 0).
    #[serde(default)]
    pub inputs: Option<usize>,
    /// Mailbox size, 0 = none (io; default 0).
    #[serde(default)]
    pub mailbox: Option<u16>,
    /// Advertise distributed clocks (io; default false).
    #[serde(default)]
    pub dc: Option<bool>,
    /// How many identical devices, serials counting up (io; default 1; the arm: 1 only).
    #[serde(default)]
    pub count: Option<usize>,
}

impl DeviceConfig {
    fn count(&self) -> usize {
        match self.kind {
            DeviceKind::Arm => 8 * self.count.unwrap_or(1),
            DeviceKind::Io => self.count.unwrap_or(1),
        }
    }

    fn io(name: &str, product_code: u32, serial: u32, outputs: usize, inputs: usize) -> Self {
        DeviceConfig {
            kind: DeviceKind::Io,
            name: Some(name.to_owned()),
            vendor_id: None,
            product_code: Some(product_code),
            revision: None,
            serial: Some(serial),
            outputs: Some(outputs),
            inputs: Some(inputs),
            mailbox: None,
            dc: None,
            count: None,
        }
    }

    fn arm() -> Self {
        DeviceConfig {
            kind: DeviceKind::Arm,
            name: None,
            vendor_id: None,
            product_code: None,
            revision: None,
            serial: None,
            outputs: None,
            inputs: None,
            mailbox: None,
            dc: None,
            count: None,
        }
    }
}

fn default_height() -> f64 {
    -0.001
}
fn default_direction() -> [f64; 2] {
    [1.0, 0.0]
}

/// The `[world.surface]` table. Heights are relative to the probe tip at the initial pose (so
/// the default, a level plane at −1 mm, sits 1 mm under the probe), in the arm's base frame,
/// z up; `s` is the horizontal distance from `origin` along `direction`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SurfaceConfig {
    /// A plane through (tip x, tip y, tip z + `height`) with slopes `slope_x`, `slope_y`.
    Plane {
        /// Height under the tip, m (negative: below the probe).
        #[serde(default = "default_height")]
        height: f64,
        /// ∂h/∂x.
        #[serde(default)]
        slope_x: f64,
        /// ∂h/∂y.
        #[serde(default)]
        slope_y: f64,
    },
    /// A ridge `h(s) = height + amplitude · sin(2π s / wavelength)`: the paper's unknown curved
    /// surface.
    Ridge {
        /// Mean height under the tip, m (negative: below the probe).
        height: f64,
        /// Half the peak-to-peak variation, m (≥ 0).
        amplitude: f64,
        /// Wavelength, m (> 0).
        wavelength: f64,
        /// Where s = 0, base-frame (x, y) in m; default: the tip at the initial pose.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        origin: Option<[f64; 2]>,
        /// Horizontal direction of s (normalised; not zero).
        #[serde(default = "default_direction")]
        direction: [f64; 2],
    },
    /// `h = tip z + profile(s)`.
    Profile {
        /// The height profile: iaac-core's profile description with its axis read as distance
        /// (`frequency_hz` is cycles per metre, `at`/`t0`/`t1` are metres); heights in metres
        /// relative to the probe tip at the initial pose (a bare number is a constant height).
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        profile: ProfileSpec,
        /// Where s = 0, base-frame (x, y) in m; default: the tip at the initial pose.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        origin: Option<[f64; 2]>,
        /// Horizontal direction of s (normalised; not zero).
        #[serde(default = "default_direction")]
        direction: [f64; 2],
    },
}

impl Default for SurfaceConfig {
    fn default() -> Self {
        SurfaceConfig::Plane {
            height: default_height(),
            slope_x: 0.0,
            slope_y: 0.0,
        }
    }
}

fn default_pose() -> [f64; 7] {
    PAPER_POSE_DEG
}
fn default_tool() -> f64 {
    0.05
}
fn default_ke() -> f64 {
    27_000.0
}

/// The `[world]` table: the arm's initial pose, its probe and the surface it touches.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Initial joint positions, degrees (the paper's pose by default).
    #[serde(default = "default_pose")]
    pub initial_deg: [f64; 7],
    /// Straight probe along the flange z axis, m (default 0.05; `iaac run` takes its `arm.tool`,
    /// which the engine's kinematics uses too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<f64>,
    /// Contact stiffness, N/m (the paper's 27000 by default).
    #[serde(default = "default_ke")]
    pub ke: f64,
    /// The surface.
    #[serde(default)]
    pub surface: SurfaceConfig,
}

impl WorldConfig {
    /// The probe length, m.
    pub fn tool(&self) -> f64 {
        self.tool.unwrap_or_else(default_tool)
    }
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            initial_deg: default_pose(),
            tool: None,
            ke: default_ke(),
            surface: SurfaceConfig::default(),
        }
    }
}

/// The `[sensor]` table: the F/T sensor's [`FtParams`] (same names; defaults as there).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Counts per N (0x2001).
    pub counts_per_newton: Option<u32>,
    /// Counts per N·m (0x2002).
    pub counts_per_newton_metre: Option<u32>,
    /// Rated force range, ± N.
    pub force_range: Option<f64>,
    /// Rated torque range, ± N·m.
    pub torque_range: Option<f64>,
    /// Uniform noise half-width on the forces, N.
    pub force_noise: Option<f64>,
    /// Uniform noise half-width on the torques, N·m.
    pub torque_noise: Option<f64>,
    /// Zero offset per channel (fx, fy, fz N, tx, ty, tz N·m).
    pub bias: Option<[f64; 6]>,
    /// Sample period, ns.
    pub sample_period_ns: Option<u64>,
    /// Noise seed.
    pub seed: Option<u64>,
}

impl SensorConfig {
    /// The sensor parameters (not yet validated).
    pub fn params(&self) -> FtParams {
        let d = FtParams::default();
        FtParams {
            counts_per_newton: self.counts_per_newton.unwrap_or(d.counts_per_newton),
            counts_per_newton_metre: self
                .counts_per_newton_metre
                .unwrap_or(d.counts_per_newton_metre),
            force_range: self.force_range.unwrap_or(d.force_range),
            torque_range: self.torque_range.unwrap_or(d.torque_range),
            force_noise: self.force_noise.unwrap_or(d.force_noise),
            torque_noise: self.torque_noise.unwrap_or(d.torque_noise),
            bias: self.bias.map_or(d.bias, |b| Vector6::from_column_slice(&b)),
            sample_period_ns: self.sample_period_ns.unwrap_or(d.sample_period_ns),
            seed: self.seed.unwrap_or(d.seed),
        }
    }
}

/// The `[drives]` table: what the arm's seven drives share.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DrivesConfig {
    /// Encoder counts per revolution of the joint output (default 2^19 = 524 288).
    pub encoder_counts_per_rev: Option<u32>,
}

impl DrivesConfig {
    /// The encoder resolution, counts per output revolution (not yet validated).
    pub fn counts_per_rev(&self) -> u32 {
        self.encoder_counts_per_rev.unwrap_or(COUNTS_PER_REV)
    }
}

/// The `[faults]` table.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FaultsConfig {
    /// Seed.
    #[serde(default)]
    pub seed: u64,
    /// Frame loss probability.
    #[serde(default)]
    pub drop_rate: f64,
    /// Frame corruption probability.
    #[serde(default)]
    pub corrupt_rate: f64,
    /// Working-counter error probability.
    #[serde(default)]
    pub wkc_error_rate: f64,
    /// Scheduled events.
    #[serde(default)]
    pub event: Vec<EventConfig>,
}

/// Kinds of scheduled events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Link down for `duration`.
    LinkDown,
    /// Device `device` without power for `duration` (back in INIT).
    PowerLoss,
    /// Wrong working counters for `duration`.
    WkcError,
    /// Drive `device` faults with `code` (default 0x1000) until a fault reset.
    DriveFault,
    /// Drive `device`'s encoder reads `offset_counts` off for `duration`.
    EncoderGlitch,
    /// The F/T sensor's readings freeze (`counter_frozen`: the sample counter too).
    FtStuck,
    /// The F/T sensor reads the NaN-like pattern 0x80000000.
    FtNan,
    /// The F/T sensor's channels are pinned at ±0x7FFFFFFF.
    FtSaturated,
    /// The F/T sensor reports overload (± full scale).
    FtOverRange,
    /// The F/T sensor is healthy again.
    FtHeal,
}

impl EventKind {
    fn is_sensor(self) -> bool {
        matches!(
            self,
            EventKind::FtStuck
                | EventKind::FtNan
                | EventKind::FtSaturated
                | EventKind::FtOverRange
                | EventKind::FtHeal
        )
    }
}

/// One `[[faults.event]]`.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct EventConfig {
    /// What happens.
    pub kind: EventKind,
    /// Start, seconds of bus time.
    pub at: f64,
    /// Duration, seconds (link_down, power_loss, wkc_error, encoder_glitch: required; F/T
    /// faults: optional, healed after it; drive_fault, ft_heal: refused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Device position in the line (power_loss, drive_fault, encoder_glitch: required; F/T
    /// faults: default the arm's sensor; link_down, wkc_error: refused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<usize>,
    /// drive_fault: the CiA 402 error code shown in 0x603F (default 0x1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub code: Option<u16>,
    /// encoder_glitch: counts added to the position reading (not 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_counts: Option<i32>,
    /// ft_stuck: whether the sample counter stops as well (default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counter_frozen: Option<bool>,
}

/// What sits at one position of the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// A reference IO device.
    Io,
    /// The arm's drive of this joint.
    Drive(usize),
    /// The arm's F/T sensor.
    Sensor,
}

/// The whole configuration. `iaac run` reads the same type under `[bus.emulator]` (its clock
/// and line are the run's own there: `clock` and `device` are then refused).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Clock (default real time).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock: Option<ClockKind>,
    /// EEPROM read size, 4 or 8 (default 8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eeprom_read_bytes: Option<u8>,
    /// The line (empty in the file: the arm).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub device: Vec<DeviceConfig>,
    /// The arm's world.
    #[serde(default)]
    pub world: WorldConfig,
    /// The arm's F/T sensor.
    #[serde(default)]
    pub sensor: SensorConfig,
    /// The arm's drives.
    #[serde(default)]
    pub drives: DrivesConfig,
    /// Faults.
    #[serde(default)]
    pub faults: FaultsConfig,
}

fn invalid(key: String, value: impl core::fmt::Display, expected: &'static str) -> ConfigError {
    ConfigError::Invalid {
        key,
        value: value.to_string(),
        expected,
    }
}

fn model(key: &str, e: impl core::fmt::Display) -> ConfigError {
    ConfigError::Model {
        key: key.to_owned(),
        message: e.to_string(),
    }
}

fn rate(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(invalid(
            format!("faults.{key}"),
            v,
            "a probability in [0, 1]",
        ))
    }
}

/// The sensor's refusal names its parameter, which is the key under `[sensor]`.
fn sensor_error(e: AppError) -> ConfigError {
    match &e {
        AppError::OutOfRange { parameter, .. } => {
            // "force_range * counts_per_newton" names two keys; point at the first.
            let key = parameter.split(' ').next().unwrap_or(parameter);
            model(&format!("sensor.{key}"), &e)
        }
        _ => model("sensor", &e),
    }
}

/// A surface `h = tip z + profile(s)`, s along `direction` from `origin` (default the tip).
fn profile_surface(
    profile: iaac_core::profile::Profile,
    origin: Option<[f64; 2]>,
    direction: [f64; 2],
    tip: nalgebra::Vector3<f64>,
) -> Result<Box<dyn SurfaceModel>, ConfigError> {
    let origin = origin.unwrap_or([tip.x, tip.y]);
    if origin.iter().any(|v| !v.is_finite()) {
        return Err(invalid(
            "world.surface.origin".into(),
            format!("{origin:?}"),
            "finite coordinates",
        ));
    }
    let s = ProfileSurface::new(
        profile,
        (origin[0], origin[1]),
        (direction[0], direction[1]),
    )
    .map_err(|e| model("world.surface.direction", e))?;
    Ok(Box::new(Raised {
        surface: s,
        dz: tip.z,
    }))
}

/// Lifts the surface heights by the tip's start height (keys are relative to the tip).
#[derive(Debug)]
struct Raised<S> {
    surface: S,
    dz: f64,
}

impl<S: SurfaceModel> SurfaceModel for Raised<S> {
    fn height(&self, x: f64, y: f64) -> f64 {
        self.surface.height(x, y) + self.dz
    }
    fn gradient(&self, x: f64, y: f64) -> (f64, f64) {
        self.surface.gradient(x, y)
    }
}

impl Config {
    /// The old default line of reference devices: IO 2/2 with DC, inputs-only 4 bytes,
    /// outputs-only 1 byte (`kind = "io"`, for tests of the ESC side).
    pub fn reference_io() -> Self {
        let mut first = DeviceConfig::io("IO 2/2", 0x1001, 1, 2, 2);
        first.dc = Some(true);
        Self {
            device: vec![
                first,
                DeviceConfig::io("IN 4", 0x1003, 2, 0, 4),
                DeviceConfig::io("OUT 1", 0x1004, 3, 1, 0),
            ],
            ..Self::default()
        }
    }

    /// Parse and validate TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// The clock (real time unless the file says otherwise).
    pub fn clock(&self) -> ClockKind {
        self.clock.unwrap_or_default()
    }

    /// The EEPROM read size, bytes (8 unless the file says otherwise).
    pub fn eeprom_read_bytes(&self) -> u8 {
        self.eeprom_read_bytes.unwrap_or_else(default_read_bytes)
    }

    /// The devices of the line, in order: the file's `[[device]]` list, or the arm when it has
    /// none.
    pub fn line(&self) -> Vec<DeviceConfig> {
        if self.device.is_empty() {
            vec![DeviceConfig::arm()]
        } else {
            self.device.clone()
        }
    }

    /// Read, parse and validate a file.
    pub fn from_file(path: &str) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text)
    }

    /// Number of devices on the line.
    pub fn device_count(&self) -> usize {
        self.line().iter().map(DeviceConfig::count).sum()
    }

    /// What sits at each position of the line.
    pub fn layout(&self) -> Vec<Slot> {
        let mut out = Vec::new();
        for d in &self.line() {
            match d.kind {
                DeviceKind::Arm => {
                    out.extend((0..7).map(Slot::Drive));
                    out.push(Slot::Sensor);
                }
                DeviceKind::Io => out.extend((0..d.count()).map(|_| Slot::Io)),
            }
        }
        out
    }

    fn has_arm(&self) -> bool {
        self.line().iter().any(|d| d.kind == DeviceKind::Arm)
    }

    /// Check every value against its valid range (and build the arm's models once, so that
    /// [`Config::build_bus`] cannot fail on a validated configuration).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let read = self.eeprom_read_bytes();
        if read != 4 && read != 8 {
            return Err(invalid("eeprom_read_bytes".into(), read, "4 or 8"));
        }
        let mut arms = 0;
        for (i, d) in self.line().iter().enumerate() {
            let k = |f: &str| format!("device[{i}].{f}");
            match d.kind {
                DeviceKind::Arm => {
                    arms += 1;
                    if arms > 1 {
                        return Err(invalid(k("kind"), "\"arm\"", "at most one arm on the line"));
                    }
                    let io_keys = [
                        ("name", d.name.is_some()),
                        ("vendor_id", d.vendor_id.is_some()),
                        ("product_code", d.product_code.is_some()),
                        ("revision", d.revision.is_some()),
                        ("serial", d.serial.is_some()),
                        ("outputs", d.outputs.is_some()),
                        ("inputs", d.inputs.is_some()),
                        ("mailbox", d.mailbox.is_some()),
                        ("dc", d.dc.is_some()),
                    ];
                    if let Some((key, _)) = io_keys.iter().find(|(_, set)| *set) {
                        return Err(invalid(
                            k(key),
                            "set",
                            "absent for kind = \"arm\" (its devices have fixed identities)",
                        ));
                    }
                    if let Some(c) = d.count
                        && c != 1
                    {
                        return Err(invalid(k("count"), c, "1 for kind = \"arm\""));
                    }
                }
                DeviceKind::Io => {
                    let count = d.count.unwrap_or(1);
                    if count == 0 || count > 64 {
                        return Err(invalid(k("count"), count, "1 to 64"));
                    }
                    if let Some(n) = &d.name
                        && (n.is_empty() || n.len() > 64)
                    {
                        return Err(invalid(k("name"), format!("{n:?}"), "1 to 64 bytes"));
                    }
                    let outputs = d.outputs.unwrap_or(0);
                    if outputs > 256 {
                        return Err(invalid(k("outputs"), outputs, "0 to 256 bytes"));
                    }
                    let inputs = d.inputs.unwrap_or(0);
                    if inputs > 256 {
                        return Err(invalid(k("inputs"), inputs, "0 to 256 bytes"));
                    }
                    let mailbox = d.mailbox.unwrap_or(0);
                    if mailbox != 0 && !(32..=1024).contains(&mailbox) {
                        return Err(invalid(
                            k("mailbox"),
                            mailbox,
                            "0 (none) or 32 to 1024 bytes",
                        ));
                    }
                }
            }
        }
        if self.device_count() > 255 {
            return Err(invalid(
                "device".into(),
                self.device_count(),
                "at most 255 SubDevices in all",
            ));
        }
        // Checked with or without an arm: a value nothing uses is still a mistake to name.
        check_counts_per_rev(self.drives.counts_per_rev())
            .map_err(|e| model("drives.encoder_counts_per_rev", e))?;
        if self.has_arm() {
            self.world_model()?;
            self.sensor.params().validate().map_err(sensor_error)?;
            self.arm_q0()?;
        }
        rate("drop_rate", self.faults.drop_rate)?;
        rate("corrupt_rate", self.faults.corrupt_rate)?;
        rate("wkc_error_rate", self.faults.wkc_error_rate)?;
        let layout = self.layout();
        for (i, e) in self.faults.event.iter().enumerate() {
            self.validate_event(i, e, &layout)?;
        }
        Ok(())
    }

    fn validate_event(
        &self,
        i: usize,
        e: &EventConfig,
        layout: &[Slot],
    ) -> Result<(), ConfigError> {
        use EventKind::*;
        let k = |f: &str| format!("faults.event[{i}].{f}");
        if !e.at.is_finite() || e.at < 0.0 {
            return Err(invalid(k("at"), e.at, "a finite time >= 0 s"));
        }
        if let Some(d) = e.duration
            && (!d.is_finite() || d < 0.0)
        {
            return Err(invalid(k("duration"), d, "a finite duration >= 0 s"));
        }
        let duration_rule = match e.kind {
            LinkDown | PowerLoss | WkcError | EncoderGlitch => Some(true),
            DriveFault | FtHeal => Some(false),
            FtStuck | FtNan | FtSaturated | FtOverRange => None,
        };
        match (duration_rule, e.duration) {
            (Some(true), None) => {
                return Err(invalid(
                    k("duration"),
                    "missing",
                    "a duration for this kind",
                ));
            }
            (Some(false), Some(d)) => {
                return Err(invalid(
                    k("duration"),
                    d,
                    "absent (drive_fault latches until a fault reset; ft_heal is instant)",
                ));
            }
            _ => {}
        }
        if e.code.is_some() && e.kind != DriveFault {
            return Err(invalid(
                k("code"),
                "set",
                "only with kind = \"drive_fault\"",
            ));
        }
        if e.offset_counts.is_some() && e.kind != EncoderGlitch {
            return Err(invalid(
                k("offset_counts"),
                "set",
                "only with kind = \"encoder_glitch\"",
            ));
        }
        if e.counter_frozen.is_some() && e.kind != FtStuck {
            return Err(invalid(
                k("counter_frozen"),
                "set",
                "only with kind = \"ft_stuck\"",
            ));
        }
        if let Some(d) = e.device
            && d >= layout.len()
        {
            return Err(invalid(
                k("device"),
                d,
                "a position below the number of devices",
            ));
        }
        match e.kind {
            LinkDown | WkcError => {
                if let Some(d) = e.device {
                    return Err(invalid(k("device"), d, "absent: the fault hits the link"));
                }
            }
            PowerLoss => {
                if e.device.is_none() {
                    return Err(invalid(
                        k("device"),
                        "missing",
                        "a device position for power_loss",
                    ));
                }
            }
            DriveFault | EncoderGlitch => match e.device {
                None => {
                    return Err(invalid(k("device"), "missing", "the position of a drive"));
                }
                Some(d) if !matches!(layout[d], Slot::Drive(_)) => {
                    return Err(invalid(k("device"), d, "the position of a drive"));
                }
                _ => {}
            },
            _ => {
                debug_assert!(e.kind.is_sensor());
                match e.device {
                    None if !layout.contains(&Slot::Sensor) => {
                        return Err(invalid(
                            k("device"),
                            "missing",
                            "an F/T sensor on the line (kind = \"arm\")",
                        ));
                    }
                    Some(d) if layout[d] != Slot::Sensor => {
                        return Err(invalid(k("device"), d, "the position of the F/T sensor"));
                    }
                    _ => {}
                }
            }
        }
        if e.kind == EncoderGlitch && e.offset_counts.unwrap_or(0) == 0 {
            return Err(invalid(
                k("offset_counts"),
                e.offset_counts.map_or("missing".into(), |o| o.to_string()),
                "a non-zero count offset",
            ));
        }
        Ok(())
    }

    fn arm_q0(&self) -> Result<[f64; 7], ConfigError> {
        let mut q0 = [0.0; 7];
        for (j, (q, d)) in q0.iter_mut().zip(self.world.initial_deg).enumerate() {
            if !d.is_finite() {
                return Err(invalid(
                    format!("world.initial_deg[{j}]"),
                    d,
                    "a finite angle",
                ));
            }
            *q = d.to_radians();
        }
        arm_devices_with_encoder(q0, self.sensor.params(), self.drives.counts_per_rev())
            .map_err(|e| model("world.initial_deg", e))?;
        Ok(q0)
    }

    /// The arm's world: the paper's arm with the configured probe, at the start pose, over the
    /// configured surface.
    pub fn world_model(&self) -> Result<World, ConfigError> {
        let w = &self.world;
        let mut q0 = [0.0; 7];
        for (j, (q, d)) in q0.iter_mut().zip(w.initial_deg).enumerate() {
            if !d.is_finite() {
                return Err(invalid(
                    format!("world.initial_deg[{j}]"),
                    d,
                    "a finite angle",
                ));
            }
            *q = d.to_radians();
        }
        let arm = paper_arm(w.tool()).map_err(|e| model("world.tool", e))?;
        let tip = crate::world::ArmModel::tcp(&arm, &q0).translation.vector;
        let surface: Box<dyn SurfaceModel> = match &w.surface {
            SurfaceConfig::Plane {
                height,
                slope_x,
                slope_y,
            } => {
                for (key, v) in [
                    ("height", height),
                    ("slope_x", slope_x),
                    ("slope_y", slope_y),
                ] {
                    if !v.is_finite() {
                        return Err(invalid(
                            format!("world.surface.{key}"),
                            v,
                            "a finite number",
                        ));
                    }
                }
                let z0 = tip.z + height - slope_x * tip.x - slope_y * tip.y;
                Box::new(Plane::new(z0, *slope_x, *slope_y).map_err(|e| model("world.surface", e))?)
            }
            SurfaceConfig::Ridge {
                height,
                amplitude,
                wavelength,
                origin,
                direction,
            } => {
                if !(amplitude.is_finite() && *amplitude >= 0.0) {
                    return Err(invalid(
                        "world.surface.amplitude".into(),
                        amplitude,
                        "a finite height >= 0 m",
                    ));
                }
                if !(wavelength.is_finite() && *wavelength > 0.0) {
                    return Err(invalid(
                        "world.surface.wavelength".into(),
                        wavelength,
                        "a finite length > 0 m",
                    ));
                }
                let profile = iaac_core::profile::Profile::sinusoid(
                    *height,
                    *amplitude,
                    1.0 / wavelength,
                    0.0,
                )
                .map_err(|e| model("world.surface.height", e))?;
                profile_surface(profile, *origin, *direction, tip)?
            }
            SurfaceConfig::Profile {
                profile,
                origin,
                direction,
            } => {
                let p = profile
                    .build()
                    .map_err(|e| model("world.surface.profile", e))?;
                profile_surface(p, *origin, *direction, tip)?
            }
        };
        let scene = Scene::new(Box::new(arm), surface, w.ke).map_err(|e| model("world.ke", e))?;
        Ok(World::new(scene, q0))
    }

    /// The fault plan (times in ns of bus time; an F/T fault with a duration is followed by
    /// its heal).
    pub fn fault_plan(&self) -> FaultPlan {
        let s = |t: f64| (t * 1e9) as u64;
        let layout = self.layout();
        let sensor = layout.iter().position(|&l| l == Slot::Sensor).unwrap_or(0);
        let mut events = Vec::new();
        for e in &self.faults.event {
            let at_ns = s(e.at);
            let duration_ns = s(e.duration.unwrap_or(0.0));
            let app = |device, fault| FaultKind::App { device, fault };
            let dev = e.device.unwrap_or(sensor);
            let ft = |f| app(dev, AppFault::Sensor(f));
            let kind = match e.kind {
                EventKind::LinkDown => FaultKind::LinkDown,
                EventKind::WkcError => FaultKind::WkcError,
                EventKind::PowerLoss => FaultKind::PowerLoss { device: dev },
                EventKind::DriveFault => app(
                    dev,
                    AppFault::DriveFault {
                        code: e.code.unwrap_or(0x1000),
                    },
                ),
                EventKind::EncoderGlitch => app(
                    dev,
                    AppFault::EncoderGlitch {
                        offset: e.offset_counts.unwrap_or(0),
                        duration_ns,
                    },
                ),
                EventKind::FtStuck => ft(FtFault::Stuck {
                    counter_frozen: e.counter_frozen.unwrap_or(false),
                }),
                EventKind::FtNan => ft(FtFault::NanLike),
                EventKind::FtSaturated => ft(FtFault::Saturated),
                EventKind::FtOverRange => ft(FtFault::OverRange),
                EventKind::FtHeal => ft(FtFault::None),
            };
            events.push(FaultEvent {
                at_ns,
                duration_ns,
                kind,
            });
            if e.kind.is_sensor() && e.kind != EventKind::FtHeal && e.duration.is_some() {
                events.push(FaultEvent {
                    at_ns: at_ns.saturating_add(duration_ns),
                    duration_ns: 0,
                    kind: ft(FtFault::None),
                });
            }
        }
        FaultPlan {
            seed: self.faults.seed,
            drop_rate: self.faults.drop_rate,
            corrupt_rate: self.faults.corrupt_rate,
            wkc_error_rate: self.faults.wkc_error_rate,
            events,
        }
    }

    /// The SubDevices of the line.
    ///
    /// # Errors
    /// Only on a configuration that [`Config::validate`] refuses.
    pub fn devices(&self) -> Result<Vec<SubDevice>, ConfigError> {
        let mut out = Vec::new();
        let read_8 = self.eeprom_read_bytes() == 8;
        for d in &self.line() {
            match d.kind {
                DeviceKind::Arm => {
                    let (q0, ft) = (self.arm_q0()?, self.sensor.params());
                    for dev in arm_devices_with_encoder(q0, ft, self.drives.counts_per_rev())
                        .map_err(|e| model("world.initial_deg", e))?
                    {
                        let pos = out.len() as u64;
                        let cfg = EscConfig {
                            eeprom_read_8: read_8,
                            ..arm_esc_config(dev.sii(), pos)
                        };
                        out.push(SubDevice::new(cfg, Box::new(dev)));
                    }
                }
                DeviceKind::Io => {
                    let (outputs, inputs) = (d.outputs.unwrap_or(0), d.inputs.unwrap_or(0));
                    for r in 0..d.count() {
                        let spec = IoSpec {
                            name: d
                                .name
                                .clone()
                                .unwrap_or_else(|| format!("IO {outputs}/{inputs}")),
                            vendor_id: d.vendor_id.unwrap_or(0x0AAC),
                            product_code: d.product_code.unwrap_or(0x1001),
                            revision: d.revision.unwrap_or(1),
                            serial: d.serial.unwrap_or(0).wrapping_add(r as u32),
                            outputs,
                            inputs,
                            mailbox: d.mailbox.unwrap_or(0),
                        };
                        let pos = out.len() as u64;
                        let cfg = EscConfig {
                            eeprom: build_sii(&spec),
                            eeprom_read_8: read_8,
                            dc: d.dc.unwrap_or(false),
                            dc_local_base_ns: 1_000_003 * pos,
                            dc_drift_ppb: 0,
                        };
                        out.push(SubDevice::new(cfg, Box::new(IoDevice::new(&spec))));
                    }
                }
            }
        }
        Ok(out)
    }

    /// Build the bus. With a virtual clock, the returned handle advances it.
    ///
    /// # Errors
    /// Only on a configuration that [`Config::validate`] refuses.
    pub fn build_bus(&self) -> Result<(Bus, Option<VirtualClock>), ConfigError> {
        let (clock, handle): (Box<dyn Clock>, _) = match self.clock() {
            ClockKind::Realtime => (Box::new(RealClock::new()), None),
            ClockKind::Virtual => {
                let v = VirtualClock::new();
                (Box::new(v.clone()), Some(v))
            }
        };
        let world = if self.has_arm() {
            self.world_model()?
        } else {
            World::default()
        };
        let plan = self.fault_plan();
        let mut bus = Bus::new(self.devices()?, world, clock);
        if plan != FaultPlan::default() {
            bus = bus.with_faults(plan);
        }
        Ok((bus, handle))
    }
}

#[cfg(test)]
mod tests;
