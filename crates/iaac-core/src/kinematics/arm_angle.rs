//! The arm angle ψ: the rotation of the shoulder–elbow–wrist plane away from its q3 = 0
//! reference plane.

use nalgebra::{Matrix3, Vector3};

use super::rotation::{ry, rz};
use super::{Joints, SrsArm};

/// Below this distance (m) of the wrist centre from the joint-1 axis, the reference plane of the
/// arm angle falls back to the base x-z plane.
const REF_EPS: f64 = 1e-12;
/// Shortest shoulder → wrist distance (m) accepted: at zero the arm-angle circle is undefined.
pub(super) const MIN_REACH: f64 = 1e-9;

impl SrsArm {
    /// The reference shoulder orientation R03° (q3 = 0) that puts the wrist centre at `x_sw`
    /// from the shoulder with elbow angle `q4`.
    pub(super) fn reference(&self, x_sw: &Vector3<f64>, q4: f64) -> Matrix3<f64> {
        let g = &self.geometry;
        let (s4, c4) = q4.sin_cos();
        let (vx, vz) = (g.d_ew * s4, g.d_se + g.d_ew * c4);
        let rho = x_sw.x.hypot(x_sw.y);
        let (q1, horizontal) = if rho > REF_EPS {
            (x_sw.y.atan2(x_sw.x), rho)
        } else {
            (0.0, x_sw.x)
        };
        let q2 = horizontal.atan2(x_sw.z) - vx.atan2(vz);
        rz(q1) * ry(q2)
    }

    /// The arm angle ψ of joints `q`, rad in (−π, π]: the rotation of the shoulder–elbow–wrist
    /// plane about the shoulder → wrist line away from the q3 = 0 reference plane (see the
    /// module docs). 0 when the wrist centre sits on the shoulder centre, where it is undefined.
    pub fn arm_angle(&self, q: &Joints) -> f64 {
        let ch = self.chain(q);
        let x_sw = ch.p_w - ch.p_s;
        let l = x_sw.norm();
        if l < MIN_REACH {
            return 0.0;
        }
        let u = x_sw / l;
        // R03 = Rot(u, ψ) R03°: read ψ off Rot(u, ψ) = R03 R03°ᵀ.
        let rot = ch.r[2] * self.reference(&x_sw, q[3]).transpose();
        let w = Vector3::new(
            rot[(2, 1)] - rot[(1, 2)],
            rot[(0, 2)] - rot[(2, 0)],
            rot[(1, 0)] - rot[(0, 1)],
        );
        (0.5 * u.dot(&w)).atan2(0.5 * (rot.trace() - 1.0))
    }
}
