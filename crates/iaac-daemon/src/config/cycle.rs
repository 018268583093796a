//! `[cycle]`: the rate, the clock, the run's length and the cycle thread's real-time options.

use serde::{Deserialize, Serialize};

use iaac_engine::bringup::{
    MAX_INTERPOLATION_PERIOD_NS, interpolation_period, nearest_interpolation_periods,
};
use iaac_engine::rt::MAX_FIFO_PRIORITY;

use super::error::{ConfigError, ConfigResult, num, ranged, whole};

/// Slowest cycle rate accepted, Hz: the longest period the drives' interpolation period (0x60C2)
/// expresses, 255 ms.
pub const MIN_RATE_HZ: f64 = 1e9 / MAX_INTERPOLATION_PERIOD_NS as f64;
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

/// The rate of a period, as short as it can be written and still give that period.
fn rate_of(period_ns: u64) -> String {
    let rate = 1e9 / period_ns as f64;
    let short = num(rate);
    match short.parse::<f64>() {
        Ok(r) if (1e9 / r).round() as u64 == period_ns => short,
        _ => format!("{rate}"),
    }
}

impl Cycle {
    /// The period, ns: the rate's, rounded to the nearest nanosecond, as the engine runs it.
    /// The one granularity rule is the engine's: a period the drives' interpolation period
    /// (0x60C2) expresses exactly, 1 to 255 steps of 1 ms, 100 µs, 10 µs or 1 µs.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// The period, s.
    pub fn dt(&self) -> f64 {
        self.period_ns() as f64 * 1e-9
    }

    /// The rate the cycle runs at, Hz: that of [`Cycle::period_ns`] (what the engine designs the
    /// force filter for; `rate_hz` itself when its period is a whole number of nanoseconds).
    pub fn rate(&self) -> f64 {
        1e9 / self.period_ns() as f64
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
        let period = self.period_ns();
        if interpolation_period(period).is_err() {
            let (shorter, longer) = nearest_interpolation_periods(period);
            let near: Vec<String> = [longer, shorter]
                .into_iter()
                .flatten()
                .map(|p| format!("{} Hz", rate_of(p)))
                .collect();
            return Err(ConfigError::new(
                "cycle.rate_hz",
                num(rate),
                format!(
                    "a rate whose period the drives' interpolation period (0x60C2) expresses \
                     exactly: 1 to 255 steps of 1 ms, 100 us, 10 us or 1 us (this one is {period} \
                     ns), e.g. {}",
                    near.join(" or ")
                ),
            ));
        }
        ranged(
            "cycle.duration",
            self.duration,
            0.0,
            1e6,
            (false, false),
            "s",
        )?;
        // 0 is the normal scheduler; 1 to 99 are SCHED_FIFO's priorities.
        whole(
            "cycle.fifo_priority",
            self.fifo_priority,
            0,
            MAX_FIFO_PRIORITY as u64,
        )?;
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
