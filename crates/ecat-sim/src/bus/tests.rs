use super::*;
use crate::app::AlState;
use crate::clock::VirtualClock;
use crate::esc::EscConfig;
use crate::esc::frame::{FrameBuilder, datagrams};
use crate::testdev::{IoDevice, IoSpec, build_sii};

fn device(spec: &IoSpec, dc: bool, base: u64) -> SubDevice {
    let cfg = EscConfig {
        dc,
        dc_local_base_ns: base,
        ..EscConfig::new(build_sii(spec))
    };
    SubDevice::new(cfg, Box::new(IoDevice::new(spec)))
}

fn bus_with(specs: &[IoSpec], dc: bool) -> (Bus, VirtualClock) {
    let clock = VirtualClock::new();
    let devs = specs
        .iter()
        .enumerate()
        .map(|(i, s)| device(s, dc, 1_000_000 * i as u64 + 777))
        .collect();
    (
        Bus::new(devs, World::default(), Box::new(clock.clone())),
        clock,
    )
}

fn io_bus(n: usize) -> (Bus, VirtualClock) {
    let specs: Vec<IoSpec> = (0..n)
        .map(|i| IoSpec {
            serial: i as u32,
            ..IoSpec::new("IO", 2, 2)
        })
        .collect();
    bus_with(&specs, false)
}

/// Send a frame and return (address, data, wkc) of each datagram of the reply.
fn xfer(bus: &mut Bus, fb: FrameBuilder) -> Vec<(u32, Vec<u8>, u16)> {
    let mut f = fb.build();
    assert_eq!(bus.process(&mut f), Outcome::Reply);
    assert_eq!(f[6] & 0x02, 0x02, "source MAC marked");
    datagrams(&f[14..])
        .map(|d| (d.address, d.data.to_vec(), d.wkc))
        .collect()
}

fn one(bus: &mut Bus, cmd: Command, adp: u16, ado: u16, data: &[u8]) -> (u32, Vec<u8>, u16) {
    xfer(
        bus,
        FrameBuilder::ethernet().physical(cmd, 1, adp, ado, data),
    )
    .remove(0)
}

fn fpwr(bus: &mut Bus, st: u16, ado: u16, data: &[u8]) -> u16 {
    one(bus, Command::Fpwr, st, ado, data).2
}

fn fprd(bus: &mut Bus, st: u16, ado: u16, n: usize) -> (Vec<u8>, u16) {
    let (_, d, w) = one(bus, Command::Fprd, st, ado, &vec![0; n]);
    (d, w)
}

fn assign_stations(bus: &mut Bus) {
    for i in 0..bus.devices().len() {
        let adp = (i as u16).wrapping_neg();
        let (_, _, w) = one(
            bus,
            Command::Apwr,
            adp,
            0x0010,
            &(0x1001 + i as u16).to_le_bytes(),
        );
        assert_eq!(w, 1);
    }
}

fn sm_regs(start: u16, len: u16, control: u8, enable: u8) -> [u8; 8] {
    let mut r = [0u8; 8];
    r[0..2].copy_from_slice(&start.to_le_bytes());
    r[2..4].copy_from_slice(&len.to_le_bytes());
    r[4] = control;
    r[6] = enable;
    r
}

fn fmmu_regs(
    logical: u32,
    len: u16,
    start_bit: u8,
    stop_bit: u8,
    phys: u16,
    phys_bit: u8,
    kind: u8,
) -> [u8; 16] {
    let mut r = [0u8; 16];
    r[0..4].copy_from_slice(&logical.to_le_bytes());
    r[4..6].copy_from_slice(&len.to_le_bytes());
    r[6] = start_bit;
    r[7] = stop_bit;
    r[8..10].copy_from_slice(&phys.to_le_bytes());
    r[10] = phys_bit;
    r[11] = kind;
    r[12] = 1;
    r
}

fn request(bus: &mut Bus, st: u16, state: u8) -> (u8, u16) {
    fpwr(bus, st, 0x0120, &[state, 0]);
    let (d, _) = fprd(bus, st, 0x0130, 6);
    (d[0], u16::from_le_bytes([d[4], d[5]]))
}

/// Configure a 2-in/2-out IO device's process data SMs (SM0 outputs at 0x1000, SM1 inputs at
/// 0x1100) and FMMUs: outputs at `out_log`, inputs at `in_log`; then go to OP.
fn to_op(bus: &mut Bus, st: u16, out_log: u32, in_log: u32) {
    assert_eq!(request(bus, st, 2), (2, 0));
    let mut sms = [0u8; 16];
    sms[..8].copy_from_slice(&sm_regs(0x1000, 2, 0x64, 1));
    sms[8..].copy_from_slice(&sm_regs(0x1100, 2, 0x20, 1));
    assert_eq!(fpwr(bus, st, 0x0800, &sms), 1);
    fpwr(bus, st, 0x0600, &fmmu_regs(out_log, 2, 0, 7, 0x1000, 0, 2));
    fpwr(bus, st, 0x0610, &fmmu_regs(in_log, 2, 0, 7, 0x1100, 0, 1));
    assert_eq!(request(bus, st, 4), (4, 0));
    assert_eq!(request(bus, st, 8), (8, 0));
}

#[test]
fn auto_increment_addresses_by_position_and_increments_adp() {
    let (mut bus, _) = io_bus(3);
    let (addr, d, w) = one(&mut bus, Command::Aprd, 0xFFFF, 0x0000, &[0; 2]);
    assert_eq!(w, 1);
    assert_eq!(d, vec![0x11, 0x02]);
    assert_eq!(addr as u16, 0xFFFF_u16.wrapping_add(3));
    assert_eq!(addr >> 16, 0);
    // Position 3 does not exist: nobody answers.
    assert_eq!(one(&mut bus, Command::Aprd, 0xFFFD, 0x0000, &[0; 2]).2, 0);
    assign_stations(&mut bus);
    for i in 0..3 {
        assert_eq!(bus.devices()[i].esc().station_address(), 0x1001 + i as u16);
    }
}

#[test]
fn configured_address_and_alias() {
    let (mut bus, _) = io_bus(2);
    assign_stations(&mut bus);
    let (d, w) = fprd(&mut bus, 0x1002, 0x0010, 2);
    assert_eq!((d, w), (vec![0x02, 0x10], 1));
    assert_eq!(fprd(&mut bus, 0x2000, 0x0010, 2).1, 0);
    // Alias 0x0BEE on device 0, usable once DL control bit 24 enables it.
    fpwr(&mut bus, 0x1001, 0x0012, &0x0BEEu16.to_le_bytes());
    assert_eq!(fprd(&mut bus, 0x0BEE, 0x0010, 2).1, 0);
    fpwr(&mut bus, 0x1001, 0x0100, &[0, 0, 0, 1]);
    assert_eq!(fprd(&mut bus, 0x0BEE, 0x0010, 2), (vec![0x01, 0x10], 1));
}

#[test]
fn broadcast_counts_every_device_and_ors_data() {
    let (mut bus, _) = io_bus(4);
    let (addr, d, w) = one(&mut bus, Command::Brd, 0, 0x0130, &[0; 2]);
    assert_eq!((d, w), (vec![0x01, 0x00], 4));
    assert_eq!(addr as u16, 4);
    assign_stations(&mut bus);
    // Each device holds a different station address: BRD ORs them.
    let (_, d, _) = one(&mut bus, Command::Brd, 0, 0x0010, &[0; 2]);
    assert_eq!(
        u16::from_le_bytes([d[0], d[1]]),
        0x1001 | 0x1002 | 0x1003 | 0x1004
    );
    assert_eq!(one(&mut bus, Command::Bwr, 0, 0x0980, &[0]).2, 4);
    let (_, _, w) = one(&mut bus, Command::Brw, 0, 0x0F80, &[0x5A]);
    assert_eq!(w, 12);
}

#[test]
fn armw_reads_at_the_addressed_device_and_writes_everywhere_else() {
    let (mut bus, _) = io_bus(3);
    assign_stations(&mut bus);
    fpwr(&mut bus, 0x1002, 0x0F80, &[0xAB, 0xCD]);
    // Position 1 (ADP -1) reads into the datagram; device 0 (before it) writes the incoming
    // data, device 2 (after it) writes what position 1 read.
    let (addr, d, w) = one(&mut bus, Command::Armw, 0xFFFF, 0x0F80, &[0x11, 0x22]);
    assert_eq!((d, w), (vec![0xAB, 0xCD], 3));
    assert_eq!(addr as u16, 2);
    assert_eq!(fprd(&mut bus, 0x1001, 0x0F80, 2).0, vec![0x11, 0x22]);
    assert_eq!(fprd(&mut bus, 0x1002, 0x0F80, 2).0, vec![0xAB, 0xCD]);
    assert_eq!(fprd(&mut bus, 0x1003, 0x0F80, 2).0, vec![0xAB, 0xCD]);
}

#[test]
fn read_write_commands_exchange_and_count_three() {
    let (mut bus, _) = io_bus(2);
    assign_stations(&mut bus);
    fpwr(&mut bus, 0x1002, 0x0F80, &[0xAA, 0xBB]);
    let (_, d, w) = one(&mut bus, Command::Fprw, 0x1002, 0x0F80, &[0x11, 0x22]);
    assert_eq!((d, w), (vec![0xAA, 0xBB], 3));
    assert_eq!(fprd(&mut bus, 0x1002, 0x0F80, 2).0, vec![0x11, 0x22]);
    let (_, d, w) = one(&mut bus, Command::Aprw, 0, 0x0F80, &[0x33, 0x44]);
    assert_eq!((d, w), (vec![0, 0], 3));
    assert_eq!(fprd(&mut bus, 0x1001, 0x0F80, 2).0, vec![0x33, 0x44]);
}

#[test]
fn read_only_registers_keep_their_values() {
    let (mut bus, _) = io_bus(1);
    assign_stations(&mut bus);
    assert_eq!(fpwr(&mut bus, 0x1001, 0x0000, &[0; 10]), 1);
    assert_eq!(fprd(&mut bus, 0x1001, 0x0000, 2).0, vec![0x11, 0x02]);
    fpwr(&mut bus, 0x1001, 0x0130, &[8, 0, 0, 0, 0x1B, 0]);
    assert_eq!(fprd(&mut bus, 0x1001, 0x0130, 1).0, vec![1]);
}

#[test]
fn dl_status_describes_a_line() {
    let (mut bus, _) = io_bus(3);
    let (_, d, _) = one(&mut bus, Command::Aprd, 0, 0x0110, &[0; 2]);
    let first = u16::from_le_bytes([d[0], d[1]]);
    let (_, d, _) = one(&mut bus, Command::Aprd, 0xFFFE, 0x0110, &[0; 2]);
    let last = u16::from_le_bytes([d[0], d[1]]);
    assert_eq!(first & 0x00F0, 0x0030, "ports 0 and 1 have link");
    assert_eq!(last & 0x00F0, 0x0010, "only port 0 has link");
    assert_eq!(
        last & 0x0400,
        0x0400,
        "port 1 loop closed on the last device"
    );
}

#[test]
fn al_transitions_and_refusals() {
    let (mut bus, _) = io_bus(1);
    assign_stations(&mut bus);
    assert_eq!(request(&mut bus, 0x1001, 8), (0x11, 0x0011));
    // Higher state ignored while the error is not acknowledged.
    assert_eq!(request(&mut bus, 0x1001, 2), (0x11, 0x0011));
    assert_eq!(request(&mut bus, 0x1001, 0x12), (0x02, 0));
    assert_eq!(request(&mut bus, 0x1001, 0x05), (0x12, 0x0012));
    assert_eq!(request(&mut bus, 0x1001, 0x12), (0x02, 0));
    // SAFE-OP without process-data SMs: invalid output configuration.
    assert_eq!(request(&mut bus, 0x1001, 4), (0x12, 0x001D));
    // Outputs SM right, inputs SM of the wrong length.
    let mut sms = [0u8; 16];
    sms[..8].copy_from_slice(&sm_regs(0x1000, 2, 0x64, 1));
    sms[8..].copy_from_slice(&sm_regs(0x1100, 3, 0x20, 1));
    fpwr(&mut bus, 0x1001, 0x0800, &sms);
    assert_eq!(request(&mut bus, 0x1001, 0x14), (0x12, 0x001E));
    fpwr(&mut bus, 0x1001, 0x080A, &2u16.to_le_bytes());
    assert_eq!(request(&mut bus, 0x1001, 0x14), (0x04, 0));
    assert_eq!(request(&mut bus, 0x1001, 8), (0x08, 0));
    assert_eq!(request(&mut bus, 0x1001, 1), (0x01, 0));
    assert_eq!(bus.devices()[0].al_state(), AlState::Init);
}

#[test]
fn eeprom_reads_identity_and_refuses_unenabled_writes() {
    let spec = IoSpec {
        serial: 0xCAFE_F00D,
        ..IoSpec::new("IO", 2, 2)
    };
    let (mut bus, _) = bus_with(&[spec], false);
    assign_stations(&mut bus);
    let (d, _) = fprd(&mut bus, 0x1001, 0x0502, 2);
    assert_eq!(
        u16::from_le_bytes([d[0], d[1]]) & 0x0040,
        0x0040,
        "8-byte reads advertised"
    );
    // Read words 0x0C.. (revision, serial) as SOEM does: command + address in one write.
    assert_eq!(
        fpwr(&mut bus, 0x1001, 0x0502, &[0x00, 0x01, 0x0C, 0, 0, 0]),
        1
    );
    let (d, _) = fprd(&mut bus, 0x1001, 0x0508, 8);
    assert_eq!(u32::from_le_bytes(d[0..4].try_into().unwrap()), 1);
    assert_eq!(u32::from_le_bytes(d[4..8].try_into().unwrap()), 0xCAFE_F00D);
    // Write without the enable bit: refused, error bit 14.
    fpwr(&mut bus, 0x1001, 0x0508, &[0x34, 0x12]);
    fpwr(&mut bus, 0x1001, 0x0502, &[0x00, 0x02, 0x0C, 0, 0, 0]);
    let (d, _) = fprd(&mut bus, 0x1001, 0x0502, 2);
    assert_ne!(u16::from_le_bytes([d[0], d[1]]) & 0x4000, 0);
    assert_eq!(bus.devices()[0].esc().eeprom().word(0x0C), 1);
    fpwr(&mut bus, 0x1001, 0x0502, &[0x01, 0x02, 0x0C, 0, 0, 0]);
    assert_eq!(bus.devices()[0].esc().eeprom().word(0x0C), 0x1234);
}

#[test]
fn mailbox_handshake_full_flag_and_repeat() {
    let spec = IoSpec {
        mailbox: 128,
        ..IoSpec::new("IO+MBX", 2, 2)
    };
    let (mut bus, _) = bus_with(&[spec], false);
    assign_stations(&mut bus);
    // PRE-OP refused until the mailbox SMs are configured.
    assert_eq!(request(&mut bus, 0x1001, 2), (0x11, 0x0016));
    let mut sms = [0u8; 16];
    sms[..8].copy_from_slice(&sm_regs(0x1000, 128, 0x26, 1));
    sms[8..].copy_from_slice(&sm_regs(0x1080, 128, 0x22, 1));
    fpwr(&mut bus, 0x1001, 0x0800, &sms);
    assert_eq!(request(&mut bus, 0x1001, 0x12), (0x02, 0));
    // Empty read mailbox: the read does not count.
    assert_eq!(fprd(&mut bus, 0x1001, 0x1080, 128).1, 0);
    // SDO upload 0x1000:00.
    let mut req = [0u8; 128];
    req[0] = 10;
    req[5] = 0x13;
    req[7] = 0x20;
    req[8] = 0x40;
    req[10] = 0x10;
    assert_eq!(fpwr(&mut bus, 0x1001, 0x1000, &req), 1);
    let (st, _) = fprd(&mut bus, 0x1001, 0x080D, 1);
    assert_eq!(st[0] & 0x08, 0x08, "SM1 full");
    let (rep, w) = fprd(&mut bus, 0x1001, 0x1080, 128);
    assert_eq!(w, 1);
    assert_eq!(rep[8], 0x43);
    assert_eq!(u32::from_le_bytes(rep[12..16].try_into().unwrap()), 0x1389);
    let (st, _) = fprd(&mut bus, 0x1001, 0x080D, 1);
    assert_eq!(st[0] & 0x08, 0, "SM1 empty after the read");
    assert_eq!(fprd(&mut bus, 0x1001, 0x1080, 128).1, 0);
    // Repeat request: toggle 0x080E bit 1; the ESC acknowledges in 0x080F and refills SM1.
    fpwr(&mut bus, 0x1001, 0x080E, &[0x03]);
    let (st, _) = fprd(&mut bus, 0x1001, 0x080D, 3);
    assert_eq!(st[0] & 0x08, 0x08);
    assert_eq!(st[2] & 0x02, 0x02);
    let (again, w) = fprd(&mut bus, 0x1001, 0x1080, 128);
    assert_eq!((again, w), (rep, 1));
}

#[test]
fn logical_exchange_across_two_devices_in_either_mapping_order() {
    for inputs_first in [false, true] {
        let (mut bus, _) = io_bus(2);
        assign_stations(&mut bus);
        // SOEM style: outputs of all devices, then inputs; ethercrab style: the reverse.
        let (o, i) = if inputs_first {
            (0x10004, 0x10000)
        } else {
            (0x10000, 0x10004)
        };
        to_op(&mut bus, 0x1001, o, i);
        to_op(&mut bus, 0x1002, o + 2, i + 2);
        let mut image = [0u8; 8];
        let ob = (o - 0x10000) as usize;
        image[ob..ob + 4].copy_from_slice(&[10, 20, 30, 40]);
        let r = xfer(
            &mut bus,
            FrameBuilder::ethernet().logical(Command::Lrw, 5, 0x10000, &image),
        )
        .remove(0);
        assert_eq!(r.2, 6, "2 × outputs + inputs");
        let ib = (i - 0x10000) as usize;
        assert_eq!(&r.1[ib..ib + 4], &[11, 21, 31, 41]);
        assert_eq!(&r.1[ob..ob + 4], &[10, 20, 30, 40]);
        // LRD counts 1 per device, LWR 1 per device.
        assert_eq!(
            xfer(
                &mut bus,
                FrameBuilder::ethernet().logical(Command::Lrd, 6, 0x10000, &[0; 8])
            )
            .remove(0)
            .2,
            2
        );
        assert_eq!(
            xfer(
                &mut bus,
                FrameBuilder::ethernet().logical(Command::Lwr, 7, 0x10000, &[0; 8])
            )
            .remove(0)
            .2,
            2
        );
        // A logical datagram covering only part of the image: only device 0's part maps.
        let r = xfer(
            &mut bus,
            FrameBuilder::ethernet().logical(Command::Lrd, 8, i, &[0; 2]),
        )
        .remove(0);
        assert_eq!(r.2, 1);
    }
}

#[test]
fn bit_granular_fmmus_share_one_logical_byte() {
    let specs = [IoSpec::new("A", 1, 1), IoSpec::new("B", 1, 1)];
    let (mut bus, _) = bus_with(&specs, false);
    assign_stations(&mut bus);
    for (k, st) in [0x1001u16, 0x1002].into_iter().enumerate() {
        request(&mut bus, st, 2);
        let mut sms = [0u8; 16];
        sms[..8].copy_from_slice(&sm_regs(0x1000, 1, 0x64, 1));
        sms[8..].copy_from_slice(&sm_regs(0x1100, 1, 0x20, 1));
        fpwr(&mut bus, st, 0x0800, &sms);
        // Device k owns logical bits 4k..4k+3 of byte 0x2000 for outputs and of 0x2001 for inputs.
        let (b0, b1) = (4 * k as u8, 4 * k as u8 + 3);
        fpwr(
            &mut bus,
            st,
            0x0600,
            &fmmu_regs(0x2000, 1, b0, b1, 0x1000, 0, 2),
        );
        fpwr(
            &mut bus,
            st,
            0x0610,
            &fmmu_regs(0x2001, 1, b0, b1, 0x1100, 0, 1),
        );
        request(&mut bus, st, 4);
        assert_eq!(request(&mut bus, st, 8), (8, 0));
    }
    let r = xfer(
        &mut bus,
        FrameBuilder::ethernet().logical(Command::Lrw, 1, 0x2000, &[0x52, 0x00]),
    )
    .remove(0);
    assert_eq!(r.2, 6);
    // Device A got 0x2 (low nibble), B got 0x5; their inputs are outputs + 1.
    assert_eq!(bus.devices()[0].esc().mem()[0x1000] & 0x0F, 0x2);
    assert_eq!(bus.devices()[1].esc().mem()[0x1000] & 0x0F, 0x5);
    assert_eq!(r.1[1], 0x63);
}

#[test]
fn several_datagrams_and_unknown_commands_in_one_frame() {
    let (mut bus, _) = io_bus(2);
    let r = xfer(
        &mut bus,
        FrameBuilder::ethernet()
            .physical(Command::Brd, 1, 0, 0x0130, &[0; 2])
            .raw(0x3F, 2, 0x0130_0000, &[9, 9])
            .physical(Command::Aprd, 3, 0xFFFF, 0x0000, &[0; 1])
            .physical(Command::Nop, 4, 0, 0, &[7]),
    );
    assert_eq!(r.len(), 4);
    assert_eq!(r[0].2, 2);
    assert_eq!((r[1].1.clone(), r[1].2), (vec![9, 9], 0));
    assert_eq!((r[2].1.clone(), r[2].2), (vec![0x11], 1));
    assert_eq!((r[3].1.clone(), r[3].2), (vec![7], 0));
}

#[test]
fn a_mailbox_at_the_end_of_the_address_space_does_not_panic() {
    // Found by the long fuzz run: SM0 configured at 0xFFFF, one byte long.
    let (mut bus, _) = io_bus(1);
    assign_stations(&mut bus);
    fpwr(&mut bus, 0x1001, 0x0800, &sm_regs(0xFFFF, 4, 0x26, 1));
    assert_eq!(fpwr(&mut bus, 0x1001, 0xFFFF, &[1]), 1);
    assert_eq!(fpwr(&mut bus, 0x1001, 0xFFFE, &[1, 2, 3, 4]), 1);
}

#[test]
fn malformed_frames_are_dropped() {
    let (mut bus, _) = io_bus(1);
    let mut f = FrameBuilder::ethernet()
        .physical(Command::Brd, 1, 0, 0, &[0; 4])
        .build();
    f[14] = 0xFF;
    f[15] = 0x17;
    assert!(matches!(bus.process(&mut f), Outcome::Malformed(_)));
    assert!(matches!(bus.process(&mut [0u8; 5]), Outcome::Malformed(_)));
}

#[test]
fn sm_watchdog_drops_to_safe_op_with_code_1b() {
    let (mut bus, clock) = io_bus(1);
    assign_stations(&mut bus);
    to_op(&mut bus, 0x1001, 0x10000, 0x10002);
    let r = xfer(
        &mut bus,
        FrameBuilder::ethernet().logical(Command::Lrw, 1, 0x10000, &[5, 6, 0, 0]),
    )
    .remove(0);
    assert_eq!((r.1[2], r.1[3], r.2), (6, 7, 3));
    // 90 ms of process data at 1 ms keeps the device in OP.
    for _ in 0..90 {
        clock.advance(1_000_000);
        xfer(
            &mut bus,
            FrameBuilder::ethernet().logical(Command::Lrw, 1, 0x10000, &[5, 6, 0, 0]),
        );
    }
    assert_eq!(bus.devices()[0].al_state(), AlState::Op);
    // Then nothing for 101 ms (default watchdog: divider 2498, time 1000 → 100 ms).
    clock.advance(101_000_000);
    bus.tick();
    assert_eq!(bus.devices()[0].al_state(), AlState::SafeOp);
    let (d, _) = fprd(&mut bus, 0x1001, 0x0130, 6);
    assert_eq!((d[0], u16::from_le_bytes([d[4], d[5]])), (0x14, 0x001B));
    assert_eq!(fprd(&mut bus, 0x1001, 0x0440, 1).0[0] & 1, 0);
    // Outputs fell to their safe value: the inputs (outputs + 1) show it.
    let r = xfer(
        &mut bus,
        FrameBuilder::ethernet().logical(Command::Lrd, 1, 0x10002, &[0, 0]),
    )
    .remove(0);
    assert_eq!(r.1, vec![1, 1]);
    // A shorter watchdog time (0x0420 = 10 → 10 ms) after acknowledging.
    fpwr(&mut bus, 0x1001, 0x0420, &10u16.to_le_bytes());
    assert_eq!(request(&mut bus, 0x1001, 0x18), (8, 0));
    clock.advance(11_000_000);
    bus.tick();
    assert_eq!(bus.devices()[0].al_state(), AlState::SafeOp);
}

#[test]
fn dc_receive_times_system_time_and_frmw() {
    let specs: Vec<IoSpec> = (0..3).map(|_| IoSpec::new("DC", 2, 2)).collect();
    let (mut bus, clock) = bus_with(&specs, true);
    assign_stations(&mut bus);
    let (d, _) = fprd(&mut bus, 0x1001, 0x0008, 2);
    assert_eq!(d[0] & 0x04, 0x04, "DC advertised");
    clock.advance(5_000_000);
    assert_eq!(one(&mut bus, Command::Bwr, 0, 0x0900, &[0; 4]).2, 3);
    let (d, _) = fprd(&mut bus, 0x1001, 0x0900, 8);
    let p0 = u32::from_le_bytes(d[0..4].try_into().unwrap());
    let p1 = u32::from_le_bytes(d[4..8].try_into().unwrap());
    assert!(p1 > p0, "the frame comes back to port 1 after port 0");
    assert_eq!(
        p1 - p0,
        2 * 2 * HOP_NS as u32,
        "two devices downstream, there and back"
    );
    let (d, _) = fprd(&mut bus, 0x1003, 0x0900, 8);
    assert_eq!(
        u32::from_le_bytes(d[4..8].try_into().unwrap()),
        0,
        "port 1 closed on the last device"
    );
    // FRMW on the system time: the reference reads, the two others write: WKC 3.
    let (_, d, w) = one(&mut bus, Command::Frmw, 0x1001, 0x0910, &[0; 8]);
    assert_eq!(w, 3);
    let st = u64::from_le_bytes(d.try_into().unwrap());
    assert_eq!(st, 5_000_000 + 777);
    // Setting the offset moves the system time.
    fpwr(&mut bus, 0x1002, 0x0920, &1_000u64.to_le_bytes());
    let (d, _) = fprd(&mut bus, 0x1002, 0x0910, 8);
    let corr = bus.devices()[1].esc().dc().correction_ns;
    assert!(
        corr < 0,
        "the drift compensation pulled device 1 towards the reference"
    );
    let want = (5_000_000i64 + 1_000_777 + 1_000 + HOP_NS as i64 + corr) as u64;
    assert_eq!(u64::from_le_bytes(d.try_into().unwrap()), want);
}

#[test]
fn power_loss_truncates_the_line_and_resets_the_device() {
    use crate::fault::{FaultEvent, FaultKind, FaultPlan};
    let (bus, clock) = io_bus(3);
    let plan = FaultPlan {
        events: vec![FaultEvent {
            at_ns: 10_000_000,
            duration_ns: 5_000_000,
            kind: FaultKind::PowerLoss { device: 1 },
        }],
        ..FaultPlan::default()
    };
    let mut bus = bus.with_faults(plan);
    assign_stations(&mut bus);
    assert_eq!(request(&mut bus, 0x1002, 2), (2, 0));
    clock.set(11_000_000);
    assert_eq!(one(&mut bus, Command::Brd, 0, 0x0130, &[0; 2]).2, 1);
    let (_, d, _) = one(&mut bus, Command::Aprd, 0, 0x0110, &[0; 2]);
    assert_eq!(
        u16::from_le_bytes([d[0], d[1]]) & 0x00F0,
        0x0010,
        "device 0 is now last"
    );
    clock.set(16_000_000);
    assert_eq!(one(&mut bus, Command::Brd, 0, 0x0130, &[0; 2]).2, 3);
    assert_eq!(bus.devices()[1].al_state(), AlState::Init);
    assert_eq!(bus.devices()[1].esc().station_address(), 0);
    assert_eq!(bus.devices()[1].esc().mem()[0x0130], 1);
    assert_eq!(bus.devices()[2].esc().station_address(), 0x1003);
}

#[test]
fn link_down_loses_frames() {
    use crate::fault::{FaultEvent, FaultKind, FaultPlan};
    let (bus, clock) = io_bus(1);
    let plan = FaultPlan {
        events: vec![FaultEvent {
            at_ns: 1_000,
            duration_ns: 1_000,
            kind: FaultKind::LinkDown,
        }],
        ..FaultPlan::default()
    };
    let mut bus = bus.with_faults(plan);
    clock.set(1_500);
    let mut f = FrameBuilder::ethernet()
        .physical(Command::Brd, 0, 0, 0, &[0; 2])
        .build();
    assert_eq!(bus.process(&mut f), Outcome::Lost);
    clock.set(2_000);
    assert_eq!(bus.process(&mut f), Outcome::Reply);
}

mod props {
    use super::*;
    use proptest::prelude::*;

    fn configured_bus() -> Bus {
        let specs = [
            IoSpec {
                mailbox: 64,
                ..IoSpec::new("M", 2, 2)
            },
            IoSpec::new("IO", 2, 2),
        ];
        let (mut bus, _) = bus_with(&specs, true);
        assign_stations(&mut bus);
        bus
    }

    fn valid_frame(cmds: &[(u8, u16, u16, usize)]) -> Vec<u8> {
        let mut fb = FrameBuilder::ethernet();
        for (k, &(c, adp, ado, len)) in cmds.iter().enumerate() {
            fb = fb.raw(
                c,
                k as u8,
                u32::from(adp) | (u32::from(ado) << 16),
                &vec![0xA5; len],
            );
        }
        fb.build()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, .. ProptestConfig::default() })]
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1600)) {
            let mut bus = configured_bus();
            let mut f = bytes.clone();
            if f.len() > 14 { f[12] = 0x88; f[13] = 0xA4; }
            let _ = bus.process(&mut f);
            let _ = bus.process_ecat(&mut f);
        }

        #[test]
        fn mutated_frames_never_panic(
            cmds in proptest::collection::vec((0u8..16, any::<u16>(), 0u16..0x1200, 0usize..300), 1..6),
            flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
            cut in any::<usize>(),
        ) {
            let mut bus = configured_bus();
            let mut f = valid_frame(&cmds);
            prop_assert_eq!(bus.process(&mut f.clone()), Outcome::Reply);
            for (at, x) in flips { let n = f.len(); f[at % n] ^= x; }
            let _ = bus.process(&mut f);
            let n = f.len();
            f.truncate(cut % (n + 1));
            let _ = bus.process(&mut f);
        }
    }
}
