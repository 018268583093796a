//! Why the cycle stopped: the reason and the record of a stop (types only; deciding a stop and
//! the stop modes' transitions are in [`super::stopping`]).
//!
//! # A stop after a stall
//! When the cycle thread stood still (its wake-to-wake interval more than [`STALL_MIN_PERIODS`]
//! periods over one period: the host did not run it) and a fault stops the run within
//! [`STALL_WINDOW_NS`] of bus time after, the record keeps the stall ([`StopRecord::stall_ns`])
//! and its message says so: "drive of joint 1 in fault (statusword 0x0208): the cycle thread
//! stalled 114 ms before the drive faulted". The drives saw no new target for that long (their
//! SM watchdog, a following error, a target that jumped); the fault is the host's, not the
//! drive's.

use crate::safety::{Joint, Reaction, Reason};
use crate::task::TaskFailure;

/// A wake-to-wake interval longer than one period by more than this many periods is a stall of
/// the cycle thread.
pub const STALL_MIN_PERIODS: u64 = 10;
/// A fault stop this long (bus time, ns) after a stall ended is recorded with it.
pub const STALL_WINDOW_NS: u64 = 250_000_000;

/// Why the cycle stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// Every phase of the task completed.
    Completed,
    /// The supervisor sent `Stop`.
    Commanded,
    /// The supervisor sent `Shutdown`.
    Shutdown,
    /// The run reached its configured duration (the engine's cycle bound).
    Duration,
    /// The safety monitor tripped.
    Safety(Reason),
    /// The drives did not enable in time (joint index of the first that did not).
    EnableTimeout {
        /// Joint index.
        joint: u8,
    },
    /// Inverse kinematics failed too many cycles in a row.
    IkFailed {
        /// Consecutive failures.
        cycles: u32,
    },
    /// The task could not go on.
    Task(TaskFailure),
    /// The gain guard found no stable gain set within its ranges against the estimated
    /// stiffness ([`super::guard`]).
    NoStableGains {
        /// The task axis.
        axis: u8,
        /// The stiffness judged against (the estimate's upper confidence bound), N/m.
        ke: f64,
    },
    /// The force error kept oscillating after the guard halved ki.
    Oscillation {
        /// The task axis.
        axis: u8,
        /// The band RMS of the force error, N.
        rms: f64,
    },
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Completed => f.write_str("task completed"),
            Self::Commanded => f.write_str("stop commanded by the supervisor"),
            Self::Shutdown => f.write_str("shutdown commanded by the supervisor"),
            Self::Duration => f.write_str("the run reached its configured duration"),
            Self::Safety(r) => write!(f, "safety: {r}"),
            Self::EnableTimeout { joint } => {
                write!(f, "drive of {} did not enable in time", Joint(*joint))
            }
            Self::IkFailed { cycles } => {
                write!(f, "inverse kinematics failed {cycles} cycles in a row")
            }
            Self::Task(TaskFailure::NoContact { phase, distance }) => {
                write!(f, "no contact in phase {phase} after {distance:.4} m")
            }
            Self::NoStableGains { axis, ke } => write!(
                f,
                "gain guard: no stable gains on axis {} within the guard's ranges for a contact \
                 stiffness up to {ke:.0} N/m",
                axis_name(*axis)
            ),
            Self::Oscillation { axis, rms } => write!(
                f,
                "gain guard: the force on axis {} kept oscillating ({rms:.2} N RMS) after ki was \
                 halved",
                axis_name(*axis)
            ),
        }
    }
}

/// A task axis' name (x, y, z, rx, ry, rz).
fn axis_name(axis: u8) -> &'static str {
    ["x", "y", "z", "rx", "ry", "rz"]
        .get(usize::from(axis))
        .copied()
        .unwrap_or("?")
}

/// A stop as it was decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRecord {
    /// Why.
    pub reason: StopReason,
    /// How.
    pub reaction: Reaction,
    /// Bus time of the decision, ns.
    pub at_ns: u64,
    /// Task phase active then (the number of phases if none).
    pub phase: usize,
    /// How long the cycle thread had stood still (beyond one period) shortly before a fault
    /// stop, ns ([`STALL_WINDOW_NS`]); `None` without such a stall.
    pub stall_ns: Option<u64>,
}

impl StopReason {
    /// Whether the run was stopped by a fault (not by its end or on request).
    pub const fn is_fault(&self) -> bool {
        !matches!(
            self,
            Self::Completed | Self::Commanded | Self::Shutdown | Self::Duration
        )
    }

    /// What happened, as "the cycle thread stalled … before ___" ends.
    const fn event(&self) -> &'static str {
        match self {
            Self::Safety(Reason::DriveFault { .. }) => "the drive faulted",
            Self::Safety(Reason::DriveDisabled { .. }) => "the drive left operation enabled",
            Self::Safety(Reason::FollowingError { .. }) => "the following error",
            Self::Safety(Reason::FramesLost { .. }) => "the replies went missing",
            Self::Safety(Reason::WorkingCounter { .. }) => "the working-counter errors",
            Self::Safety(Reason::JointLimit { .. }) => "the joint left its limits",
            Self::IkFailed { .. } => "inverse kinematics failed",
            _ => "this stop",
        }
    }
}

/// The stop's message: the reason, and the stall before it if there was one.
impl core::fmt::Display for StopRecord {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.reason)?;
        if let Some(ns) = self.stall_ns {
            let ms = ns as f64 / 1e6;
            let digits = if ms >= 10.0 { 0 } else { 1 };
            write!(
                f,
                ": the cycle thread stalled {ms:.digits$} ms before {}",
                self.reason.event()
            )?;
        }
        Ok(())
    }
}
