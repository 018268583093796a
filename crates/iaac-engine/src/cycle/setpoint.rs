//! The running task's setpoint each cycle: xd and fd (the supervisor's force or profile in place
//! of the task's on the law's axes, reached along a ramp: [`super::ramp`]), the law on or off, the per-phase statistics; and the clamp
//! of fd to the force limit, whatever set it.

use iaac_core::Vector6;
use iaac_core::law::SixAxisLaw;

use super::controller::Controller;
use super::counts::MAX_PHASES;
use super::stop::StopReason;
use crate::safety::{FaultFlags, Reaction};
use crate::task::{Setpoint, TaskStep};

impl Controller {
    /// One step of the task (frozen while paused): its setpoint, the law restarted at contact, a
    /// controlled stop and retract when it is done or failed.
    pub(super) fn running(&mut self) {
        let axis = self.task.task().force_axis();
        let force = self.force.filtered()[axis];
        let dt = if self.paused { 0.0 } else { self.dt };
        let step = self
            .task
            .step(dt, force, [self.xr[0], self.xr[1], self.xr[2]]);
        let setpoint = match step {
            TaskStep::Run(s) => s,
            TaskStep::Contact(s) => {
                // Contact: the law starts from rest at the pose of contact (bumpless, no windup).
                self.law.reset();
                self.ex = Vector6::zeros();
                self.contact_ns = Some(self.now_ns);
                s
            }
            TaskStep::Done => {
                self.sample_phase = self.task.task().phases().len() as i64;
                self.begin_stop(StopReason::Completed, Reaction::ControlledStop, true);
                return;
            }
            TaskStep::Failed(f) => {
                self.begin_stop(StopReason::Task(f), Reaction::ControlledStop, true);
                return;
            }
        };
        self.apply(&setpoint, axis, dt);
    }

    /// Takes the task's `setpoint` on force axis `axis`, `dt` into the phase.
    fn apply(&mut self, setpoint: &Setpoint, axis: usize, dt: f64) {
        self.sample_phase = setpoint.phase as i64;
        self.xd[0] = setpoint.xd[0];
        self.xd[1] = setpoint.xd[1];
        self.xd[2] = setpoint.xd[2];
        self.fd = Vector6::zeros();
        self.fd[axis] = setpoint.fd;
        if let (Some(o), true) = (self.fd_override, setpoint.admittance) {
            let mut target: [f64; 6] = self.fd.into();
            for (i, a) in self.config.axes.iter().enumerate() {
                if a.is_some() {
                    target[i] = o[i];
                }
            }
            if let Some((i, profile, t)) = &mut self.fd_profile {
                target[*i] = profile.eval(*t);
                *t += dt;
            }
            // From the fd in force when the command came to what it asks, smoothly.
            self.fd = self.ramped_fd(target).into();
        }
        self.law_on = setpoint.admittance;
        if !setpoint.admittance {
            self.ex = Vector6::zeros();
        }
        if setpoint.phase < MAX_PHASES {
            let (f, raw) = (self.force.filtered()[axis], self.force.task()[axis]);
            self.phase_stats[setpoint.phase].add(f - self.fd[axis], f, raw);
        }
    }

    /// Clamps fd to the force limit, whatever set it; the warning bit when it did.
    pub(super) fn clamp_fd(&mut self) -> FaultFlags {
        let limit = &self.config.safety.force_limit;
        let mut clamped = false;
        for (i, fd) in self.fd.iter_mut().enumerate() {
            let c = fd.clamp(-limit[i], limit[i]);
            clamped |= c != *fd;
            *fd = c;
        }
        if clamped {
            self.limits.fd_clamped += 1;
            FaultFlags::FD_CLAMPED
        } else {
            FaultFlags::NONE
        }
    }
}
