//! Why and how the cycle stops: the record of a stop, its decision (a more severe stop overrides
//! a milder one in progress), and the transitions of the stop modes down to disabled drives.

use iaac_core::Vector6;

use super::controller::Controller;
use super::drives::DriveStep;
use super::mode::{Mode, State};
use crate::cia402::{Goal, Progress};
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

impl Controller {
    /// Decides a stop unless a stop at least as severe is already under way.
    pub(super) fn begin_stop(
        &mut self,
        reason: StopReason,
        reaction: Reaction,
        retract_after: bool,
    ) {
        if self.stop.is_some_and(|s| reaction <= s.reaction) {
            return;
        }
        if matches!(self.mode(), Mode::Disabling | Mode::Finished)
            && reaction != Reaction::QuickStop
        {
            return;
        }
        // Keep the first reason; escalate the reaction.
        let reason = self.stop.map_or(reason, |s| s.reason);
        self.stop = Some(StopRecord {
            reason,
            reaction,
            at_ns: self.now_ns,
            phase: self.task.phase(),
        });
        // Before the drives are enabled there is nothing to move: disable at once.
        if self.mode() == Mode::Enabling {
            self.enter_disabling();
            return;
        }
        match reaction {
            Reaction::ControlledStop => {
                self.state = State::ControlledStop {
                    t: 0.0,
                    fd_at_stop: self.fd,
                    retract_after,
                }
            }
            Reaction::RetractAndStop => self.state = State::Retracting { done: 0.0 },
            Reaction::QuickStop => {
                self.state = State::QuickStopping;
                self.drives.set_goal(Goal::QuickStop);
            }
        }
    }

    fn enter_disabling(&mut self) {
        self.state = State::Disabling;
        self.drives.set_goal(Goal::Disable);
    }

    /// fd ramps to 0 with the law running (the tool lifts off by itself: with fd = 0 a pressing
    /// force gives a retracting ex); then retract or disable.
    pub(super) fn controlled_stop(&mut self, t: f64, fd_at_stop: Vector6, retract_after: bool) {
        let t = t + self.dt;
        let ramp = self.config.stop.force_ramp_s;
        self.fd = fd_at_stop * (1.0 - t / ramp).max(0.0);
        if t < ramp {
            self.state = State::ControlledStop {
                t,
                fd_at_stop,
                retract_after,
            };
        } else if retract_after && self.config.stop.retract_distance > 0.0 {
            self.state = State::Retracting { done: 0.0 };
        } else {
            self.enter_disabling();
        }
    }

    /// With the law frozen, xd moves away from the surface along the force axis at the retract
    /// speed, then the drives are disabled.
    pub(super) fn retracting(&mut self, done: f64) {
        self.law_on = false;
        let stop = &self.config.stop;
        let step = (stop.retract_speed * self.dt).min(stop.retract_distance - done);
        let done = done + step;
        // Away from the surface: positive along the force axis (a positive ex retracts).
        self.xd[self.task.task().force_axis()] += step;
        if done >= stop.retract_distance - 1e-12 {
            self.enter_disabling();
        } else {
            self.state = State::Retracting { done };
        }
    }

    /// Waits for the drives' quick stop (or its time-out), then disables them.
    pub(super) fn quick_stopping(&mut self, drives: &DriveStep) {
        self.law_on = false;
        if matches!(drives.worst, Progress::Done | Progress::TimedOut)
            || self
                .drives
                .any_waited(self.config.stop.drive_timeout_cycles)
        {
            self.enter_disabling();
        }
    }

    /// Waits for the drives' disable (or its time-out), and records how it went.
    pub(super) fn disabling(&mut self, drives: &DriveStep) {
        self.law_on = false;
        let done = drives.worst == Progress::Done;
        if done
            || self
                .drives
                .any_waited(self.config.stop.drive_timeout_cycles)
        {
            self.disable = Some(if done {
                Progress::Done
            } else {
                Progress::TimedOut
            });
            self.state = State::Finished;
        }
    }
}
