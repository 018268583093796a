//! Forward kinematics: the chain of link rotations and joint centres, the TCP and flange poses.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::rotation::{ry, rz};
use super::{Joints, SrsArm};

/// Rotations and joint-centre positions along the chain for one q.
#[derive(Clone, Copy)]
pub(super) struct Chain {
    /// `r[i]`: orientation of the link after joint i+1 in the base frame.
    pub(super) r: [Matrix3<f64>; 7],
    pub(super) p_s: Vector3<f64>,
    pub(super) p_e: Vector3<f64>,
    pub(super) p_w: Vector3<f64>,
    pub(super) p_f: Vector3<f64>,
}

impl SrsArm {
    pub(super) fn chain(&self, q: &Joints) -> Chain {
        let g = &self.geometry;
        let r0 = rz(q[0]);
        let r1 = r0 * ry(q[1]);
        let r2 = r1 * rz(q[2]);
        let r3 = r2 * ry(q[3]);
        let r4 = r3 * rz(q[4]);
        let r5 = r4 * ry(q[5]);
        let r6 = r5 * rz(q[6]);
        let p_s = Vector3::new(0.0, 0.0, g.d_bs);
        let p_e = p_s + r2.column(2) * g.d_se;
        let p_w = p_e + r3.column(2) * g.d_ew;
        let p_f = p_w + r6.column(2) * g.d_wf;
        Chain {
            r: [r0, r1, r2, r3, r4, r5, r6],
            p_s,
            p_e,
            p_w,
            p_f,
        }
    }

    /// TCP rotation and position of a chain.
    #[inline]
    pub(super) fn tcp(&self, ch: &Chain) -> (Matrix3<f64>, Vector3<f64>) {
        let r7 = &ch.r[6];
        (
            r7 * self.geometry.tool_r,
            ch.p_f + r7 * self.geometry.tool_p,
        )
    }

    /// Forward kinematics: the TCP pose (flange · tool) in the base frame.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        let (r, p) = self.tcp(&self.chain(q));
        Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
        )
    }

    /// The flange pose in the base frame (the TCP without the tool).
    pub fn flange(&self, q: &Joints) -> Isometry3<f64> {
        let ch = self.chain(q);
        Isometry3::from_parts(
            Translation3::from(ch.p_f),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(ch.r[6])),
        )
    }

    /// The shoulder centre (intersection of joints 1–3), fixed at (0, 0, d_bs).
    pub fn shoulder(&self) -> Point3<f64> {
        Point3::new(0.0, 0.0, self.geometry.d_bs)
    }

    /// The elbow centre (on the joint-4 axis) for joints `q`.
    pub fn elbow(&self, q: &Joints) -> Point3<f64> {
        Point3::from(self.chain(q).p_e)
    }

    /// The wrist centre (intersection of joints 5–7) for joints `q`.
    pub fn wrist_centre(&self, q: &Joints) -> Point3<f64> {
        Point3::from(self.chain(q).p_w)
    }
}
