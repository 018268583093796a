//! `[telemetry]` and `[api]`: what the Python supervisor does around the cycle — the MCAP
//! recording and the control socket. Declared here with the rest of the run, so one parser
//! refuses their unknown keys and ranges like every other section's.

use serde::{Deserialize, Serialize};

use std::fmt;

use serde::Serializer;
use serde::de::{self, Deserializer, Visitor};

use super::error::{ConfigError, ConfigResult, ranged};

/// Longest telemetry flush period, s. A killed run loses what was not flushed: up to one flush
/// period, plus the supervisor's drain period (20 ms) twice. 0.9 s keeps that under a second.
pub const MAX_FLUSH_PERIOD: f64 = 0.9;

/// Longest Unix socket path, bytes (`sun_path` holds 108 with the terminating NUL).
pub const MAX_SOCKET_PATH: usize = 107;

/// `[telemetry]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Telemetry {
    /// The MCAP file ("" for none).
    pub file: String,
    /// How often the file is flushed, s.
    pub flush_period: f64,
    /// A PNG of the run beside the file.
    pub png: bool,
}

impl Telemetry {
    pub(super) fn check(&self) -> ConfigResult<()> {
        ranged(
            "telemetry.flush_period",
            self.flush_period,
            0.01,
            MAX_FLUSH_PERIOD,
            (false, false),
            "s",
        )?;
        Ok(())
    }
}

/// Longest ramp time of a live command, s.
pub const MAX_COMMAND_RAMP_TIME: f64 = 60.0;

/// `"auto"` or a time in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutoSeconds {
    /// Derived from the rest of the run (the key's docs say how).
    Auto,
    /// This many seconds.
    Seconds(f64),
}

impl<'de> Deserialize<'de> for AutoSeconds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = AutoSeconds;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("\"auto\" or a number of seconds")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<AutoSeconds, E> {
                Ok(AutoSeconds::Seconds(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<AutoSeconds, E> {
                Ok(AutoSeconds::Seconds(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<AutoSeconds, E> {
                Ok(AutoSeconds::Seconds(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<AutoSeconds, E> {
                match v {
                    "auto" => Ok(AutoSeconds::Auto),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

impl Serialize for AutoSeconds {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Auto => s.serialize_str("auto"),
            Self::Seconds(t) => s.serialize_f64(*t),
        }
    }
}

/// `[api]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Api {
    /// The control socket: `"auto"`, `""` (no API) or a path.
    pub socket: String,
    /// The supervisor's heartbeat period, s.
    pub heartbeat_period: f64,
    /// How long a live `set_force` or `set_gains` takes to come into force, s: the cycle moves
    /// fd (and the gains) from the values in force to the new ones along a quintic over this
    /// time. `"auto"`: the task's loading time ([`super::TaskSpec::loading_time`]), else
    /// `safety.force_ramp_time`.
    pub command_ramp_time: AutoSeconds,
}

impl Api {
    pub(super) fn check(&self) -> ConfigResult<()> {
        if self.socket.len() > MAX_SOCKET_PATH {
            return Err(ConfigError::new(
                "api.socket",
                format!("{:?}", self.socket),
                "a path of at most 107 bytes (the AF_UNIX limit)",
            ));
        }
        ranged(
            "api.heartbeat_period",
            self.heartbeat_period,
            0.001,
            10.0,
            (false, false),
            "s",
        )?;
        if let AutoSeconds::Seconds(t) = self.command_ramp_time {
            ranged(
                "api.command_ramp_time",
                t,
                0.0,
                MAX_COMMAND_RAMP_TIME,
                (true, false),
                "s",
            )?;
        }
        Ok(())
    }
}
