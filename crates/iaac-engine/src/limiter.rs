//! The bound on the reference's motion: whatever the law asks, the reference xr that the inverse
//! kinematics follows moves at most at the configured Cartesian speed and changes its velocity
//! at most at the configured acceleration, translation and rotation each by the norm of its
//! three components.
//!
//! The law's output is a correction ex added to the task's xd; a gain set far outside what the
//! loop was analysed for, a huge step in fd or a sensor glitch can make ex jump by centimetres
//! in one cycle. The limiter sits between xr = xd + ex and the inverse kinematics, so one
//! cycle's step of the reference is never more than the speed limit times the period. When it
//! clips, the cycle hands the clipped motion back to the law (back-calculation,
//! [`iaac_core::admittance::IntegralAdmittance::continue_from`]), which then carries on from
//! where the reference really is.
//!
//! The velocity it tracks with is the target's own velocity plus the closure of the lag it has,
//! the latter bounded by the speed at which the lag can still be braked to zero
//! (√(2·a·|lag|)): while the target moves within the limits the reference is the target,
//! exactly; a target that jumps is followed at the limits without overshooting by more than a
//! braking distance.

use iaac_core::Vector6;
use nalgebra::Vector3;

/// The limits of the reference's motion (each > 0 and finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceLimits {
    /// Translation speed, m/s.
    pub speed: f64,
    /// Rotation speed, rad/s.
    pub angular_speed: f64,
    /// Translation acceleration, m/s².
    pub acceleration: f64,
    /// Rotation acceleration, rad/s².
    pub angular_acceleration: f64,
}

impl Default for ReferenceLimits {
    /// 0.25 m/s (the reduced speed of collaborative operation, ISO 10218-1), 1 rad/s, 5 m/s²,
    /// 20 rad/s².
    fn default() -> Self {
        Self {
            speed: 0.25,
            angular_speed: 1.0,
            acceleration: 5.0,
            angular_acceleration: 20.0,
        }
    }
}

impl ReferenceLimits {
    /// Checks every limit, by name.
    ///
    /// # Errors
    /// A limit that is not finite or not > 0.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::error::positive_in;
        positive_in("reference.speed", self.speed, "a value > 0 m/s")?;
        positive_in(
            "reference.angular_speed",
            self.angular_speed,
            "a value > 0 rad/s",
        )?;
        positive_in(
            "reference.acceleration",
            self.acceleration,
            "a value > 0 m/s²",
        )?;
        positive_in(
            "reference.angular_acceleration",
            self.angular_acceleration,
            "a value > 0 rad/s²",
        )?;
        Ok(())
    }
}

/// One half (translation or rotation) of the limiter's state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Half {
    speed: f64,
    acceleration: f64,
    /// The reference after the last cycle.
    x: Vector3<f64>,
    /// Its velocity in the last cycle.
    v: Vector3<f64>,
    /// The target in the last cycle.
    target: Vector3<f64>,
}

/// Scales `v` down to norm `limit` when it is longer; whether it did. The usual vector is
/// within the limit and costs no square root.
fn clamp_norm(v: &mut Vector3<f64>, limit: f64) -> bool {
    let n2 = v.norm_squared();
    if n2 > limit * limit {
        *v *= limit / n2.sqrt();
        true
    } else {
        false
    }
}

impl Half {
    fn new(speed: f64, acceleration: f64) -> Self {
        Self {
            speed,
            acceleration,
            x: Vector3::zeros(),
            v: Vector3::zeros(),
            target: Vector3::zeros(),
        }
    }

    fn reset(&mut self, x: Vector3<f64>) {
        self.x = x;
        self.v = Vector3::zeros();
        self.target = x;
    }

    /// The next reference toward `target`; whether it differs from the target.
    fn step(&mut self, target: Vector3<f64>, dt: f64) -> bool {
        let target_v = (target - self.target) / dt;
        // The lag left from the last cycle, closed as fast as it can still be braked.
        let lag = self.target - self.x;
        self.target = target;
        let lagging = lag != Vector3::zeros();
        let mut wanted = target_v;
        if lagging {
            let lag_norm = lag.norm();
            let rate = (lag_norm / dt).min((2.0 * self.acceleration * lag_norm).sqrt());
            wanted += lag * (rate / lag_norm);
        }
        let mut limited = clamp_norm(&mut wanted, self.speed);
        let mut dv = wanted - self.v;
        limited |= clamp_norm(&mut dv, self.acceleration * dt);
        let mut v = self.v + dv;
        limited |= clamp_norm(&mut v, self.speed);
        self.v = v;
        if !limited && !lagging {
            // The usual cycle: the reference is the target, exactly.
            self.x = target;
            return false;
        }
        let next = self.x + v * dt;
        // Reaching the target is not clipping (rounding of the sums aside).
        let tolerance = 1e-12 * (1.0 + target.norm());
        let clipped = (next - target).norm_squared() > tolerance * tolerance;
        self.x = if clipped { next } else { target };
        clipped
    }
}

/// The limiter of the reference xr (x, y, z, rx, ry, rz; the rotation as a rotation vector).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceLimiter {
    dt: f64,
    translation: Half,
    rotation: Half,
}

impl ReferenceLimiter {
    /// A limiter for period `dt` (s), at rest at the origin until [`ReferenceLimiter::reset`].
    ///
    /// # Errors
    /// As [`ReferenceLimits::validate`], or a period that is not > 0.
    pub fn new(limits: ReferenceLimits, dt: f64) -> crate::Result<Self> {
        limits.validate()?;
        crate::error::positive("dt", dt)?;
        Ok(Self {
            dt,
            translation: Half::new(limits.speed, limits.acceleration),
            rotation: Half::new(limits.angular_speed, limits.angular_acceleration),
        })
    }

    /// At rest at `xr`.
    pub fn reset(&mut self, xr: &Vector6) {
        self.translation.reset(xr.fixed_rows::<3>(0).into());
        self.rotation.reset(xr.fixed_rows::<3>(3).into());
    }

    /// The reference this cycle toward `target`, within the limits; the flag says whether it
    /// was clipped (the reference is not the target).
    pub fn step(&mut self, target: &Vector6) -> (Vector6, bool) {
        let t = self
            .translation
            .step(target.fixed_rows::<3>(0).into(), self.dt);
        let r = self
            .rotation
            .step(target.fixed_rows::<3>(3).into(), self.dt);
        let (p, w) = (self.translation.x, self.rotation.x);
        (Vector6::new(p.x, p.y, p.z, w.x, w.y, w.z), t || r)
    }

    /// The reference's velocity in the last cycle (m/s, rad/s).
    pub fn velocity(&self) -> Vector6 {
        let (v, w) = (self.translation.v, self.rotation.v);
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limiter() -> ReferenceLimiter {
        let mut l = ReferenceLimiter::new(ReferenceLimits::default(), 1e-3).unwrap();
        l.reset(&Vector6::zeros());
        l
    }

    #[test]
    fn a_target_within_the_limits_is_followed_exactly() {
        let mut l = limiter();
        // 20 mm/s along x with a quintic start, a slow rotation.
        for n in 1..=3000 {
            let t = n as f64 * 1e-3;
            let s = (t / 3.0).min(1.0);
            let x = 0.06 * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            let target = Vector6::new(x, 0.0, -0.3 * x, 0.0, 0.0, 2.0 * x);
            let (xr, clipped) = l.step(&target);
            assert!(!clipped, "{n}");
            assert_eq!(xr, target);
        }
    }

    #[test]
    fn a_jump_is_followed_at_the_speed_limit_and_arrives_without_ringing() {
        let mut l = limiter();
        let target = Vector6::new(0.0, 0.0, -0.038, 0.0, 0.0, 0.0);
        let mut last = Vector6::zeros();
        let mut arrived = None;
        for n in 0..2000 {
            let (xr, clipped) = l.step(&target);
            let step = (xr - last).fixed_rows::<3>(0).norm();
            assert!(step <= 0.25e-3 * (1.0 + 1e-12), "{n}: step {step}");
            last = xr;
            if !clipped && arrived.is_none() {
                arrived = Some(n);
            }
        }
        // 38 mm at 0.25 m/s after accelerating at 5 m/s²: about 0.2 s.
        let n = arrived.expect("arrives");
        assert!((150..300).contains(&n), "{n}");
        assert!((last - target).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn no_target_makes_the_reference_step_or_accelerate_beyond_the_limits(
            jumps in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0usize..200), 1..20),
        ) {
            let mut l = limiter();
            let (mut x_prev, mut v_prev) = (Vector6::zeros(), Vector6::zeros());
            for (dx, dy, dr, hold) in jumps {
                let target = Vector6::new(dx, dy, 0.0, 0.0, 0.0, dr);
                for _ in 0..=hold {
                    let (xr, _) = l.step(&target);
                    let v = (xr - x_prev) / 1e-3;
                    let (vt, vr) = (v.fixed_rows::<3>(0).norm(), v.fixed_rows::<3>(3).norm());
                    prop_assert!(vt <= 0.25 * (1.0 + 1e-9) && vr <= 1.0 * (1.0 + 1e-9));
                    let a = (v - v_prev) / 1e-3;
                    let (at, ar) = (a.fixed_rows::<3>(0).norm(), a.fixed_rows::<3>(3).norm());
                    prop_assert!(at <= 5.0 * (1.0 + 1e-6) + 1e-6 && ar <= 20.0 * (1.0 + 1e-6) + 1e-6,
                        "acceleration {at} {ar}");
                    x_prev = xr;
                    v_prev = v;
                }
            }
        }
    }
}
