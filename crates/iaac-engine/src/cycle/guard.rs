//! The gain guard in the cycle (docs/design.md §2.10): the contact stiffness estimated online on
//! each translational force axis ([`iaac_core::estimator`]), the gains judged against the
//! estimate's upper confidence bound at a low rate ([`iaac_core::guard::judge`]: the sampled
//! loop with the one-sample delay and the cycle's force filter), and an oscillation detector on
//! the force error.
//!
//! - Every `check_period_s` of bus time, per guarded axis with a confident estimate: the
//!   verdict's gains become the target (ki lowered to `fraction` of the sampled bound, or b raised
//!   within `b_ratio` × the configured b), reached along the quintic of [`super::ramp`] over
//!   `ramp_s` — bumpless, never a step. A verdict of no stable gain set is a controlled stop.
//!   When the estimate later allows more (a softer surface), the target moves back towards the
//!   configured gains, never beyond them.
//! - The oscillation detector: the unfiltered force error band-passed between 5 Hz and 0.4 × the
//!   cycle rate (two first-order low-passes, their difference), its mean square over 50 ms; above
//!   `oscillation_rms` for 0.2 s, or above four times it at all (a bouncing contact), it halves
//!   ki (within the same target, so along a ramp); if the oscillation
//!   is still there `oscillation_persist_s` after the halving, a controlled stop.
//! - Every change is a [`GuardEvent`], kept (the first [`MAX_GUARD_EVENTS`]) for the run's report
//!   and counted in the telemetry; the estimate and its σ are in every sample, as of the last
//!   check.
//!
//! This module holds the guard's state and its pieces; the cycle steps it in
//! [`super::guarding`].
//!
//! The cost: the estimator's 3 × 3 update every cycle; one sign test per axis per check while the
//! gains keep their margin, a search (a ki bound, about 190 sign tests, or a b floor) only when
//! they do not — spread over cycles at a fixed number of sign tests per cycle
//! ([`super::guard_search`]), so no cycle pays a whole search. Nothing allocates, locks or logs.

use iaac_core::admittance::AxisParams;
use iaac_core::estimator::{EstimatorConfig, StiffnessEstimate, StiffnessEstimator};
use iaac_core::stability::Feedback;

use super::guard_search::{Searches, sign_tests_per_cycle};

/// Guard events kept for the report (later ones are counted, not kept).
pub const MAX_GUARD_EVENTS: usize = 32;

/// The lower edge of the oscillation detector's band, Hz.
pub(super) const BAND_LOW_HZ: f64 = 5.0;
/// Its upper edge, as a fraction of the cycle rate.
pub(super) const BAND_HIGH_OF_RATE: f64 = 0.4;
/// Its averaging window, s.
pub(super) const BAND_WINDOW_S: f64 = 0.05;
/// A relative change of b or ki below this is no change of target.
pub(super) const SAME: f64 = 1e-3;
/// A target less aggressive than the present one by less than this (relative) waits: the
/// estimate converging on a stiffer surface moves the gains in steps, not every check.
pub(super) const CALMER_STEP: f64 = 0.02;
/// How long the band RMS must stay above `oscillation_rms` to be an oscillation, s: the burst of
/// a contact's first touch decays within it, a sustained oscillation does not.
pub(super) const OSCILLATION_SUSTAIN_S: f64 = 0.2;
/// A band RMS this many times `oscillation_rms` is an oscillation at once (a contact that
/// bounces: each impact's burst decays before it has lasted the sustain time). The first touch
/// of a stable loop stays below it (measured on the default loop at 10 mm/s: 1.1 N against 2 N).
pub(super) const OSCILLATION_BURST: f64 = 4.0;
/// A target less aggressive than the present one is taken at once; a more aggressive one (back
/// towards the configured gains) only when it differs by more than this (relative), so that an
/// estimate fluctuating within its confidence does not move the gains to and fro.
pub(super) const RESTORE_HYSTERESIS: f64 = 0.1;

/// The guard's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardConfig {
    /// The guard runs.
    pub enabled: bool,
    /// ki is held to at most this fraction of the sampled bound, in (0, 1].
    pub fraction: f64,
    /// b may rise to this multiple of the configured b (≥ 1).
    pub b_ratio: f64,
    /// How often the gains are judged, s of bus time.
    pub check_period_s: f64,
    /// How long a change of the guard's takes to come into force, s.
    pub ramp_s: f64,
    /// RMS of the band-passed force error that is an oscillation, N.
    pub oscillation_rms: f64,
    /// How long an oscillation may persist after a halving of ki before the stop, s.
    pub oscillation_persist_s: f64,
    /// Samples of delay in the loop the guard judges: the measurement's one, and one more
    /// when the drives are DC-synchronous ([`crate::dc::SyncMode::loop_delay_samples`]).
    pub loop_delay: usize,
}

impl GuardConfig {
    /// The guard off (every other field is then not used).
    pub const fn off() -> Self {
        Self {
            enabled: false,
            fraction: 0.5,
            b_ratio: 1.0,
            check_period_s: 0.01,
            ramp_s: 0.05,
            oscillation_rms: 1.0,
            oscillation_persist_s: 0.5,
            loop_delay: 1,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// The first out of range, by name.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::error::positive_in;
        iaac_core::guard::check_limits(self.fraction, self.b_ratio).map_err(|e| match e {
            iaac_core::Error::OutOfRange {
                parameter: "fraction",
                value,
                allowed,
            } => iaac_core::Error::OutOfRange {
                parameter: "guard.fraction",
                value,
                allowed,
            },
            iaac_core::Error::OutOfRange { value, allowed, .. } => iaac_core::Error::OutOfRange {
                parameter: "guard.b_ratio",
                value,
                allowed,
            },
            other => other,
        })?;
        positive_in("guard.check_period_s", self.check_period_s, "a value > 0 s")?;
        positive_in("guard.ramp_s", self.ramp_s, "a value > 0 s")?;
        positive_in(
            "guard.oscillation_rms",
            self.oscillation_rms,
            "a value > 0 N",
        )?;
        positive_in(
            "guard.oscillation_persist_s",
            self.oscillation_persist_s,
            "a value > 0 s",
        )?;
        Ok(())
    }
}

/// What the guard did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GuardAction {
    /// ki lowered to the margin.
    LowerKi,
    /// b raised (and ki held to the margin there).
    RaiseB,
    /// The gains moved back towards the configured ones.
    Restore,
    /// ki halved on an oscillation.
    HalveKi,
    /// No stable gain set: a controlled stop.
    Stop,
    /// The oscillation persisted after a halving: a controlled stop.
    OscillationStop,
}

impl GuardAction {
    /// Its name in the report.
    pub const fn name(self) -> &'static str {
        match self {
            Self::LowerKi => "lower_ki",
            Self::RaiseB => "raise_b",
            Self::Restore => "restore",
            Self::HalveKi => "halve_ki",
            Self::Stop => "stop",
            Self::OscillationStop => "oscillation_stop",
        }
    }
}

/// One change the guard made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardEvent {
    /// Bus time, ns.
    pub at_ns: u64,
    /// The task axis.
    pub axis: u8,
    /// What it did.
    pub action: GuardAction,
    /// The stiffness it judged against (the upper confidence bound), N/m; NaN for an oscillation
    /// without a confident estimate.
    pub ke: f64,
    /// The gains it set out to reach (the configured ones for a stop).
    pub b: f64,
    /// ki of that target.
    pub ki: f64,
    /// The band RMS of the force error then, N.
    pub oscillation_rms: f64,
}

/// The band-passed force error's mean square.
#[derive(Debug, Clone, Copy)]
pub(super) struct Oscillation {
    pub(super) a_low: f64,
    pub(super) a_high: f64,
    pub(super) a_ms: f64,
    pub(super) low: f64,
    pub(super) high: f64,
    pub(super) ms: f64,
    pub(super) primed: bool,
}

impl Oscillation {
    fn new(rate_hz: f64) -> Self {
        let alpha = |hz: f64| 1.0 - (-core::f64::consts::TAU * hz / rate_hz).exp();
        Self {
            a_low: alpha(BAND_LOW_HZ),
            a_high: alpha(BAND_HIGH_OF_RATE * rate_hz),
            a_ms: 1.0 - (-1.0 / (BAND_WINDOW_S * rate_hz)).exp(),
            low: 0.0,
            high: 0.0,
            ms: 0.0,
            primed: false,
        }
    }

    pub(super) fn step(&mut self, e: f64) -> f64 {
        if !self.primed {
            (self.low, self.high, self.primed) = (e, e, true);
        }
        self.low += self.a_low * (e - self.low);
        self.high += self.a_high * (e - self.high);
        let band = self.high - self.low;
        self.ms += self.a_ms * (band * band - self.ms);
        self.ms.sqrt()
    }

    pub(super) fn restart(&mut self) {
        self.ms = 0.0;
    }
}

/// One guarded axis.
#[derive(Debug, Clone, Copy)]
pub(super) struct AxisGuard {
    pub(super) estimator: StiffnessEstimator,
    /// The gains the configuration or the last `SetGains` asked for.
    pub(super) configured: AxisParams,
    /// The guard's target (the configured gains while it has nothing to say).
    pub(super) target: AxisParams,
    /// ki halvings on oscillations so far.
    pub(super) halvings: i32,
    pub(super) oscillation: Oscillation,
    pub(super) rms: f64,
    /// Since when the band RMS has been above the threshold, ns.
    pub(super) above_since_ns: Option<u64>,
    /// Bus time of the last halving (or of a later calmer change while it persisted).
    pub(super) halved_ns: Option<u64>,
}

/// The guard of every force axis.
pub(super) struct Guard {
    pub(super) config: GuardConfig,
    pub(super) feedback: Feedback,
    pub(super) axes: [Option<AxisGuard>; 6],
    pub(super) next_check_ns: u64,
    /// The desired pose's path length across each axis (the travel along the surface), m, and
    /// the desired translation it was last measured at.
    pub(super) travel: [f64; 3],
    pub(super) last_xd: Option<[f64; 3]>,
    pub(super) events: [Option<GuardEvent>; MAX_GUARD_EVENTS],
    pub(super) count: u32,
    /// What the telemetry shows: the estimates and the band RMS as of the last check, held
    /// between checks (the guard acts on nothing finer, and a value held compresses to nothing).
    pub(super) shown: Shown,
    /// The judgements in progress, and the sign tests they may make per cycle.
    pub(super) searches: Searches,
    pub(super) tests_per_cycle: usize,
}

/// The guard's state as of its last check, for the telemetry sample.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shown {
    /// The estimate on each axis (`None`: none yet, or unguarded).
    pub(super) estimates: [Option<StiffnessEstimate>; 6],
    /// The oscillation detector's band RMS on each axis (0 where unguarded).
    pub(super) rms: [f64; 6],
}

impl Guard {
    /// The guard of the translational force axes of `axes` (the rotational ones unguarded: the
    /// estimator models a translational spring), at `dt` with the cycle's filter `feedback`.
    pub(super) fn new(
        config: GuardConfig,
        axes: &[Option<AxisParams>; 6],
        feedback: Feedback,
        dt: f64,
    ) -> crate::Result<Self> {
        config.validate()?;
        let estimator = StiffnessEstimator::new(EstimatorConfig::new(dt))?;
        let oscillation = Oscillation::new(1.0 / dt);
        let guarded = core::array::from_fn(|i| match axes[i] {
            Some(p) if config.enabled && i < 3 => Some(AxisGuard {
                estimator,
                configured: p,
                target: p,
                halvings: 0,
                oscillation,
                rms: 0.0,
                above_since_ns: None,
                halved_ns: None,
            }),
            _ => None,
        });
        Ok(Self {
            config,
            feedback,
            axes: guarded,
            next_check_ns: 0,
            travel: [0.0; 3],
            last_xd: None,
            events: [None; MAX_GUARD_EVENTS],
            count: 0,
            shown: Shown {
                estimates: [None; 6],
                rms: [0.0; 6],
            },
            searches: Searches::default(),
            tests_per_cycle: sign_tests_per_cycle(dt),
        })
    }

    /// The estimates and band RMS as of the last check (what the telemetry records).
    pub(super) const fn shown(&self) -> &Shown {
        &self.shown
    }

    /// The estimate on each axis (`None`: none, or unguarded).
    pub(super) fn estimates(&self) -> [Option<StiffnessEstimate>; 6] {
        core::array::from_fn(|i| self.axes[i].and_then(|a| a.estimator.estimate()))
    }

    /// The oscillation detector's band RMS on each axis (0 where unguarded).
    pub(super) fn oscillation_rms(&self) -> [f64; 6] {
        core::array::from_fn(|i| self.axes[i].map_or(0.0, |a| a.rms))
    }

    /// Events so far (kept and not).
    pub(super) const fn count(&self) -> u32 {
        self.count
    }

    /// The kept events, in order.
    pub(super) fn events(&self) -> impl Iterator<Item = GuardEvent> + '_ {
        self.events.iter().flatten().copied()
    }

    /// New configured gains on `axis` (a `SetGains`): the guard judges them afresh.
    pub(super) fn configure(&mut self, axis: usize, gains: AxisParams) {
        // A judgement of the old gains says nothing about the new ones.
        self.searches.cancel(axis);
        if let Some(a) = self.axes.get_mut(axis).and_then(Option::as_mut) {
            a.configured = gains;
            a.target = gains;
            a.halvings = 0;
            a.halved_ns = None;
        }
    }

    pub(super) fn record(&mut self, event: GuardEvent) {
        if let Some(slot) = self.events.get_mut(self.count as usize) {
            *slot = Some(event);
        }
        self.count = self.count.saturating_add(1);
    }
}

/// Whether two gain sets are the same target (b and ki within [`SAME`]).
pub(super) fn same(a: &AxisParams, b: &AxisParams) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= SAME * x.abs().max(y.abs());
    close(a.b, b.b) && close(a.ki, b.ki)
}
