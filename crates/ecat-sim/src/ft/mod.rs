//! The six-axis force/torque sensor at the flange.
//!
//! - [`model`]: the sensor itself — calibration, scale, tare, seeded noise and bias, the faults
//!   it can show — sampling the wrench it is given;
//! - [`dictionary`]: what the MainDevice sees of it — the object dictionary, the TxPDO and the
//!   SII image;
//! - [`application`]: the two joined behind the ESC ([`ForceTorqueSensor`]).

mod application;
mod dictionary;
mod model;

pub use crate::app::FtFault;
pub use application::ForceTorqueSensor;
pub(crate) use dictionary::ft_sii_image;
pub use dictionary::{FT_NAME, ft_sii};
pub use model::{FtParams, FtSensorModel, status};

#[cfg(test)]
mod tests;
