//! The geometric Jacobian of the TCP.

use nalgebra::{SMatrix, Vector3};

use super::{Joints, SrsArm};

/// Geometric Jacobian of the TCP in the base frame: rows (vx, vy, vz, ωx, ωy, ωz), one column
/// per joint.
pub type Jacobian = SMatrix<f64, 6, 7>;

impl SrsArm {
    /// The geometric Jacobian of the TCP: `[v; ω] = J(q) q̇`, base frame.
    pub fn jacobian(&self, q: &Joints) -> Jacobian {
        let mut j = Jacobian::zeros();
        self.jacobian_mut(q, &mut j);
        j
    }

    /// [`Self::jacobian`] written into `jac`.
    pub fn jacobian_mut(&self, q: &Joints, jac: &mut Jacobian) {
        let ch = self.chain(q);
        let (_, p_t) = self.tcp(&ch);
        let r = &ch.r;
        // Joint i+1 turns about the z (odd joints) or y (even joints) axis of the link before
        // it; joint 1's link before is the base.
        let axes: [Vector3<f64>; 7] = [
            Vector3::z(),
            r[0].column(1).into(),
            r[1].column(2).into(),
            r[2].column(1).into(),
            r[3].column(2).into(),
            r[4].column(1).into(),
            r[5].column(2).into(),
        ];
        let points = [ch.p_s, ch.p_s, ch.p_s, ch.p_e, ch.p_e, ch.p_w, ch.p_w];
        for i in 0..7 {
            let lin = axes[i].cross(&(p_t - points[i]));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&axes[i]);
        }
    }
}
