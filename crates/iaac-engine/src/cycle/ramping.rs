//! The live commands' transitions stepped by the cycle, a facet of [`Controller`]: fd's blend
//! and the gains' line, as [`super::ramp`] describes them.

use iaac_core::admittance::AxisParams;

use super::controller::Controller;
use super::ramp::{FdRamp, GainRamp, smooth};

impl Controller {
    /// This cycle's fd on the law's axes, `target` being what the supervisor's value or
    /// profile asks for now: the blend from where the ramp started, its time moved on.
    pub(super) fn ramped_fd(&mut self, target: [f64; 6]) -> [f64; 6] {
        let Some(r) = &mut self.fd_ramp else {
            return target;
        };
        let s = smooth(r.t / self.config.command_ramp_s);
        let out = core::array::from_fn(|i| r.from[i] + s * (target[i] - r.from[i]));
        r.t += self.dt;
        if s >= 1.0 {
            self.fd_ramp = None;
        }
        out
    }

    /// Starts fd's transition from the fd in force now (the last cycle's).
    pub(super) fn start_fd_ramp(&mut self) {
        self.fd_ramp = Some(FdRamp {
            from: self.fd.into(),
            t: 0.0,
        });
    }

    /// Starts one axis' transition from the gains in force now to `to` (already checked).
    pub(super) fn start_gain_ramp(&mut self, axis: usize, to: AxisParams) {
        self.start_gain_ramp_over(axis, to, self.config.command_ramp_s);
    }

    /// Starts one axis' transition from the gains in force now to `to` over `duration` s.
    pub(super) fn start_gain_ramp_over(&mut self, axis: usize, to: AxisParams, duration: f64) {
        let Ok(from) = self.law.params(axis) else {
            return;
        };
        self.gain_ramps[axis] = Some(GainRamp {
            from,
            to,
            t: 0.0,
            duration,
        });
    }

    /// Moves every gain transition one cycle on (before the law steps): the gains of this
    /// cycle set bumplessly; the last cycle's are exactly the commanded ones.
    pub(super) fn step_gain_ramps(&mut self) {
        for axis in 0..6 {
            let Some(r) = &mut self.gain_ramps[axis] else {
                continue;
            };
            r.t += self.dt;
            let s = smooth(r.t / r.duration);
            let params = r.at(s);
            if s >= 1.0 {
                self.gain_ramps[axis] = None;
            }
            // Each intermediate set lies between two checked ones; a refusal (none expected)
            // leaves the previous cycle's gains and ends the transition.
            if self.law.set_params(axis, params).is_err() {
                self.gain_ramps[axis] = None;
                self.limits.gains_refused += 1;
            }
        }
    }

    /// Seconds until every transition in progress ends (0: none).
    pub(super) fn ramp_remaining_s(&self) -> f64 {
        let ramp_s = self.config.command_ramp_s;
        let fd = self.fd_ramp.map_or(0.0, |r| ramp_s - r.t);
        self.gain_ramps
            .iter()
            .flatten()
            .map(|r| r.duration - r.t)
            .fold(fd, f64::max)
            .max(0.0)
    }
}
