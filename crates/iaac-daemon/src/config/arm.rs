//! `[arm]`: the SRS arm's geometry, probe, joint limits and joint speed limits, as the engine's
//! kinematics model them.

use iaac_core::kinematics::{JointLimits, Joints, SrsArm, SrsGeometry};
use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, num, positive_degrees, ranged};

/// Joints of the arm.
pub const JOINTS: usize = 7;

/// `[arm]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// Base to shoulder centre, m.
    pub base_to_shoulder: f64,
    /// Shoulder to elbow, m.
    pub shoulder_to_elbow: f64,
    /// Elbow to wrist centre, m.
    pub elbow_to_wrist: f64,
    /// Wrist centre to flange, m.
    pub wrist_to_flange: f64,
    /// Probe length along the flange z, m (the emulated probe too).
    pub tool: f64,
    /// Lower joint limits, degrees.
    pub lower_deg: [f64; JOINTS],
    /// Upper joint limits, degrees.
    pub upper_deg: [f64; JOINTS],
    /// Joint speed limits of the command, degrees per second.
    pub joint_speed_limit_deg_s: [f64; JOINTS],
}

impl Arm {
    pub(super) fn check(&self) -> ConfigResult<()> {
        for (key, v) in [
            ("arm.base_to_shoulder", self.base_to_shoulder),
            ("arm.shoulder_to_elbow", self.shoulder_to_elbow),
            ("arm.elbow_to_wrist", self.elbow_to_wrist),
            ("arm.wrist_to_flange", self.wrist_to_flange),
        ] {
            ranged(key, v, 0.0, 2.0, (true, false), "m")?;
        }
        ranged("arm.tool", self.tool, 0.0, 1.0, (false, false), "m")?;
        for j in 0..JOINTS {
            let lo = ranged(
                &format!("arm.lower_deg[{j}]"),
                self.lower_deg[j],
                -360.0,
                360.0,
                (false, false),
                "deg",
            )?;
            let hi = ranged(
                &format!("arm.upper_deg[{j}]"),
                self.upper_deg[j],
                -360.0,
                360.0,
                (false, false),
                "deg",
            )?;
            if hi <= lo {
                return Err(ConfigError::new(
                    format!("arm.upper_deg[{j}]"),
                    num(hi),
                    format!("a limit above arm.lower_deg[{j}] = {}", num(lo)),
                ));
            }
            positive_degrees(
                &format!("arm.joint_speed_limit_deg_s[{j}]"),
                self.joint_speed_limit_deg_s[j],
                3600.0,
                "deg/s",
            )?;
        }
        self.model().map(|_| ())
    }

    /// The engine's kinematic model of the arm.
    ///
    /// # Errors
    /// A geometry the model refuses, named by the arm's keys.
    pub fn model(&self) -> ConfigResult<SrsArm> {
        let g = SrsGeometry::new(
            self.base_to_shoulder,
            self.shoulder_to_elbow,
            self.elbow_to_wrist,
            self.wrist_to_flange,
        )
        .and_then(|g| g.with_tool(nalgebra::Isometry3::translation(0.0, 0.0, self.tool)))
        .map_err(|e| ConfigError::new("arm", e, "a valid SRS geometry"))?;
        let limits = JointLimits::new(
            Joints::from_column_slice(&self.lower_rad()),
            Joints::from_column_slice(&self.upper_rad()),
        )
        .map_err(|e| ConfigError::new("arm.lower_deg", e, "valid joint limits"))?;
        Ok(SrsArm::new(g, limits))
    }

    /// Lower joint limits, rad.
    pub fn lower_rad(&self) -> [f64; JOINTS] {
        self.lower_deg.map(f64::to_radians)
    }

    /// Upper joint limits, rad.
    pub fn upper_rad(&self) -> [f64; JOINTS] {
        self.upper_deg.map(f64::to_radians)
    }
}
