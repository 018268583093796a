//! Kinematics of the paper's 7-DOF SRS arm: forward kinematics, the geometric Jacobian and an
//! analytic inverse kinematics that resolves the redundancy with the arm angle ψ.
//!
//! # Geometry
//!
//! The paper (section 2, Table 1) gives a 7-DOF SRS arm (spherical shoulder, revolute elbow,
//! spherical wrist) with an 800 mm operating range and no link lengths. This module uses the
//! KUKA iiwa / DLR LWR layout, joint axes alternating z, y, z, y, z, y, z:
//!
//! | joint | axis (in the frame of the link before it) | sits at            | default limit |
//! |-------|-------------------------------------------|--------------------|---------------|
//! | 1     | z (vertical, the base axis)               | base               | ±170°         |
//! | 2     | y                                         | shoulder centre    | ±120°         |
//! | 3     | z (along the upper arm)                   | shoulder centre    | ±170°         |
//! | 4     | y (the elbow)                             | elbow              | ±120°         |
//! | 5     | z (along the forearm)                     | elbow              | ±170°         |
//! | 6     | y                                         | wrist centre       | ±120°         |
//! | 7     | z (the flange axis)                       | wrist centre       | ±175°         |
//!
//! with the lengths of [`SrsGeometry::default`]: base → shoulder centre d_bs = 0.20 m (not part
//! of the reach), shoulder → elbow d_se = 0.33 m, elbow → wrist centre d_ew = 0.33 m, wrist
//! centre → flange d_wf = 0.14 m, so the flange reaches 0.33 + 0.33 + 0.14 = 0.80 m from the
//! shoulder centre. The chain is
//!
//! ```text
//! T(q) = Rz(q1) Tz(d_bs) Ry(q2) Rz(q3) Tz(d_se) Ry(q4) Rz(q5) Tz(d_ew) Ry(q6) Rz(q7) Tz(d_wf) · tool
//! ```
//!
//! The zero pose stands straight up. The pitch joints 2, 4, 6 turn about parallel y axes in the
//! same sense, so at the paper's experiment pose q = [0, 60, 0, 60, 0, 60, 0]° (section 5) their
//! rotations add to 180° about y: the flange z axis points along −z of the base, pressing down,
//! with the flange 0.572 m in front of the base axis and 0.06 m above the base plane.
//!
//! Joint angles are in radians, `q[0]` is joint 1. Positions are in metres in the base frame.
//! The Jacobian is the geometric one, rows (vx, vy, vz, ωx, ωy, ωz) of the TCP in the base
//! frame, matching the axis order of [`crate::Vector6`].
//!
//! # The arm angle
//!
//! With the wrist centre fixed by the target, the elbow can still swing on a circle about the
//! shoulder → wrist line. Following Shimizu et al. (2008), the arm angle ψ is the rotation of
//! the actual shoulder–elbow–wrist plane, about the unit vector u from the shoulder centre to
//! the wrist centre, away from a reference plane: the plane the arm takes with q3 = 0 and the
//! same elbow angle q4 (which contains the base z axis). The shoulder orientation is then
//! `R03(ψ) = Rot(u, ψ) · R03°`, linear in (sin ψ, cos ψ), and so is the wrist orientation
//! `R47(ψ) = Ry(q4)ᵀ R03(ψ)ᵀ R07`; joints 1–3 and 5–7 are read from them as z-y-z Euler angles.
//! For one ψ there are 8 solutions (elbow, shoulder and wrist branches: the signs of sin q4,
//! sin q2, sin q6).
//!
//! The reference plane is undefined when the wrist centre lies on the joint-1 axis (directly
//! above or below the shoulder); there the reference falls back to the base x-z plane. The arm
//! angle is therefore discontinuous across that axis, a property of any arm-angle
//! parameterization, not of this implementation.
//!
//! # Choosing a solution
//!
//! [`SrsArm::inverse`] resolves the redundancy from the current joints, in this order:
//!
//! 1. the current branch at the current arm angle (the everyday case: one analytic solve);
//! 2. the current branch at the nearest arm angle where it satisfies every limit: a 1° scan
//!    outward in both directions over a full turn, then regula falsi onto the limit boundary
//!    (to 1e-12 rad), so an arm pushed against a limit slides along it by self-motion;
//! 3. any branch at the current arm angle, then any branch at the nearest feasible arm angle;
//!    among branches, the solution nearest the current joints (sum of squared travels).
//!
//! Each joint angle is placed at the representative (modulo 2π) nearest its current value, so
//! a joint whose range exceeds a turn follows its current value across ±π. Steps 1–3 first
//! require every joint to move by less than half a turn (no wrapping round); only if that fails
//! everywhere are the other representatives within the limits allowed. Holding ψ makes the
//! solution a function of the pose along a path (repeatable, no drift), and a small pose change
//! gives a small joint change except where the path runs into a dead end of the current branch
//! (no ψ left that satisfies the limits) or passes a singularity.
//!
//! The analytic answer is exact to rounding (measured worst 6e-16 m, 1.2e-15 rad over 10⁵
//! random poses); it is polished by up to two damped Newton steps on the Jacobian if its
//! residual ever exceeds 1e-12 (m or rad), and clamped into the limits.
//!
//! Cost (no allocation on any path; see `benches/kinematics.rs`): one analytic solve, ~1 µs;
//! sliding along a limit, ~10 evaluations of one branch more (a few µs). Off the tracking path
//! it grows: a current pose far from the target (its ψ infeasible) scans until the nearest
//! feasible ψ, tens of µs; a target that no ψ reaches is refused in microseconds when an
//! analytic bound on the pitch joints 2 and 6 (their cosines are sinusoids in ψ) rules out
//! every branch, and otherwise after a full-turn scan of every branch, ~0.2–0.5 ms. An engine
//! should treat a refusal as a fault rather than retry it every cycle.
//!
//! Singular cases never produce NaN: a stretched elbow (q4 = 0) gives sin q4 = 0 and both elbow
//! branches coincide; a shoulder or wrist with its two z axes aligned (sin q2 = 0 or
//! sin q6 = 0) keeps joint 1 (or 5) at its current value and puts the whole rotation about the
//! common axis on joint 3 (or 7). Targets outside the workspace are refused with
//! [`Error::Unreachable`], targets that no arm angle reaches within the limits with
//! [`Error::JointLimits`].
//!
//! Nothing here allocates: every quantity is a fixed-size `nalgebra` type on the stack.

mod arm_angle;
mod branch;
mod forward;
mod geometry;
mod inverse;
mod jacobian;
mod limits;
mod prepare;
mod rotation;
mod search;

#[cfg(test)]
mod tests;

pub use geometry::SrsGeometry;
pub use jacobian::Jacobian;
pub use limits::JointLimits;

use nalgebra::SVector;

// Only the module docs name it.
#[cfg(doc)]
use crate::error::Error;

/// Joint angles q1…q7 in radians; index 0 is joint 1.
pub type Joints = SVector<f64, 7>;

/// The joint pose of the paper's experiments (section 5), in degrees.
pub const PAPER_POSE_DEG: [f64; 7] = [0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0];

/// The joint pose of the paper's experiments, q = [0, 60, 0, 60, 0, 60, 0]°, in radians.
pub fn paper_pose() -> Joints {
    Joints::from_fn(|i, _| PAPER_POSE_DEG[i].to_radians())
}

/// The 7-DOF SRS arm: geometry and joint limits, with forward and inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SrsArm {
    geometry: SrsGeometry,
    limits: JointLimits,
}

impl SrsArm {
    /// An arm from a geometry and joint limits (both validated at their construction).
    pub fn new(geometry: SrsGeometry, limits: JointLimits) -> Self {
        Self { geometry, limits }
    }

    /// The link lengths and the tool.
    pub fn geometry(&self) -> &SrsGeometry {
        &self.geometry
    }

    /// The joint limits.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }
}
