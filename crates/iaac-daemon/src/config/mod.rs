//! The run configuration: one TOML document, the only description of a run.
//!
//! `iaac run --config FILE`, `iaac config --check FILE`, the Python API (`iaac.RunConfig`) and
//! the engine all read it through [`RunConfig::from_toml`]: the file is merged over the embedded
//! default ([`DEFAULT_TOML`], commented key by key; what `iaac config --default` prints), read
//! into these sections with unknown keys refused ("did you mean"), and validated — every range,
//! and the checks that span sections (the gains against the sampled loop the cycle runs, the
//! task's forces against the force limit and the loop's bandwidth, the emulated arm against the
//! arm's limits). A configuration that passes is one the engine accepts:
//! [`RunConfig::engine_parts`] cannot fail on it for a configuration reason.
//!
//! Merging: a table of the file merges key by key into the default's; an array replaces the
//! default's; a table with a `kind` different from the default's (a filter, a surface, a
//! profile) replaces it whole. So a file gives only what differs from the default.
//!
//! Sections: [`Bus`] (with the emulated arm, ecat-sim's own [`ecat_sim::config::Config`]),
//! [`Cycle`], [`Arm`], [`Sensor`], [`ForceSensor`], [`Controller`], [`TaskSpec`], [`Safety`],
//! [`Guard`],
//! [`Telemetry`], [`Api`]. The last three and the CAN half of `[force_sensor]` are the Python
//! supervisor's, declared here so that one parser judges the whole file.
//!
//! Units are SI (m, s, N, N·m, rad) except where a key says otherwise (`_deg`, `_hz`, `_ns`).

mod arm;
mod bus;
mod checks;
mod controller;
mod cycle;
mod engine;
mod error;
mod force_sensor;
mod guard;
mod parse;
mod profile;
mod safety;
mod sensor;
mod services;
mod task;
mod value;

#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

pub use arm::{Arm, JOINTS};
pub use bus::{Bus, DEFAULT_SYNC_ERROR_LIMIT, EMULATED, MAX_INTERFACE_NAME};
pub use controller::{
    Controller, DEFAULT_KAISER_ATTENUATION_DB, Filter, Law, MAX_TAPS, RealizationName, WindowName,
};
pub use cycle::{Clock, Cycle, MAX_RATE_HZ, MIN_RATE_HZ};
pub use engine::EngineParts;
pub use error::{ConfigError, ConfigResult, MAX_MESSAGE, Range, nearest, num, preview};
pub use force_sensor::{
    CAN_FAULT_KINDS, CAN_FRAME_BITS, CAN_LOG_SUFFIXES, CAN_MAX_LOAD, CanFault, ForceSensor, Source,
};
pub use guard::Guard;
pub use safety::{STUCK_SAMPLES, Safety};
pub use sensor::Sensor;
pub use services::{Api, AutoSeconds, MAX_COMMAND_RAMP_TIME, MAX_FLUSH_PERIOD, Telemetry};
pub use task::{Line, MAX_TASK_SPEED, Phase, TaskSpec};
pub use value::{AXIS_NAMES, AutoOr, Axis, Channel, PerAxis, PerAxisOrInf};

/// The embedded default run, commented key by key: the paper's unknown-surface task on the
/// emulated arm. Every key of the schema appears in it.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// One run: every section of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Where the EtherCAT line is, and the emulated arm.
    pub bus: Bus,
    /// Rate, clock, length, real-time options.
    pub cycle: Cycle,
    /// The arm's geometry and limits.
    pub arm: Arm,
    /// The F/T sensor's mounting and calibration.
    pub sensor: Sensor,
    /// Where the wrench comes from (and the CAN sensor).
    pub force_sensor: ForceSensor,
    /// The law, its gains and filter.
    pub controller: Controller,
    /// The task.
    pub task: TaskSpec,
    /// Safety limits and stops.
    pub safety: Safety,
    /// The stiffness estimate and the gain guard.
    pub guard: Guard,
    /// The supervisor's telemetry file.
    pub telemetry: Telemetry,
    /// The supervisor's control socket and heartbeat.
    pub api: Api,
}

/// A force or height profile from JSON text (a number, or a table with a `kind`), refused as
/// the file's profiles are: by key under `key` (`scenario.fd.kind`,
/// `scenario.fd.pieces[1].start`), with the nearest kind for a misspelt one.
///
/// # Errors
/// Text that is not JSON, or a profile description the schema refuses.
pub fn profile_from_json(json: &str, key: &str) -> ConfigResult<iaac_core::profile::ProfileSpec> {
    profile::from_json(json, key)
}

impl RunConfig {
    /// The embedded default ([`DEFAULT_TOML`]).
    pub fn default_run() -> Self {
        // The embedded text is checked by the test suite; failing here is a build defect.
        Self::from_toml(DEFAULT_TOML).unwrap_or_else(|e| panic!("embedded default: {e}"))
    }

    /// A validated run from TOML text, merged over the default.
    ///
    /// # Errors
    /// The first refusal, naming its key.
    pub fn from_toml(text: &str) -> ConfigResult<Self> {
        Self::from_table(parse::table(text)?)
    }

    /// A validated run from TOML bytes (a file's content): refuses text that is not UTF-8.
    ///
    /// # Errors
    /// As [`RunConfig::from_toml`].
    pub fn from_bytes(bytes: &[u8]) -> ConfigResult<Self> {
        let text = core::str::from_utf8(bytes).map_err(|e| {
            ConfigError::new(
                "(file)",
                format!(
                    "a byte 0x{:02x} at offset {}",
                    bytes[e.valid_up_to()],
                    e.valid_up_to()
                ),
                "UTF-8 text (TOML)",
            )
        })?;
        Self::from_toml(text)
    }

    /// A validated run from a parsed document, merged over the default.
    ///
    /// # Errors
    /// As [`RunConfig::from_toml`].
    pub fn from_table(user: toml::Table) -> ConfigResult<Self> {
        let mut doc = parse::table(DEFAULT_TOML)?;
        parse::merge(&mut doc, user);
        let run: Self = parse::deserialize(doc)?;
        run.validate()?;
        Ok(run)
    }

    /// This run with `changes` merged in (a table in the file's shape, e.g.
    /// `{cycle = {clock = "virtual"}}`), validated again.
    ///
    /// # Errors
    /// As [`RunConfig::from_toml`].
    pub fn with_changes(&self, changes: toml::Table) -> ConfigResult<Self> {
        let mut doc = self.to_table();
        parse::merge(&mut doc, changes);
        let run: Self = parse::deserialize(doc)?;
        run.validate()?;
        Ok(run)
    }

    /// The ramp time of a live command in force, s: `api.command_ramp_time`, `"auto"` resolved
    /// (the task's loading time, else `safety.force_ramp_time`).
    pub fn command_ramp_time(&self) -> f64 {
        match self.api.command_ramp_time {
            AutoSeconds::Seconds(t) => t,
            AutoSeconds::Auto => self
                .task
                .loading_time()
                .unwrap_or(self.safety.force_ramp_time),
        }
    }

    /// The whole run as a TOML table (every key, the default's included).
    pub fn to_table(&self) -> toml::Table {
        // Serializing plain data with string keys into a table cannot fail.
        toml::Table::try_from(self).unwrap_or_default()
    }

    /// The whole run as TOML text (without the default's comments).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Every numeric range the checks hold this run's keys to, as the checks state them (the
    /// bounds of the cross-section checks as they are for this run: the filter's cutoff below
    /// this rate's Nyquist frequency, the heartbeat within half of this watchdog), first per key,
    /// in the order the checks meet them. Only the checks this run reaches are met (a CAN
    /// sensor's ranges with `source = "can"`, a FIR's taps with `kind = "fir"`).
    pub fn ranges(&self) -> Vec<Range> {
        let (_, mut ranges) = error::recording(|| self.validate());
        let mut seen = std::collections::HashSet::new();
        ranges.retain(|r| seen.insert(r.key.clone()));
        ranges
    }

    /// Every check: each section's ranges, then the checks across sections, then the engine's
    /// and the emulator's own validation of what this run maps onto.
    ///
    /// # Errors
    /// The first refusal, naming its key.
    pub fn validate(&self) -> ConfigResult<()> {
        self.bus.check()?;
        self.cycle.check()?;
        self.arm.check()?;
        self.sensor.check()?;
        self.force_sensor.check()?;
        self.controller.check(self.cycle.rate())?;
        self.task.check()?;
        self.safety.check()?;
        self.guard.check()?;
        self.telemetry.check()?;
        self.api.check()?;
        self.check_across()?;
        self.engine_config()?;
        Ok(())
    }
}
