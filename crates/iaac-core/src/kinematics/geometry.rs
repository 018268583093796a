//! The link lengths of the SRS arm and its tool.

use nalgebra::{Isometry3, Matrix3, Vector3};

use crate::Result;
use crate::error::{Error, finite, non_negative, positive};

/// Link lengths of the SRS arm and the tool (flange → TCP) transform. See the module docs for
/// the frame conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SrsGeometry {
    pub(super) d_bs: f64,
    pub(super) d_se: f64,
    pub(super) d_ew: f64,
    pub(super) d_wf: f64,
    tool: Isometry3<f64>,
    pub(super) tool_r: Matrix3<f64>,
    pub(super) tool_p: Vector3<f64>,
}

impl SrsGeometry {
    /// Default base → shoulder-centre height, m.
    pub const PAPER_BASE_TO_SHOULDER: f64 = 0.20;
    /// Default shoulder-centre → elbow length, m.
    pub const PAPER_SHOULDER_TO_ELBOW: f64 = 0.33;
    /// Default elbow → wrist-centre length, m.
    pub const PAPER_ELBOW_TO_WRIST: f64 = 0.33;
    /// Default wrist-centre → flange length, m.
    pub const PAPER_WRIST_TO_FLANGE: f64 = 0.14;

    /// An SRS geometry with no tool (TCP = flange). `base_to_shoulder` and `wrist_to_flange`
    /// must be ≥ 0, `shoulder_to_elbow` and `elbow_to_wrist` > 0, all in metres.
    pub fn new(
        base_to_shoulder: f64,
        shoulder_to_elbow: f64,
        elbow_to_wrist: f64,
        wrist_to_flange: f64,
    ) -> Result<Self> {
        Ok(Self {
            d_bs: non_negative("base_to_shoulder", base_to_shoulder)?,
            d_se: positive("shoulder_to_elbow", shoulder_to_elbow)?,
            d_ew: positive("elbow_to_wrist", elbow_to_wrist)?,
            d_wf: non_negative("wrist_to_flange", wrist_to_flange)?,
            tool: Isometry3::identity(),
            tool_r: Matrix3::identity(),
            tool_p: Vector3::zeros(),
        })
    }

    /// The same geometry with a tool: `tool` is the TCP pose in the flange frame. Its
    /// translation must be finite and its rotation a finite unit quaternion.
    pub fn with_tool(self, tool: Isometry3<f64>) -> Result<Self> {
        for &v in tool.translation.vector.iter() {
            finite("tool.translation", v)?;
        }
        for &v in tool.rotation.coords.iter() {
            finite("tool.rotation", v)?;
        }
        let norm = tool.rotation.coords.norm();
        if (norm - 1.0).abs() > 1e-9 {
            return Err(Error::OutOfRange {
                parameter: "tool.rotation",
                value: norm,
                allowed: "a unit quaternion (norm 1)",
            });
        }
        Ok(Self {
            tool,
            tool_r: tool.rotation.to_rotation_matrix().into_inner(),
            tool_p: tool.translation.vector,
            ..self
        })
    }

    /// Base → shoulder-centre height d_bs, m.
    pub fn base_to_shoulder(&self) -> f64 {
        self.d_bs
    }

    /// Shoulder-centre → elbow length d_se, m.
    pub fn shoulder_to_elbow(&self) -> f64 {
        self.d_se
    }

    /// Elbow → wrist-centre length d_ew, m.
    pub fn elbow_to_wrist(&self) -> f64 {
        self.d_ew
    }

    /// Wrist-centre → flange length d_wf, m.
    pub fn wrist_to_flange(&self) -> f64 {
        self.d_wf
    }

    /// The TCP pose in the flange frame.
    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// Reach of the flange from the shoulder centre, d_se + d_ew + d_wf, m (0.80 m by default).
    pub fn reach(&self) -> f64 {
        self.d_se + self.d_ew + self.d_wf
    }
}

impl Default for SrsGeometry {
    /// The documented paper arm: 0.20 / 0.33 / 0.33 / 0.14 m, no tool.
    fn default() -> Self {
        Self::new(
            Self::PAPER_BASE_TO_SHOULDER,
            Self::PAPER_SHOULDER_TO_ELBOW,
            Self::PAPER_ELBOW_TO_WRIST,
            Self::PAPER_WRIST_TO_FLANGE,
        )
        .expect("the paper geometry is valid")
    }
}
