//! From the law to the joint command: IAAC on the selected axes (ef = f − fd, eq. (9)–(11)),
//! xr = xd + ex under the bound on the reference's speed and acceleration ([`crate::limiter`];
//! when it clips, the law continues from the clipped reference), then inverse kinematics from
//! the current joint command (not the measured joints: see the module docs of
//! [`crate::cycle`]), joint limits and a per-joint rate limit.

use iaac_core::Vector6;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::controller::Controller;
use super::mode::Mode;
use super::stop::StopReason;
use crate::JOINTS;
use crate::safety::{FaultFlags, Reaction};

impl Controller {
    /// The law's step, while force control is on and the reading is trusted (`wrench_ok`):
    /// ex before it, if it ran.
    pub(super) fn step_law(&mut self, wrench_ok: bool) -> Option<Vector6> {
        if !(self.law_on && wrench_ok && self.mode().force_controlled()) {
            return None;
        }
        let ex_before = self.ex;
        let ef = self.force.filtered() - self.fd;
        self.law.step_mut(&ef, &mut self.ex);
        Some(ex_before)
    }

    /// The limited reference and the joint command that tracks it, in the modes that track
    /// (`before`: the mode at the start of the cycle — a mode left in this cycle for disabling
    /// still gets this cycle's reference, the last retract step); otherwise (quick stop,
    /// disabling, finished) the last command is held. `law_ran`: ex before the law's step, if it
    /// ran. The warning bit when the reference was limited.
    pub(super) fn update_reference(
        &mut self,
        before: Mode,
        law_ran: Option<Vector6>,
    ) -> FaultFlags {
        let now = self.mode();
        if !(now.tracking() || (before.tracking() && now == Mode::Disabling)) {
            return FaultFlags::NONE;
        }
        let (xr, clipped) = self.limiter.step(&(self.xd + self.ex));
        let mut warnings = FaultFlags::NONE;
        if clipped {
            warnings.insert(FaultFlags::REFERENCE_LIMITED);
            self.limits.reference_limited += 1;
            if let Some(ex_before) = law_ran {
                self.continue_law_from(&xr, &ex_before);
            }
        }
        self.xr = xr;
        self.track();
        warnings
    }

    /// Hands the limited reference back to the law on its force axes (back-calculation): ex
    /// becomes what the reference did, xr − xd, moving at what it moved this cycle.
    fn continue_law_from(&mut self, xr: &Vector6, ex_before: &Vector6) {
        for (i, a) in self.config.axes.iter().enumerate() {
            if a.is_some() {
                let ex = xr[i] - self.xd[i];
                let v = (ex - ex_before[i]) / self.dt;
                // The axis exists (0..6) and is enabled: nothing to refuse.
                let _ = self.law.continue_from(i, ex, v);
                self.ex[i] = ex;
            }
        }
    }

    /// Inverse kinematics of xr from the current command, joint limits and rate limit; a
    /// controlled stop after too many failures in a row.
    fn track(&mut self) {
        if !self.xr.iter().all(|v| v.is_finite()) {
            return;
        }
        let target = self.pose_of(&self.xr);
        match self.config.arm.inverse(&target, &self.q_cmd) {
            Ok(q) => {
                self.ik_failures = 0;
                let limits = self.config.arm.limits();
                for j in 0..JOINTS {
                    let max_step = self.config.joint_speed_limit[j] * self.dt;
                    let lim = q[j].clamp(limits.lower()[j], limits.upper()[j]);
                    self.q_cmd[j] += (lim - self.q_cmd[j]).clamp(-max_step, max_step);
                }
            }
            Err(_) => {
                self.ik_failures += 1;
                self.ik_failures_total += 1;
                if self.ik_failures > self.config.ik_failures_tolerated {
                    let cycles = self.ik_failures;
                    self.begin_stop(
                        StopReason::IkFailed { cycles },
                        Reaction::ControlledStop,
                        false,
                    );
                }
            }
        }
    }

    /// The pose of a task-frame reference: its translation, and its rotation vector applied to
    /// the tool's orientation at enabling.
    fn pose_of(&self, x: &Vector6) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * self.r0;
        Isometry3::from_parts(Translation3::new(x[0], x[1], x[2]), rot)
    }
}
