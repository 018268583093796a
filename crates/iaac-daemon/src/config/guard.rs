//! `[guard]`: the online stiffness estimate and the gain guard in the cycle (docs/design.md
//! §2.10), and its switch.

use iaac_engine::cycle::GuardConfig;
use serde::{Deserialize, Serialize};

use super::error::{ConfigResult, positive, ranged};

/// `[guard]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Guard {
    /// The guard runs.
    pub enabled: bool,
    /// ki is held to at most this fraction of the sampled bound at the estimate's upper
    /// confidence bound.
    pub fraction: f64,
    /// b may rise to this multiple of the configured b where no ki is stable.
    pub max_damping_ratio: f64,
    /// How often the gains are judged, s.
    pub check_period: f64,
    /// How long a change of the guard's takes to come into force, s.
    pub ramp_time: f64,
    /// RMS of the band-passed force error that is an oscillation, N.
    pub oscillation_rms: f64,
    /// How long an oscillation may persist after a halving of ki before the stop, s.
    pub oscillation_persist: f64,
}

impl Guard {
    pub(super) fn check(&self) -> ConfigResult<()> {
        ranged("guard.fraction", self.fraction, 0.0, 1.0, (true, false), "")?;
        ranged(
            "guard.max_damping_ratio",
            self.max_damping_ratio,
            1.0,
            100.0,
            (false, false),
            "",
        )?;
        ranged(
            "guard.check_period",
            self.check_period,
            0.001,
            1.0,
            (false, false),
            "s",
        )?;
        ranged(
            "guard.ramp_time",
            self.ramp_time,
            0.001,
            10.0,
            (false, false),
            "s",
        )?;
        positive("guard.oscillation_rms", self.oscillation_rms, "N")?;
        ranged(
            "guard.oscillation_persist",
            self.oscillation_persist,
            0.01,
            10.0,
            (false, false),
            "s",
        )?;
        Ok(())
    }

    /// The engine's guard, judging a loop with `loop_delay` samples of delay.
    pub fn engine(&self, loop_delay: usize) -> GuardConfig {
        GuardConfig {
            enabled: self.enabled,
            fraction: self.fraction,
            b_ratio: self.max_damping_ratio,
            check_period_s: self.check_period,
            ramp_s: self.ramp_time,
            oscillation_rms: self.oscillation_rms,
            oscillation_persist_s: self.oscillation_persist,
            loop_delay,
        }
    }
}
