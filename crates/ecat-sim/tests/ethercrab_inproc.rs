//! ethercrab 0.7.1 as the MainDevice against the emulated line, over the in-process link:
//! discovery (names and identities from the SII), DC static sync, PRE-OP → SAFE-OP → OP, and
//! cyclic process data with the expected working counter and the devices' echo of the outputs,
//! then the SM watchdog, all on the virtual lock-step clock (50 µs of bus time per frame).

mod common;

use std::future::Future;

use common::{MAX_SUBDEVICES, PDU_STORAGE, now_ns, run_observed};
use ecat_sim::{Bus, EscConfig, IoDevice, IoSpec, SubDevice, VirtualClock, World, build_sii};
use ethercrab::{MainDevice, MainDeviceConfig, PduRx, PduTx, Timeouts};

/// The IO devices' process image is small.
const PDI_LEN: usize = 64;

/// Bus time that passes per frame served: the bus runs on the virtual lock-step clock.
const FRAME_NS: u64 = 50_000;

/// Poll `fut` to completion through `bus` ([`common::run_observed`]), each frame counted in
/// `frames` and moving the virtual clock on by [`FRAME_NS`] before the bus processes it.
fn run<F: Future>(
    fut: F,
    clock: &VirtualClock,
    bus: &mut Bus,
    tx: &mut PduTx<'_>,
    rx: &mut PduRx<'_>,
    frames: &mut u64,
) -> F::Output {
    run_observed(fut, bus, tx, rx, |_| {
        *frames += 1;
        clock.advance(FRAME_NS);
    })
}

fn specs() -> Vec<(IoSpec, bool)> {
    vec![
        (
            IoSpec {
                serial: 1,
                ..IoSpec::new("IO 2/2 DC", 2, 2)
            },
            true,
        ),
        (
            IoSpec {
                serial: 2,
                product_code: 0x1002,
                ..IoSpec::new("IO 2/2", 2, 2)
            },
            false,
        ),
        (
            IoSpec {
                serial: 3,
                product_code: 0x1003,
                ..IoSpec::new("IN 4", 0, 4)
            },
            false,
        ),
        (
            IoSpec {
                serial: 4,
                product_code: 0x1004,
                ..IoSpec::new("OUT 1", 1, 0)
            },
            false,
        ),
    ]
}

#[test]
fn ethercrab_reaches_op_and_exchanges_process_data() {
    let devices: Vec<SubDevice> = specs()
        .iter()
        .enumerate()
        .map(|(i, (s, dc))| {
            let cfg = EscConfig {
                dc: *dc,
                dc_local_base_ns: 123_456_789 * i as u64,
                ..EscConfig::new(build_sii(s))
            };
            SubDevice::new(cfg, Box::new(IoDevice::new(s)))
        })
        .collect();
    let clock = VirtualClock::new();
    let mut bus = Bus::new(devices, World::default(), Box::new(clock.clone()));

    let (mut tx, mut rx, pdu_loop) = PDU_STORAGE.try_split().expect("split once");
    // Default configuration: 10,000 DC static-sync FRMWs because device 0 advertises DC.
    let maindevice = MainDevice::new(pdu_loop, Timeouts::default(), MainDeviceConfig::default());
    let mut frames = 0u64;

    let group = run(
        maindevice.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now_ns),
        &clock,
        &mut bus,
        &mut tx,
        &mut rx,
        &mut frames,
    )
    .expect("init");
    assert_eq!(group.len(), 4);
    let want = specs();
    for (sd, (spec, _)) in group.iter(&maindevice).zip(want.iter()) {
        assert_eq!(sd.name(), spec.name);
        let id = sd.identity();
        assert_eq!(
            (id.vendor_id, id.product_id, id.revision, id.serial),
            (
                spec.vendor_id,
                spec.product_code,
                spec.revision,
                spec.serial
            )
        );
    }
    assert!(
        frames > 10_000,
        "DC static sync ran its FRMWs ({frames} frames)"
    );

    let group = run(
        group.into_op(&maindevice),
        &clock,
        &mut bus,
        &mut tx,
        &mut rx,
        &mut frames,
    )
    .expect("into OP");
    for d in bus.devices() {
        assert_eq!(d.al_state(), ecat_sim::AlState::Op);
    }
    // WKC per LRW: 3 for each device with inputs and outputs, 1 for inputs only, 2 for outputs only.
    let expected_wkc = 3 + 3 + 1 + 2;
    for cycle in 0..500u32 {
        for (k, sd) in group.iter(&maindevice).enumerate() {
            let mut o = sd.outputs_raw_mut();
            for (j, b) in o.iter_mut().enumerate() {
                *b = (cycle as u8).wrapping_add((10 * k + j) as u8);
            }
        }
        let r = run(
            group.tx_rx(&maindevice),
            &clock,
            &mut bus,
            &mut tx,
            &mut rx,
            &mut frames,
        )
        .expect("tx_rx");
        assert_eq!(r.working_counter, expected_wkc, "cycle {cycle}");
        // The IO devices' inputs are their outputs plus one, within the same LRW.
        for (k, sd) in group.iter(&maindevice).enumerate().take(2) {
            let i = sd.inputs_raw();
            for j in 0..2 {
                assert_eq!(
                    i[j],
                    (cycle as u8)
                        .wrapping_add((10 * k + j) as u8)
                        .wrapping_add(1)
                );
            }
        }
    }
    // The inputs-only device counts its reads.
    let sd = group.iter(&maindevice).nth(2).unwrap();
    let count = u32::from_le_bytes(sd.inputs_raw()[..4].try_into().unwrap());
    assert!(count >= 500, "input reads counted: {count}");

    // Process data stops for 200 ms of bus time: the SM watchdog (100 ms by default) of every
    // device with outputs expires and it drops to SAFE-OP; the inputs-only device stays in OP.
    clock.advance(200_000_000);
    bus.tick();
    let r = run(
        group.tx_rx(&maindevice),
        &clock,
        &mut bus,
        &mut tx,
        &mut rx,
        &mut frames,
    )
    .expect("tx_rx after the watchdog");
    use ethercrab::SubDeviceState::{Op, SafeOp};
    assert_eq!(r.subdevice_states.as_slice(), &[SafeOp, SafeOp, Op, SafeOp]);
    for k in [0, 1, 3] {
        assert_eq!(bus.devices()[k].esc().al().status_code, 0x001B);
    }
}
