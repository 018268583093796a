//! Where the cycle stands: the modes with the state each carries, and the transitions of the
//! start-up modes (enabling → taring → ready → running). The stop modes' are in
//! [`super::stop`], the running task's in [`super::setpoint`].

use iaac_core::Vector6;
use nalgebra::Rotation3;

use super::controller::Controller;
use super::drives::DriveStep;
use super::force::Reading;
use super::stop::StopReason;
use crate::cia402::Progress;
use crate::safety::Reaction;

/// Where the cycle stands (the kind of its mode, without the mode's state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Enabling the drives.
    #[default]
    Enabling,
    /// Averaging the tare.
    Taring,
    /// Holding; waiting for `Start`.
    Ready,
    /// Running the task.
    Running,
    /// A controlled stop: fd ramping to 0.
    ControlledStop,
    /// Moving away from the surface.
    Retracting,
    /// Quick stop of all drives.
    QuickStopping,
    /// Disabling the drives.
    Disabling,
    /// Done: drives disabled (or their disable timed out).
    Finished,
}

impl Mode {
    /// The mode's name, snake case (`controlled_stop`): how the status names it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Enabling => "enabling",
            Self::Taring => "taring",
            Self::Ready => "ready",
            Self::Running => "running",
            Self::ControlledStop => "controlled_stop",
            Self::Retracting => "retracting",
            Self::QuickStopping => "quick_stopping",
            Self::Disabling => "disabling",
            Self::Finished => "finished",
        }
    }

    /// The drives are expected in operation enabled.
    pub(super) const fn drives_enabled(self) -> bool {
        matches!(
            self,
            Self::Taring | Self::Ready | Self::Running | Self::ControlledStop | Self::Retracting
        )
    }

    /// The law may run (when the setpoint asks for force control).
    pub(super) const fn force_controlled(self) -> bool {
        matches!(self, Self::Running | Self::ControlledStop)
    }

    /// The reference is limited and tracked (otherwise the last joint command is held).
    pub(super) const fn tracking(self) -> bool {
        matches!(
            self,
            Self::Running | Self::ControlledStop | Self::Retracting | Self::Ready | Self::Taring
        )
    }
}

/// A mode and the state it carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum State {
    /// Enabling the drives; targets follow the actual positions.
    Enabling,
    /// Averaging the raw readings: their sum and count so far.
    Taring { sum: Vector6, n: u32 },
    /// Holding; waiting for `Start`.
    Ready,
    /// Running the task.
    Running,
    /// fd ramps from `fd_at_stop` to 0 over the ramp time; `t` into it so far, s. Then retract
    /// if `retract_after`, else disable.
    ControlledStop {
        t: f64,
        fd_at_stop: Vector6,
        retract_after: bool,
    },
    /// Moving away from the surface; `done` of the retract distance so far, m.
    Retracting { done: f64 },
    /// Quick stop of all drives.
    QuickStopping,
    /// Disabling the drives.
    Disabling,
    /// Done.
    Finished,
}

impl State {
    /// The mode's kind.
    pub(super) const fn kind(&self) -> Mode {
        match self {
            Self::Enabling => Mode::Enabling,
            Self::Taring { .. } => Mode::Taring,
            Self::Ready => Mode::Ready,
            Self::Running => Mode::Running,
            Self::ControlledStop { .. } => Mode::ControlledStop,
            Self::Retracting { .. } => Mode::Retracting,
            Self::QuickStopping => Mode::QuickStopping,
            Self::Disabling => Mode::Disabling,
            Self::Finished => Mode::Finished,
        }
    }
}

impl Controller {
    /// This cycle's transition of the mode, given the drives' progress, the reading and the
    /// flange rotation (for the tare's end).
    pub(super) fn advance_mode(
        &mut self,
        drives: &DriveStep,
        reading: &Reading,
        flange: &Rotation3<f64>,
    ) {
        match self.state {
            State::Enabling => self.enabling(drives),
            State::Taring { sum, n } => self.taring(sum, n, reading, flange),
            State::Ready => {
                if self.started {
                    self.task.restart([self.xr[0], self.xr[1], self.xr[2]]);
                    self.state = State::Running;
                }
            }
            State::Running => self.running(),
            State::ControlledStop {
                t,
                fd_at_stop,
                retract_after,
            } => self.controlled_stop(t, fd_at_stop, retract_after),
            State::Retracting { done } => self.retracting(done),
            State::QuickStopping => self.quick_stopping(drives),
            State::Disabling => self.disabling(drives),
            State::Finished => {}
        }
    }

    /// Targets follow the actual positions until every drive is enabled; then the reference
    /// starts at the tool's pose.
    fn enabling(&mut self, drives: &DriveStep) {
        self.q_cmd = self.q;
        match drives.worst {
            Progress::Done => {
                let tcp = self.config.arm.forward(&self.q);
                self.r0 = tcp.rotation;
                let p = tcp.translation.vector;
                self.xd = Vector6::new(p.x, p.y, p.z, 0.0, 0.0, 0.0);
                self.xr = self.xd;
                self.limiter.reset(&self.xr);
                self.state = State::Taring {
                    sum: Vector6::zeros(),
                    n: 0,
                };
                self.enabled_once = true;
                self.last_heartbeat_ns = self.now_ns;
            }
            Progress::TimedOut | Progress::Dropped => {
                let joint = drives.first_not_done();
                // Before the drives are enabled a stop disables them at once.
                self.begin_stop(
                    StopReason::EnableTimeout { joint },
                    Reaction::ControlledStop,
                    false,
                );
            }
            Progress::Pending => {}
        }
    }

    /// Adds a new finite raw reading to the tare; at `tare_samples` readings the bias is their
    /// mean (with none configured, the configured bias stays).
    fn taring(&mut self, mut sum: Vector6, mut n: u32, reading: &Reading, flange: &Rotation3<f64>) {
        let samples = self.config.sensor.tare_samples;
        if samples == 0 {
            self.finish_tare(None, flange);
            return;
        }
        let raw = *self.force.raw();
        if reading.new && raw.iter().all(|v| v.is_finite()) {
            sum += raw;
            n += 1;
            if n >= samples {
                self.finish_tare(Some(sum / f64::from(n)), flange);
                return;
            }
        }
        self.state = State::Taring { sum, n };
    }

    fn finish_tare(&mut self, bias: Option<Vector6>, flange: &Rotation3<f64>) {
        self.force.tared(bias, flange);
        self.state = State::Ready;
    }
}
