//! The interfaces every force law implements, so that the simulator and the engine can run
//! IAAC and the baselines alike.

use crate::Vector6;

/// A single-axis force law: maps the force error ef(n) = f(n) − fd(n) to the position
/// correction ex(n) = xr(n) − xd(n). A positive ex retracts from the surface.
pub trait AxisLaw {
    /// One sample: takes ef(n), returns ex(n). Never allocates.
    fn step(&mut self, ef: f64) -> f64;
    /// Returns the law to rest (all states zero).
    fn reset(&mut self);
}

/// A six-axis force law (x, y, z, rx, ry, rz) with diagonal parameters.
pub trait SixAxisLaw {
    /// One sample for all six axes: takes ef(n), returns ex(n). Never allocates.
    fn step(&mut self, ef: &Vector6) -> Vector6;
    /// Returns the law to rest (all states zero).
    fn reset(&mut self);
}
