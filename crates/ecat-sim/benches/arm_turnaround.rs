//! Frame turnaround with the arm's own eight SubDevices (seven CiA 402 drives, the F/T sensor,
//! the world behind them), built from the default configuration and brought to OP by register
//! writes: µs per LRW of the whole 182-byte logical image (outputs 7 × 7 bytes first, then
//! inputs 7 × 15 + 28), through the in-process link (`Bus::process`).
//!
//! The drives are enabled in CSP and hold their positions. Two figures: `lrw_arm_frame` on a
//! frozen bus clock (ESC path + PDO packing only) and `lrw_arm_1ms_cycle` with the virtual clock
//! advanced 1 ms per frame (plus 1 ms of drive dynamics, the world's kinematics and contact, one
//! sensor sample: what a 1 kHz master costs the emulator).
//!
//! `cargo bench -p ecat-sim --bench arm_turnaround -- --warm-up-time 1 --measurement-time 2`

use criterion::{Criterion, criterion_group, criterion_main};
use ecat_sim::config::Config;
use ecat_sim::frame::{Command, FrameBuilder};
use ecat_sim::{AlState, Bus, Outcome};
use std::hint::black_box;

const OUT: [usize; 8] = [7, 7, 7, 7, 7, 7, 7, 0];
const IN: [usize; 8] = [15, 15, 15, 15, 15, 15, 15, 28];

fn send(bus: &mut Bus, cmd: Command, adp: u16, ado: u16, data: &[u8]) {
    let mut f = FrameBuilder::ethernet()
        .physical(cmd, 0, adp, ado, data)
        .build();
    assert_eq!(bus.process(&mut f), Outcome::Reply);
}

fn sm(start: u16, len: usize, control: u8) -> [u8; 8] {
    let mut r = [0u8; 8];
    r[0..2].copy_from_slice(&start.to_le_bytes());
    r[2..4].copy_from_slice(&(len as u16).to_le_bytes());
    r[4] = control;
    r[6] = 1;
    r
}

fn fmmu(log: u32, len: usize, phys: u16, kind: u8) -> [u8; 16] {
    let mut r = [0u8; 16];
    r[0..4].copy_from_slice(&log.to_le_bytes());
    r[4..6].copy_from_slice(&(len as u16).to_le_bytes());
    r[7] = 7;
    r[8..10].copy_from_slice(&phys.to_le_bytes());
    r[11] = kind;
    r[12] = 1;
    r
}

/// An LRW with every drive's RxPDO = (controlword, target, mode 8 = CSP).
fn lrw(image: usize, controlword: u16, targets: &[i32; 7]) -> Vec<u8> {
    let mut data = vec![0u8; image];
    for (d, t) in targets.iter().enumerate() {
        data[d * 7..d * 7 + 2].copy_from_slice(&controlword.to_le_bytes());
        data[d * 7 + 2..d * 7 + 6].copy_from_slice(&t.to_le_bytes());
        data[d * 7 + 6] = 8;
    }
    FrameBuilder::ethernet()
        .logical(Command::Lrw, 1, 0, &data)
        .build()
}

/// The default line (the arm) on a virtual clock, in OP, every drive enabled in CSP holding its
/// position; returns the bus, its clock, the image size and the held targets.
fn line() -> (Bus, ecat_sim::VirtualClock, usize, [i32; 7]) {
    let config = Config::from_toml("clock = \"virtual\"").unwrap();
    let (mut bus, clock) = config.build_bus().unwrap();
    let clock = clock.unwrap();
    let outs: usize = OUT.iter().sum();
    let image = outs + IN.iter().sum::<usize>();
    let (mut o, mut i) = (0u32, outs as u32);
    for k in 0..8 {
        let st = 0x1001 + k as u16;
        send(
            &mut bus,
            Command::Apwr,
            (k as u16).wrapping_neg(),
            0x0010,
            &st.to_le_bytes(),
        );
        send(&mut bus, Command::Fpwr, st, 0x0800, &sm(0x1000, 128, 0x26));
        send(&mut bus, Command::Fpwr, st, 0x0808, &sm(0x1080, 128, 0x22));
        send(&mut bus, Command::Fpwr, st, 0x0120, &[2, 0]);
        assert_eq!(bus.devices()[k].al_state(), AlState::PreOp, "device {k}");
        if OUT[k] > 0 {
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0810,
                &sm(0x1100, OUT[k], 0x64),
            );
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0818,
                &sm(0x1180, IN[k], 0x20),
            );
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0600,
                &fmmu(o, OUT[k], 0x1100, 2),
            );
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0610,
                &fmmu(i, IN[k], 0x1180, 1),
            );
        } else {
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0810,
                &sm(0x1100, IN[k], 0x20),
            );
            send(
                &mut bus,
                Command::Fpwr,
                st,
                0x0600,
                &fmmu(i, IN[k], 0x1100, 1),
            );
        }
        o += OUT[k] as u32;
        i += IN[k] as u32;
        send(&mut bus, Command::Fpwr, st, 0x0120, &[4, 0]);
        assert_eq!(bus.devices()[k].al_state(), AlState::SafeOp, "device {k}");
    }
    // Valid outputs before OP, as a drive wants them; the reply holds the positions.
    let mut f = lrw(image, 0, &[0; 7]);
    assert_eq!(bus.process(&mut f), Outcome::Reply);
    // Ethernet header (14), EtherCAT header (2), datagram header (10).
    let off = 14 + ecat_sim::frame::ECAT_HEADER_LEN + 10;
    let mut hold = [0i32; 7];
    for (d, h) in hold.iter_mut().enumerate() {
        let at = off + outs + d * 15 + 2;
        *h = i32::from_le_bytes(f[at..at + 4].try_into().unwrap());
    }
    for k in 0..8 {
        send(&mut bus, Command::Fpwr, 0x1001 + k as u16, 0x0120, &[8, 0]);
        assert_eq!(bus.devices()[k].al_state(), AlState::Op, "device {k}");
    }
    // shutdown → switch on → enable operation, 1 ms apart.
    for word in [0x06, 0x07, 0x0F] {
        clock.advance(1_000_000);
        let mut f = lrw(image, word, &hold);
        assert_eq!(bus.process(&mut f), Outcome::Reply);
    }
    let mut f = lrw(image, 0x0F, &hold);
    assert_eq!(bus.process(&mut f), Outcome::Reply);
    for d in 0..7 {
        let at = off + outs + d * 15;
        let sw = u16::from_le_bytes([f[at], f[at + 1]]);
        assert_eq!(sw & 0x6F, 0x27, "drive {d} operation enabled");
    }
    (bus, clock, image, hold)
}

fn bench(c: &mut Criterion) {
    let (mut bus, clock, image, hold) = line();
    assert_eq!(image, 182);
    let template = lrw(image, 0x0F, &hold);
    let mut f = template.clone();
    assert_eq!(bus.process(&mut f), Outcome::Reply);
    let wkc = u16::from_le_bytes([f[f.len() - 2], f[f.len() - 1]]);
    assert_eq!(
        wkc,
        7 * 3 + 1,
        "2 per device with outputs + 1 per device with inputs"
    );
    c.bench_function("lrw_arm_frame", |b| {
        b.iter(|| {
            f.copy_from_slice(&template);
            black_box(bus.process(black_box(&mut f)))
        })
    });
    c.bench_function("lrw_arm_1ms_cycle", |b| {
        b.iter(|| {
            clock.advance(1_000_000);
            f.copy_from_slice(&template);
            black_box(bus.process(black_box(&mut f)))
        })
    });
    let wkc = u16::from_le_bytes([f[f.len() - 2], f[f.len() - 1]]);
    assert_eq!(wkc, 22, "still in OP after the runs (no watchdog expired)");
}

criterion_group!(benches, bench);
criterion_main!(benches);
