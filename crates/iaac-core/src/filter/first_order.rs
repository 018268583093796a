//! The first-order low-pass, one and six channels.

use super::checks::{check_cutoff, check_lengths};
use super::traits::{Filter, Filter6};
use crate::Vector6;

/// A first-order low-pass y(n) = y(n−1) + α (x(n) − y(n−1)), unit DC gain.
///
/// α = 1 − e^(−2π fc / fs) places the discrete pole at e^(−2π fc T), where the sampled RC filter
/// of time constant 1/(2π fc) has it (impulse invariance). Its delay at low frequency is about
/// 1/(2π fc) seconds, and it attenuates only 20 dB per decade: cheap, but no stop band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLowPass {
    alpha: f64,
    y: f64,
}

impl FirstOrderLowPass {
    /// A first-order low-pass with cutoff `cutoff_hz` at `sample_rate_hz`, at rest.
    ///
    /// # Errors
    /// `cutoff_hz` not in (0, sample_rate_hz / 2), `sample_rate_hz ≤ 0`, or a non-finite value.
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<Self> {
        Ok(Self {
            alpha: first_order_alpha(cutoff_hz, sample_rate_hz)?,
            y: 0.0,
        })
    }

    /// The smoothing factor α in (0, 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Sets the output (the state) to `value`, as if the input had been `value` forever.
    pub fn reset_to(&mut self, value: f64) {
        self.y = value;
    }

    /// Filters `input` into `output` sample by sample, continuing from the current state.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[f64], output: &mut [f64]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        for (x, y) in input.iter().zip(output.iter_mut()) {
            *y = self.step(*x);
        }
        Ok(())
    }
}

impl Filter for FirstOrderLowPass {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        self.y += self.alpha * (x - self.y);
        self.y
    }

    fn reset(&mut self) {
        self.y = 0.0;
    }
}

/// The six-channel [`FirstOrderLowPass`]: one cutoff, six independent channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLowPass6 {
    alpha: f64,
    y: Vector6,
}

impl FirstOrderLowPass6 {
    /// A six-channel first-order low-pass with cutoff `cutoff_hz` at `sample_rate_hz`, at rest.
    ///
    /// # Errors
    /// As [`FirstOrderLowPass::new`].
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<Self> {
        Ok(Self {
            alpha: first_order_alpha(cutoff_hz, sample_rate_hz)?,
            y: Vector6::zeros(),
        })
    }

    /// The smoothing factor α in (0, 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Sets the output (the state) of each channel to `value`.
    pub fn reset_to(&mut self, value: &Vector6) {
        self.y = *value;
    }
}

impl Filter6 for FirstOrderLowPass6 {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        self.y += (x - self.y) * self.alpha;
        self.y
    }

    fn reset(&mut self) {
        self.y = Vector6::zeros();
    }
}

fn first_order_alpha(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<f64> {
    check_cutoff(cutoff_hz, sample_rate_hz)?;
    Ok(-(-2.0 * core::f64::consts::PI * cutoff_hz / sample_rate_hz).exp_m1())
}
