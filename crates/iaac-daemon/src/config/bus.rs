//! `[bus]`: where the EtherCAT line is — the emulated arm in-process, or a network card — and
//! the emulated arm's world (`[bus.emulator]`, ecat-sim's own configuration type).

use serde::{Deserialize, Serialize};

pub use iaac_engine::bringup::DEFAULT_SYNC_ERROR_LIMIT;
use iaac_engine::bringup::SyncMode;

use super::error::{ConfigError, ConfigResult, num, ranged, whole};

/// The interface name meaning the in-process emulated arm.
pub const EMULATED: &str = "emulated";

/// Longest network interface name Linux accepts (IFNAMSIZ − 1).
pub const MAX_INTERFACE_NAME: usize = 15;

/// `[bus]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bus {
    /// `"emulated"` or a network interface name.
    pub interface: String,
    /// Reply time-out of a frame, s (0: the engine's defaults).
    pub pdu_timeout: f64,
    /// How the drives are synchronised: `"dc"` (distributed clocks, SYNC0 every cycle) or
    /// `"free_run"`.
    pub sync: String,
    /// DC: where the exchange reaches the drives, as a fraction of the period after SYNC0.
    pub dc_shift: f64,
    /// DC: the sync error counter limit written to every drive (0x10F1:02, ETG.1020 error settings):
    /// each SYNC0 edge without new outputs adds 3 to the drive's counter, each good one takes
    /// 1 off, and a counter past the limit is a fatal sync error (AL status 0x002C). 1 to 65535;
    /// the default is the largest ([`DEFAULT_SYNC_ERROR_LIMIT`]).
    pub sync_error_limit: u64,
    /// The emulated arm: ecat-sim's configuration (the same tables `iaac sim --config` reads;
    /// its `clock` and its line of devices are the run's own, so they are refused here).
    pub emulator: ecat_sim::config::Config,
}

/// The values of `bus.sync`.
pub const SYNC_MODES: [(&str, SyncMode); 2] =
    [("dc", SyncMode::Dc), ("free_run", SyncMode::FreeRun)];

impl Bus {
    /// The sync mode `bus.sync` names (checked by [`Bus::check`]).
    pub fn sync_mode(&self) -> SyncMode {
        SYNC_MODES
            .iter()
            .find(|(n, _)| *n == self.sync)
            .map_or(SyncMode::Dc, |(_, m)| *m)
    }

    /// Whether the bus is the in-process emulated arm.
    pub fn emulated(&self) -> bool {
        self.interface == EMULATED
    }

    pub(super) fn check(&self) -> ConfigResult<()> {
        let name = &self.interface;
        let ok = !name.is_empty()
            && name.len() <= MAX_INTERFACE_NAME
            && !name.contains(['/', ' ', '\t', '\n', '\0']);
        if !ok {
            return Err(ConfigError::new(
                "bus.interface",
                format!("{name:?}"),
                format!(
                    "\"emulated\" or a network interface name of 1 to {MAX_INTERFACE_NAME} characters, no '/' or space"
                ),
            ));
        }
        ranged(
            "bus.pdu_timeout",
            self.pdu_timeout,
            0.0,
            1.0,
            (false, false),
            "s",
        )?;
        if !SYNC_MODES.iter().any(|(n, _)| *n == self.sync) {
            return Err(ConfigError::new(
                "bus.sync",
                format!("{:?}", self.sync),
                "\"dc\" (distributed clocks) or \"free_run\"",
            ));
        }
        ranged(
            "bus.dc_shift",
            self.dc_shift,
            0.05,
            0.95,
            (false, false),
            "of the period",
        )?;
        // An UNSIGNED16 object; 0 would leave no room for a single missed edge (and some drives
        // read it as "monitoring off"), so the smallest limit is 1.
        whole(
            "bus.sync_error_limit",
            self.sync_error_limit,
            1,
            u64::from(u16::MAX),
        )?;
        let e = &self.emulator;
        if let Some(c) = e.clock {
            return Err(ConfigError::new(
                "bus.emulator.clock",
                format!("{c:?}").to_lowercase(),
                "absent: the emulated arm runs on cycle.clock",
            ));
        }
        if !e.device.is_empty() {
            return Err(ConfigError::new(
                "bus.emulator.device",
                format!("{} devices", e.device.len()),
                "absent: the run's emulated line is the arm (seven drives and the F/T sensor)",
            ));
        }
        if let Some(t) = e.world.tool {
            return Err(ConfigError::new(
                "bus.emulator.world.tool",
                num(t),
                "absent: the emulated probe is arm.tool",
            ));
        }
        Ok(())
    }
}
