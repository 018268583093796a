//! The transitions of the start-up modes (enabling → taring → ready → running), a facet of
//! [`Controller`]; the modes themselves are in [`super::mode`].

use iaac_core::Vector6;
use nalgebra::Rotation3;

use super::controller::Controller;
use super::drives::DriveStep;
use super::force::Reading;
use super::mode::State;
use super::stop::StopReason;
use crate::cia402::Progress;
use crate::safety::Reaction;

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
