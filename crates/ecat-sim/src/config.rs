//! Emulator configuration in TOML, validated, with errors that name the offending key.
//!
//! ```toml
//! clock = "real"              # "real" or "virtual"
//! eeprom_read_bytes = 8       # 4 or 8
//!
//! [[device]]                  # in line order; repeat with `count`
//! kind = "io"                 # reference digital-IO device (inputs = outputs + 1)
//! name = "IO 2/2"
//! vendor_id = 0xAAC
//! product_code = 0x1001
//! revision = 1
//! serial = 1                  # incremented for each repeated device
//! outputs = 2
//! inputs = 2
//! mailbox = 0                 # mailbox size in bytes, 0 = none
//! dc = false
//! count = 1
//!
//! [faults]
//! seed = 1
//! drop_rate = 0.0
//! corrupt_rate = 0.0
//! wkc_error_rate = 0.0
//! [[faults.event]]
//! kind = "link_down"          # "link_down", "power_loss" (needs device), "wkc_error"
//! at_s = 1.0
//! duration_s = 0.5
//! ```

use serde::Deserialize;

use crate::bus::Bus;
use crate::clock::{Clock, RealClock, VirtualClock};
use crate::esc::EscConfig;
use crate::fault::{FaultEvent, FaultKind, FaultPlan};
use crate::subdevice::SubDevice;
use crate::testdev::{IoDevice, IoSpec, build_sii};
use crate::world::World;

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
    /// The file could not be read.
    #[error("config file {path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        message: String,
    },
}

/// Which clock the bus runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Real time.
    #[default]
    Real,
    /// Virtual lock-step time (advanced by the caller).
    Virtual,
}

/// Kinds of devices the configuration can place on the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceKind {
    /// The reference digital-IO device of [`crate::testdev`].
    Io,
}

fn one() -> usize {
    1
}
fn default_vendor() -> u32 {
    0x0AAC
}
fn default_product() -> u32 {
    0x1001
}
fn default_read_bytes() -> u8 {
    8
}

/// One `[[device]]` entry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    /// Device kind.
    pub kind: DeviceKind,
    /// Name in the SII.
    #[serde(default)]
    pub name: Option<String>,
    /// Vendor ID.
    #[serde(default = "default_vendor")]
    pub vendor_id: u32,
    /// Product code.
    #[serde(default = "default_product")]
    pub product_code: u32,
    /// Revision.
    #[serde(default = "one_u32")]
    pub revision: u32,
    /// Serial number of the first of `count` devices.
    #[serde(default)]
    pub serial: u32,
    /// Output bytes.
    #[serde(default)]
    pub outputs: usize,
    /// Input bytes.
    #[serde(default)]
    pub inputs: usize,
    /// Mailbox size (0 = none).
    #[serde(default)]
    pub mailbox: u16,
    /// Advertise distributed clocks.
    #[serde(default)]
    pub dc: bool,
    /// How many identical devices (serials counting up).
    #[serde(default = "one")]
    pub count: usize,
}

fn one_u32() -> u32 {
    1
}

/// The `[faults]` table.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Link down.
    LinkDown,
    /// A device loses power.
    PowerLoss,
    /// Wrong working counters.
    WkcError,
}

/// One `[[faults.event]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventConfig {
    /// What happens.
    pub kind: EventKind,
    /// Start, seconds of bus time.
    pub at_s: f64,
    /// Duration, seconds.
    pub duration_s: f64,
    /// Device position (power_loss).
    #[serde(default)]
    pub device: Option<usize>,
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Clock.
    #[serde(default)]
    pub clock: ClockKind,
    /// EEPROM read size, 4 or 8.
    #[serde(default = "default_read_bytes")]
    pub eeprom_read_bytes: u8,
    /// The line.
    #[serde(default)]
    pub device: Vec<DeviceConfig>,
    /// Faults.
    #[serde(default)]
    pub faults: FaultsConfig,
}

impl Default for Config {
    /// Three reference devices: IO 2/2 with DC, inputs-only 4 bytes, outputs-only 1 byte.
    fn default() -> Self {
        let io = |name: &str, product_code, serial, outputs, inputs, dc| DeviceConfig {
            kind: DeviceKind::Io,
            name: Some(name.to_owned()),
            vendor_id: default_vendor(),
            product_code,
            revision: 1,
            serial,
            outputs,
            inputs,
            mailbox: 0,
            dc,
            count: 1,
        };
        Self {
            clock: ClockKind::Real,
            eeprom_read_bytes: 8,
            device: vec![
                io("IO 2/2", 0x1001, 1, 2, 2, true),
                io("IN 4", 0x1003, 2, 0, 4, false),
                io("OUT 1", 0x1004, 3, 1, 0, false),
            ],
            faults: FaultsConfig::default(),
        }
    }
}

fn invalid(key: String, value: impl core::fmt::Display, expected: &'static str) -> ConfigError {
    ConfigError::Invalid {
        key,
        value: value.to_string(),
        expected,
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

impl Config {
    /// Parse and validate TOML text.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        c.validate()?;
        Ok(c)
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
        self.device.iter().map(|d| d.count).sum()
    }

    /// Check every value against its valid range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.eeprom_read_bytes != 4 && self.eeprom_read_bytes != 8 {
            return Err(invalid(
                "eeprom_read_bytes".into(),
                self.eeprom_read_bytes,
                "4 or 8",
            ));
        }
        if self.device.is_empty() {
            return Err(invalid("device".into(), "[]", "at least one [[device]]"));
        }
        for (i, d) in self.device.iter().enumerate() {
            let k = |f: &str| format!("device[{i}].{f}");
            if d.count == 0 || d.count > 64 {
                return Err(invalid(k("count"), d.count, "1 to 64"));
            }
            if let Some(n) = &d.name
                && (n.is_empty() || n.len() > 64)
            {
                return Err(invalid(k("name"), format!("{n:?}"), "1 to 64 bytes"));
            }
            if d.outputs > 256 {
                return Err(invalid(k("outputs"), d.outputs, "0 to 256 bytes"));
            }
            if d.inputs > 256 {
                return Err(invalid(k("inputs"), d.inputs, "0 to 256 bytes"));
            }
            if d.mailbox != 0 && !(32..=1024).contains(&d.mailbox) {
                return Err(invalid(
                    k("mailbox"),
                    d.mailbox,
                    "0 (none) or 32 to 1024 bytes",
                ));
            }
        }
        rate("drop_rate", self.faults.drop_rate)?;
        rate("corrupt_rate", self.faults.corrupt_rate)?;
        rate("wkc_error_rate", self.faults.wkc_error_rate)?;
        let n = self.device_count();
        for (i, e) in self.faults.event.iter().enumerate() {
            let k = |f: &str| format!("faults.event[{i}].{f}");
            if !e.at_s.is_finite() || e.at_s < 0.0 {
                return Err(invalid(k("at_s"), e.at_s, "a finite time >= 0 s"));
            }
            if !e.duration_s.is_finite() || e.duration_s < 0.0 {
                return Err(invalid(
                    k("duration_s"),
                    e.duration_s,
                    "a finite duration >= 0 s",
                ));
            }
            match (e.kind, e.device) {
                (EventKind::PowerLoss, None) => {
                    return Err(invalid(
                        k("device"),
                        "missing",
                        "a device position for power_loss",
                    ));
                }
                (EventKind::PowerLoss, Some(d)) if d >= n => {
                    return Err(invalid(
                        k("device"),
                        d,
                        "a position below the number of devices",
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// The fault plan.
    pub fn fault_plan(&self) -> FaultPlan {
        let s = |t: f64| (t * 1e9) as u64;
        FaultPlan {
            seed: self.faults.seed,
            drop_rate: self.faults.drop_rate,
            corrupt_rate: self.faults.corrupt_rate,
            wkc_error_rate: self.faults.wkc_error_rate,
            events: self
                .faults
                .event
                .iter()
                .map(|e| FaultEvent {
                    at_ns: s(e.at_s),
                    duration_ns: s(e.duration_s),
                    kind: match e.kind {
                        EventKind::LinkDown => FaultKind::LinkDown,
                        EventKind::WkcError => FaultKind::WkcError,
                        EventKind::PowerLoss => FaultKind::PowerLoss {
                            device: e.device.unwrap_or(0),
                        },
                    },
                })
                .collect(),
        }
    }

    /// The SubDevices of the line.
    pub fn devices(&self) -> Vec<SubDevice> {
        let mut out = Vec::new();
        for d in &self.device {
            for r in 0..d.count {
                let spec = IoSpec {
                    name: d
                        .name
                        .clone()
                        .unwrap_or_else(|| format!("IO {}/{}", d.outputs, d.inputs)),
                    vendor_id: d.vendor_id,
                    product_code: d.product_code,
                    revision: d.revision,
                    serial: d.serial.wrapping_add(r as u32),
                    outputs: d.outputs,
                    inputs: d.inputs,
                    mailbox: d.mailbox,
                };
                let pos = out.len() as u64;
                let cfg = EscConfig {
                    eeprom: build_sii(&spec),
                    eeprom_read_8: self.eeprom_read_bytes == 8,
                    dc: d.dc,
                    dc_local_base_ns: 1_000_003 * pos,
                };
                match d.kind {
                    DeviceKind::Io => out.push(SubDevice::new(cfg, Box::new(IoDevice::new(&spec)))),
                }
            }
        }
        out
    }

    /// Build the bus. With a virtual clock, the returned handle advances it.
    pub fn build_bus(&self) -> (Bus, Option<VirtualClock>) {
        let (clock, handle): (Box<dyn Clock>, _) = match self.clock {
            ClockKind::Real => (Box::new(RealClock::new()), None),
            ClockKind::Virtual => {
                let v = VirtualClock::new();
                (Box::new(v.clone()), Some(v))
            }
        };
        let plan = self.fault_plan();
        let mut bus = Bus::new(self.devices(), World::default(), clock);
        if plan != FaultPlan::default() {
            bus = bus.with_faults(plan);
        }
        (bus, handle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_full_file() {
        let c = Config::from_toml(
            r#"
            clock = "virtual"
            [[device]]
            kind = "io"
            outputs = 2
            inputs = 2
            count = 3
            serial = 10
            [[device]]
            kind = "io"
            name = "IN"
            inputs = 4
            dc = true
            [faults]
            seed = 3
            drop_rate = 0.01
            [[faults.event]]
            kind = "power_loss"
            device = 3
            at_s = 1.5
            duration_s = 0.25
            "#,
        )
        .unwrap();
        assert_eq!(c.device_count(), 4);
        let (bus, clock) = c.build_bus();
        assert!(clock.is_some());
        assert_eq!(bus.devices().len(), 4);
        assert_eq!(
            bus.devices()[2].esc().eeprom().word(14),
            12,
            "serials count up"
        );
        let p = c.fault_plan();
        assert_eq!(
            p.events[0],
            FaultEvent {
                at_ns: 1_500_000_000,
                duration_ns: 250_000_000,
                kind: FaultKind::PowerLoss { device: 3 }
            }
        );
    }

    #[test]
    fn errors_name_the_key() {
        let e = Config::from_toml("[[device]]\nkind = \"io\"\noutputs = 999\n").unwrap_err();
        assert!(e.to_string().contains("device[0].outputs"), "{e}");
        let e = Config::from_toml("[[device]]\nkind = \"io\"\n[faults]\ndrop_rate = 1.5\n")
            .unwrap_err();
        assert!(e.to_string().contains("faults.drop_rate"), "{e}");
        let e = Config::from_toml("[[device]]\nkind = \"io\"\n[[faults.event]]\nkind = \"power_loss\"\nat_s = 0\nduration_s = 1\n").unwrap_err();
        assert!(e.to_string().contains("faults.event[0].device"), "{e}");
        let e = Config::from_toml("[[device]]\nkind = \"io\"\nbogus = 1\n").unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        let e = Config::from_toml("[[device]]\nkind = \"drive9\"\n").unwrap_err();
        assert!(e.to_string().contains("drive9"), "{e}");
        let e =
            Config::from_toml("eeprom_read_bytes = 6\n[[device]]\nkind = \"io\"\n").unwrap_err();
        assert!(e.to_string().contains("eeprom_read_bytes"), "{e}");
        assert!(matches!(
            Config::from_file("/nonexistent/x.toml"),
            Err(ConfigError::Io { .. })
        ));
    }

    #[test]
    fn default_is_valid() {
        let c = Config::default();
        c.validate().unwrap();
        assert_eq!(c.device_count(), 3);
    }
}
