//! Streaming FIR filters, one and six channels, on a doubled ring buffer.

use super::checks::check_lengths;
use super::traits::{Filter, Filter6};
use crate::Vector6;
use crate::error::{Error, finite};

/// Dot product with eight independent accumulators, so that the compiler can keep several
/// multiply-adds in flight (a single running sum serializes on the add latency) and pack them
/// into SIMD registers. The streaming and the batch paths both call this on a full, oldest-first
/// window, so they round alike.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let (ca, ra) = a.as_chunks::<8>();
    let (cb, rb) = b.as_chunks::<8>();
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// A streaming single-channel FIR filter: y(n) = Σ h\[k\] x(n − k).
///
/// The past inputs live in a ring buffer of twice the tap count, each sample written at two
/// places, so that the last `taps` inputs are always one contiguous oldest-first slice and the
/// convolution is a straight dot product with no wrap-around test per tap.
#[derive(Debug, Clone, PartialEq)]
pub struct FirFilter {
    /// The taps in reverse order (oldest sample first), to match the window's order.
    reversed: Box<[f64]>,
    /// 2 × taps samples; the window ending at the newest sample is `ring[pos + 1..pos + 1 + taps]`.
    ring: Box<[f64]>,
    /// Where the newest sample sits (and again at `pos + taps`).
    pos: usize,
}

impl FirFilter {
    /// A streaming filter with arbitrary taps h\[0..\], h\[0\] applying to the newest sample.
    ///
    /// # Errors
    /// No taps, or a non-finite tap.
    pub fn from_taps(taps: &[f64]) -> crate::Result<Self> {
        if taps.is_empty() {
            return Err(Error::OutOfRange {
                parameter: "taps",
                value: 0.0,
                allowed: "at least one tap",
            });
        }
        for &h in taps {
            finite("taps", h)?;
        }
        Ok(Self::with_taps(taps))
    }

    pub(super) fn with_taps(taps: &[f64]) -> Self {
        let n = taps.len();
        Self {
            reversed: taps.iter().rev().copied().collect(),
            ring: vec![0.0; 2 * n].into_boxed_slice(),
            pos: n - 1,
        }
    }

    /// The number of taps.
    pub fn len(&self) -> usize {
        self.reversed.len()
    }

    /// Always false: a filter has at least one tap. (Present because `len` is.)
    pub fn is_empty(&self) -> bool {
        self.reversed.is_empty()
    }

    /// Fills the past with `value`, as if the input had been `value` forever: with unit DC gain
    /// the next outputs start at `value` instead of rising from zero.
    pub fn reset_to(&mut self, value: f64) {
        self.ring.fill(value);
    }

    /// Filters `input` into `output`, continuing from the current state and leaving the state
    /// after the last sample, exactly as calling [`step`](Filter::step) on each sample would
    /// (bit for bit): the two paths round alike. Where the whole window lies inside `input` the
    /// dot product reads the slice directly instead of going through the ring.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[f64], output: &mut [f64]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        let n = self.reversed.len();
        // The first n − 1 outputs need samples from before `input`: go through the ring.
        let head = input.len().min(n - 1);
        for (x, y) in input[..head].iter().zip(&mut output[..head]) {
            *y = self.step(*x);
        }
        if input.len() > head {
            for (i, y) in output.iter_mut().enumerate().skip(head) {
                *y = dot(&self.reversed, &input[i + 1 - n..=i]);
            }
            // Leave the ring holding the last n − 1 samples (oldest first), as `step` would.
            for &x in &input[input.len() - (n - 1)..] {
                self.push(x);
            }
        }
        Ok(())
    }

    #[inline]
    fn push(&mut self, x: f64) {
        let n = self.reversed.len();
        self.pos = if self.pos + 1 == n { 0 } else { self.pos + 1 };
        self.ring[self.pos] = x;
        self.ring[self.pos + n] = x;
    }
}

impl Filter for FirFilter {
    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        self.push(x);
        let n = self.reversed.len();
        let start = self.pos + 1;
        dot(&self.reversed, &self.ring[start..start + n])
    }

    fn reset(&mut self) {
        self.ring.fill(0.0);
    }
}

/// A streaming six-channel FIR filter: the same taps on each of the six axes, channels
/// independent. Same ring-buffer layout as [`FirFilter`], one `Vector6` per slot.
#[derive(Debug, Clone, PartialEq)]
pub struct FirFilter6 {
    reversed: Box<[f64]>,
    ring: Box<[Vector6]>,
    pos: usize,
}

impl FirFilter6 {
    /// A six-channel filter with arbitrary taps h\[0..\], h\[0\] applying to the newest sample.
    ///
    /// # Errors
    /// No taps, or a non-finite tap.
    pub fn from_taps(taps: &[f64]) -> crate::Result<Self> {
        FirFilter::from_taps(taps)?;
        Ok(Self::with_taps(taps))
    }

    pub(super) fn with_taps(taps: &[f64]) -> Self {
        let n = taps.len();
        Self {
            reversed: taps.iter().rev().copied().collect(),
            ring: vec![Vector6::zeros(); 2 * n].into_boxed_slice(),
            pos: n - 1,
        }
    }

    /// The number of taps.
    pub fn len(&self) -> usize {
        self.reversed.len()
    }

    /// Always false: a filter has at least one tap. (Present because `len` is.)
    pub fn is_empty(&self) -> bool {
        self.reversed.is_empty()
    }

    /// Fills the past with `value` on each channel (see [`FirFilter::reset_to`]).
    pub fn reset_to(&mut self, value: &Vector6) {
        self.ring.fill(*value);
    }

    /// Filters `input` into `output` sample by sample, continuing from the current state.
    ///
    /// # Errors
    /// `output.len() != input.len()` (nothing is processed then).
    pub fn process(&mut self, input: &[Vector6], output: &mut [Vector6]) -> crate::Result<()> {
        check_lengths(input.len(), output.len())?;
        for (x, y) in input.iter().zip(output.iter_mut()) {
            *y = self.step(x);
        }
        Ok(())
    }
}

impl Filter6 for FirFilter6 {
    #[inline]
    fn step(&mut self, x: &Vector6) -> Vector6 {
        let n = self.reversed.len();
        self.pos = if self.pos + 1 == n { 0 } else { self.pos + 1 };
        self.ring[self.pos] = *x;
        self.ring[self.pos + n] = *x;
        let start = self.pos + 1;
        // Two accumulators: the six lanes already run in parallel, two rows hide the add latency.
        let mut acc = [Vector6::zeros(); 2];
        let window = &self.ring[start..start + n];
        let (pairs, rest) = self.reversed.as_chunks::<2>();
        for (h, v) in pairs.iter().zip(window.chunks_exact(2)) {
            acc[0] += v[0] * h[0];
            acc[1] += v[1] * h[1];
        }
        let mut y = acc[0] + acc[1];
        if let (Some(h), Some(v)) = (rest.first(), window.last()) {
            y += v * *h;
        }
        y
    }

    fn reset(&mut self) {
        self.ring.fill(Vector6::zeros());
    }
}
