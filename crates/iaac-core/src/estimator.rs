//! Online estimation of the contact stiffness ke along one force axis (docs/design.md §2.10).
//!
//! # Method: exponentially weighted least squares on the spring (15), with a slope term
//!
//! In contact the spring (15) gives f = ke (xe − x): the force is affine in the measured tip
//! position x, with the surface's height xe unknown and, in a move over a curved surface,
//! changing with the tool's lateral position s. Each sample in contact is taken as
//!
//! ```text
//! f(n) = c0 + c1 (s(n) − s_now) − ke x(n) + e(n)
//! ```
//!
//! — an offset c0 = ke xe and the surface's local slope c1 = ke dxe/ds, fitted by least squares
//! weighted with forgetting λ = exp(−T / memory). s is the distance the tool has travelled
//! along the surface (the cycle passes the path length of the desired pose across the force
//! axis; a simulation whose surface is given in time passes a time times a speed). While the
//! tool does not travel the slope regressor is zero and the fit is the plain one of f on x: a
//! drift in *time* would be collinear with a loading ramp, where f and x are both nearly linear
//! in t. The fit keeps its sufficient statistics (a 3 × 3 information matrix and a 3-vector)
//! instead of a covariance matrix updated by the RLS recursion: the same estimate, but rounding
//! cannot make the information indefinite, and the slope regressor's origin moves with `s_now`
//! by an exact congruence (shift) of the statistics. Solving the 3 × 3 system is a Cholesky
//! factorization on the stack, once per sample taken.
//!
//! - **Why least squares on levels, not increments.** The force read at n answers the command
//!   sent before it (docs/design.md §2.4): x(n) is set by the noise of earlier samples only, so
//!   white measurement noise e(n) is uncorrelated with the regressor and the fit is unbiased in
//!   closed loop. Regressing Δf on Δx would correlate them.
//! - **Why a slope term.** Over a ridge the tool follows the surface at constant force: x moves
//!   by millimetres while f does not, which a fit of f on x alone would read as ke ≈ 0. With the
//!   slope term that motion is explained by xe; ke is carried by the motion that is not linear
//!   in s (the loading, a change of fd, the loop's own response to the noise).
//! - **The excitation check.** ke is the ratio of a change of force to the change of
//!   penetration that made it; the position alone cannot tell penetration from the surface
//!   moving under the tool. While the force holds still (the arm at rest, or a move at constant
//!   force) a forgetting fit forgets what it knew and learns nothing but how the surface moves,
//!   which beyond the drift term it would read as a softer contact. A sample is therefore taken
//!   only while the *force* changes: its RMS about its short-time mean (over
//!   `excitation_window_s`) must be at least `min_excitation` — above the sensor's noise, so that
//!   noise alone never opens the gate. Out of contact (f below `contact_force`: the contact is
//!   unilateral, docs/design.md §2.7) nothing is taken either.
//! - **The confidence.** σ(ke) = s · √((S⁻¹)_kk), s² the weighted residual variance over the
//!   effective number of samples minus the three parameters; the estimate is *confident* when
//!   it rests on at least `min_samples` effective samples and σ ≤ `max_relative_sigma` · ke.
//!   The guard (`crate::guard`) judges the gains against the upper bound ke + z σ.
//!
//! Everything is fixed-size and on the stack: [`StiffnessEstimator::update`] allocates nothing
//! and cannot panic.

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, finite, positive};

/// The position scale of the regressor, m: the fit works on x / X_SCALE so that its
/// information matrix is of order 1 for penetrations of tens of micrometres.
const X_SCALE: f64 = 1e-4;
/// The travel scale of the slope regressor, m.
const S_SCALE: f64 = 0.01;
/// The prior precision on the slope (relative to one sample's), which keeps the fit determined
/// while the tool does not travel (the slope is then 0 and plays no part).
const SLOPE_PRIOR: f64 = 1e-9;

/// How the estimator takes its samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// The sample period, s.
    pub dt: f64,
    /// The forgetting's time constant, s: λ = exp(−dt / memory_s).
    pub memory_s: f64,
    /// Samples with a force below this are out of contact and not taken, N.
    pub contact_force: f64,
    /// The RMS of the force about its short-time mean below which a sample is not taken, N.
    pub min_excitation: f64,
    /// The window of that short-time mean, s.
    pub excitation_window_s: f64,
    /// Effective samples an estimate must rest on to be confident.
    pub min_samples: f64,
    /// The largest σ(ke)/ke of a confident estimate.
    pub max_relative_sigma: f64,
    /// z of the upper confidence bound ke + z σ.
    pub confidence_z: f64,
}

impl EstimatorConfig {
    /// The defaults at period `dt`: 0.5 s memory, contact above 1 N, a force changing by 0.5 N
    /// RMS over 0.1 s (the emulated sensor's ±0.2 N uniform noise is 0.12 N RMS), 50 effective
    /// samples, σ ≤ 10 % of ke, the bound at 3 σ.
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            memory_s: 0.5,
            contact_force: 1.0,
            min_excitation: 0.5,
            excitation_window_s: 0.1,
            min_samples: 50.0,
            max_relative_sigma: 0.1,
            confidence_z: 3.0,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// The first field out of range, by name.
    pub fn validate(&self) -> crate::Result<()> {
        positive("dt", self.dt)?;
        let memory = positive("memory_s", self.memory_s)?;
        if memory < 10.0 * self.dt {
            return Err(Error::OutOfRange {
                parameter: "memory_s",
                value: memory,
                allowed: "at least 10 sample periods",
            });
        }
        if finite("contact_force", self.contact_force)? < 0.0 {
            return Err(Error::OutOfRange {
                parameter: "contact_force",
                value: self.contact_force,
                allowed: "contact_force >= 0 N",
            });
        }
        if finite("min_excitation", self.min_excitation)? < 0.0 {
            return Err(Error::OutOfRange {
                parameter: "min_excitation",
                value: self.min_excitation,
                allowed: "min_excitation >= 0 N",
            });
        }
        positive("excitation_window_s", self.excitation_window_s)?;
        let n = finite("min_samples", self.min_samples)?;
        if n < 4.0 {
            return Err(Error::OutOfRange {
                parameter: "min_samples",
                value: n,
                allowed: "min_samples >= 4",
            });
        }
        positive("max_relative_sigma", self.max_relative_sigma)?;
        if finite("confidence_z", self.confidence_z)? < 0.0 {
            return Err(Error::OutOfRange {
                parameter: "confidence_z",
                value: self.confidence_z,
                allowed: "confidence_z >= 0",
            });
        }
        Ok(())
    }
}

/// An estimate of ke and its confidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessEstimate {
    /// The estimate, N/m.
    pub ke: f64,
    /// Its standard deviation, N/m.
    pub sigma: f64,
    /// The effective number of samples it rests on.
    pub samples: f64,
    /// Enough samples and σ small enough (see the module docs).
    pub confident: bool,
    /// The upper confidence bound ke + z σ, N/m.
    pub upper: f64,
}

/// Online estimator of one axis' contact stiffness (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessEstimator {
    config: EstimatorConfig,
    lambda: f64,
    /// The smoothing factor of the excitation's short-time mean.
    beta: f64,
    /// Weighted information Σ λ^(n−i) φ φᵀ, φ = [1, (s − s_now)/S_SCALE, −(x − x_ref)/X_SCALE].
    info: Matrix3<f64>,
    /// Σ λ^(n−i) φ f.
    moment: Vector3<f64>,
    /// Σ λ^(n−i) f².
    ff: f64,
    /// Σ λ^(n−i): the effective number of samples.
    weight: f64,
    /// The position origin (the first sample in contact), m.
    x_ref: Option<f64>,
    /// The travel at the last sample taken.
    s_last: Option<f64>,
    /// Short-time mean and variance of f (the excitation check).
    f_mean: f64,
    f_var: f64,
    /// Samples seen since the excitation statistics started.
    seen: u64,
    /// Samples in contact since the last one taken.
    idle: u64,
    /// The last estimate.
    estimate: Option<StiffnessEstimate>,
}

impl StiffnessEstimator {
    /// An estimator with nothing learnt.
    ///
    /// # Errors
    /// As [`EstimatorConfig::validate`].
    pub fn new(config: EstimatorConfig) -> crate::Result<Self> {
        config.validate()?;
        let lambda = (-config.dt / config.memory_s).exp();
        let beta = 1.0 - (-config.dt / config.excitation_window_s).exp();
        Ok(Self::learnt_nothing(config, lambda, beta))
    }

    /// The estimator of a validated `config` and its forgetting and excitation weights, with
    /// nothing learnt.
    fn learnt_nothing(config: EstimatorConfig, lambda: f64, beta: f64) -> Self {
        Self {
            config,
            lambda,
            beta,
            info: Matrix3::zeros(),
            moment: Vector3::zeros(),
            ff: 0.0,
            weight: 0.0,
            x_ref: None,
            s_last: None,
            f_mean: 0.0,
            f_var: 0.0,
            seen: 0,
            idle: 0,
            estimate: None,
        }
    }

    /// The configuration.
    pub const fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Forgets everything (a new contact).
    pub fn reset(&mut self) {
        *self = Self::learnt_nothing(self.config, self.lambda, self.beta);
    }

    /// The last estimate (`None` until the fit is determined).
    pub const fn estimate(&self) -> Option<StiffnessEstimate> {
        self.estimate
    }

    /// One sample: the measured tip position `x` along the axis (m; positive retracts, so that
    /// the force grows as x falls), the measured force `f` (N, positive in compression) and the
    /// tool's travel along the surface `s` (m, see the module docs). Returns whether the sample
    /// was taken (in contact, excited, finite).
    pub fn update(&mut self, x: f64, f: f64, s: f64) -> bool {
        if !(x.is_finite() && f.is_finite() && s.is_finite()) || f < self.config.contact_force {
            return false;
        }
        let x_ref = *self.x_ref.get_or_insert(x);
        let xi = (x - x_ref) / X_SCALE;
        // The excitation check: the short-time RMS of f about its own mean.
        if self.seen == 0 {
            self.f_mean = f;
        }
        let d = f - self.f_mean;
        self.f_mean += self.beta * d;
        self.f_var = (1.0 - self.beta) * (self.f_var + self.beta * d * d);
        self.seen += 1;
        let min = self.config.min_excitation;
        if self.f_var < min * min {
            self.idle = self.idle.saturating_add(1);
            return false;
        }
        // After a pause longer than the excitation window the surface has moved under the tool
        // by more than the drift term describes: what was learnt is kept as knowledge of ke
        // alone, the offset and the drift learnt afresh.
        if self.idle as f64 * self.config.dt > self.config.excitation_window_s {
            self.keep_only_stiffness();
        }
        self.idle = 0;
        // Age the statistics by one sample (the slope regressor's origin moves to this sample's
        // travel, an exact congruence φ' = A φ), then add this sample.
        let step = (s - *self.s_last.get_or_insert(s)) / S_SCALE;
        self.s_last = Some(s);
        let a = Matrix3::new(1.0, 0.0, 0.0, -step, 1.0, 0.0, 0.0, 0.0, 1.0);
        let l = self.lambda;
        self.info = (a * self.info * a.transpose()) * l;
        self.moment = (a * self.moment) * l;
        self.ff *= l;
        self.weight *= l;
        let phi = Vector3::new(1.0, 0.0, -xi);
        self.info += phi * phi.transpose();
        self.moment += phi * f;
        self.ff += f * f;
        self.weight += 1.0;
        if let Some(e) = self.solve() {
            self.estimate = Some(e);
        }
        true
    }

    /// Reduces the statistics to what they say about ke alone: the offset and the drift
    /// marginalized out (the Schur complement of their block), the residual kept.
    fn keep_only_stiffness(&mut self) {
        let Some(e) = self.estimate else {
            return;
        };
        let mut info = self.info;
        info[(1, 1)] += SLOPE_PRIOR * self.weight;
        let Some(chol) = info.cholesky() else {
            return;
        };
        let inverse = chol.inverse();
        let k = 1.0 / inverse[(2, 2)];
        if !(k.is_finite() && k > 0.0) {
            return;
        }
        let theta = e.ke * X_SCALE;
        let residual = (self.ff - chol.solve(&self.moment).dot(&self.moment)).max(0.0);
        self.info = Matrix3::zeros();
        self.info[(2, 2)] = k;
        self.moment = Vector3::new(0.0, 0.0, k * theta);
        self.ff = residual + k * theta * theta;
    }

    /// The weighted least-squares fit of the statistics, if they determine it.
    fn solve(&self) -> Option<StiffnessEstimate> {
        if self.weight <= 3.0 {
            return None;
        }
        let mut info = self.info;
        info[(1, 1)] += SLOPE_PRIOR * self.weight;
        let chol = info.cholesky()?;
        let theta = chol.solve(&self.moment);
        let inverse = chol.inverse();
        let residual = (self.ff - theta.dot(&self.moment)).max(0.0);
        let s2 = residual / (self.weight - 3.0);
        let ke = theta[2] / X_SCALE;
        let sigma = (s2 * inverse[(2, 2)]).max(0.0).sqrt() / X_SCALE;
        if !(ke.is_finite() && sigma.is_finite()) {
            return None;
        }
        let c = &self.config;
        Some(StiffnessEstimate {
            ke,
            sigma,
            samples: self.weight,
            confident: self.weight >= c.min_samples
                && ke > 0.0
                && sigma <= c.max_relative_sigma * ke,
            upper: ke + c.confidence_z * sigma,
        })
    }
}
