//! Integral adaptive admittance control, eqs. (9)–(14) of the paper.
//!
//! Per axis, m ëx + b ėx + k ex = sat(ef + ki ∫ ef dt) (eqs. (9), (10)), ef = f − fd,
//! ex = xr − xd. Two realizations:
//!
//! - [`Cascade`] (default): trapezoidal integrator of ki·ef → saturation with anti-windup →
//!   second-order Tustin admittance on physical states. Bumpless under parameter changes and
//!   accurate in float64 even with k = 0.
//! - [`DirectForm`]: eq. (14) verbatim, the fused third-order difference equation with the
//!   coefficients (13) ([`Coefficients`]); no saturation; drifts in float64 when k = 0.
//!
//! [`IntegralAdmittance`] runs six axes (x, y, z, rx, ry, rz) with diagonal parameters.

mod cascade;
mod coefficients;
mod direct;
mod dot2;
mod lanes;
mod params;
mod section;
mod six;

#[cfg(test)]
mod tests;

pub use cascade::Cascade;
pub use coefficients::Coefficients;
pub use direct::DirectForm;
pub use params::AxisParams;
pub use six::{IntegralAdmittance, Realization};

pub(crate) use lanes::CascadeLanes;
pub(crate) use params::check_dt;
pub(crate) use section::Section;
pub(crate) use six::try_array;
