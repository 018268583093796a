//! A run of the loop, as whole arrays.

use crate::Vector6;

/// The whole run, one row per sample in each array, as whole arrays so they hand to numpy without
/// copying. `t` has N values; every other array has N rows of one value per axis, row-major
/// (sample n, axis i at index width·n + i): N values for one axis, N×6 for six.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Time t = nT, s.
    pub t: Vec<f64>,
    /// Surface height xe(n).
    pub xe: Vec<f64>,
    /// Desired position xd(n).
    pub xd: Vec<f64>,
    /// Command xr(n) = xd(n) + ex(n), sent at n.
    pub xr: Vec<f64>,
    /// Actual position x(n) = xr(n−1).
    pub x: Vec<f64>,
    /// True contact force f(n).
    pub f: Vec<f64>,
    /// Measured force f(n) + noise(n).
    pub f_measured: Vec<f64>,
    /// Filtered measured force, what the law sees.
    pub f_filtered: Vec<f64>,
    /// Desired force fd(n).
    pub fd: Vec<f64>,
    /// Force error ef(n) = f_filtered(n) − fd(n).
    pub ef: Vec<f64>,
    /// Position correction ex(n), the law's output.
    pub ex: Vec<f64>,
}

/// The six-axis run: a [`Trace`] whose arrays (but `t`) are N×6, row-major, so each hands to
/// numpy as an (N, 6) array without copying.
pub type Trace6 = Trace;

impl Trace {
    /// The number of samples N (rows).
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True for a trace of no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Row `n` of one of the N×6 arrays of a six-axis run as a vector, e.g.
    /// `Trace6::row(&trace.f, 10)`.
    ///
    /// # Panics
    /// If the array has fewer than n + 1 rows of 6.
    pub fn row(array: &[f64], n: usize) -> Vector6 {
        Vector6::from_column_slice(&array[6 * n..6 * n + 6])
    }

    /// Empties the arrays and makes room for `n` samples of `width` values (no allocation when
    /// a reused trace already has the capacity).
    pub(super) fn clear_for(&mut self, n: usize, width: usize) {
        self.t.clear();
        self.t.reserve_exact(n);
        for a in [
            &mut self.xe,
            &mut self.xd,
            &mut self.x,
            &mut self.f,
            &mut self.f_measured,
            &mut self.f_filtered,
            &mut self.fd,
            &mut self.ef,
            &mut self.ex,
            &mut self.xr,
        ] {
            a.clear();
            a.reserve_exact(width * n);
        }
    }
}
