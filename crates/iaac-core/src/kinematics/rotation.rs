//! Elementary rotations and angles: Rz, Ry, the two z-y-z Euler readings, the rotation vector,
//! wrapping into (−π, π].

use core::f64::consts::{PI, TAU};

use nalgebra::{Matrix3, Vector3};

/// Below this |sin| of the middle z-y-z angle, the first angle is taken from the current joints.
const ZYZ_EPS: f64 = 1e-12;

#[inline]
pub(super) fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

#[inline]
pub(super) fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Both z-y-z Euler readings (a, b, c) of R = Rz(a) Ry(b) Rz(c): index 0 with sin b ≥ 0,
/// index 1 with sin b ≤ 0, which is (a + π, −b, c + π) since Rz(π) Ry(−b) Rz(π) = Ry(b). When
/// sin b vanishes, `a` is taken as `prefer_a` and c carries the whole rotation about the common
/// axis (both readings then coincide). `c` is read from Ry(b)ᵀ Rz(a)ᵀ R, so R is reproduced to
/// rounding even when `a` is ill-conditioned (near the singularity).
#[inline]
pub(super) fn zyz(r: &Matrix3<f64>, prefer_a: f64) -> [[f64; 3]; 2] {
    let h = r[(0, 2)].hypot(r[(1, 2)]);
    let b = h.atan2(r[(2, 2)]);
    let regular = h > ZYZ_EPS;
    let a = if regular {
        r[(1, 2)].atan2(r[(0, 2)])
    } else {
        prefer_a
    };
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let m00 = cb * (ca * r[(0, 0)] + sa * r[(1, 0)]) - sb * r[(2, 0)];
    let m10 = -sa * r[(0, 0)] + ca * r[(1, 0)];
    let c = m10.atan2(m00);
    if regular {
        [[a, b, c], [a + PI, -b, c + PI]]
    } else {
        [[a, b, c], [a, -b, c]]
    }
}

/// Angle wrapped into (−π, π].
#[inline]
pub(super) fn wrap(a: f64) -> f64 {
    let w = a - TAU * (a / TAU).round();
    if w <= -PI { w + TAU } else { w }
}

/// Rotation vector (axis · angle) of a rotation matrix, accurate for small angles (which is
/// where the Newton polish uses it).
#[inline]
pub(super) fn rotation_vector(m: &Matrix3<f64>) -> Vector3<f64> {
    let w = 0.5
        * Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
    let s = w.norm();
    if s == 0.0 {
        return w;
    }
    let angle = s.atan2(0.5 * (m.trace() - 1.0));
    w * (angle / s)
}
