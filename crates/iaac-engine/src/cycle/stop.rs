//! Why and how the cycle stopped.

use crate::safety::{Reaction, Reason};
use crate::task::TaskFailure;

/// Why the cycle stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// Every phase of the task completed.
    Completed,
    /// The supervisor sent `Stop`.
    Commanded,
    /// The supervisor sent `Shutdown`.
    Shutdown,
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
}

impl core::fmt::Display for StopReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Completed => f.write_str("task completed"),
            Self::Commanded => f.write_str("stop commanded by the supervisor"),
            Self::Shutdown => f.write_str("shutdown commanded by the supervisor"),
            Self::Safety(r) => write!(f, "safety: {r}"),
            Self::EnableTimeout { joint } => {
                write!(f, "drive {} did not enable in time", joint + 1)
            }
            Self::IkFailed { cycles } => {
                write!(f, "inverse kinematics failed {cycles} cycles in a row")
            }
            Self::Task(TaskFailure::NoContact { phase, distance }) => {
                write!(f, "no contact in phase {phase} after {distance:.4} m")
            }
        }
    }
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
}
