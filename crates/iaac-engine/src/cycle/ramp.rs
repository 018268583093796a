//! Live commands as transitions, not steps. A `SetForce` arrives as a new value; applied as is
//! it steps fd (a pressing tool feels the whole difference at once). The cycle instead moves fd
//! from the value in force to the new one along the quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ over
//! [`super::CycleConfig::command_ramp_s`] (zero slope and curvature at both ends, as the task's
//! own loading), a `SetForceProfile` is blended in over the same time (fd = (1 − s)·from +
//! s·profile(t)), and a `SetGains` moves m, b, k and ki along the same s (the saturation
//! `u_max` in 1/u_max, so that "none" is reached or left smoothly), each cycle's gains set
//! bumplessly. A command arriving mid-transition starts a new one from where the old one is.
//!
//! fd moves by at most `S_MAX · |Δfd| · T / ramp` per cycle on top of what the task or the
//! profile does ([`S_MAX`] = 15/8, the quintic's steepest slope). The ramp's time is the
//! cycle's (a pause of the task does not hold it); a profile's own time is the task's.
//!
//! Everything here is `Copy` state stepped once per cycle: no allocation.

use iaac_core::admittance::AxisParams;

use super::controller::Controller;

/// The steepest slope of [`smooth`], ds/dτ at τ = ½.
pub const S_MAX: f64 = 15.0 / 8.0;

/// s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ clamped to [0, 1].
pub(super) fn smooth(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// fd's transition to the supervisor's: from the fd in force when the command came, `t` s in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FdRamp {
    pub(super) from: [f64; 6],
    pub(super) t: f64,
}

/// One axis' transition to new gains, `t` s in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GainRamp {
    pub(super) from: AxisParams,
    pub(super) to: AxisParams,
    pub(super) t: f64,
}

/// 1/u_max (0 for none), the coordinate in which the saturation moves.
fn inverse(u_max: Option<f64>) -> f64 {
    u_max.map_or(0.0, |u| 1.0 / u)
}

impl GainRamp {
    /// The gains `s` of the way (s in [0, 1]): m, b, k, ki on the straight line between the
    /// two sets (so every intermediate set is within the sampled range both ends are in), the
    /// saturation on the line in 1/u_max.
    pub(super) fn at(&self, s: f64) -> AxisParams {
        let (a, b) = (&self.from, &self.to);
        let lerp = |x: f64, y: f64| x + s * (y - x);
        let inv = lerp(inverse(a.u_max), inverse(b.u_max));
        AxisParams {
            m: lerp(a.m, b.m),
            b: lerp(a.b, b.b),
            k: lerp(a.k, b.k),
            ki: lerp(a.ki, b.ki),
            u_max: if s >= 1.0 {
                b.u_max
            } else if inv > 0.0 {
                Some(1.0 / inv)
            } else {
                None
            },
        }
    }
}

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
        let Ok(from) = self.law.params(axis) else {
            return;
        };
        self.gain_ramps[axis] = Some(GainRamp { from, to, t: 0.0 });
    }

    /// Moves every gain transition one cycle on (before the law steps): the gains of this
    /// cycle set bumplessly; the last cycle's are exactly the commanded ones.
    pub(super) fn step_gain_ramps(&mut self) {
        let ramp_s = self.config.command_ramp_s;
        for axis in 0..6 {
            let Some(r) = &mut self.gain_ramps[axis] else {
                continue;
            };
            r.t += self.dt;
            let s = smooth(r.t / ramp_s);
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
            .map(|r| ramp_s - r.t)
            .fold(fd, f64::max)
            .max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quintic_is_smooth_and_its_slope_bounded() {
        assert_eq!(
            (smooth(-1.0), smooth(0.0), smooth(1.0), smooth(2.0)),
            (0.0, 0.0, 1.0, 1.0)
        );
        let n = 10_000;
        let steepest = (0..n)
            .map(|i| (smooth((i + 1) as f64 / n as f64) - smooth(i as f64 / n as f64)) * n as f64)
            .fold(0.0, f64::max);
        assert!(
            (steepest - S_MAX).abs() < 1e-3 && steepest <= S_MAX,
            "{steepest}"
        );
    }

    #[test]
    fn gains_move_on_the_line_and_the_saturation_in_its_inverse() {
        let a = AxisParams::new(1.0, 300.0, 0.0, 5.0).unwrap();
        let b = AxisParams::new(2.0, 100.0, 10.0, 25.0)
            .unwrap()
            .with_u_max(50.0)
            .unwrap();
        let r = GainRamp {
            from: a,
            to: b,
            t: 0.0,
        };
        assert_eq!(r.at(0.0).u_max, None);
        let mid = r.at(0.5);
        assert_eq!((mid.m, mid.b, mid.k, mid.ki), (1.5, 200.0, 5.0, 15.0));
        assert_eq!(mid.u_max, Some(100.0), "1/u halfway between 0 and 1/50");
        assert_eq!(r.at(1.0), b);
        let back = GainRamp {
            from: b,
            to: a,
            t: 0.0,
        };
        assert_eq!(back.at(1.0).u_max, None);
        assert_eq!(back.at(0.5).u_max, Some(100.0));
    }
}
