//! What the cycle counts: force-error statistics per task phase, and what its limits did.

/// Force-error statistics of one task phase (force axis, f − fd, filtered force).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseStats {
    /// Cycles in the phase.
    pub cycles: u64,
    /// Sum of the error, N (mean = sum / cycles).
    pub sum: f64,
    /// Sum of squares, N².
    pub sum_sq: f64,
    /// Largest |error|, N.
    pub max_abs: f64,
    /// Largest force (filtered), N.
    pub max_force: f64,
    /// Largest raw force on the force axis (task frame, unfiltered), N.
    pub max_force_raw: f64,
}

impl PhaseStats {
    /// Mean error, N.
    pub fn mean(&self) -> f64 {
        if self.cycles == 0 {
            0.0
        } else {
            self.sum / self.cycles as f64
        }
    }

    /// RMS error, N.
    pub fn rms(&self) -> f64 {
        if self.cycles == 0 {
            0.0
        } else {
            (self.sum_sq / self.cycles as f64).sqrt()
        }
    }

    pub(super) fn add(&mut self, error: f64, force: f64, raw: f64) {
        self.cycles += 1;
        self.sum += error;
        self.sum_sq += error * error;
        self.max_abs = self.max_abs.max(error.abs());
        self.max_force = self.max_force.max(force);
        self.max_force_raw = self.max_force_raw.max(raw);
    }
}

/// Phases tracked in [`PhaseStats`].
pub const MAX_PHASES: usize = 16;

/// What the cycle's limits did so far (each also flagged in the telemetry of its cycles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LimitCounts {
    /// Cycles whose reference was held to its speed or acceleration limit.
    pub reference_limited: u64,
    /// Cycles whose desired wrench was clamped to the force limit.
    pub fd_clamped: u64,
    /// Gain changes refused by the cycle (outside the range of the sampled analysis).
    pub gains_refused: u64,
}
