//! The six-axis force/torque sensor at the flange.

mod model;

pub use model::{FtFault, FtParams, FtSensorModel, status};
