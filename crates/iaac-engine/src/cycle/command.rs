//! The supervisor's commands, as the cycle applies them at the start of a cycle.

use iaac_core::admittance::AxisParams;

use super::controller::Controller;
use super::stop::StopReason;
use crate::ring::{AxisGains, Command};
use crate::safety::Reaction;

impl Controller {
    /// The run reached its configured duration: a controlled stop, then the retract, as for a
    /// commanded stop, recorded as [`StopReason::Duration`].
    pub fn reach_duration(&mut self) {
        self.begin_stop(StopReason::Duration, Reaction::ControlledStop, true);
    }

    /// Applies a supervisor command (already validated by its sender).
    pub fn command(&mut self, command: Command) {
        match command {
            Command::Heartbeat { .. } => self.last_heartbeat_ns = self.now_ns,
            Command::Start => {
                self.started = true;
                self.paused = false;
            }
            Command::Pause => self.paused = true,
            Command::Stop => self.begin_stop(StopReason::Commanded, Reaction::ControlledStop, true),
            Command::Shutdown => {
                self.begin_stop(StopReason::Shutdown, Reaction::ControlledStop, true)
            }
            // Both move fd from the value in force along a ramp ([`super::ramp`]).
            Command::SetForce { fd } => {
                self.fd_override = Some(fd);
                self.fd_profile = None;
                self.start_fd_ramp();
            }
            Command::SetForceProfile { axis, profile } => {
                self.fd_override.get_or_insert(self.fd.into());
                self.fd_profile = Some((usize::from(axis), profile, 0.0));
                self.start_fd_ramp();
            }
            Command::SetGains { axis, gains } => self.set_gains(usize::from(axis), &gains),
        }
    }

    /// New gains on one axis of the law. Validated by the sender; the cycle checks again,
    /// against the range of the sampled analysis, and a refusal leaves the old gains and is
    /// counted. Accepted gains come into force along a transition ([`super::ramp`]), each
    /// cycle's set bumplessly.
    fn set_gains(&mut self, axis: usize, gains: &AxisGains) {
        let params = AxisParams {
            m: gains.m,
            b: gains.b,
            k: gains.k,
            ki: gains.ki,
            u_max: gains.u_max.is_finite().then_some(gains.u_max),
        };
        if self.law.check_sampled(axis, &params).is_ok() {
            self.start_gain_ramp(axis, params);
            self.guard.configure(axis, params);
        } else {
            self.limits.gains_refused += 1;
        }
    }
}
