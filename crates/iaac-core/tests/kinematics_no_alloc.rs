//! The kinematics run inside the engine's control cycle, where nothing may allocate: this test
//! counts heap allocations made by the calling thread around forward kinematics, the Jacobian
//! and every inverse-kinematics path (plain solve, limit search, refusals). It lives in its own
//! test binary because it installs a counting global allocator.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use iaac_core::kinematics::{JointLimits, Joints, SrsArm, SrsGeometry, paper_pose};
use nalgebra::{Isometry3, Vector3};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialized thread-local Cell, which itself never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn kinematics_never_allocate() {
    let arm = SrsArm::default();
    let q = paper_pose();
    let target = Isometry3::new(Vector3::new(0.0, 0.0, -5e-4), Vector3::new(0.0, 1e-3, 0.0))
        * arm.forward(&q);
    let mut half = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
    half[2] = 5f64.to_radians();
    let tight = SrsArm::new(
        SrsGeometry::default(),
        JointLimits::symmetric(half).unwrap(),
    );
    let far = arm.inverse_with_arm_angle(&target, 0.5, &q).unwrap();
    let mut pinned_half = Joints::from_fn(|i, _| JointLimits::PAPER_HALF_RANGE_DEG[i].to_radians());
    pinned_half[0] = 5f64.to_radians();
    let pinned = SrsArm::new(
        SrsGeometry::default(),
        JointLimits::symmetric(pinned_half).unwrap(),
    );
    let mut turned = q;
    turned[0] = 90f64.to_radians();
    let side = arm.forward(&turned);
    let far_away = Isometry3::translation(2.0, 0.0, 0.0);

    let mut results = [false; 6];
    let n = allocations_in(|| {
        let mut jac = nalgebra::SMatrix::<f64, 6, 7>::zeros();
        std::hint::black_box(arm.forward(&q));
        arm.jacobian_mut(&q, &mut jac);
        std::hint::black_box(arm.arm_angle(&q));
        results[0] = arm.inverse(&target, &q).is_ok();
        results[1] = arm.inverse_with_arm_angle(&target, 0.3, &q).is_ok();
        results[2] = tight.inverse(&target, &far).is_ok(); // arm-angle search
        results[3] = pinned.inverse(&side, &q).is_err(); // full scan, then refusal
        results[4] = arm.inverse(&far_away, &q).is_err(); // out of reach
        results[5] = arm.inverse(&target, &Joints::repeat(f64::NAN)).is_err();
    });
    assert_eq!(results, [true; 6]);
    assert_eq!(n, 0, "{n} heap allocations");
    // The counter does see allocations.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![0u8; 16]))) >= 1);
}
