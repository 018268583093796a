//! The per-sample filter interfaces, one and six channels, and the filter that does nothing.

use crate::Vector6;

/// A one-sample-in, one-sample-out filter: what the simulator and the engine run the force
/// signal through.
pub trait Filter {
    /// Takes the newest input sample, returns the newest output sample. Never allocates.
    fn step(&mut self, x: f64) -> f64;
    /// Returns the filter to rest (all past inputs zero).
    fn reset(&mut self);
}

/// A six-channel [`Filter`], one independent channel per Cartesian axis.
pub trait Filter6 {
    /// Takes the newest input sample of all six channels, returns their outputs. Never allocates.
    fn step(&mut self, x: &Vector6) -> Vector6;
    /// Returns the filter to rest (all past inputs zero).
    fn reset(&mut self);
}

/// No filter: the output is the input. Lets the simulator run unfiltered through the same
/// monomorphized loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Passthrough;

impl Filter for Passthrough {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        x
    }
    fn reset(&mut self) {}
}

impl Filter6 for Passthrough {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        *x
    }
    fn reset(&mut self) {}
}
