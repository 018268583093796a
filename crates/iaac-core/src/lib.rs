//! # iaac-core
//!
//! The control law of *integral adaptive admittance control* (IAAC) and the models around it:
//! the admittance law by eq. (13)/(14) of the paper in two realizations, the traditional
//! adaptive-admittance baselines (1)–(6), FIR and first-order filters, a unilateral spring
//! environment with surface profiles and seeded noise, kinematics of the 7-DOF SRS arm, a
//! closed-loop simulator of the paper's section 4 loop, an extended-precision (double-double)
//! reference of the law that measures the float64 drift of its realizations, and the stability
//! analysis of the sampled, delayed, filtered force loop (verdict, pole radius, ki bound, b floor).
//!
//! Nothing here does I/O and nothing allocates per sample: every `step` works on fixed-size
//! `nalgebra` types or scalars, with all buffers sized at construction.

pub mod accuracy;
pub mod admittance;
pub mod baselines;
pub mod environment;
pub mod error;
pub mod estimator;
pub mod filter;
pub mod guard;
pub mod kinematics;
pub mod law;
pub mod profile;
pub mod sim;
pub mod stability;
pub mod sweep;

pub use error::Error;
pub use law::{AxisLaw, SixAxisLaw};

/// The six Cartesian axes (x, y, z, rx, ry, rz) as a fixed-size vector.
pub type Vector6 = nalgebra::SVector<f64, 6>;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;
