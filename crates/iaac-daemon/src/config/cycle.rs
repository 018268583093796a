//! `[cycle]`: the rate, the clock, the run's length and the cycle thread's real-time options.

use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, num, ranged, whole};

/// Slowest cycle rate accepted, Hz.
pub const MIN_RATE_HZ: f64 = 1.0;
/// Fastest cycle rate accepted, Hz (the engine's).
pub const MAX_RATE_HZ: f64 = iaac_engine::engine::MAX_RATE_HZ;

/// Which clock the cycle runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Clock {
    /// `CLOCK_MONOTONIC`, sleeping to absolute deadlines.
    Realtime,
    /// Lock-step virtual time: deterministic, as fast as it goes.
    Virtual,
}

/// `[cycle]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cycle {
    /// Cycle rate, Hz.
    pub rate_hz: f64,
    /// The clock.
    pub clock: Clock,
    /// Stop after this many seconds of bus time (0: when the task ends).
    pub duration: f64,
    /// `SCHED_FIFO` priority of the cycle thread, 1 to 99 (0: the normal scheduler).
    pub fifo_priority: u64,
    /// CPUs the cycle thread is pinned to (empty: any).
    pub cpus: Vec<u64>,
    /// `mlockall` and a prefaulted stack.
    pub lock_memory: bool,
    /// Timer slack of the cycle thread, ns (0: the kernel's default).
    pub timer_slack_ns: u64,
}

impl Cycle {
    /// The period, ns. The one granularity rule: a whole number of microseconds, because the
    /// drives take the cycle as their interpolation period (0x60C2) in µs steps.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// The period, s.
    pub fn dt(&self) -> f64 {
        self.period_ns() as f64 * 1e-9
    }

    pub(super) fn check(&self) -> ConfigResult<()> {
        let rate = ranged(
            "cycle.rate_hz",
            self.rate_hz,
            MIN_RATE_HZ,
            MAX_RATE_HZ,
            (false, false),
            "Hz",
        )?;
        let period_us = 1e6 / rate;
        if (period_us - period_us.round()).abs() > 1e-6 {
            let lower = (1e6 / period_us.ceil()).max(MIN_RATE_HZ);
            let upper = (1e6 / period_us.floor()).min(MAX_RATE_HZ);
            return Err(ConfigError::new(
                "cycle.rate_hz",
                num(rate),
                format!(
                    "a rate whose period is a whole number of microseconds (the drives' \
                     interpolation period), e.g. {} or {} Hz",
                    num(lower),
                    num(upper)
                ),
            ));
        }
        ranged("cycle.duration", self.duration, 0.0, 1e6, (false, false), "s")?;
        if self.fifo_priority != 0 {
            whole("cycle.fifo_priority", self.fifo_priority, 1, 99)?;
        }
        for (i, c) in self.cpus.iter().enumerate() {
            whole(&format!("cycle.cpus[{i}]"), *c, 0, 1023)?;
        }
        whole(
            "cycle.timer_slack_ns",
            self.timer_slack_ns,
            0,
            u64::from(u32::MAX),
        )?;
        Ok(())
    }
}
