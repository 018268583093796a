//! The checks that span sections: what a value means depends on another section's (the gains on
//! the rate, the filter and the stiffness estimate; a force profile on the force limit and on the
//! loop's bandwidth; the heartbeat on the watchdog; the emulated arm on the arm's limits).

use iaac_core::admittance::AxisParams;
use iaac_core::stability::SampledLoop;

use super::RunConfig;
use super::controller::{Filter, Law};
use super::error::{ConfigError, ConfigResult, note, num};
use super::profile::build;
use super::value::AXIS_NAMES;

impl RunConfig {
    pub(super) fn check_across(&self) -> ConfigResult<()> {
        let (hb, wd) = (self.api.heartbeat_period, self.safety.watchdog_timeout);
        note("api.heartbeat_period", 0.0, wd / 2.0, (true, false), false);
        if hb > wd / 2.0 {
            return Err(ConfigError::new(
                "api.heartbeat_period",
                num(hb),
                format!(
                    "(0, {}] s: at most half of safety.watchdog_timeout = {} s",
                    num(wd / 2.0),
                    num(wd)
                ),
            ));
        }
        self.check_force_sensor()?;
        self.check_emulator()?;
        self.check_margin()?;
        let axis = self.force_axis()?;
        for i in self.controller.axis_indices() {
            self.check_gains(i)?;
        }
        self.check_task_forces(axis)
    }

    /// The task's force axis: the first translational axis of `controller.axes`.
    ///
    /// # Errors
    /// No translational axis among them.
    pub fn force_axis(&self) -> ConfigResult<usize> {
        self.controller
            .axis_indices()
            .into_iter()
            .find(|&i| i < 3)
            .ok_or_else(|| {
                let names: Vec<&str> = self.controller.axes.iter().map(|a| a.name()).collect();
                ConfigError::new(
                    "controller.axes",
                    format!("{names:?}"),
                    "at least one translational axis (x, y or z): the task's force axis",
                )
            })
    }

    fn check_force_sensor(&self) -> ConfigResult<()> {
        if self.force_sensor.can() && self.cycle.clock == super::cycle::Clock::Virtual {
            return Err(ConfigError::new(
                "force_sensor.source",
                "\"can\"",
                "\"ethercat\" with cycle.clock = \"virtual\" (a CAN sensor runs on its own \
                 clock and cannot be judged against simulated time; use \"realtime\")",
            ));
        }
        self.force_sensor.check_with_bus(self.bus.emulated())
    }

    fn check_emulator(&self) -> ConfigResult<()> {
        let w = &self.bus.emulator.world;
        for j in 0..7 {
            let (lo, hi, q) = (
                self.arm.lower_deg[j],
                self.arm.upper_deg[j],
                w.initial_deg[j],
            );
            if !(q >= lo && q <= hi) {
                return Err(ConfigError::new(
                    format!("bus.emulator.world.initial_deg[{j}]"),
                    num(q),
                    format!(
                        "[{}, {}] deg (arm.lower_deg, arm.upper_deg of joint {})",
                        num(lo),
                        num(hi),
                        j + 1
                    ),
                ));
            }
        }
        self.emulator_config()?;
        Ok(())
    }

    fn check_margin(&self) -> ConfigResult<()> {
        let m = self.safety.joint_limit_margin_deg;
        for j in 0..7 {
            if 2.0 * m >= self.arm.upper_deg[j] - self.arm.lower_deg[j] {
                return Err(ConfigError::new(
                    "safety.joint_limit_margin_deg",
                    num(m),
                    format!(
                        "less than half of every joint's range (joint {} spans {} deg)",
                        j + 1,
                        num(self.arm.upper_deg[j] - self.arm.lower_deg[j])
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Samples of delay in the force loop: one, and one more DC-synchronous
    /// ([`iaac_engine::dc::SyncMode::loop_delay_samples`]).
    pub fn loop_delay(&self) -> usize {
        self.bus.sync_mode().loop_delay_samples()
    }

    /// The sampled force loop of axis `i` as the cycle runs it: the measurement delay
    /// ([`Self::loop_delay`]) and the force filter in the feedback, against `controller.ke`.
    ///
    /// # Errors
    /// A filter or a stiffness the analysis refuses.
    pub fn sampled_loop(&self, i: usize) -> ConfigResult<SampledLoop> {
        let rate = self.cycle.rate();
        let feedback = self.controller.filter.feedback(rate)?;
        SampledLoop::new(
            self.controller.ke.get(i),
            self.cycle.dt(),
            self.loop_delay(),
            &feedback,
        )
        .map_err(|e| {
            ConfigError::new(
                format!("controller.ke[{i}]"),
                num(self.controller.ke.get(i)),
                e.to_string(),
            )
        })
    }

    fn check_gains(&self, i: usize) -> ConfigResult<()> {
        let c = &self.controller;
        let p = c.params(i);
        let dt = self.cycle.dt();
        if let Err(e) = p.check_sampled(dt) {
            let (name, value, allowed) = match e {
                iaac_core::Error::OutOfRange {
                    parameter,
                    value,
                    allowed,
                } => (parameter, value, allowed),
                other => {
                    return Err(ConfigError::new(
                        "controller",
                        other,
                        "gains the analysis describes",
                    ));
                }
            };
            let key = format!("controller.{name}[{i}]");
            let rule = format!(
                "{allowed}; T = {} ms at {} Hz",
                num(dt * 1e3),
                num(self.cycle.rate())
            );
            return Err(ConfigError::with_message(
                &key,
                num(value),
                &rule,
                format!(
                    "{key} = {} is outside the range the sampled analysis describes on axis {}; allowed: {rule}",
                    num(value),
                    AXIS_NAMES[i]
                ),
            ));
        }
        if c.allow_unstable {
            return Ok(());
        }
        let lp = self.sampled_loop(i)?;
        let stable = match c.law {
            Law::Iaac => lp.is_stable(&p),
            Law::Classical => lp.is_stable_without_integral(&p),
        }
        .map_err(|e| ConfigError::new(format!("controller.m[{i}]"), num(p.m), e.to_string()))?;
        if stable {
            return Ok(());
        }
        Err(self.instability(i, &p, &lp).unstable())
    }

    fn instability(&self, i: usize, p: &AxisParams, lp: &SampledLoop) -> ConfigError {
        let c = &self.controller;
        let rate = self.cycle.rate();
        // The messages name the loop compactly, so that the longest numbers still fit a line.
        let filter = match c.filter {
            Filter::None {} => String::new(),
            f => format!(
                " and the {}'s {} ms",
                filter_name(&f),
                num(f.delay_samples(rate) / rate * 1e3)
            ),
        };
        let where_ = format!(
            "m = {}, b = {}, k = {}, ke = {} N/m at {} Hz, {}{filter}",
            num(p.m),
            num(p.b),
            num(p.k),
            num(c.ke.get(i)),
            num(rate),
            if self.loop_delay() == 1 {
                "one sample of delay".to_string()
            } else {
                format!(
                    "{} samples of delay (DC-synchronous drives)",
                    self.loop_delay()
                )
            }
        );
        let axis = AXIS_NAMES[i];
        let over = "controller.allow_unstable = true overrides";
        if c.law == Law::Classical {
            let key = format!("controller.b[{i}]");
            return ConfigError::with_message(
                &key,
                num(p.b),
                "gains whose sampled loop is stable",
                format!(
                    "{key} = {}: the sampled loop of axis {axis} is unstable ({where_}); raise b or lower ke; {over}",
                    num(p.b)
                ),
            );
        }
        let key = format!("controller.ki[{i}]");
        let bound = lp.ki_bound(p.m, p.b, p.k, 1e-9).unwrap_or(0.0);
        if p.ki == 0.0 {
            let allowed = format!("0 < ki < {} 1/s", num(bound));
            return ConfigError::with_message(
                &key,
                "0",
                &allowed,
                format!(
                    "{key} = 0: without integral action the IAAC loop does not settle (a pole at z = 1); allowed: {allowed} ({where_}); law = \"classical\" has no integral"
                ),
            );
        }
        if bound > 0.0 {
            let allowed = format!("ki < {} 1/s (the sampled loop's bound)", num(bound));
            return ConfigError::with_message(
                &key,
                num(p.ki),
                &allowed,
                format!(
                    "{key} = {} makes the sampled loop of axis {axis} unstable; allowed: ki < {} 1/s ({where_}); {over}",
                    num(p.ki),
                    num(bound)
                ),
            );
        }
        let hint = self.filter_hint(i, p);
        let allowed =
            "a loop with a stable ki: more damping b, a shorter filter or a lower ke".to_string();
        ConfigError::with_message(
            &key,
            num(p.ki),
            &allowed,
            format!(
                "{key} = {}: no ki makes the sampled loop of axis {axis} stable ({where_}){hint}; {over}",
                num(p.ki)
            ),
        )
    }

    /// Which filter knob to turn when no ki is stable: the longest FIR that is, or the
    /// first-order filter at the same cutoff.
    fn filter_hint(&self, i: usize, p: &AxisParams) -> String {
        let Filter::Fir {
            cutoff_hz,
            taps,
            window,
            attenuation_db,
        } = self.controller.filter
        else {
            return String::new();
        };
        let mut other = self.clone();
        let mut stable = |f: Filter| {
            other.controller.filter = f;
            other
                .sampled_loop(i)
                .ok()
                .and_then(|lp| lp.is_stable(p).ok())
                == Some(true)
        };
        if let Some(t) = (3..taps).rev().filter(|t| t % 2 == 1).find(|&t| {
            stable(Filter::Fir {
                cutoff_hz,
                taps: t,
                window,
                attenuation_db,
            })
        }) {
            return format!("; use controller.filter.taps <= {t} or kind = \"first_order\"");
        }
        if stable(Filter::FirstOrder { cutoff_hz }) {
            return format!(
                "; use kind = \"first_order\" (cutoff_hz = {}) or raise b",
                num(cutoff_hz)
            );
        }
        if stable(Filter::None {}) {
            return "; use kind = \"none\" or raise b".into();
        }
        "; raise b or lower ke's estimate".into()
    }

    fn check_task_forces(&self, axis: usize) -> ConfigResult<()> {
        let limit = self.safety.force_limit[axis];
        for (i, p) in self.task.phases.iter().enumerate() {
            if let super::task::Phase::Approach { contact_force, .. } = p {
                if *contact_force > limit {
                    return Err(ConfigError::new(
                        format!("task.phases[{i}].contact_force"),
                        num(*contact_force),
                        format!("at most safety.force_limit[{axis}] = {} N", num(limit)),
                    ));
                }
                continue;
            }
            if let Some((fd, duration)) = p.force() {
                self.profile_error(&format!("task.phases[{i}].fd"), fd, axis, duration)?;
            }
        }
        Ok(())
    }

    /// Refuses a force profile fd(t) on `axis` over t in [0, `duration`): its largest |value|
    /// there, exact from its pieces (sampling misses what falls between samples), must stay
    /// within the force limit, and its highest frequency within the force loop's bandwidth (the
    /// loop cannot follow a faster one). The control API's live profiles take the same rule.
    ///
    /// # Errors
    /// The first of the two that fails, naming `key`.
    pub fn profile_error(
        &self,
        key: &str,
        spec: &iaac_core::profile::ProfileSpec,
        axis: usize,
        duration: f64,
    ) -> ConfigResult<()> {
        let profile = build(spec, key)?;
        let limit = self.safety.force_limit[axis];
        let peak = profile.max_abs_over(0.0, duration);
        if peak > limit {
            let allowed = format!("|fd| <= {} (safety.force_limit[{axis}])", num(limit));
            return Err(ConfigError::with_message(
                key,
                num(peak),
                &allowed,
                format!("{key} reaches |fd| = {}; allowed: {allowed}", num(peak)),
            ));
        }
        let freq = profile.max_frequency_hz_over(0.0, duration);
        if freq > 0.0 {
            let bw = self.force_bandwidth_hz(axis)?;
            if freq > bw {
                let c = &self.controller;
                let allowed = format!(
                    "at most {} Hz, the force loop's -3 dB bandwidth on axis {} (m = {}, b = {}, ki = {}, ke = {} N/m, {} Hz)",
                    num(bw),
                    AXIS_NAMES[axis],
                    num(c.m.get(axis)),
                    num(c.b.get(axis)),
                    num(c.params(axis).ki),
                    num(c.ke.get(axis)),
                    num(self.cycle.rate())
                );
                return Err(ConfigError::with_message(
                    key,
                    num(freq),
                    &allowed,
                    format!(
                        "{key} has a {} Hz component, faster than the loop can follow; allowed: {allowed}",
                        num(freq)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The force loop's −3 dB bandwidth on `axis`, Hz.
    ///
    /// # Errors
    /// A loop the analysis refuses.
    pub fn force_bandwidth_hz(&self, axis: usize) -> ConfigResult<f64> {
        let p = self.controller.params(axis);
        self.sampled_loop(axis)?
            .force_bandwidth_hz(&p)
            .map_err(|e| ConfigError::new(format!("controller.m[{axis}]"), num(p.m), e.to_string()))
    }
}

fn filter_name(f: &Filter) -> String {
    match f {
        Filter::None {} => "no filter".into(),
        Filter::Fir { taps, .. } => format!("{taps}-tap FIR"),
        Filter::FirstOrder { cutoff_hz } => format!("{} Hz first-order filter", num(*cutoff_hz)),
    }
}
