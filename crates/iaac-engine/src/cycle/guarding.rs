//! The gain guard stepped by the cycle, a facet of [`Controller`]: the estimators and the
//! oscillation detectors fed every cycle, the gains judged at the check rate, and the guard's
//! stops; what the guard holds and decides is in [`super::guard`].

use iaac_core::admittance::AxisParams;
use iaac_core::guard::Verdict;
use iaac_core::stability::SampledLoop;

use super::controller::Controller;
use super::guard::{
    CALMER_STEP, GuardAction, GuardEvent, OSCILLATION_BURST, OSCILLATION_SUSTAIN_S,
    RESTORE_HYSTERESIS, SAME, Shown, same,
};
use super::stop::StopReason;
use crate::safety::Reaction;

impl Controller {
    /// The guard's cycle: the estimators and oscillation detectors fed with this cycle's
    /// measured tip position and force error (while the law runs), and at the check rate the
    /// gains judged. Before the law steps.
    pub(super) fn step_guard(&mut self) {
        if !(self.law_on && self.mode().force_controlled()) {
            return;
        }
        if self.guard.axes.iter().all(Option::is_none) {
            return;
        }
        let tip = self.config.arm.forward(&self.q).translation.vector;
        let force = *self.force.task();
        let now = self.now_ns;
        let xd = [self.xd[0], self.xd[1], self.xd[2]];
        let last = *self.guard.last_xd.get_or_insert(xd);
        self.guard.last_xd = Some(xd);
        for i in 0..3 {
            let d: f64 = (0..3)
                .filter(|&j| j != i)
                .map(|j| (xd[j] - last[j]).powi(2))
                .sum();
            self.guard.travel[i] += d.sqrt();
        }
        let threshold = self.guard.config.oscillation_rms;
        let mut stop = None;
        let mut halved = [None; 3];
        for i in 0..3 {
            let Some(a) = &mut self.guard.axes[i] else {
                continue;
            };
            a.estimator.update(tip[i], force[i], self.guard.travel[i]);
            a.rms = a.oscillation.step(force[i] - self.fd[i]);
            let above = a.rms > threshold;
            if !above {
                a.above_since_ns = None;
            }
            let since = *a.above_since_ns.get_or_insert(now);
            let sustained = above && now - since >= (OSCILLATION_SUSTAIN_S * 1e9) as u64;
            if sustained || a.rms > OSCILLATION_BURST * threshold {
                let persist = (self.guard.config.oscillation_persist_s * 1e9) as u64;
                match a.halved_ns {
                    Some(t) if now.saturating_sub(t) >= persist => {
                        stop = Some((i, GuardAction::OscillationStop));
                    }
                    Some(_) => {}
                    None => {
                        a.halvings += 1;
                        a.halved_ns = Some(now);
                        a.above_since_ns = None;
                        a.oscillation.restart();
                        let ke = a.estimator.estimate().filter(|e| e.confident);
                        let (target, ke) = (a.target, ke.map_or(f64::NAN, |e| e.upper));
                        halved[i] = Some((target, ke));
                    }
                }
            } else if let (false, Some(t)) = (above, a.halved_ns) {
                // Quiet for the persistence time after a halving: a later oscillation may
                // halve again.
                let persist = (self.guard.config.oscillation_persist_s * 1e9) as u64;
                if now.saturating_sub(t) >= persist {
                    a.halved_ns = None;
                }
            }
        }
        if let Some((axis, action)) = stop {
            self.guard_stop(axis, action, f64::NAN);
            return;
        }
        // A halving acts at once, on what the guard last set (the next check judges afresh).
        for (axis, h) in halved.into_iter().enumerate() {
            if let Some((target, ke)) = h {
                self.settle(axis, GuardAction::HalveKi, target, ke);
            }
        }
        if now >= self.guard.next_check_ns {
            self.guard.next_check_ns = now + (self.guard.config.check_period_s * 1e9) as u64;
            self.guard.shown = Shown {
                estimates: self.guard.estimates(),
                rms: self.guard.oscillation_rms(),
            };
            for i in 0..3 {
                self.check_axis(i);
            }
        }
        self.advance_judgements();
    }

    /// A check of axis `axis`: against its estimate's upper bound when the estimate is
    /// confident (a judgement started, unless the last one still runs), else only the
    /// oscillation's halvings on top of what the guard last set.
    fn check_axis(&mut self, axis: usize) {
        let Some(a) = self.guard.axes[axis] else {
            return;
        };
        match a.estimator.estimate().filter(|e| e.confident) {
            Some(e) => {
                self.guard.searches.start(axis, e.upper, a.configured);
            }
            None => self.settle(axis, GuardAction::Restore, a.target, f64::NAN),
        }
    }

    /// This cycle's share of the judgements in progress, and what the finished ones say.
    fn advance_judgements(&mut self) {
        let guard = &mut self.guard;
        let (feedback, delay, dt) = (&guard.feedback, guard.config.loop_delay, self.dt);
        let build = |ke: f64| SampledLoop::new(ke, dt, delay, feedback);
        let (fraction, b_ratio) = (guard.config.fraction, guard.config.b_ratio);
        let budget = guard.tests_per_cycle;
        let (_, finished) = guard.searches.advance(budget, build, fraction, b_ratio);
        for (axis, done) in finished.into_iter().enumerate() {
            let (Some((ke, verdict)), Some(a)) = (done, self.guard.axes[axis]) else {
                continue;
            };
            match verdict {
                Ok(Verdict::Unstable) => self.guard_stop(axis, GuardAction::Stop, ke),
                Ok(v) => {
                    let gains = v.gains(&a.configured).unwrap_or(a.configured);
                    self.settle(axis, GuardAction::Restore, gains, ke);
                }
                // A loop or gains that cannot be judged: the axis keeps what it has.
                Err(_) => {}
            }
        }
    }

    /// Moves axis `axis` towards `target` (a verdict's gains, judged against `ke`, or what the
    /// guard last set) with the oscillation's halvings applied, if that changes the target; `why`
    /// names an oscillation's halving (otherwise the change is named by what it does).
    fn settle(&mut self, axis: usize, why: GuardAction, mut target: AxisParams, ke: f64) {
        let Some(a) = self.guard.axes[axis] else {
            return;
        };
        let config = self.guard.config;
        target.ki = target.ki.min(a.configured.ki * 0.5_f64.powi(a.halvings));
        let calmer = target.b > a.target.b * (1.0 + CALMER_STEP)
            || target.ki < a.target.ki * (1.0 - CALMER_STEP);
        let bolder = target.b < a.target.b * (1.0 - RESTORE_HYSTERESIS)
            || target.ki > a.target.ki * (1.0 + RESTORE_HYSTERESIS)
            || (same(&target, &a.configured) && !same(&a.target, &a.configured));
        if why != GuardAction::HalveKi && !calmer && !bolder {
            return;
        }
        let action = if why == GuardAction::HalveKi {
            why
        } else if target.b > a.target.b * (1.0 + SAME) {
            GuardAction::RaiseB
        } else if target.ki < a.target.ki * (1.0 - SAME) {
            GuardAction::LowerKi
        } else {
            GuardAction::Restore
        };
        if let Some(g) = &mut self.guard.axes[axis] {
            g.target = target;
            // A new remedy for an oscillation in progress: it has its persistence time to work.
            if calmer && g.halved_ns.is_some() {
                g.halved_ns = Some(self.now_ns);
            }
        }
        let rms = a.rms;
        self.guard.record(GuardEvent {
            at_ns: self.now_ns,
            axis: axis as u8,
            action,
            ke,
            b: target.b,
            ki: target.ki,
            oscillation_rms: rms,
        });
        self.start_gain_ramp_over(axis, target, config.ramp_s);
    }

    /// A controlled stop by the guard (then the retract), recorded as an event.
    fn guard_stop(&mut self, axis: usize, action: GuardAction, ke: f64) {
        if self.stop.is_some() {
            return;
        }
        let Some(a) = self.guard.axes[axis] else {
            return;
        };
        self.guard.record(GuardEvent {
            at_ns: self.now_ns,
            axis: axis as u8,
            action,
            ke,
            b: a.configured.b,
            ki: a.configured.ki,
            oscillation_rms: a.rms,
        });
        let reason = match action {
            GuardAction::OscillationStop => StopReason::Oscillation {
                axis: axis as u8,
                rms: a.rms,
            },
            _ => StopReason::NoStableGains {
                axis: axis as u8,
                ke,
            },
        };
        self.begin_stop(reason, Reaction::ControlledStop, true);
    }
}
