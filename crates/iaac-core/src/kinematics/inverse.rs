//! Inverse kinematics: the public entry points, the order in which solutions are tried, the
//! Newton polish and the diagnosis of a refusal.

use core::f64::consts::TAU;

use nalgebra::{Isometry3, Matrix6};

use super::branch::classes;
use super::limits::place;
use super::prepare::Prepared;
use super::rotation::{rotation_vector, wrap, zyz};
use super::{Joints, SrsArm};
use crate::error::{Error, finite};
use crate::{Result, Vector6};

/// Residual (m, rad) above which the analytic solution is polished by Newton steps.
const REFINE_TOL: f64 = 1e-12;
/// Newton steps at most.
const REFINE_ITERS: usize = 2;
/// Damping of the Newton step, so that a singular Jacobian still gives a finite step.
const DAMPING: f64 = 1e-9;

impl SrsArm {
    /// Damped Newton steps on the pose residual, then a clamp into the limits.
    pub(super) fn refine(&self, p: &Prepared, q: &mut Joints) {
        for _ in 0..REFINE_ITERS {
            let (r, pos) = self.tcp(&self.chain(q));
            let ep = p.p_t - pos;
            let er = rotation_vector(&(p.r_t * r.transpose()));
            if ep.amax() <= REFINE_TOL && er.amax() <= REFINE_TOL {
                return;
            }
            let j = self.jacobian(q);
            let e = Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z);
            let jjt = j * j.transpose() + Matrix6::identity() * (DAMPING * DAMPING);
            let Some(chol) = jjt.cholesky() else { return };
            *q += j.transpose() * chol.solve(&e);
            *q = self.limits.clamp(q);
        }
    }

    /// Why nothing was found at `psi`: the joint furthest outside its limits on the current
    /// branch there.
    fn diagnose(&self, p: &Prepared, psi: f64, current: &Joints) -> Error {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let br = Self::branch_of(current);
        let el = &p.elbows[br.elbow.unwrap_or(0)];
        let (s, c) = psi.sin_cos();
        let sh = zyz(&(el.a_s * s + el.b_s * c + el.c_s), current[0])[br.shoulder.unwrap_or(0)];
        let wr = zyz(&(el.a_w * s + el.b_w * c + el.c_w), current[4])[br.wrist.unwrap_or(0)];
        let raw = [sh[0], sh[1], sh[2], el.q4, wr[0], wr[1], wr[2]];
        let mut worst = (3, 0.0, el.q4);
        for (i, &r) in raw.iter().enumerate() {
            let v = r + TAU * ((current[i] - r) / TAU).round();
            let over = (lo[i] - v).max(v - hi[i]);
            if over > worst.1 {
                worst = (i, over, v);
            }
        }
        let i = worst.0;
        Error::JointLimits {
            joint: i + 1,
            value: worst.2,
            lower: lo[i],
            upper: hi[i],
        }
    }

    fn check_current(current: &Joints) -> Result<()> {
        for &v in current.iter() {
            finite("current", v)?;
        }
        Ok(())
    }

    /// Inverse kinematics of a full TCP pose, resolving the redundancy from the current joints
    /// (which may lie outside the limits; the result never does): keeps their arm angle and
    /// branch when feasible, otherwise the nearest feasible arm angle on their branch,
    /// otherwise the nearest solution on any branch. FK of the result reproduces `target` to
    /// rounding (≤ 1e-12 m / rad after the Newton polish). See the module docs for the rules.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a non-finite target or current joint, [`Error::OutOfRange`] for
    /// a target rotation that is not a unit quaternion, [`Error::Unreachable`] when the wrist
    /// centre of `target` is out of reach, [`Error::JointLimits`] when no arm angle in any
    /// branch satisfies the joint limits.
    pub fn inverse(&self, target: &Isometry3<f64>, current: &Joints) -> Result<Joints> {
        Self::check_current(current)?;
        let p = self.prepare(target)?;
        let psi = self.arm_angle(current);
        self.solve(&p, psi, current, true)
    }

    /// Inverse kinematics at a given arm angle `psi` (rad): among the solutions at that ψ that
    /// satisfy the joint limits, the one nearest `current` on the branch of `current`, or, when
    /// that branch has none, the nearest on any branch.
    ///
    /// # Errors
    /// As [`Self::inverse`]; [`Error::JointLimits`] when no branch at `psi` satisfies the limits.
    pub fn inverse_with_arm_angle(
        &self,
        target: &Isometry3<f64>,
        psi: f64,
        current: &Joints,
    ) -> Result<Joints> {
        finite("psi", psi)?;
        Self::check_current(current)?;
        let p = self.prepare(target)?;
        self.solve(&p, psi, current, false)
    }

    fn solve(&self, p: &Prepared, psi: f64, current: &Joints, search: bool) -> Result<Joints> {
        let (lo, hi) = (self.limits.lower[3], self.limits.upper[3]);
        if p.elbows
            .iter()
            .all(|e| place(e.q4, current[3], lo, hi, false).is_none())
        {
            let e = p.elbows[Self::branch_of(current).elbow.unwrap_or(0)].q4;
            return Err(Error::JointLimits {
                joint: 4,
                value: e,
                lower: lo,
                upper: hi,
            });
        }
        // Tracking first (no joint wraps round), then any representative within the limits;
        // the current branch first, at the requested ψ, then (when searching) at the nearest
        // feasible ψ; then the same over every branch.
        let own = Self::branch_of(current);
        let found = if search {
            self.best_at(p, psi, current, true, &own).or_else(|| {
                let (psi, class) = self.search(p, psi, current, &own)?;
                let (strict, only) = classes(&own)[class];
                self.best_at(p, psi, current, strict, only)
            })
        } else {
            classes(&own)
                .into_iter()
                .find_map(|(strict, only)| self.best_at(p, psi, current, strict, only))
        };
        if let Some((mut q, _)) = found {
            self.refine(p, &mut q);
            return Ok(q);
        }
        Err(self.diagnose(p, wrap(psi), current))
    }
}
