//! Extended-precision reference of the law and the float64 drift measurement (docs/design.md §2.8).
//!
//! The paper claims that the fused difference equation (14) "improves calculation accuracy". In
//! float64 the opposite holds when k = 0: (14) has a double pole at z = 1, and its rounding
//! errors accumulate, while the cascade realization ([`Cascade`](crate::admittance::Cascade))
//! does not drift. This module measures that against the same law evaluated in double-double
//! arithmetic (~32 significant digits, the [`twofloat`] crate):
//!
//! - [`DirectRef`] (eq. (14) verbatim, the yardstick) and [`CascadeRef`] (the cascade), two
//!   independent double-double evaluations whose agreement shows how exact the yardstick is;
//!   both divide only through [`recip`], a Newton-corrected reciprocal, because twofloat's own
//!   division is only about float64-accurate;
//! - [`WhiteNoise`], the seeded input, and [`RelErr`], the `max |ex − ref| / max |ref|`
//!   accumulator;
//! - [`drift`], one run open loop or closed through a spring, reported at checkpoints: what
//!   `examples/accuracy.rs`, the accuracy tests of the admittance module and the Python
//!   `iaac._core.accuracy_drift` (behind `iaac reproduce`) all call.
//!
//! `twofloat` is therefore a regular dependency of this crate, not a dev-dependency: the
//! measurement is part of what the project ships (the reproduction report runs it through the
//! bindings), and a test-only module can be shared with the bindings and examples only by
//! including its source file by path, which duplicates the code per crate and hides it from the
//! documentation. twofloat is small and pure Rust (its dependencies are hexf, libm and
//! num-traits); nothing in the real-time path uses it.
//!
//! None of this belongs in a control loop: the references are several times slower than the
//! float64 laws, and [`drift`] allocates its output.

mod drift;
mod reference;

pub use drift::{Drift, drift};
pub use reference::{CascadeRef, DirectRef, RelErr, WhiteNoise, recip};
/// The double-double number type the references return, re-exported so that callers need not
/// depend on twofloat themselves.
pub use twofloat::TwoFloat;
