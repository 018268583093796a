//! The F/T sensor behind its ESC: its SII, reading by PDO, tare, scale and calibration by SDO,
//! and the fault hook.

use iaac_proto::identity::{FT_PRODUCT, VENDOR_ID};

use super::*;
use crate::app::{AlState, Application};
use crate::coe::abort;
use crate::esc::sii::reader;
use crate::testkit::{Client, to_op};
use crate::world::World;

#[test]
fn ft_sii_has_no_outputs_sm_and_parses_back() {
    let p = reader::parse(&ft_sii());
    assert!(p.checksum_ok);
    assert_eq!((p.vendor, p.product), (VENDOR_ID, FT_PRODUCT));
    assert_eq!(p.strings[0], FT_NAME);
    assert_eq!(p.sms.iter().map(|s| s.4).collect::<Vec<_>>(), vec![1, 2, 4]);
    assert!(p.rx.is_empty());
    assert_eq!(p.tx[0].1, 2, "TxPDO on SM2");
    assert_eq!(p.fmmu[..2], [2, 3]);
    let s = ForceTorqueSensor::new(FtParams::default()).unwrap();
    assert_eq!(s.process_data_len(), (0, 28));
    let mut entries = vec!["channel"; 6];
    entries.extend(["status", "sample counter"]);
    assert_eq!(
        p.pdo_names,
        vec![(
            "TxPDO 1 mapping".to_owned(),
            entries.iter().map(|e| e.to_string()).collect()
        )]
    );
}

#[test]
fn ft_sensor_reads_by_pdo_and_tares_and_scales_by_sdo() {
    let mut world = World::default();
    let params = FtParams {
        bias: Vector6Ext::z(2.5),
        force_noise: 0.0,
        torque_noise: 0.0,
        ..FtParams::default()
    };
    let mut s = ForceTorqueSensor::new(params).unwrap();
    to_op(&mut s);
    s.request_state(AlState::Op, AlState::PreOp).unwrap();
    let mut c = Client { counter: 0 };
    s.advance(0, &mut world);
    let read = |s: &mut ForceTorqueSensor, world: &World| {
        let mut i = [0u8; 28];
        s.read_inputs(&mut i, world);
        let ch: Vec<i32> = (0..6)
            .map(|k| i32::from_le_bytes(i[4 * k..4 * k + 4].try_into().unwrap()))
            .collect();
        (
            ch,
            u16::from_le_bytes([i[24], i[25]]),
            u16::from_le_bytes([i[26], i[27]]),
        )
    };
    let (ch, status, counter) = read(&mut s, &world);
    assert_eq!(ch[2], 2500, "bias shows");
    assert_eq!((status, counter), (0, 1));
    c.write(&mut s, &mut world, 0x2010, 0, &[1]).unwrap();
    s.advance(1_000_000, &mut world);
    let (ch, status, counter) = read(&mut s, &world);
    assert_eq!(ch[2], 0);
    assert_eq!(status, 0, "a tared sensor is healthy");
    assert_eq!(
        c.read(&mut s, &mut world, 0x2012, 0).unwrap(),
        [1],
        "tare active"
    );
    assert_eq!(counter, 2);
    assert_eq!(
        c.read(&mut s, &mut world, 0x2010, 0),
        Err(abort::WRITE_ONLY)
    );
    assert_eq!(
        c.read(&mut s, &mut world, 0x2011, 3).unwrap(),
        2.5f32.to_bits().to_le_bytes()
    );
    c.write(&mut s, &mut world, 0x2010, 0, &[0]).unwrap();
    c.write(&mut s, &mut world, 0x2001, 0, &10_000u32.to_le_bytes())
        .unwrap();
    s.advance(2_000_000, &mut world);
    assert_eq!(read(&mut s, &world).0[2], 25_000);
    // The calibration matrix: invert z.
    c.write(
        &mut s,
        &mut world,
        0x2000,
        15,
        &(-1.0f32).to_bits().to_le_bytes(),
    )
    .unwrap();
    s.advance(3_000_000, &mut world);
    assert_eq!(read(&mut s, &world).0[2], -25_000);
    // 0x1C00 lists three SMs, the third inputs; 0x1C12 assigns the TxPDO.
    assert_eq!(c.read(&mut s, &mut world, 0x1C00, 0).unwrap(), [3]);
    assert_eq!(c.read(&mut s, &mut world, 0x1C00, 3).unwrap(), [4]);
    assert_eq!(
        c.read(&mut s, &mut world, 0x1C12, 1).unwrap(),
        0x1A00u16.to_le_bytes()
    );
    assert_eq!(
        c.read(&mut s, &mut world, 0x1008, 0).unwrap(),
        FT_NAME.as_bytes()
    );
    // Fault hooks.
    s.inject(FtFault::NanLike);
    s.advance(4_000_000, &mut world);
    let (ch, status, _) = read(&mut s, &world);
    assert_eq!(ch, vec![i32::MIN; 6]);
    assert_ne!(status & crate::ft::status::INVALID, 0);
}

/// A small helper for wrenches in tests.
struct Vector6Ext;
impl Vector6Ext {
    fn z(fz: f64) -> iaac_core::Vector6 {
        iaac_core::Vector6::new(0.0, 0.0, fz, 0.0, 0.0, 0.0)
    }
}
