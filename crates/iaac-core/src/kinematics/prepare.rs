//! A target pose reduced to what every arm angle needs: the wrist centre, the elbow angle of
//! each elbow branch, and the shoulder and wrist orientations as linear functions of
//! (sin ψ, cos ψ).

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::SrsArm;
use super::arm_angle::MIN_REACH;
use super::rotation::ry;
use crate::Result;
use crate::error::{Error, finite};

/// Slack on the elbow cosine for rounding at the workspace boundary.
const REACH_TOL: f64 = 1e-12;

/// One elbow branch of a prepared target: the elbow angle and the (sin ψ, cos ψ, 1)
/// coefficients of the shoulder and wrist orientations.
#[derive(Clone, Copy)]
pub(super) struct Elbow {
    pub(super) q4: f64,
    pub(super) a_s: Matrix3<f64>,
    pub(super) b_s: Matrix3<f64>,
    pub(super) c_s: Matrix3<f64>,
    pub(super) a_w: Matrix3<f64>,
    pub(super) b_w: Matrix3<f64>,
    pub(super) c_w: Matrix3<f64>,
}

/// A target, reduced to what every arm angle needs.
#[derive(Clone, Copy)]
pub(super) struct Prepared {
    pub(super) r_t: Matrix3<f64>,
    pub(super) p_t: Vector3<f64>,
    pub(super) elbows: [Elbow; 2],
}

impl SrsArm {
    pub(super) fn prepare(&self, target: &Isometry3<f64>) -> Result<Prepared> {
        for &v in target.translation.vector.iter() {
            finite("target.translation", v)?;
        }
        for &v in target.rotation.coords.iter() {
            finite("target.rotation", v)?;
        }
        let norm = target.rotation.coords.norm_squared();
        if (norm - 1.0).abs() > 1e-9 {
            return Err(Error::OutOfRange {
                parameter: "target.rotation",
                value: norm.sqrt(),
                allowed: "a unit quaternion (norm 1)",
            });
        }
        let g = &self.geometry;
        let r_t = target.rotation.to_rotation_matrix().into_inner();
        let p_t = target.translation.vector;
        let r07 = r_t * g.tool_r.transpose();
        let p_f = p_t - r07 * g.tool_p;
        let p_w = p_f - r07.column(2) * g.d_wf;
        let x_sw = p_w - Vector3::new(0.0, 0.0, g.d_bs);
        let l = x_sw.norm();
        let c4 = (l * l - g.d_se * g.d_se - g.d_ew * g.d_ew) / (2.0 * g.d_se * g.d_ew);
        if l < MIN_REACH || !(-1.0 - REACH_TOL..=1.0 + REACH_TOL).contains(&c4) {
            return Err(Error::Unreachable {
                distance: l,
                min: (g.d_se - g.d_ew).abs().max(MIN_REACH),
                max: g.d_se + g.d_ew,
            });
        }
        let c4 = c4.clamp(-1.0, 1.0);
        let s4 = ((1.0 - c4) * (1.0 + c4)).sqrt();
        let u = x_sw / l;
        let k = u.cross_matrix();
        let kk = k * k;
        let uu = u * u.transpose();
        let elbow = |sigma: f64| {
            let q4 = (sigma * s4).atan2(c4);
            let r0 = self.reference(&x_sw, q4);
            // Rot(u, ψ) = uuᵀ + sin ψ [u]× − cos ψ [u]×²  (Rodrigues, with uuᵀ = I + [u]×²).
            let a_s = k * r0;
            let b_s = -(kk * r0);
            let c_s = uu * r0;
            let ry4t = ry(q4).transpose();
            Elbow {
                q4,
                a_w: ry4t * a_s.transpose() * r07,
                b_w: ry4t * b_s.transpose() * r07,
                c_w: ry4t * c_s.transpose() * r07,
                a_s,
                b_s,
                c_s,
            }
        };
        Ok(Prepared {
            r_t,
            p_t,
            elbows: [elbow(1.0), elbow(-1.0)],
        })
    }
}
