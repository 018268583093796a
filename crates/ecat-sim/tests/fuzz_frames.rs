//! Robustness of the frame path: random and mutated frames never panic the emulator, the reply
//! is always the frame itself (same length, processed in place), and frames with consistent
//! lengths are always answered.
//!
//! The fast variant runs in the normal suite; the long one (≥ 1,000,000 frames) is ignored by
//! default:
//!
//! ```text
//! cargo test -p ecat-sim --release --test fuzz_frames -- --ignored --nocapture
//! ```
//! (`FUZZ_FRAMES=N` changes the count, `FUZZ_SEED=S` the seed.)

use ecat_sim::frame::{Command, FrameBuilder, MAX_DATAGRAM_DATA};
use ecat_sim::{
    Bus, EscConfig, IoDevice, IoSpec, Outcome, SubDevice, VirtualClock, World, build_sii,
};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn line(clock: &VirtualClock) -> Bus {
    let specs = [
        (
            IoSpec {
                mailbox: 128,
                ..IoSpec::new("MBX", 2, 2)
            },
            true,
        ),
        (IoSpec::new("IO", 4, 4), false),
        (IoSpec::new("IN", 0, 3), true),
    ];
    let devs = specs
        .iter()
        .map(|(s, dc)| {
            SubDevice::new(
                EscConfig {
                    dc: *dc,
                    ..EscConfig::new(build_sii(s))
                },
                Box::new(IoDevice::new(s)),
            )
        })
        .collect();
    Bus::new(devs, World::default(), Box::new(clock.clone()))
}

/// Addresses worth hitting: registers with side effects, SM areas, anywhere.
fn ado(rng: &mut Xoshiro256PlusPlus) -> u16 {
    const HOT: [u16; 14] = [
        0x0010, 0x0120, 0x0130, 0x0502, 0x0508, 0x0600, 0x0800, 0x0808, 0x0810, 0x0900, 0x0910,
        0x0920, 0x1000, 0x1080,
    ];
    match rng.next_u32() % 4 {
        0 => HOT[(rng.next_u32() as usize) % HOT.len()].wrapping_add((rng.next_u32() % 24) as u16),
        1 => 0x1000 + (rng.next_u32() % 0x400) as u16,
        2 => 0xFF00 | (rng.next_u32() as u16 & 0xFF),
        _ => rng.next_u32() as u16,
    }
}

fn data(rng: &mut Xoshiro256PlusPlus, len: usize) -> Vec<u8> {
    let mut d = vec![0u8; len];
    match rng.next_u32() % 3 {
        // Plausible register values: small numbers, AL states, SM configs.
        0 => {
            for b in d.iter_mut() {
                *b = [
                    0u8, 1, 2, 4, 8, 0x10, 0x14, 0x18, 0x22, 0x26, 0x64, 0x20, 0x80,
                ][(rng.next_u32() % 13) as usize];
            }
        }
        1 => rng.fill_bytes(&mut d),
        _ => {}
    }
    d
}

fn random_frame(rng: &mut Xoshiro256PlusPlus) -> (Vec<u8>, bool) {
    let ethernet = !rng.next_u32().is_multiple_of(8);
    let mut fb = if ethernet {
        FrameBuilder::ethernet()
    } else {
        FrameBuilder::udp()
    };
    let n = 1 + rng.next_u32() % 5;
    let mut total = 0;
    for k in 0..n {
        let cmd = (rng.next_u32() % 17) as u8;
        let len = match rng.next_u32() % 4 {
            0 => (rng.next_u32() % 4) as usize,
            1 => (rng.next_u32() % 64) as usize,
            2 => (rng.next_u32() % 300) as usize,
            _ => (rng.next_u32() as usize) % (MAX_DATAGRAM_DATA + 1),
        };
        let len = len.min(1400usize.saturating_sub(total));
        total += len + 12;
        let address = if Command::from_u8(cmd).is_some_and(Command::is_logical) {
            (rng.next_u32() % 0x40) | 0x0001_0000
        } else {
            let adp = match rng.next_u32() % 3 {
                0 => (rng.next_u32() % 4) as u16,
                1 => 0u16.wrapping_sub((rng.next_u32() % 4) as u16),
                _ => 0x1000 + (rng.next_u32() % 4) as u16,
            };
            u32::from(adp) | (u32::from(ado(rng)) << 16)
        };
        let d = data(rng, len);
        fb = fb.raw(cmd, k as u8, address, &d);
    }
    (fb.build(), ethernet)
}

fn mutate(rng: &mut Xoshiro256PlusPlus, f: &mut Vec<u8>) {
    match rng.next_u32() % 6 {
        0 => {}
        1 => {
            for _ in 0..1 + rng.next_u32() % 4 {
                let i = (rng.next_u32() as usize) % f.len();
                f[i] ^= 1 << (rng.next_u32() % 8);
            }
        }
        2 => {
            let n = (rng.next_u32() as usize) % (f.len() + 1);
            f.truncate(n);
        }
        3 => {
            // Tamper with a length field (EtherCAT header or the first datagram).
            let i = [14usize, 15, 22, 23, 0, 1, 8, 9][(rng.next_u32() % 8) as usize];
            if i < f.len() {
                f[i] = rng.next_u32() as u8;
            }
        }
        4 => {
            let extra = (rng.next_u32() % 2000) as usize;
            f.extend((0..extra).map(|_| rng.next_u32() as u8));
        }
        _ => {
            let mut r = vec![0u8; (rng.next_u32() % 1600) as usize];
            rng.fill_bytes(&mut r);
            *f = r;
        }
    }
}

fn fuzz(frames: u64, seed: u64) -> (u64, u64) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let clock = VirtualClock::new();
    let mut bus = line(&clock);
    let (mut replies, mut dropped) = (0, 0);
    for i in 0..frames {
        if i % 50_000 == 0 {
            // A fresh line now and then, so early states (INIT, unconfigured) stay covered.
            bus = line(&clock);
        }
        clock.advance(u64::from(rng.next_u32() % 2_000_000));
        let (mut f, ethernet) = random_frame(&mut rng);
        let intact = rng.next_u32() % 2 == 0;
        if !intact {
            mutate(&mut rng, &mut f);
        }
        let before = f.len();
        let out = if ethernet {
            bus.process(&mut f)
        } else {
            bus.process_ecat(&mut f)
        };
        assert_eq!(f.len(), before);
        if intact {
            assert_eq!(
                out,
                Outcome::Reply,
                "frame {i}: consistent frames are answered"
            );
        }
        match out {
            Outcome::Reply => replies += 1,
            _ => dropped += 1,
        }
        if i % 1000 == 0 {
            bus.tick();
        }
    }
    (replies, dropped)
}

#[test]
fn fuzz_fast() {
    let (r, d) = fuzz(20_000, 1);
    assert!(
        r > 5_000 && d > 1_000,
        "both paths exercised: {r} replies, {d} dropped"
    );
}

#[test]
#[ignore = "long run: ≥ 1,000,000 frames, use --release"]
fn fuzz_million() {
    let frames = std::env::var("FUZZ_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let seed = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x1AAC);
    let t = std::time::Instant::now();
    let (r, d) = fuzz(frames, seed);
    println!(
        "fuzz: {frames} frames (seed {seed}): {r} answered, {d} dropped, {:.1} s",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(r + d, frames);
}
