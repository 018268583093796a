//! The stops, a facet of [`Controller`]: deciding one (the most severe wins), and the stop
//! modes' transitions (controlled stop, retract, quick stop, disable); what a stop is, is in
//! [`super::stop`].

use iaac_core::Vector6;

use super::controller::Controller;
use super::drives::DriveStep;
use super::mode::{Mode, State};
use super::stop::{STALL_WINDOW_NS, StopReason, StopRecord};
use crate::cia402::{Goal, Progress};
use crate::safety::Reaction;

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
        // Keep the first reason (and its stall); escalate the reaction.
        let stall_ns = match self.stop {
            Some(s) => s.stall_ns,
            None => self.stall_before(&reason),
        };
        let reason = self.stop.map_or(reason, |s| s.reason);
        self.stop = Some(StopRecord {
            reason,
            reaction,
            at_ns: self.now_ns,
            phase: self.task.phase(),
            stall_ns,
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

    /// The cycle thread stood still for `stall_ns` (beyond one period) until bus time `now_ns`:
    /// a fault stop soon after is recorded with it.
    pub fn note_stall(&mut self, now_ns: u64, stall_ns: u64) {
        self.last_stall = Some((now_ns, stall_ns));
    }

    /// The stall a fault stop decided now follows, if any.
    fn stall_before(&self, reason: &StopReason) -> Option<u64> {
        let (ended_ns, stall_ns) = self.last_stall?;
        (reason.is_fault() && self.now_ns.saturating_sub(ended_ns) <= STALL_WINDOW_NS)
            .then_some(stall_ns)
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
