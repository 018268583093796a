//! Tests of the kinematics: FK at known poses, refusals, IK accuracy, arm-angle keeping and
//! limit search, singular poses, joint wrapping, the Newton polish, the Jacobian against finite
//! differences, path continuity and the pitch certificate.

use core::f64::consts::{PI, TAU};

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::rotation::zyz;
use super::*;
use crate::Error;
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
    Isometry3::new(
        Vector3::new(0.01, -0.02, 0.12),
        Vector3::new(0.1, -0.2, 0.3),
    )
}

fn arm_with_tool() -> SrsArm {
    SrsArm::new(
        SrsGeometry::default().with_tool(tool()).unwrap(),
        JointLimits::default(),
    )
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
    assert!(
        (z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12,
        "flange z = {z}"
    );
    // Shoulder (0, 0, 0.2) → elbow at 60° → wrist at 120° → flange down.
    let s60 = 60f64.to_radians().sin();
    let p = f.translation.vector;
    assert!(
        (p - Vector3::new(2.0 * 0.33 * s60, 0.0, 0.06)).norm() < 1e-12,
        "flange at {p}"
    );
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
    assert!(
        matches!(
            e,
            Error::OutOfRange {
                parameter: "shoulder_to_elbow",
                ..
            }
        ),
        "{e}"
    );
    let e = SrsGeometry::new(0.2, 0.33, f64::NAN, 0.14).unwrap_err();
    assert!(matches!(
        e,
        Error::NotFinite {
            parameter: "elbow_to_wrist",
            ..
        }
    ));
    let e = SrsGeometry::new(-0.1, 0.33, 0.33, 0.14).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "base_to_shoulder",
            ..
        }
    ));
    assert!(SrsGeometry::new(0.0, 0.33, 0.33, 0.0).is_ok());
    let bad = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.1),
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(2.0, 0.0, 0.0, 0.0)),
    );
    let e = SrsGeometry::default().with_tool(bad).unwrap_err();
    assert!(matches!(
        e,
        Error::OutOfRange {
            parameter: "tool.rotation",
            ..
        }
    ));
    let bad = Isometry3::translation(f64::INFINITY, 0.0, 0.0);
    let e = SrsGeometry::default().with_tool(bad).unwrap_err();
    assert!(matches!(
        e,
        Error::NotFinite {
            parameter: "tool.translation",
            ..
        }
    ));

    let mut lo = -Joints::repeat(1.0);
    let hi = Joints::repeat(1.0);
    lo[2] = 1.0;
    let e = JointLimits::new(lo, hi).unwrap_err();
    assert!(matches!(
        e,
        Error::Conflict {
            parameter: "upper[2]",
            other: "lower[2]",
            ..
        }
    ));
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
        Error::OutOfRange {
            parameter: "half_range[6]",
            ..
        }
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
    assert!(
        arm.arm_angle(&q0).abs() < 1e-12,
        "q3 = 0 is the reference plane"
    );
    let s = arm.shoulder().coords;
    let w = arm.wrist_centre(&q0).coords;
    let u = (w - s).normalize();
    let e0 = arm.elbow(&q0).coords - s;
    for psi in [-0.7, 0.3, 1.2] {
        let q = arm.inverse_with_arm_angle(&target, psi, &q0).unwrap();
        assert!((arm.arm_angle(&q) - psi).abs() < 1e-10);
        let e = arm.elbow(&q).coords - s;
        let want = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(u), psi) * e0;
        assert!(
            (e - want).norm() < 1e-10,
            "psi {psi}: elbow {e} want {want}"
        );
        let (dp, dr) = pose_err(&arm.forward(&q), &target);
        assert!(dp < 1e-12 && dr < 1e-12);
    }
}

#[test]
fn nearest_feasible_arm_angle_when_the_current_one_breaks_a_limit() {
    // Joint 3 limited to ±20°: at the paper pose the arm angle can only swing a little.
    let mut half = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
    half[2] = 20f64.to_radians();
    let arm = SrsArm::new(
        SrsGeometry::default(),
        JointLimits::symmetric(half).unwrap(),
    );
    let free = SrsArm::default();
    let target = free.forward(&paper_pose());
    let start = free
        .inverse_with_arm_angle(&target, 1.0, &paper_pose())
        .unwrap();
    assert!(
        start[2].abs() > half[2],
        "the start pose must break the joint-3 limit"
    );
    let q = arm.inverse(&target, &start).unwrap();
    assert!(arm.limits().contains(&q));
    let psi = arm.arm_angle(&q);
    let (dp, dr) = pose_err(&arm.forward(&q), &target);
    assert!(dp < 1e-9 && dr < 1e-9);
    // No arm angle between the chosen one and 1.0 is feasible on the same branch, and the
    // chosen one sits on the limit boundary.
    assert!(
        psi < 1.0 && (q[2].abs() - half[2]).abs() < 1e-9,
        "psi {psi}, q3 {}",
        q[2]
    );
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
    assert!(
        e.to_string()
            .starts_with("no arm angle keeps every joint within its limits")
    );
    let e = tight
        .inverse_with_arm_angle(&target, 0.0, &Joints::zeros())
        .unwrap_err();
    assert!(matches!(e, Error::JointLimits { .. }));
    let skewed = Isometry3::from_parts(
        Translation3::new(0.5, 0.0, 0.2),
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(0.0, 0.0, 1.5, 0.0)),
    );
    assert!(matches!(
        arm.inverse(&skewed, &paper_pose()),
        Err(Error::OutOfRange {
            parameter: "target.rotation",
            ..
        })
    ));
    let nan = Isometry3::translation(f64::NAN, 0.0, 0.5);
    assert!(matches!(
        arm.inverse(&nan, &paper_pose()),
        Err(Error::NotFinite {
            parameter: "target.translation",
            ..
        })
    ));
    let mut cur = paper_pose();
    cur[5] = f64::NAN;
    assert!(matches!(
        arm.inverse(&target, &cur),
        Err(Error::NotFinite {
            parameter: "current",
            ..
        })
    ));
    assert!(matches!(
        arm.inverse_with_arm_angle(&target, f64::INFINITY, &paper_pose()),
        Err(Error::NotFinite {
            parameter: "psi",
            ..
        })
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
    let arm = SrsArm::new(
        SrsGeometry::default(),
        JointLimits::symmetric(half).unwrap(),
    );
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
