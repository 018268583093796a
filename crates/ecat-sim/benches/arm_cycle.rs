//! The application side of one 1 ms cycle of the arm's bus: the seven drives take their RxPDO,
//! integrate 1 ms of joint dynamics (10 steps of 100 µs), the world recomputes the contact
//! (forward kinematics, Jacobian), the sensor samples, and all eight fill their TxPDO — what the
//! ESC side adds on top of its frame handling for an LRW cycle.
//!
//! `cargo bench -p ecat-sim --bench arm_cycle -- --warm-up-time 1 --measurement-time 2`

use criterion::{Criterion, criterion_group, criterion_main};
use ecat_sim::{
    AlState, Application, ArmModel, FtParams, Plane, Scene, World, arm_devices, paper_arm,
};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut q0 = [0.0; 7];
    for (q, d) in q0.iter_mut().zip(iaac_core::kinematics::PAPER_POSE_DEG) {
        *q = d.to_radians();
    }
    let arm = paper_arm(0.05).unwrap();
    let tip = arm.tcp(&q0).translation.vector;
    // In contact, so the contact path is the one measured.
    let scene = Scene::new(
        Box::new(arm),
        Box::new(Plane::level(tip.z + 0.001).unwrap()),
        27_000.0,
    )
    .unwrap();
    let mut world = World::new(scene, q0);
    let mut bus = arm_devices(q0, FtParams::default()).unwrap();
    for d in bus.iter_mut() {
        d.request_state(AlState::Init, AlState::PreOp).unwrap();
        d.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
        d.request_state(AlState::SafeOp, AlState::Op).unwrap();
    }
    let targets: Vec<i32> = q0
        .iter()
        .map(|q| (q * f64::from(1u32 << 19) / std::f64::consts::TAU).round() as i32)
        .collect();
    let mut t = 0u64;
    let mut out = [0u8; 7];
    let mut inp = [0u8; 28];
    // Enable the drives first.
    for word in [0x06u16, 0x07, 0x0F] {
        for (k, d) in bus.iter_mut().enumerate().take(7) {
            out[..2].copy_from_slice(&word.to_le_bytes());
            out[2..6].copy_from_slice(&targets[k].to_le_bytes());
            out[6] = 8;
            d.write_outputs(&out, AlState::Op, &mut world);
        }
    }
    c.bench_function("arm application cycle (8 devices, 1 ms of dynamics)", |b| {
        b.iter(|| {
            t += 1_000_000;
            for (k, d) in bus.iter_mut().enumerate() {
                if k < 7 {
                    out[2..6].copy_from_slice(&targets[k].to_le_bytes());
                    d.write_outputs(&out, AlState::Op, &mut world);
                }
                d.advance(t, &mut world);
                let n = d.process_data_len().1;
                d.read_inputs(&mut inp[..n], &world);
            }
            black_box(&inp);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
