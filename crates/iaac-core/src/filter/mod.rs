//! Force-signal filters: a windowed-sinc FIR low-pass (design, single-channel and six-channel
//! streaming, batch processing) and a first-order low-pass.
//!
//! The paper restores the noise-contaminated force through "a low-pass filter" in simulation
//! (section 4, Fig. 6) and "a finite impulse response FIR filter" on the arm (section 5); it gives
//! neither the cutoff nor the length, so both are parameters here and the design reports what it
//! achieves (stop-band attenuation, transition width, group delay) so that a caller can see what
//! delay it adds to the force loop.
//!
//! Every `step` works on buffers sized at construction: no allocation, no panic, no lock.

mod checks;
mod design;
mod fir;
mod first_order;
mod normalize;
mod traits;
mod window;

#[cfg(test)]
mod tests;

pub use design::FirLowPass;
pub use fir::{FirFilter, FirFilter6};
pub use first_order::{FirstOrderLowPass, FirstOrderLowPass6};
pub use traits::{Filter, Filter6, Passthrough};
pub use window::{Window, kaiser_beta};
