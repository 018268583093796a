//! `[force_sensor]`: where the F/T reading comes from — the F/T SubDevice on the EtherCAT bus,
//! or a CAN sensor that the Python supervisor reads with python-can (docs/can.md) and hands to
//! the cycle as an external source. Declared here with the rest of the run; the CAN adapter's
//! own names (python-can's interfaces) are checked by the Python side, which knows them.

use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, num, ranged, whole};
use super::value::Channel;

/// Kinds of fault the embedded CAN sensor emulator injects.
pub const CAN_FAULT_KINDS: [&str; 4] = ["drop", "stale", "garble", "bus_off"];
/// Suffixes of the CAN log formats (python-can's ASC and BLF writers).
pub const CAN_LOG_SUFFIXES: [&str; 2] = [".asc", ".blf"];
/// Bits of one classic CAN data frame of 8 bytes with an 11-bit identifier, worst-case bit
/// stuffing included (98 stuffable bits: at most 24 stuff bits; 13 fixed bits after the CRC).
pub const CAN_FRAME_BITS: f64 = 135.0;
/// Bus load the emulated sensor may take (two frames per sample).
pub const CAN_MAX_LOAD: f64 = 0.8;

/// The source of the wrench.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The F/T SubDevice's process data, every cycle.
    Ethercat,
    /// A CAN sensor read by the supervisor (python-can).
    Can,
}

/// One `[[force_sensor.faults]]`: a fault the emulated CAN sensor injects `at` s after it started,
/// for `count` frames (`drop`, `garble`) or samples (`stale`); `bus_off` for good.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanFault {
    /// One of [`CAN_FAULT_KINDS`].
    pub kind: String,
    /// When, s after the sensor started.
    pub at: f64,
    /// How many frames or samples.
    #[serde(default = "one")]
    pub count: u64,
}

fn one() -> u64 {
    1
}

/// `[force_sensor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSensor {
    /// Where the reading comes from.
    pub source: Source,
    /// python-can interface name.
    pub interface: String,
    /// Its channel.
    pub channel: Channel,
    /// Bit rate, bit/s.
    pub bitrate: u64,
    /// Identifier of the force frame (the torque frame is `base_id + 1`).
    pub base_id: u64,
    /// Oldest sample the cycle uses, s.
    pub max_age: f64,
    /// Bad frames in a row tolerated.
    pub max_bad_frames: u64,
    /// The CAN log: `"auto"`, `""` or a path ending in .asc or .blf.
    pub log: String,
    /// Other nodes share the bus: read only the sensor's two identifiers.
    pub shared_bus: bool,
    /// The emulated CAN sensor's sample rate, Hz.
    pub rate_hz: f64,
    /// Its uniform noise, ± N.
    pub noise: f64,
    /// Its noise seed.
    pub seed: u64,
    /// Its scripted faults (none by default: the default file shows the table in a comment, so
    /// that a file can add `[[force_sensor.faults]]` tables).
    #[serde(default)]
    pub faults: Vec<CanFault>,
}

impl ForceSensor {
    /// Whether the force comes over CAN.
    pub fn can(&self) -> bool {
        self.source == Source::Can
    }

    pub(super) fn check(&self) -> ConfigResult<()> {
        if let Channel::Name(n) = &self.channel
            && n.is_empty()
        {
            return Err(ConfigError::new(
                "force_sensor.channel",
                "\"\"",
                "the interface's channel: a non-empty name or an integer >= 0",
            ));
        }
        whole("force_sensor.bitrate", self.bitrate, 10_000, 1_000_000)?;
        whole("force_sensor.base_id", self.base_id, 0, 0x7FE)?;
        ranged(
            "force_sensor.max_age",
            self.max_age,
            0.0,
            1.0,
            (true, false),
            "s",
        )?;
        whole("force_sensor.max_bad_frames", self.max_bad_frames, 0, 1000)?;
        let log = self.log.to_lowercase();
        if !(log == "auto" || log.is_empty() || CAN_LOG_SUFFIXES.iter().any(|s| log.ends_with(s))) {
            return Err(ConfigError::new(
                "force_sensor.log",
                format!("{:?}", self.log),
                "\"auto\", \"\" (none) or a file ending in .asc or .blf (python-can's ASC or BLF)",
            ));
        }
        ranged(
            "force_sensor.rate_hz",
            self.rate_hz,
            0.0,
            4000.0,
            (true, false),
            "Hz",
        )?;
        ranged(
            "force_sensor.noise",
            self.noise,
            0.0,
            100.0,
            (false, false),
            "N",
        )?;
        for (i, f) in self.faults.iter().enumerate() {
            let key = |k: &str| format!("force_sensor.faults[{i}].{k}");
            if !CAN_FAULT_KINDS.contains(&f.kind.as_str()) {
                let hint = super::error::nearest(&f.kind, &CAN_FAULT_KINDS)
                    .map(|n| format!(" (did you mean {n:?}?)"))
                    .unwrap_or_default();
                let allowed = format!("one of {}", CAN_FAULT_KINDS.join(", "));
                return Err(ConfigError::with_message(
                    key("kind"),
                    format!("{:?}", f.kind),
                    &allowed,
                    format!(
                        "{} = {:?} is unknown{hint}; allowed: {allowed}",
                        key("kind"),
                        f.kind
                    ),
                ));
            }
            ranged(&key("at"), f.at, 0.0, 86_400.0, (false, false), "s")?;
            whole(&key("count"), f.count, 1, 10_000_000)?;
        }
        Ok(())
    }

    /// The checks that depend on the bus: a CAN sensor on python-can's in-process `virtual`
    /// bus exists only with the emulated arm, whose emulated sensor must fit the bus and the
    /// age limit.
    pub(super) fn check_with_bus(&self, emulated: bool) -> ConfigResult<()> {
        if !self.can() {
            return Ok(());
        }
        if self.interface == "virtual" && !emulated {
            return Err(ConfigError::new(
                "force_sensor.interface",
                "\"virtual\"",
                "an interface that reaches the sensor (\"socketcan\", \"pcan\", \"kvaser\", \
                 \"udp_multicast\", ...): python-can's \"virtual\" bus exists only inside this \
                 process, where only the emulated arm (bus.interface = \"emulated\") has a sensor",
            ));
        }
        if emulated {
            let most = CAN_MAX_LOAD * self.bitrate as f64 / (2.0 * CAN_FRAME_BITS);
            if self.rate_hz > most {
                return Err(ConfigError::new(
                    "force_sensor.rate_hz",
                    num(self.rate_hz),
                    format!(
                        "(0, {most:.0}] Hz at bitrate = {}: two frames of up to 135 bits per \
                         sample, at most 80% bus load",
                        self.bitrate
                    ),
                ));
            }
            let least = 2.0 / self.rate_hz;
            if self.max_age < least {
                return Err(ConfigError::new(
                    "force_sensor.max_age",
                    num(self.max_age),
                    format!(
                        "[{}, 1] s: at least two periods of the emulated sensor (rate_hz = {})",
                        num(least),
                        num(self.rate_hz)
                    ),
                ));
            }
        }
        Ok(())
    }
}
