//! `[telemetry]` and `[api]`: what the Python supervisor does around the cycle — the MCAP
//! recording and the control socket. Declared here with the rest of the run, so one parser
//! refuses their unknown keys and ranges like every other section's.

use serde::{Deserialize, Serialize};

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
        ranged("telemetry.flush_period", self.flush_period, 0.01, MAX_FLUSH_PERIOD, (false, false), "s")?;
        Ok(())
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
        ranged("api.heartbeat_period", self.heartbeat_period, 0.001, 10.0, (false, false), "s")?;
        Ok(())
    }
}
