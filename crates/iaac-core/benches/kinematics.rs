//! Criterion benchmarks of the SRS kinematics on the per-cycle path of the engine: one forward
//! kinematics and one inverse kinematics near the paper pose q = [0, 60, 0, 60, 0, 60, 0]°.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use iaac_core::kinematics::{Joints, SrsArm, paper_pose};
use nalgebra::{Isometry3, Vector3};

fn kinematics(c: &mut Criterion) {
    let arm = SrsArm::default();
    let q = paper_pose();
    c.bench_function("forward (paper pose)", |b| {
        b.iter(|| arm.forward(black_box(&q)))
    });
    c.bench_function("jacobian (paper pose)", |b| {
        b.iter(|| arm.jacobian(black_box(&q)))
    });

    // A control-cycle-sized step: the target 0.5 mm deeper along z and slightly turned,
    // solved from the previous joints.
    let target = Isometry3::new(Vector3::new(0.0, 0.0, -5e-4), Vector3::new(0.0, 1e-3, 0.0))
        * arm.forward(&q);
    c.bench_function("inverse (near the paper pose)", |b| {
        b.iter(|| arm.inverse(black_box(&target), black_box(&q)))
    });
    c.bench_function("inverse_with_arm_angle (near the paper pose)", |b| {
        b.iter(|| arm.inverse_with_arm_angle(black_box(&target), black_box(0.3), black_box(&q)))
    });

    // Riding a joint limit: joint 3 limited to ±5° and the current arm angle outside it, so
    // every call scans and bisects for the nearest feasible arm angle.
    let mut half = Joints::from_fn(|i, _| {
        iaac_core::kinematics::JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians()
    });
    half[2] = 5f64.to_radians();
    let tight = SrsArm::new(
        *arm.geometry(),
        iaac_core::kinematics::JointLimits::symmetric(half).expect("valid limits"),
    );
    let far = arm
        .inverse_with_arm_angle(&target, 0.5, &q)
        .expect("reachable");
    c.bench_function("inverse (arm-angle search, 0.5 rad away)", |b| {
        b.iter(|| tight.inverse(black_box(&target), black_box(&far)))
    });
    // The cycle after: the current joints sit on the limit boundary and the target moves on by
    // one cycle's step, so the boundary moves a little.
    let riding = tight.inverse(&target, &far).expect("feasible");
    let next = Isometry3::translation(0.0, 0.0, 5e-4) * target;
    c.bench_function("inverse (riding a joint limit)", |b| {
        b.iter(|| tight.inverse(black_box(&next), black_box(&riding)))
    });

    // A target that no arm angle reaches within the limits (every joint but the elbow limited
    // to ±30°): the worst case, scanning every branch over a full turn, tracking and then
    // wrapping, before refusing.
    let mut half = Joints::repeat(30f64.to_radians());
    half[3] = 120f64.to_radians();
    let boxed = SrsArm::new(
        *arm.geometry(),
        iaac_core::kinematics::JointLimits::symmetric(half).expect("valid limits"),
    );
    let paper = arm.forward(&q);
    assert!(
        boxed.inverse(&paper, &Joints::zeros()).is_err(),
        "the bench target must be refused"
    );
    c.bench_function("inverse (refused by the pitch bound)", |b| {
        b.iter(|| boxed.inverse(black_box(&paper), black_box(&Joints::zeros())))
    });

    // A target the pitch bound cannot rule out (joint 1 limited to ±5°, the target turned 90°
    // about the base axis): refused only after scanning every branch over a full turn.
    let mut half = Joints::from_fn(|i, _| {
        iaac_core::kinematics::JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians()
    });
    half[0] = 5f64.to_radians();
    let pinned = SrsArm::new(
        *arm.geometry(),
        iaac_core::kinematics::JointLimits::symmetric(half).expect("valid limits"),
    );
    let mut turned = q;
    turned[0] = 90f64.to_radians();
    let side = arm.forward(&turned);
    assert!(
        pinned.inverse(&side, &q).is_err(),
        "the bench target must be refused"
    );
    c.bench_function("inverse (refused after a full scan)", |b| {
        b.iter(|| pinned.inverse(black_box(&side), black_box(&q)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
