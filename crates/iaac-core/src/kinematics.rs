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

use core::f64::consts::{PI, TAU};

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Point3, Rotation3, SMatrix, SVector, Translation3, UnitQuaternion,
    Vector3,
};

use crate::error::{Error, finite, non_negative, positive};
use crate::{Result, Vector6};

/// Joint angles q1…q7 in radians; index 0 is joint 1.
pub type Joints = SVector<f64, 7>;

/// Geometric Jacobian of the TCP in the base frame: rows (vx, vy, vz, ωx, ωy, ωz), one column
/// per joint.
pub type Jacobian = SMatrix<f64, 6, 7>;

/// The joint pose of the paper's experiments (section 5), in degrees.
pub const PAPER_POSE_DEG: [f64; 7] = [0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0];

/// The joint pose of the paper's experiments, q = [0, 60, 0, 60, 0, 60, 0]°, in radians.
pub fn paper_pose() -> Joints {
    Joints::from_fn(|i, _| PAPER_POSE_DEG[i].to_radians())
}

/// Below this |sin| of q2, q4 or q6 the current joints sit on both branches of that joint.
const BRANCH_EPS: f64 = 1e-9;
/// Slack on the joint limits for rounding: a solution this close outside is clamped in.
const LIMIT_TOL: f64 = 1e-10;
/// Below this |sin| of the middle z-y-z angle, the first angle is taken from the current joints.
const ZYZ_EPS: f64 = 1e-12;
/// Below this distance (m) of the wrist centre from the joint-1 axis, the reference plane of the
/// arm angle falls back to the base x-z plane.
const REF_EPS: f64 = 1e-12;
/// Shortest shoulder → wrist distance (m) accepted: at zero the arm-angle circle is undefined.
const MIN_REACH: f64 = 1e-9;
/// Slack on the elbow cosine for rounding at the workspace boundary.
const REACH_TOL: f64 = 1e-12;
/// Steps of the arm-angle scan over a full turn (1° each).
const SCAN_STEPS: usize = 360;
/// Evaluations at most when homing onto a limit boundary (bisection alone would need 36).
const BOUNDARY_ITERS: usize = 60;
/// Bracket width or joint margin (rad) at which the boundary search stops.
const BOUNDARY_TOL: f64 = 1e-12;
/// Residual (m, rad) above which the analytic solution is polished by Newton steps.
const REFINE_TOL: f64 = 1e-12;
/// Newton steps at most.
const REFINE_ITERS: usize = 2;
/// Damping of the Newton step, so that a singular Jacobian still gives a finite step.
const DAMPING: f64 = 1e-9;

const LOWER_NAMES: [&str; 7] =
    ["lower[0]", "lower[1]", "lower[2]", "lower[3]", "lower[4]", "lower[5]", "lower[6]"];
const UPPER_NAMES: [&str; 7] =
    ["upper[0]", "upper[1]", "upper[2]", "upper[3]", "upper[4]", "upper[5]", "upper[6]"];
const HALF_NAMES: [&str; 7] = [
    "half_range[0]",
    "half_range[1]",
    "half_range[2]",
    "half_range[3]",
    "half_range[4]",
    "half_range[5]",
    "half_range[6]",
];

/// Link lengths of the SRS arm and the tool (flange → TCP) transform. See the module docs for
/// the frame conventions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SrsGeometry {
    d_bs: f64,
    d_se: f64,
    d_ew: f64,
    d_wf: f64,
    tool: Isometry3<f64>,
    tool_r: Matrix3<f64>,
    tool_p: Vector3<f64>,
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

/// Lower and upper joint limits in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    lower: Joints,
    upper: Joints,
}

impl JointLimits {
    /// Default half ranges, degrees: ±170, ±120, ±170, ±120, ±170, ±120, ±175.
    pub const PAPER_HALF_RANGE_DEG: [f64; 7] = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0];

    /// Limits `lower[i] < upper[i]`, each finite and within −2π…2π (a joint may turn more than
    /// a full revolution in total, up to two).
    pub fn new(lower: Joints, upper: Joints) -> Result<Self> {
        for i in 0..7 {
            let lo = finite(LOWER_NAMES[i], lower[i])?;
            let hi = finite(UPPER_NAMES[i], upper[i])?;
            for (name, v) in [(LOWER_NAMES[i], lo), (UPPER_NAMES[i], hi)] {
                if v.abs() > TAU {
                    return Err(Error::OutOfRange {
                        parameter: name,
                        value: v,
                        allowed: "-2π <= value <= 2π rad",
                    });
                }
            }
            if hi <= lo {
                return Err(Error::Conflict {
                    parameter: UPPER_NAMES[i],
                    other: LOWER_NAMES[i],
                    reason: "the upper limit must exceed the lower limit",
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// Symmetric limits ±`half_range[i]`, each in 0 < h ≤ 2π rad.
    pub fn symmetric(half_range: Joints) -> Result<Self> {
        for i in 0..7 {
            let h = positive(HALF_NAMES[i], half_range[i])?;
            if h > TAU {
                return Err(Error::OutOfRange {
                    parameter: HALF_NAMES[i],
                    value: h,
                    allowed: "0 < value <= 2π rad",
                });
            }
        }
        Self::new(-half_range, half_range)
    }

    /// Lower limits, rad.
    pub fn lower(&self) -> &Joints {
        &self.lower
    }

    /// Upper limits, rad.
    pub fn upper(&self) -> &Joints {
        &self.upper
    }

    /// Whether every joint of `q` is within its limits (inclusive).
    pub fn contains(&self, q: &Joints) -> bool {
        (0..7).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// `q` with every joint clamped into its limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        Joints::from_fn(|i, _| q[i].clamp(self.lower[i], self.upper[i]))
    }
}

impl Default for JointLimits {
    /// The documented paper arm: ±170°, ±120°, ±170°, ±120°, ±170°, ±120°, ±175°.
    fn default() -> Self {
        Self::symmetric(Joints::from_fn(|i, _| Self::PAPER_HALF_RANGE_DEG[i].to_radians()))
            .expect("the paper limits are valid")
    }
}

/// The 7-DOF SRS arm: geometry and joint limits, with forward and inverse kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SrsArm {
    geometry: SrsGeometry,
    limits: JointLimits,
}

/// Rotations and joint-centre positions along the chain for one q.
#[derive(Clone, Copy)]
struct Chain {
    /// `r[i]`: orientation of the link after joint i+1 in the base frame.
    r: [Matrix3<f64>; 7],
    p_s: Vector3<f64>,
    p_e: Vector3<f64>,
    p_w: Vector3<f64>,
    p_f: Vector3<f64>,
}

/// One elbow branch of a prepared target: the elbow angle and the (sin ψ, cos ψ, 1)
/// coefficients of the shoulder and wrist orientations.
#[derive(Clone, Copy)]
struct Elbow {
    q4: f64,
    a_s: Matrix3<f64>,
    b_s: Matrix3<f64>,
    c_s: Matrix3<f64>,
    a_w: Matrix3<f64>,
    b_w: Matrix3<f64>,
    c_w: Matrix3<f64>,
}

/// A target, reduced to what every arm angle needs.
#[derive(Clone, Copy)]
struct Prepared {
    r_t: Matrix3<f64>,
    p_t: Vector3<f64>,
    elbows: [Elbow; 2],
}

/// A set of the 8 solutions at one ψ: index 0 is the + sign of sin q4 / sin q2 / sin q6,
/// `None` allows both signs.
#[derive(Clone, Copy, PartialEq, Debug)]
struct Branch {
    elbow: Option<usize>,
    shoulder: Option<usize>,
    wrist: Option<usize>,
}

impl Branch {
    const ANY: Self = Self { elbow: None, shoulder: None, wrist: None };
}

const SIGNS: [f64; 2] = [1.0, -1.0];

#[inline]
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

#[inline]
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Both z-y-z Euler readings (a, b, c) of R = Rz(a) Ry(b) Rz(c): index 0 with sin b ≥ 0,
/// index 1 with sin b ≤ 0, which is (a + π, −b, c + π) since Rz(π) Ry(−b) Rz(π) = Ry(b). When
/// sin b vanishes, `a` is taken as `prefer_a` and c carries the whole rotation about the common
/// axis (both readings then coincide). `c` is read from Ry(b)ᵀ Rz(a)ᵀ R, so R is reproduced to
/// rounding even when `a` is ill-conditioned (near the singularity).
#[inline]
fn zyz(r: &Matrix3<f64>, prefer_a: f64) -> [[f64; 3]; 2] {
    let h = r[(0, 2)].hypot(r[(1, 2)]);
    let b = h.atan2(r[(2, 2)]);
    let regular = h > ZYZ_EPS;
    let a = if regular { r[(1, 2)].atan2(r[(0, 2)]) } else { prefer_a };
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let m00 = cb * (ca * r[(0, 0)] + sa * r[(1, 0)]) - sb * r[(2, 0)];
    let m10 = -sa * r[(0, 0)] + ca * r[(1, 0)];
    let c = m10.atan2(m00);
    if regular { [[a, b, c], [a + PI, -b, c + PI]] } else { [[a, b, c], [a, -b, c]] }
}

/// Places `raw` (an angle modulo 2π) in `lo..=hi`: the representative nearest `current`. With
/// `strict`, only the representative nearest `current` overall is allowed (no wrapping round);
/// otherwise any representative within the limits. Values within `LIMIT_TOL` outside are
/// clamped in.
#[inline]
fn place(raw: f64, current: f64, lo: f64, hi: f64, strict: bool) -> Option<f64> {
    let near = raw + TAU * ((current - raw) / TAU).round();
    if near >= lo - LIMIT_TOL && near <= hi + LIMIT_TOL {
        return Some(near.clamp(lo, hi));
    }
    if strict {
        return None;
    }
    let mut best: Option<f64> = None;
    for k in [-2.0, -1.0, 1.0, 2.0] {
        let v = near + k * TAU;
        if v >= lo - LIMIT_TOL
            && v <= hi + LIMIT_TOL
            && best.is_none_or(|b| (v - current).abs() < (b - current).abs())
        {
            best = Some(v.clamp(lo, hi));
        }
    }
    best
}

/// Signed distance (rad) of `raw`, placed as [`place`] would, inside `lo..=hi`; negative
/// outside. Without `strict`, the best representative within two turns.
#[inline]
fn joint_margin(raw: f64, current: f64, lo: f64, hi: f64, strict: bool) -> f64 {
    let near = raw + TAU * ((current - raw) / TAU).round();
    let m = |v: f64| (v - lo).min(hi - v);
    if strict {
        m(near)
    } else {
        [-2.0, -1.0, 0.0, 1.0, 2.0]
            .iter()
            .map(|k| m(near + k * TAU))
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// A point on the feasible side (g ≥ 0) of the boundary between `a` (g(a) = `fa` < 0) and
/// `b` (g(b) = `fb` ≥ 0): regula falsi with the Illinois halving, falling back to bisection
/// when the secant leaves the bracket; at most `BOUNDARY_ITERS` evaluations.
fn boundary(g: &impl Fn(f64) -> f64, mut a: f64, mut fa: f64, mut b: f64, mut fb: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..BOUNDARY_ITERS {
        if (b - a).abs() <= BOUNDARY_TOL || fb <= BOUNDARY_TOL {
            break;
        }
        let mut x = (a * fb - b * fa) / (fb - fa);
        if !(x > a.min(b) && x < a.max(b)) {
            x = 0.5 * (a + b);
        }
        let fx = g(x);
        if fx >= 0.0 {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
    }
    b
}

/// The four search classes in priority order: (strict, branch set) — tracking on the current
/// branch, tracking on any branch, wrapping allowed on the current branch, on any branch.
#[inline]
fn classes(own: &Branch) -> [(bool, &Branch); 4] {
    [(true, own), (true, &Branch::ANY), (false, own), (false, &Branch::ANY)]
}

/// Whether a pitch joint (2 or 6), read on branch `sigma` as ±acos x with x(ψ) = a sin ψ +
/// b cos ψ + c (the (2, 2) entry of R03 or R47), can meet `lo..=hi` at some arm angle. The
/// range of x over ψ is c ± hypot(a, b), so this is exact and cheap. A certificate only when
/// the limits lie within −π…π (otherwise other representatives could fit): then `true`.
/// Deliberately generous at the edges, so it never refuses a feasible target.
#[inline]
fn pitch_possible(a: f64, b: f64, c: f64, lo: f64, hi: f64, sigma: f64) -> bool {
    const SLACK: f64 = 1e-9;
    if lo < -PI || hi > PI {
        return true;
    }
    let r = a.hypot(b);
    let (x_lo, x_hi) = ((c - r).clamp(-1.0, 1.0), (c + r).clamp(-1.0, 1.0));
    // |q| available over ψ, and |q| the limits allow on this branch.
    let (have_lo, have_hi) = (x_hi.acos(), x_lo.acos());
    let (need_lo, need_hi) =
        if sigma > 0.0 { (lo.max(0.0), hi.min(PI)) } else { ((-hi).max(0.0), (-lo).min(PI)) };
    need_lo <= need_hi + SLACK && have_lo <= need_hi + SLACK && have_hi >= need_lo - SLACK
}

/// Angle wrapped into (−π, π].
#[inline]
fn wrap(a: f64) -> f64 {
    let w = a - TAU * (a / TAU).round();
    if w <= -PI { w + TAU } else { w }
}

/// Rotation vector (axis · angle) of a rotation matrix, accurate for small angles (which is
/// where the Newton polish uses it).
#[inline]
fn rotation_vector(m: &Matrix3<f64>) -> Vector3<f64> {
    let w = 0.5 * Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]);
    let s = w.norm();
    if s == 0.0 {
        return w;
    }
    let angle = s.atan2(0.5 * (m.trace() - 1.0));
    w * (angle / s)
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

    fn chain(&self, q: &Joints) -> Chain {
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
        Chain { r: [r0, r1, r2, r3, r4, r5, r6], p_s, p_e, p_w, p_f }
    }

    /// TCP rotation and position of a chain.
    #[inline]
    fn tcp(&self, ch: &Chain) -> (Matrix3<f64>, Vector3<f64>) {
        let r7 = &ch.r[6];
        (r7 * self.geometry.tool_r, ch.p_f + r7 * self.geometry.tool_p)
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

    /// The reference shoulder orientation R03° (q3 = 0) that puts the wrist centre at `x_sw`
    /// from the shoulder with elbow angle `q4`.
    fn reference(&self, x_sw: &Vector3<f64>, q4: f64) -> Matrix3<f64> {
        let g = &self.geometry;
        let (s4, c4) = q4.sin_cos();
        let (vx, vz) = (g.d_ew * s4, g.d_se + g.d_ew * c4);
        let rho = x_sw.x.hypot(x_sw.y);
        let (q1, horizontal) =
            if rho > REF_EPS { (x_sw.y.atan2(x_sw.x), rho) } else { (0.0, x_sw.x) };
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

    fn prepare(&self, target: &Isometry3<f64>) -> Result<Prepared> {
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
        Ok(Prepared { r_t, p_t, elbows: [elbow(1.0), elbow(-1.0)] })
    }

    /// The best solution at arm angle `psi`, over all branches or only `only`, with the squared
    /// joint travel from `current`.
    fn best_at(
        &self,
        p: &Prepared,
        psi: f64,
        current: &Joints,
        strict: bool,
        only: &Branch,
    ) -> Option<(Joints, f64)> {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let (s, c) = psi.sin_cos();
        let mut best: Option<(Joints, f64)> = None;
        for (e, el) in p.elbows.iter().enumerate() {
            if only.elbow.is_some_and(|b| b != e) {
                continue;
            }
            let Some(q4) = place(el.q4, current[3], lo[3], hi[3], strict) else {
                continue;
            };
            let r03 = el.a_s * s + el.b_s * c + el.c_s;
            let r47 = el.a_w * s + el.b_w * c + el.c_w;
            // The shoulder (joints 1–3) and wrist (5–7) choices are independent, and so are
            // their contributions to the travel: pick the best of each.
            let side = |r: &Matrix3<f64>, first: usize, pick: Option<usize>| {
                let mut out: Option<([f64; 3], f64)> = None;
                let pair = zyz(r, current[first]);
                for (b, raw) in pair.iter().enumerate() {
                    if pick.is_some_and(|k| k != b) {
                        continue;
                    }
                    let mut v = [0.0; 3];
                    let mut d = 0.0;
                    let mut ok = true;
                    for j in 0..3 {
                        let i = first + j;
                        match place(raw[j], current[i], lo[i], hi[i], strict) {
                            Some(x) => {
                                v[j] = x;
                                d += (x - current[i]) * (x - current[i]);
                            }
                            None => {
                                ok = false;
                                break;
                            }
                        }
                    }
                    if ok && out.is_none_or(|(_, od)| d < od) {
                        out = Some((v, d));
                    }
                }
                out
            };
            let Some((sh, ds)) = side(&r03, 0, only.shoulder) else {
                continue;
            };
            let Some((wr, dw)) = side(&r47, 4, only.wrist) else {
                continue;
            };
            let d = ds + dw + (q4 - current[3]) * (q4 - current[3]);
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((Joints::from([sh[0], sh[1], sh[2], q4, wr[0], wr[1], wr[2]]), d));
            }
        }
        best
    }

    /// How far inside its limits (rad; negative outside) the tightest joint is at `psi`, on
    /// the best branch, for each search class in priority order (see [`classes`]): ≥ 0 exactly
    /// when [`Self::best_at`] finds a solution of that class there without clamping. One pass
    /// shares the z-y-z readings of all four classes. Continuous in ψ wherever the solution
    /// is, which the boundary search relies on.
    ///
    /// With `all` false only class 0 (tracking on the current branch) is computed, on that
    /// branch's elbow only; the other entries are −∞.
    fn margins_at(
        &self,
        p: &Prepared,
        psi: f64,
        current: &Joints,
        own: &Branch,
        all: bool,
    ) -> [f64; 4] {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let (s, c) = psi.sin_cos();
        let mut out = [f64::NEG_INFINITY; 4];
        // m[sigma][mode] per side; mode 0 strict, 1 relaxed.
        let side = |r: &Matrix3<f64>, first: usize| {
            let mut m = [[f64::INFINITY; 2]; 2];
            for (b, raw) in zyz(r, current[first]).iter().enumerate() {
                for (j, &x) in raw.iter().enumerate() {
                    let i = first + j;
                    for (mode, strict) in [true, false].into_iter().enumerate() {
                        m[b][mode] =
                            m[b][mode].min(joint_margin(x, current[i], lo[i], hi[i], strict));
                    }
                }
            }
            m
        };
        for (e, el) in p.elbows.iter().enumerate() {
            if !all && own.elbow.is_some_and(|b| b != e) {
                continue;
            }
            let m4 = [
                joint_margin(el.q4, current[3], lo[3], hi[3], true),
                joint_margin(el.q4, current[3], lo[3], hi[3], false),
            ];
            let ms = side(&(el.a_s * s + el.b_s * c + el.c_s), 0);
            let mw = side(&(el.a_w * s + el.b_w * c + el.c_w), 4);
            for (class, (strict, only)) in classes(own).into_iter().enumerate() {
                if (!all && class > 0) || only.elbow.is_some_and(|b| b != e) {
                    continue;
                }
                let mode = usize::from(!strict);
                let best = |m: &[[f64; 2]; 2], pick: Option<usize>| {
                    (0..2)
                        .filter(|&b| pick.is_none_or(|k| k == b))
                        .map(|b| m[b][mode])
                        .fold(f64::NEG_INFINITY, f64::max)
                };
                let v = m4[mode].min(best(&ms, only.shoulder)).min(best(&mw, only.wrist));
                out[class] = out[class].max(v);
            }
        }
        out
    }

    /// The arm angle and class to solve at when `psi_c` has no tracking solution on the
    /// current branch. First scans the current branch alone in 1° steps both ways over a full
    /// turn; only if it is nowhere feasible, scans all four classes (see [`classes`]) and takes
    /// the first in priority order that is feasible at `psi_c` or somewhere on the scan. For a
    /// scan hit it finds the limit boundary inside the bracket by regula falsi (Illinois
    /// variant) on that class's margin, ending on the feasible side within 1e-12 rad or 1e-12
    /// rad of margin.
    ///
    /// Branches that [`Self::possible`] rules out are not scanned: a target no branch can
    /// reach returns at once.
    fn search(
        &self,
        p: &Prepared,
        psi_c: f64,
        current: &Joints,
        own: &Branch,
    ) -> Option<(f64, usize)> {
        let possible = self.possible(p);
        let any = |b: &Branch| {
            (0..2).any(|e| {
                b.elbow.is_none_or(|x| x == e)
                    && (0..2).any(|k| b.shoulder.is_none_or(|x| x == k) && possible[e][0][k])
                    && (0..2).any(|k| b.wrist.is_none_or(|x| x == k) && possible[e][1][k])
            })
        };
        if !any(&Branch::ANY) {
            return None;
        }
        let own_possible = any(own);
        let h = TAU / SCAN_STEPS as f64;
        // first[class]: the scan step at which the class first turned feasible.
        let scan = |all: bool| {
            let mut first: [Option<usize>; 4] = [None; 4];
            for k in 1..=SCAN_STEPS / 2 {
                for dir in SIGNS {
                    let m = self.margins_at(p, psi_c + dir * k as f64 * h, current, own, all);
                    for c in 0..4 {
                        if first[c].is_none() && m[c] >= 0.0 {
                            first[c] = Some(k);
                        }
                    }
                }
                if first[0].is_some() {
                    break;
                }
            }
            first
        };
        let mut first = if own_possible { scan(false) } else { [None; 4] };
        let mut at_c = [f64::NEG_INFINITY; 4];
        if first[0].is_none() {
            at_c = self.margins_at(p, psi_c, current, own, true);
            first = scan(true);
        }
        let class = (0..4).find(|&c| at_c[c] >= 0.0 || first[c].is_some())?;
        if at_c[class] >= 0.0 {
            return Some((psi_c, class));
        }
        let k = first[class]? as f64;
        let all = class > 0;
        let g = |psi: f64| self.margins_at(p, psi, current, own, all)[class];
        let mut found: Option<f64> = None;
        for dir in SIGNS {
            let (a, b) = (psi_c + dir * (k - 1.0) * h, psi_c + dir * k * h);
            let (fa, fb) = (g(a), g(b));
            if fb < 0.0 || fa >= 0.0 {
                continue;
            }
            let good = boundary(&g, a, fa, b, fb);
            if found.is_none_or(|f| (good - psi_c).abs() < (f - psi_c).abs()) {
                found = Some(good);
            }
        }
        found.map(|psi| (psi, class))
    }

    /// `possible[elbow][side][sign]`: whether the elbow can be placed within its limits and the
    /// pitch joint of that side (0: joint 2, 1: joint 6) on that branch sign can meet its limits
    /// at some arm angle ([`pitch_possible`]).
    fn possible(&self, p: &Prepared) -> [[[bool; 2]; 2]; 2] {
        let (lo, hi) = (&self.limits.lower, &self.limits.upper);
        let mut out = [[[false; 2]; 2]; 2];
        for (e, el) in p.elbows.iter().enumerate() {
            if joint_margin(el.q4, el.q4, lo[3], hi[3], false) < -LIMIT_TOL {
                continue;
            }
            for (k, &sigma) in SIGNS.iter().enumerate() {
                let (a, b, c) = (el.a_s[(2, 2)], el.b_s[(2, 2)], el.c_s[(2, 2)]);
                out[e][0][k] = pitch_possible(a, b, c, lo[1], hi[1], sigma);
                let (a, b, c) = (el.a_w[(2, 2)], el.b_w[(2, 2)], el.c_w[(2, 2)]);
                out[e][1][k] = pitch_possible(a, b, c, lo[5], hi[5], sigma);
            }
        }
        out
    }

    /// The branch `q` sits on (sign of sin q4, sin q2, sin q6; both where it vanishes).
    fn branch_of(q: &Joints) -> Branch {
        let b = |x: f64| {
            let s = x.sin();
            (s.abs() > BRANCH_EPS).then_some(usize::from(s < 0.0))
        };
        Branch { elbow: b(q[3]), shoulder: b(q[1]), wrist: b(q[5]) }
    }

    /// Damped Newton steps on the pose residual, then a clamp into the limits.
    fn refine(&self, p: &Prepared, q: &mut Joints) {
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
        Error::JointLimits { joint: i + 1, value: worst.2, lower: lo[i], upper: hi[i] }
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
        if p.elbows.iter().all(|e| place(e.q4, current[3], lo, hi, false).is_none()) {
            let e = p.elbows[Self::branch_of(current).elbow.unwrap_or(0)].q4;
            return Err(Error::JointLimits { joint: 4, value: e, lower: lo, upper: hi });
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Position (m) and orientation (rad) distance between two poses; the angle comes from
    /// atan2 so it stays accurate near zero (acos of the quaternion w would floor at ~1e-8).
    fn pose_err(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        let dp = (a.translation.vector - b.translation.vector).norm();
        let d = a.rotation.inverse() * b.rotation;
        (dp, 2.0 * d.imag().norm().atan2(d.w.abs()))
    }

    fn deg(q: [f64; 7]) -> Joints {
        Joints::from_fn(|i, _| q[i].to_radians())
    }

    fn tool() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.01, -0.02, 0.12), Vector3::new(0.1, -0.2, 0.3))
    }

    fn arm_with_tool() -> SrsArm {
        SrsArm::new(SrsGeometry::default().with_tool(tool()).unwrap(), JointLimits::default())
    }

    /// Maps a point of [0, 1]^7 into the default limits, `margin` rad inside them.
    fn in_limits(u: [f64; 7], margin: f64) -> Joints {
        let l = JointLimits::default();
        Joints::from_fn(|i, _| {
            let (lo, hi) = (l.lower()[i] + margin, l.upper()[i] - margin);
            lo + u[i] * (hi - lo)
        })
    }

    /// Shoulder → wrist-centre distance a target asks for.
    fn wrist_distance(arm: &SrsArm, target: &Isometry3<f64>) -> f64 {
        let g = arm.geometry();
        let f = target * g.tool().inverse();
        let w = f.translation.vector - f.rotation * Vector3::z() * g.wrist_to_flange();
        (w - arm.shoulder().coords).norm()
    }

    /// Whether no arm angle (sampled every 0.1°) reaches `target` on the branch of `from`
    /// within the limits without a joint wrapping round.
    fn dead_end(arm: &SrsArm, target: &Isometry3<f64>, from: &Joints) -> bool {
        let p = arm.prepare(target).unwrap();
        let own = SrsArm::branch_of(from);
        (0..3600).all(|k| {
            let psi = TAU * k as f64 / 3600.0;
            arm.best_at(&p, psi, from, true, &own).is_none()
        })
    }

    /// Away from the singular sets (aligned axes, wrist above the shoulder).
    fn well_conditioned(arm: &SrsArm, q: &Joints) -> bool {
        let w = arm.wrist_centre(q);
        [q[1], q[3], q[5]].iter().all(|x| x.sin().abs() > 0.15) && w.x.hypot(w.y) > 0.05
    }

    #[test]
    fn paper_pose_points_the_flange_straight_down() {
        let arm = SrsArm::default();
        let f = arm.forward(&paper_pose());
        let z = f.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "flange z = {z}");
        // Shoulder (0, 0, 0.2) → elbow at 60° → wrist at 120° → flange down.
        let s60 = 60f64.to_radians().sin();
        let p = f.translation.vector;
        assert!((p - Vector3::new(2.0 * 0.33 * s60, 0.0, 0.06)).norm() < 1e-12, "flange at {p}");
        let e = arm.elbow(&paper_pose()).coords;
        assert!((e - Vector3::new(0.33 * s60, 0.0, 0.2 + 0.165)).norm() < 1e-12);
        let w = arm.wrist_centre(&paper_pose()).coords;
        assert!((w - Vector3::new(2.0 * 0.33 * s60, 0.0, 0.2)).norm() < 1e-12);
        assert!(JointLimits::default().contains(&paper_pose()));
    }

    #[test]
    fn zero_pose_stands_straight_up_at_full_reach() {
        let arm = SrsArm::default();
        let f = arm.forward(&Joints::zeros());
        assert!((f.translation.vector - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
        assert!(pose_err(&f, &Isometry3::translation(0.0, 0.0, 1.0)).1 < 1e-15);
        assert_eq!(arm.geometry().reach(), 0.80);
        assert_eq!(arm.shoulder(), Point3::new(0.0, 0.0, 0.2));
    }

    #[test]
    fn tool_offset_is_applied_in_the_flange_frame() {
        let arm = arm_with_tool();
        let q = paper_pose();
        let want = arm.flange(&q) * tool();
        let (dp, dr) = pose_err(&arm.forward(&q), &want);
        assert!(dp < 1e-15 && dr < 1e-15);
    }

    #[test]
    fn geometry_and_limits_refuse_bad_parameters_by_name() {
        let e = SrsGeometry::new(0.2, -0.33, 0.33, 0.14).unwrap_err();
        assert!(matches!(e, Error::OutOfRange { parameter: "shoulder_to_elbow", .. }), "{e}");
        let e = SrsGeometry::new(0.2, 0.33, f64::NAN, 0.14).unwrap_err();
        assert!(matches!(e, Error::NotFinite { parameter: "elbow_to_wrist", .. }));
        let e = SrsGeometry::new(-0.1, 0.33, 0.33, 0.14).unwrap_err();
        assert!(matches!(e, Error::OutOfRange { parameter: "base_to_shoulder", .. }));
        assert!(SrsGeometry::new(0.0, 0.33, 0.33, 0.0).is_ok());
        let bad = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.1),
            UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0)),
        );
        let e = SrsGeometry::default().with_tool(bad).unwrap_err();
        assert!(matches!(e, Error::OutOfRange { parameter: "tool.rotation", .. }));
        let bad = Isometry3::translation(f64::INFINITY, 0.0, 0.0);
        let e = SrsGeometry::default().with_tool(bad).unwrap_err();
        assert!(matches!(e, Error::NotFinite { parameter: "tool.translation", .. }));

        let mut lo = -Joints::repeat(1.0);
        let hi = Joints::repeat(1.0);
        lo[2] = 1.0;
        let e = JointLimits::new(lo, hi).unwrap_err();
        assert!(matches!(e, Error::Conflict { parameter: "upper[2]", other: "lower[2]", .. }));
        let mut h = Joints::repeat(1.0);
        h[6] = 7.0;
        let e = JointLimits::symmetric(h).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `half_range[6]` = 7 is out of range; allowed: 0 < value <= 2π rad"
        );
        h[6] = 0.0;
        assert!(matches!(
            JointLimits::symmetric(h).unwrap_err(),
            Error::OutOfRange { parameter: "half_range[6]", .. }
        ));
        let l = JointLimits::default();
        assert!((l.upper()[1] - 120f64.to_radians()).abs() < 1e-15);
        assert!((l.lower()[6] + 175f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn ik_of_the_paper_pose_returns_the_paper_pose() {
        let arm = SrsArm::default();
        let q0 = paper_pose();
        let target = arm.forward(&q0);
        let q = arm.inverse(&target, &q0).unwrap();
        assert!((q - q0).amax() < 1e-12, "{q}");
        // From a perturbed current pose the same target still gives a nearby solution.
        let cur = q0 + Joints::from([0.05, -0.04, 0.03, 0.02, -0.05, 0.04, -0.03]);
        let q = arm.inverse(&target, &cur).unwrap();
        let (dp, dr) = pose_err(&arm.forward(&q), &target);
        assert!(dp < 1e-12 && dr < 1e-12);
        assert!((q - q0).amax() < 0.2, "{q}");
    }

    #[test]
    fn pressing_and_following_a_curved_surface_at_1khz_is_smooth() {
        // The paper's tasks: from the section-5 pose, press 20 mm down along z, then follow a
        // surface rising and falling ±10 mm while moving 100 mm along −x (section 4), in 1 ms
        // steps of at most 0.1 mm. The arm stays on one branch at one arm angle and no joint
        // moves by more than 2 mrad per step.
        let arm = arm_with_tool();
        let q0 = paper_pose();
        let start = arm.forward(&q0);
        let psi0 = arm.arm_angle(&q0);
        let mut q = q0;
        let mut worst: f64 = 0.0;
        for k in 1..=3000 {
            let t = k as f64 * 1e-3;
            let (x, z) = if t <= 1.0 {
                (0.0, -0.02 * t)
            } else {
                let s = (t - 1.0) / 2.0;
                (-0.1 * s, -0.02 + 0.01 * (TAU * s * 2.0).sin())
            };
            let target = Isometry3::translation(x, 0.0, z) * start;
            let next = arm.inverse(&target, &q).unwrap();
            let (dp, dr) = pose_err(&arm.forward(&next), &target);
            assert!(dp < 1e-12 && dr < 1e-12, "step {k}: {dp} {dr}");
            assert!((arm.arm_angle(&next) - psi0).abs() < 1e-9);
            assert_eq!(SrsArm::branch_of(&next), SrsArm::branch_of(&q0));
            worst = worst.max((next - q).amax());
            q = next;
        }
        println!("worst step {worst}");
        assert!(worst < 2e-3, "largest joint step {worst} rad");
    }

    #[test]
    fn inverse_keeps_the_current_arm_angle() {
        let arm = arm_with_tool();
        let q0 = deg([20.0, 50.0, -30.0, 70.0, 40.0, -60.0, 10.0]);
        let psi = arm.arm_angle(&q0);
        let target = Isometry3::translation(0.02, -0.01, -0.03) * arm.forward(&q0);
        let q = arm.inverse(&target, &q0).unwrap();
        assert!((arm.arm_angle(&q) - psi).abs() < 1e-9);
        let (dp, dr) = pose_err(&arm.forward(&q), &target);
        assert!(dp < 1e-12 && dr < 1e-12);
    }

    #[test]
    fn arm_angle_rotates_the_elbow_about_the_shoulder_wrist_line() {
        let arm = SrsArm::default();
        let q0 = paper_pose();
        let target = arm.forward(&q0);
        assert!(arm.arm_angle(&q0).abs() < 1e-12, "q3 = 0 is the reference plane");
        let s = arm.shoulder().coords;
        let w = arm.wrist_centre(&q0).coords;
        let u = (w - s).normalize();
        let e0 = arm.elbow(&q0).coords - s;
        for psi in [-0.7, 0.3, 1.2] {
            let q = arm.inverse_with_arm_angle(&target, psi, &q0).unwrap();
            assert!((arm.arm_angle(&q) - psi).abs() < 1e-10);
            let e = arm.elbow(&q).coords - s;
            let want = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(u), psi) * e0;
            assert!((e - want).norm() < 1e-10, "psi {psi}: elbow {e} want {want}");
            let (dp, dr) = pose_err(&arm.forward(&q), &target);
            assert!(dp < 1e-12 && dr < 1e-12);
        }
    }

    #[test]
    fn nearest_feasible_arm_angle_when_the_current_one_breaks_a_limit() {
        // Joint 3 limited to ±20°: at the paper pose the arm angle can only swing a little.
        let mut half = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
        half[2] = 20f64.to_radians();
        let arm = SrsArm::new(SrsGeometry::default(), JointLimits::symmetric(half).unwrap());
        let free = SrsArm::default();
        let target = free.forward(&paper_pose());
        let start = free.inverse_with_arm_angle(&target, 1.0, &paper_pose()).unwrap();
        assert!(start[2].abs() > half[2], "the start pose must break the joint-3 limit");
        let q = arm.inverse(&target, &start).unwrap();
        assert!(arm.limits().contains(&q));
        let psi = arm.arm_angle(&q);
        let (dp, dr) = pose_err(&arm.forward(&q), &target);
        assert!(dp < 1e-9 && dr < 1e-9);
        // No arm angle between the chosen one and 1.0 is feasible on the same branch, and the
        // chosen one sits on the limit boundary.
        assert!(psi < 1.0 && (q[2].abs() - half[2]).abs() < 1e-9, "psi {psi}, q3 {}", q[2]);
        for k in 1..100 {
            let p = psi + (1.0 - psi) * k as f64 / 100.0;
            if let Ok(qq) = arm.inverse_with_arm_angle(&target, p, &start) {
                assert!(
                    SrsArm::branch_of(&qq) != SrsArm::branch_of(&start),
                    "psi {p} was feasible"
                );
            }
        }
    }

    #[test]
    fn unreachable_targets_are_refused_with_typed_errors() {
        let arm = SrsArm::default();
        let far = Isometry3::translation(1.5, 0.0, 0.2);
        match arm.inverse(&far, &paper_pose()) {
            Err(Error::Unreachable { distance, min, max }) => {
                assert!(distance > max && min > 0.0 && (max - 0.66).abs() < 1e-15);
            }
            other => panic!("{other:?}"),
        }
        // Wrist centre 0.1 m from the shoulder: needs |q4| ≈ 171° > 120°.
        let near = Isometry3::translation(0.1, 0.0, 0.2 + 0.14);
        let e = arm.inverse(&near, &paper_pose()).unwrap_err();
        assert!(matches!(e, Error::JointLimits { joint: 4, .. }), "{e}");
        // Every joint limited to ±10°: the paper pose is out of reach.
        let tight = SrsArm::new(
            SrsGeometry::default(),
            JointLimits::symmetric(Joints::repeat(10f64.to_radians())).unwrap(),
        );
        let target = arm.forward(&paper_pose());
        let e = tight.inverse(&target, &Joints::zeros()).unwrap_err();
        assert!(matches!(e, Error::JointLimits { .. }), "{e}");
        assert!(e.to_string().starts_with("no arm angle keeps every joint within its limits"));
        let e = tight.inverse_with_arm_angle(&target, 0.0, &Joints::zeros()).unwrap_err();
        assert!(matches!(e, Error::JointLimits { .. }));
        let skewed = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 0.2),
            UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(0.0, 0.0, 1.5, 0.0)),
        );
        assert!(matches!(
            arm.inverse(&skewed, &paper_pose()),
            Err(Error::OutOfRange { parameter: "target.rotation", .. })
        ));
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
        assert!(matches!(
            arm.inverse(&nan, &paper_pose()),
            Err(Error::NotFinite { parameter: "target.translation", .. })
        ));
        let mut cur = paper_pose();
        cur[5] = f64::NAN;
        assert!(matches!(
            arm.inverse(&target, &cur),
            Err(Error::NotFinite { parameter: "current", .. })
        ));
        assert!(matches!(
            arm.inverse_with_arm_angle(&target, f64::INFINITY, &paper_pose()),
            Err(Error::NotFinite { parameter: "psi", .. })
        ));
    }

    #[test]
    fn singular_poses_give_finite_exact_solutions() {
        let arm = SrsArm::default();
        let cases = [
            Joints::zeros(),                             // stretched, wrist on the joint-1 axis
            deg([30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),   // same, joint 1 turned
            deg([0.0, 0.0, 40.0, 90.0, 0.0, 0.0, 20.0]), // shoulder aligned (q2 = 0)
            deg([10.0, 45.0, 0.0, 0.0, 30.0, 0.0, 0.0]), // stretched elbow, aligned wrist
            deg([0.0, 60.0, 0.0, 60.0, 0.0, 0.0, 0.0]),  // wrist aligned (q6 = 0)
            deg([0.0, 45.0, 180.0, 90.0, 0.0, 45.0, 0.0]).map(|x| x.clamp(-2.9, 2.9)),
        ];
        for q0 in cases {
            let target = arm.forward(&q0);
            for cur in [q0, q0.map(|x| x + 0.01), Joints::zeros()] {
                let q = arm.inverse(&target, &cur).unwrap();
                assert!(q.iter().all(|x| x.is_finite()));
                assert!(arm.limits().contains(&q));
                let (dp, dr) = pose_err(&arm.forward(&q), &target);
                assert!(dp < 1e-9 && dr < 1e-9, "q0 {q0} cur {cur}: {dp} {dr}");
            }
            let q = arm.inverse(&target, &q0).unwrap();
            assert!((q - q0).amax() < 1e-6, "from itself {q0} → {q}");
            assert!(arm.arm_angle(&q0).is_finite());
        }
    }

    #[test]
    fn joints_with_a_full_turn_follow_the_current_value_across_pi() {
        let mut half = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
        half[6] = TAU;
        let arm = SrsArm::new(SrsGeometry::default(), JointLimits::symmetric(half).unwrap());
        let mut q0 = paper_pose();
        q0[6] = 3.1;
        let mut q1 = q0;
        q1[6] = 3.2; // the raw z-y-z reading of this is 3.2 − 2π
        let q = arm.inverse(&arm.forward(&q1), &q0).unwrap();
        assert!((q - q1).amax() < 1e-9, "{q}");
        // From far away the representative nearest the current value is chosen.
        let q = arm.inverse(&arm.forward(&q1), &Joints::zeros()).unwrap();
        assert!((q[6] - (3.2 - TAU)).abs() < 1e-9, "{q}");
    }

    #[test]
    fn newton_polish_converges_from_a_perturbed_solution() {
        let arm = arm_with_tool();
        let q0 = deg([10.0, 40.0, -20.0, 80.0, 30.0, 50.0, -40.0]);
        let p = arm.prepare(&arm.forward(&q0)).unwrap();
        let mut q = q0 + Joints::from([1e-7, -2e-7, 1e-7, 3e-7, -1e-7, 2e-7, -3e-7]);
        arm.refine(&p, &mut q);
        let (dp, dr) = pose_err(&arm.forward(&q), &arm.forward(&q0));
        assert!(dp < 1e-13 && dr < 1e-13, "{dp} {dr}");
    }

    #[test]
    fn jacobian_mut_matches_jacobian() {
        let arm = arm_with_tool();
        let q = paper_pose();
        let mut j = Jacobian::repeat(f64::NAN);
        arm.jacobian_mut(&q, &mut j);
        assert_eq!(j, arm.jacobian(&q));
    }

    fn unit7() -> impl Strategy<Value = [f64; 7]> {
        prop::array::uniform7(0.0f64..=1.0)
    }

    fn config() -> ProptestConfig {
        ProptestConfig {
            cases: 256,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x5125_2008),
            ..ProptestConfig::default()
        }
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn jacobian_matches_finite_differences_of_fk(u in unit7()) {
            let arm = arm_with_tool();
            let q = in_limits(u, 0.0);
            let j = arm.jacobian(&q);
            let h = 1e-6;
            for i in 0..7 {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let (tp, tm) = (arm.forward(&qp), arm.forward(&qm));
                let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
                // Spatial angular velocity: log(Rp Rmᵀ) / 2h.
                let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
                prop_assert!((j.fixed_view::<3, 1>(0, i) - v).amax() < 1e-8, "joint {} v", i + 1);
                prop_assert!((j.fixed_view::<3, 1>(3, i) - w).amax() < 1e-8, "joint {} w", i + 1);
            }
        }

        #[test]
        fn fk_of_ik_returns_the_pose_within_limits(u in unit7(), n in unit7()) {
            let arm = arm_with_tool();
            let q = in_limits(u, 0.0);
            let target = arm.forward(&q);
            let cur = q + Joints::from_fn(|i, _| 0.2 * (n[i] - 0.5));
            let sol = arm.inverse(&target, &cur).unwrap();
            prop_assert!(arm.limits().contains(&sol));
            let (dp, dr) = pose_err(&arm.forward(&sol), &target);
            prop_assert!(dp < 1e-9 && dr < 1e-9, "q {} sol {} err {} {}", q, sol, dp, dr);
            // Away from singularities and from the corners of the limit box (where the feasible
            // arm angles of q's own branch can shrink to a point), the solution is q's.
            let inner = arm.limits().contains(&q.add_scalar(0.1)) && arm.limits().contains(&q.add_scalar(-0.1));
            if well_conditioned(&arm, &q) && inner {
                // A small perturbation of the current joints moves the solution only a little.
                let near = q + Joints::from_fn(|i, _| 2e-3 * (n[i] - 0.5));
                let sol = arm.inverse(&target, &near).unwrap();
                prop_assert!((sol - q).amax() < 0.05, "q {} sol {}", q, sol);
            }
            // The arm angle of the current joints is kept whenever it is feasible on their
            // branch without a joint wrapping round.
            let psi = arm.arm_angle(&cur);
            if let Ok(at) = arm.inverse_with_arm_angle(&target, psi, &cur)
                && SrsArm::branch_of(&at) == SrsArm::branch_of(&cur)
                && (at - cur).amax() < PI
            {
                prop_assert!((sol - at).amax() < 1e-9, "sol {} at psi {}", sol, at);
            }
        }

        #[test]
        fn ik_at_the_arm_angle_of_q_returns_q(u in unit7()) {
            let arm = arm_with_tool();
            let q = in_limits(u, 0.0);
            prop_assume!(well_conditioned(&arm, &q));
            let sol = arm.inverse_with_arm_angle(&arm.forward(&q), arm.arm_angle(&q), &q).unwrap();
            prop_assert!((sol - q).amax() < 1e-9, "q {} sol {}", q, sol);
        }

        #[test]
        fn ik_follows_a_smooth_cartesian_path_continuously(
            u in unit7(),
            dir in prop::array::uniform3(-1.0f64..1.0),
            rot in prop::array::uniform3(-1.0f64..1.0),
        ) {
            let arm = arm_with_tool();
            let q0 = in_limits(u, 0.3);
            prop_assume!(well_conditioned(&arm, &q0));
            let start = arm.forward(&q0);
            // Up to 2 cm and 0.1 rad about the TCP, in its own frame, kept inside the workspace.
            let d = Vector3::from(dir) * 0.02;
            let r = Vector3::from(rot) * 0.1;
            let steps = 100;
            let at = |t: f64| start * Isometry3::new(d * t, r * t);
            let path = |k: usize| at(k as f64 / steps as f64);
            prop_assume!((0..=steps).all(|k| {
                let l = wrist_distance(&arm, &path(k));
                (0.35..0.65).contains(&l)
            }));
            let mut q = q0;
            for k in 1..=steps {
                let target = path(k);
                let next = arm.inverse(&target, &q).unwrap();
                prop_assert!(arm.limits().contains(&next));
                let (dp, dr) = pose_err(&arm.forward(&next), &target);
                prop_assert!(dp < 1e-9 && dr < 1e-9);
                // Each step moves the TCP by ≤ 0.35 mm and 1.7 mrad: the joints move little.
                // Sliding along a joint limit can take a large self-motion per step; then
                // tenfold finer steps over the same stretch must take steps at least 4 times
                // smaller, which a jump (a branch switch, a wrap) would not. A jump is only
                // allowed where the path runs into a dead end: no arm angle (checked at 0.1°
                // independently of the solver's scan) keeps the current branch within the
                // limits without a joint wrapping round.
                let jump = (next - q).amax();
                if jump > 0.05 {
                    let mut qs = q;
                    let mut worst = (0.0, q, target);
                    for i in 1..=10 {
                        let t = (k as f64 - 1.0 + i as f64 / 10.0) / steps as f64;
                        let qn = arm.inverse(&at(t), &qs).unwrap();
                        if (qn - qs).amax() > worst.0 {
                            worst = ((qn - qs).amax(), qs, at(t));
                        }
                        qs = qn;
                    }
                    if worst.0 >= 0.25 * jump {
                        prop_assert!(dead_end(&arm, &worst.2, &worst.1), "step {}: {} → {}", k, q, next);
                    }
                }
                q = next;
            }
        }

        #[test]
        fn the_pitch_certificate_never_rules_out_a_feasible_branch(
            p in prop::array::uniform3(-0.7f64..0.7),
            r in prop::array::uniform3(-3.2f64..3.2),
            half in prop::array::uniform2(0.2f64..2.5),
        ) {
            let mut h = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
            h[1] = half[0];
            h[5] = half[1];
            let arm = SrsArm::new(SrsGeometry::default(), JointLimits::symmetric(h).unwrap());
            let target = Isometry3::new(Vector3::from(p) + Vector3::new(0.0, 0.0, 0.2), Vector3::from(r));
            let Ok(prep) = arm.prepare(&target) else { return Ok(()) };
            let possible = arm.possible(&prep);
            for (e, el) in prep.elbows.iter().enumerate() {
                if el.q4.abs() > h[3] {
                    prop_assert!(!possible[e][0][0] && !possible[e][1][0]);
                    continue;
                }
                for k in 0..3600 {
                    let (s, c) = (TAU * k as f64 / 3600.0).sin_cos();
                    let sh = zyz(&(el.a_s * s + el.b_s * c + el.c_s), 0.0);
                    let wr = zyz(&(el.a_w * s + el.b_w * c + el.c_w), 0.0);
                    for b in 0..2 {
                        if sh[b][1].abs() <= h[1] {
                            prop_assert!(possible[e][0][b], "shoulder e{} b{} feasible at k{}", e, b, k);
                        }
                        if wr[b][1].abs() <= h[5] {
                            prop_assert!(possible[e][1][b], "wrist e{} b{} feasible at k{}", e, b, k);
                        }
                    }
                }
            }
        }

        #[test]
        fn arbitrary_targets_are_solved_or_refused_never_nan(
            p in prop::array::uniform3(-1.1f64..1.1),
            r in prop::array::uniform3(-3.2f64..3.2),
            u in unit7(),
        ) {
            let arm = arm_with_tool();
            let target = Isometry3::new(Vector3::from(p), Vector3::from(r));
            match arm.inverse(&target, &in_limits(u, 0.0)) {
                Ok(q) => {
                    prop_assert!(arm.limits().contains(&q));
                    let (dp, dr) = pose_err(&arm.forward(&q), &target);
                    prop_assert!(dp < 1e-9 && dr < 1e-9);
                }
                Err(Error::Unreachable { distance, min, max }) => {
                    prop_assert!(distance < min || distance > max - 1e-12);
                }
                Err(Error::JointLimits { joint, value, lower, upper }) => {
                    prop_assert!((1..=7).contains(&joint) && value.is_finite());
                    prop_assert!(value < lower || value > upper);
                }
                Err(e) => prop_assert!(false, "{}", e),
            }
        }
    }
}
