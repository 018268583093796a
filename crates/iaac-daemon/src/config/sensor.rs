//! `[sensor]`: the F/T sensor's mounting and calibration, f = sign · R · (raw − bias), then the
//! tare; it applies to an EtherCAT and a CAN sensor alike.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, num, whole};
use super::value::PerAxis;

/// `[sensor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// The sensor frame in the flange frame, rows of a rotation matrix.
    pub rotation: [[f64; 3]; 3],
    /// +1, or −1 for a sensor that reads pressing as negative.
    pub sign: f64,
    /// Bias subtracted when no tare runs, N and N·m.
    pub bias: PerAxis,
    /// Samples averaged for the tare at start (0: keep `bias`).
    pub tare_samples: u64,
}

impl Sensor {
    /// The rotation as a matrix.
    pub fn rotation_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.rotation[i][j])
    }

    pub(super) fn check(&self) -> ConfigResult<()> {
        let r = self.rotation_matrix();
        let shown = || format!("{:?}", self.rotation);
        if !r.iter().all(|v| v.is_finite())
            || (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6
        {
            return Err(ConfigError::new(
                "sensor.rotation",
                shown(),
                "an orthonormal 3x3 matrix (R Rt = I within 1e-6)",
            ));
        }
        if r.determinant() < 0.0 {
            return Err(ConfigError::new(
                "sensor.rotation",
                shown(),
                "a proper rotation (det = +1); use `sign` to flip",
            ));
        }
        if self.sign != 1.0 && self.sign != -1.0 {
            return Err(ConfigError::new("sensor.sign", num(self.sign), "1 or -1"));
        }
        for (i, b) in self.bias.0.iter().enumerate() {
            if !b.is_finite() {
                return Err(ConfigError::new(
                    format!("sensor.bias[{i}]"),
                    num(*b),
                    "a finite number",
                ));
            }
        }
        whole("sensor.tare_samples", self.tare_samples, 0, 1_000_000)?;
        Ok(())
    }
}
