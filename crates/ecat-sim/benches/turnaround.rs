//! Frame turnaround through the in-process link: µs per LRW frame through 8 SubDevices in OP
//! (sized like the arm: seven drives with 8 output / 12 input bytes, one sensor with 4 / 28),
//! plus a BRD of AL status for the per-device overhead without FMMUs.
//!
//! `cargo bench -p ecat-sim --bench turnaround -- --warm-up-time 1 --measurement-time 2`

use criterion::{Criterion, criterion_group, criterion_main};
use ecat_sim::frame::{Command, FrameBuilder};
use ecat_sim::{
    Bus, EscConfig, IoDevice, IoSpec, Outcome, SubDevice, VirtualClock, World, build_sii,
};
use std::hint::black_box;

fn send(bus: &mut Bus, cmd: Command, adp: u16, ado: u16, data: &[u8]) {
    let mut f = FrameBuilder::ethernet()
        .physical(cmd, 0, adp, ado, data)
        .build();
    assert_eq!(bus.process(&mut f), Outcome::Reply);
}

/// Eight devices in OP, outputs of all devices first in the logical image, then inputs.
fn line() -> (Bus, usize) {
    let mut specs: Vec<IoSpec> = (0..7)
        .map(|i| IoSpec {
            serial: i,
            ..IoSpec::new("drive", 8, 12)
        })
        .collect();
    specs.push(IoSpec {
        product_code: 0x2000,
        ..IoSpec::new("ft", 4, 28)
    });
    let devs = specs
        .iter()
        .map(|s| SubDevice::new(EscConfig::new(build_sii(s)), Box::new(IoDevice::new(s))))
        .collect();
    let mut bus = Bus::new(devs, World::default(), Box::new(VirtualClock::new()));
    let outs: usize = specs.iter().map(|s| s.outputs).sum();
    let ins: usize = specs.iter().map(|s| s.inputs).sum();
    let (mut o, mut i) = (0u32, outs as u32);
    for (k, s) in specs.iter().enumerate() {
        let st = 0x1001 + k as u16;
        send(
            &mut bus,
            Command::Apwr,
            (k as u16).wrapping_neg(),
            0x0010,
            &st.to_le_bytes(),
        );
        send(&mut bus, Command::Fpwr, st, 0x0120, &[2, 0]);
        let mut sm = [0u8; 16];
        sm[0..2].copy_from_slice(&0x1000u16.to_le_bytes());
        sm[2..4].copy_from_slice(&(s.outputs as u16).to_le_bytes());
        sm[4] = 0x64;
        sm[6] = 1;
        sm[8..10].copy_from_slice(&0x1100u16.to_le_bytes());
        sm[10..12].copy_from_slice(&(s.inputs as u16).to_le_bytes());
        sm[12] = 0x20;
        sm[14] = 1;
        send(&mut bus, Command::Fpwr, st, 0x0800, &sm);
        let fmmu = |log: u32, len: usize, phys: u16, kind: u8| {
            let mut r = [0u8; 16];
            r[0..4].copy_from_slice(&log.to_le_bytes());
            r[4..6].copy_from_slice(&(len as u16).to_le_bytes());
            r[7] = 7;
            r[8..10].copy_from_slice(&phys.to_le_bytes());
            r[11] = kind;
            r[12] = 1;
            r
        };
        send(
            &mut bus,
            Command::Fpwr,
            st,
            0x0600,
            &fmmu(o, s.outputs, 0x1000, 2),
        );
        send(
            &mut bus,
            Command::Fpwr,
            st,
            0x0610,
            &fmmu(i, s.inputs, 0x1100, 1),
        );
        o += s.outputs as u32;
        i += s.inputs as u32;
        send(&mut bus, Command::Fpwr, st, 0x0120, &[4, 0]);
        send(&mut bus, Command::Fpwr, st, 0x0120, &[8, 0]);
        assert_eq!(bus.devices()[k].al_state(), ecat_sim::AlState::Op);
    }
    (bus, outs + ins)
}

fn bench(c: &mut Criterion) {
    let (mut bus, image) = line();
    let template = FrameBuilder::ethernet()
        .logical(Command::Lrw, 1, 0, &vec![0x55; image])
        .build();
    let mut f = template.clone();
    assert_eq!(bus.process(&mut f), Outcome::Reply);
    let wkc = u16::from_le_bytes([f[f.len() - 2], f[f.len() - 1]]);
    assert_eq!(wkc, 8 * 3);
    c.bench_function("lrw_8_subdevices", |b| {
        b.iter(|| {
            f.copy_from_slice(&template);
            black_box(bus.process(black_box(&mut f)))
        })
    });
    let brd = FrameBuilder::ethernet()
        .physical(Command::Brd, 1, 0, 0x0130, &[0; 2])
        .build();
    let mut g = brd.clone();
    c.bench_function("brd_al_status_8_subdevices", |b| {
        b.iter(|| {
            g.copy_from_slice(&brd);
            black_box(bus.process(black_box(&mut g)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
