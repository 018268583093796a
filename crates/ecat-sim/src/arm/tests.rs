//! The whole bus behind the ESCs: both SII images and dictionaries as strict masters read them,
//! the drives pressing the tool into the surface and the sensor reading it, determinism under a
//! seed, arbitrary mailbox traffic, fault routing, and a cyclic path that does not allocate.

use iaac_proto::PowerState;
use iaac_proto::cia402::controlword::command;

use super::*;
use crate::app::FtFault;
use crate::coe::od::{Access, ObjectDictionary};
use crate::coe::sdo::client;
use crate::drive::COUNTS_PER_REV;
use crate::esc::sii::{COE_ENABLE_SDO, reader};
use crate::layout::MAILBOX_SIZE;
use crate::testkit::{Client, mbx, outputs, to_op};

#[test]
fn images_keep_to_the_bits_strict_decoders_accept() {
    // ethercrab aborts init on undefined bits (docs/design.md §4); SOEM would use complete access
    // if CoE details bit 0x20 were set.
    for w in [drive_sii(), ft_sii()] {
        let p = reader::parse(&w);
        let g = &p.general;
        assert_eq!(g[11] & !0x1F, 0, "General flags");
        assert_eq!(g[5] & !0x1F, 0, "CoE details, complete access clear");
        assert_ne!(g[5] & COE_ENABLE_SDO, 0);
        assert!(g[6] <= 1 && g[7] <= 1, "FoE/EoE are booleans");
        assert_eq!(p.protocols & !0x3F, 0);
        for sm in &p.sms {
            assert_eq!(sm.3 & !0x0F, 0, "SM enable");
            assert!((1..=4).contains(&sm.4), "SM type");
        }
        assert!(p.fmmu.iter().all(|&f| f <= 3 || f == 0xFF));
        let name = &p.strings[usize::from(g[2]) - 1];
        assert!(
            name.len() <= 64 && name.starts_with("IAAC-"),
            "the order index names the device"
        );
        assert_eq!(g[2], g[3]);
        // Mailboxes as the SMs say, and big enough that no upload needs segments.
        assert_eq!(p.rx_mbx, (p.sms[0].0, p.sms[0].1));
        assert_eq!(p.tx_mbx, (p.sms[1].0, p.sms[1].1));
        assert_eq!(p.tx_mbx.1, 128);
    }
}

#[test]
fn every_readable_object_uploads_in_one_reply() {
    let mut world = World::default();
    let mut c = Client { counter: 0 };
    let mut d = Drive::new(2, 0.0).unwrap();
    let mut s = ForceTorqueSensor::new(FtParams::default()).unwrap();
    let keys = |od: &ObjectDictionary| {
        od.entries()
            .iter()
            .filter(|e| e.access != Access::WriteOnly)
            .map(|e| (e.index, e.sub))
            .collect::<Vec<_>>()
    };
    let (kd, ks) = (keys(d.od()), keys(s.od()));
    assert!(kd.len() > 60 && ks.len() > 50);
    for (index, sub) in kd {
        // `read` asserts the reply is expedited or a complete normal upload.
        c.read(&mut d, &mut world, index, sub).unwrap();
    }
    for (index, sub) in ks {
        c.read(&mut s, &mut world, index, sub).unwrap();
    }
}

/// The whole bus behind the ESCs: seven drives and the sensor, joints 0..3 of a gantry test
/// arm with its tool tip at 0.3 m over a level surface at 0.299 m; joint 2 (z) is driven 3 mm
/// down in CSP.
/// Returns the sensor's input images, one per 1 ms cycle.
fn press(seed: u64) -> Vec<[u8; 28]> {
    use crate::world::tests::Gantry;
    use crate::world::{Plane, Scene};
    let q0 = [0.2, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0];
    let scene = Scene::new(
        Box::new(Gantry { tool: 0.1 }),
        Box::new(Plane::level(0.299).unwrap()),
        27_000.0,
    )
    .unwrap();
    let mut world = World::new(scene, q0);
    let mut drives: Vec<Drive> = (0..7).map(|j| Drive::new(j, q0[j]).unwrap()).collect();
    let mut ft = ForceTorqueSensor::new(FtParams {
        seed,
        ..FtParams::default()
    })
    .unwrap();
    for d in drives.iter_mut() {
        to_op(d);
    }
    to_op(&mut ft);
    let k = f64::from(COUNTS_PER_REV) / std::f64::consts::TAU;
    let start = drives[2].model().position_actual();
    let mut images = Vec::new();
    for cycle in 0..1500u64 {
        let t = cycle * 1_000_000;
        for d in drives.iter_mut() {
            let p = if d.joint() == 2 {
                // 3 mm over 300 ms, starting at 100 ms.
                start - ((cycle.saturating_sub(100).min(300) as f64) * 1e-5 * k).round() as i32
            } else {
                d.model().target()
            };
            let word = match cycle {
                0 => command::SHUTDOWN,
                1 => command::SWITCH_ON,
                _ => command::ENABLE_OPERATION,
            };
            d.write_outputs(&outputs(word, p, 8), AlState::Op, &mut world);
            d.advance(t, &mut world);
        }
        ft.advance(t, &mut world);
        let mut img = [0u8; 28];
        ft.read_inputs(&mut img, &world);
        images.push(img);
    }
    images
}

fn fz(img: &[u8; 28]) -> f64 {
    f64::from(i32::from_le_bytes(img[8..12].try_into().unwrap())) / 1000.0
}

#[test]
fn driving_the_arm_into_the_surface_changes_the_reading_with_the_right_sign() {
    let images = press(3);
    // Free space before the move: noise only.
    assert!(fz(&images[50]).abs() <= 0.2 + 1e-3);
    // 2 mm in (3 mm down from 1 mm above), pressing reads negative. The position servo (P
    // velocity loop, no integrator) yields under the load like a spring of stiffness
    // J·Kv·Kp in series with the surface, so the force is ke·ks/(ke + ks) · 2 mm.
    let p = JointParams::of_joint(2).unwrap();
    let ks = p.output_inertia() * p.velocity_gain * p.position_gain;
    let want = -27_000.0 * ks / (27_000.0 + ks) * 0.002;
    let end = fz(&images[1499]);
    assert!((end - want).abs() < 0.3, "{end} vs {want}");
    // The sample counter runs.
    let c = |i: &[u8; 28]| u16::from_le_bytes([i[26], i[27]]);
    assert_eq!(c(&images[1499]).wrapping_sub(c(&images[499])), 1000);
}

#[test]
fn the_bus_is_deterministic_under_a_seed() {
    let a = press(11);
    assert_eq!(a, press(11));
    assert_ne!(a, press(12), "the noise follows the seed");
}

proptest::proptest! {
    /// Whatever a MainDevice writes into SM0, the devices never panic and every reply fits SM1.
    #[test]
    fn arbitrary_mailbox_messages_never_panic(msgs in proptest::collection::vec(proptest::collection::vec(proptest::prelude::any::<u8>(), 0..140), 1..8)) {
        let mut world = World::default();
        let mut d = Drive::new(0, 0.0).unwrap();
        let mut s = ForceTorqueSensor::new(FtParams::default()).unwrap();
        d.request_state(AlState::Init, AlState::PreOp).unwrap();
        for m in &msgs {
            for app in [&mut d as &mut dyn Application, &mut s] {
                app.mailbox_write(m, &mut world);
                while let Some(r) = app.next_mailbox_reply() {
                    proptest::prop_assert!(r.len() <= usize::from(MAILBOX_SIZE));
                    app.mailbox_reply_taken();
                }
            }
        }
    }
}

#[test]
fn the_arm_bus_has_eight_devices_and_routes_faults() {
    let mut bus = arm_devices([0.0; 7], FtParams::default()).unwrap();
    assert_eq!(bus.len(), 8);
    assert!(bus[..7].iter().all(|d| d.sii() == drive_sii()));
    assert_eq!(bus[7].sii(), ft_sii());
    assert_eq!(bus[0].process_data_len(), (7, 15));
    assert_eq!(bus[7].process_data_len(), (0, 28));
    assert!(bus[4].inject(AppFault::DriveFault { code: 0x7500 }));
    assert!(!bus[4].inject(AppFault::Sensor(FtFault::NanLike)));
    assert!(bus[7].inject(AppFault::Sensor(FtFault::Saturated)));
    assert!(!bus[7].inject(AppFault::EncoderGlitch {
        offset: 1,
        duration_ns: 1
    }));
    let ArmDevice::Drive(d) = &bus[4] else {
        panic!()
    };
    assert_eq!(d.model().error_code(), 0x7500);
    let ArmDevice::Sensor(s) = &bus[7] else {
        panic!()
    };
    assert_eq!(s.model().fault(), FtFault::Saturated);
    // The same hook through the trait object the ESC holds.
    let app: &mut dyn Application = &mut bus[2];
    assert!(app.inject_fault(AppFault::EncoderGlitch {
        offset: 77,
        duration_ns: 1_000_000
    }));
    let ArmDevice::Drive(d) = &bus[2] else {
        panic!()
    };
    assert_eq!(d.model().position_actual(), 77);
    // Power loss: the drive reboots clean (no fault, switch on disabled), joint unmoved.
    bus[4].power_on();
    let ArmDevice::Drive(d) = &bus[4] else {
        panic!()
    };
    assert_eq!((d.model().error_code(), d.al_state()), (0, AlState::Init));
    assert_eq!(d.model().state(), PowerState::SwitchOnDisabled);
    bus[7].power_on();
    let ArmDevice::Sensor(s) = &bus[7] else {
        panic!()
    };
    assert_eq!(s.model().fault(), FtFault::None);
    fn is_send<T: Send>() {}
    is_send::<ArmDevice>();
    is_send::<World>();
}

#[test]
fn the_paper_arm_driven_into_the_surface_by_its_elbow_reads_the_contact() {
    use crate::world::{ArmModel, Jacobian, Plane, Scene, paper_arm};
    let arm = paper_arm(0.05).unwrap();
    let mut q0 = [0.0; 7];
    for (i, d) in iaac_core::kinematics::PAPER_POSE_DEG.iter().enumerate() {
        q0[i] = d.to_radians();
    }
    let tip = arm.tcp(&q0).translation.vector;
    let mut jac = Jacobian::zeros();
    ArmModel::jacobian_mut(&arm, &q0, &mut jac);
    // The elbow move that lowers the tip by 3 mm (to first order).
    let dq = -0.003 / jac[(2, 3)];
    let scene = Scene::new(
        Box::new(arm),
        Box::new(Plane::level(tip.z - 0.001).unwrap()),
        27_000.0,
    )
    .unwrap();
    let mut world = World::new(scene, q0);
    let mut bus = arm_devices(
        q0,
        FtParams {
            seed: 5,
            ..FtParams::default()
        },
    )
    .unwrap();
    for d in bus.iter_mut() {
        to_op(d);
    }
    let k = f64::from(COUNTS_PER_REV) / std::f64::consts::TAU;
    let mut fz_counts = 0;
    for cycle in 0..1500u64 {
        let t = cycle * 1_000_000;
        for dev in bus.iter_mut() {
            if let ArmDevice::Drive(d) = dev {
                let j = d.joint();
                let ramp = (cycle.saturating_sub(100).min(400) as f64) / 400.0;
                let q = q0[j] + if j == 3 { dq * ramp } else { 0.0 };
                let word = match cycle {
                    0 => command::SHUTDOWN,
                    1 => command::SWITCH_ON,
                    _ => command::ENABLE_OPERATION,
                };
                d.write_outputs(
                    &outputs(word, (q * k).round() as i32, 8),
                    AlState::Op,
                    &mut world,
                );
            }
            dev.advance(t, &mut world);
        }
        let mut img = [0u8; 28];
        bus[7].read_inputs(&mut img, &world);
        fz_counts = i32::from_le_bytes(img[8..12].try_into().unwrap());
        if cycle == 90 {
            assert!(fz_counts.abs() <= 200, "free space: {fz_counts}");
        }
    }
    let fz = f64::from(fz_counts) / 1000.0;
    let felt = 27_000.0 * world.penetration();
    // Pressing reads negative; the reading is the contact the world computes (± noise); the
    // joints are stiff enough that most of the 2 mm commanded goes into the surface.
    assert!(fz < -40.0, "{fz}");
    assert!((fz + felt).abs() < 0.3, "{fz} vs {felt}");
    assert!(felt < 54.5);
    for dev in &bus[..7] {
        let ArmDevice::Drive(d) = dev else {
            unreachable!()
        };
        assert_eq!(
            d.model().state(),
            PowerState::OperationEnabled,
            "no following error"
        );
    }
}

mod alloc_count {
    //! A counting global allocator for this test binary: counts the allocations of the
    //! thread that switched counting on, so parallel tests do not disturb it.
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    pub struct Counting;

    thread_local! {
        static ON: Cell<bool> = const { Cell::new(false) };
        static COUNT: Cell<u64> = const { Cell::new(0) };
    }

    // SAFETY: defers to the system allocator; the counters are thread-local Cells with const
    // initialisers, which never allocate.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            if ON.with(Cell::get) {
                COUNT.with(|c| c.set(c.get() + 1));
            }
            // SAFETY: same contract as ours.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: same contract as ours.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    /// Allocations made by `f` on this thread.
    pub fn count(f: impl FnOnce()) -> u64 {
        COUNT.with(|c| c.set(0));
        ON.with(|o| o.set(true));
        f();
        ON.with(|o| o.set(false));
        COUNT.with(Cell::get)
    }
}

#[test]
fn the_cyclic_path_and_the_sdo_server_do_not_allocate() {
    use crate::world::{Plane, Scene, paper_arm};
    let q0 = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
    let scene = Scene::new(
        Box::new(paper_arm(0.05).unwrap()),
        Box::new(Plane::level(0.0).unwrap()),
        27_000.0,
    )
    .unwrap();
    let mut world = World::new(scene, q0);
    let mut bus = arm_devices(q0, FtParams::default()).unwrap();
    for d in bus.iter_mut() {
        to_op(d);
    }
    let mut out = outputs(command::SHUTDOWN, 0, 8);
    let mut inp = [0u8; 28];
    let req = mbx(1, &client::upload(0x6064, 0));
    let req2 = mbx(
        2,
        &client::download_expedited(0x6065, 0, &5000u32.to_le_bytes()),
    );
    let n = alloc_count::count(|| {
        for cycle in 0..200u64 {
            for (i, dev) in bus.iter_mut().enumerate() {
                if i < 7 {
                    out[..2].copy_from_slice(&command::ENABLE_OPERATION.to_le_bytes());
                    dev.write_outputs(&out, AlState::Op, &mut world);
                }
                dev.advance(cycle * 1_000_000, &mut world);
                let len = dev.process_data_len().1;
                dev.read_inputs(&mut inp[..len], &world);
            }
            let m = if cycle % 2 == 0 { &req } else { &req2 };
            bus[3].mailbox_write(m, &mut world);
            bus[3].mailbox_reply_taken();
        }
    });
    assert_eq!(n, 0, "allocations in 200 cycles of the whole bus");
    // The counter does count.
    assert_eq!(
        alloc_count::count(|| drop(std::hint::black_box(vec![1u8; 10]))),
        1
    );
}
