//! The emulated arm's turnaround of one cyclic frame, free-run versus DC-synchronous: µs the
//! in-process arm (seven CiA 402 drives, the F/T sensor, the world behind them) takes to process
//! the frame ethercrab 0.7.1 sends each cycle, replayed through `Bus::process`.
//!
//! Both lines are brought up by ethercrab's MainDevice over the in-process link (the loop the
//! ethercrab tests share, tests/common) to OP, every drive enabled in CSP holding its position.
//! `free_run`: no DC, the cycle is `tx_rx` — one LRW of the 182-byte process image (and the
//! AL status reads ethercrab packs behind it). `dc`: SYNC0 on every drive (`set_dc_sync`,
//! `configure_dc_sync`, a 1 ms period), the cycle is `tx_rx_dc` — the same frame with the FRMW
//! in front that carries the reference clock's system time (0x0910) to the others, as the
//! engine sends it. The frame is captured from
//! ethercrab once and replayed with the virtual clock advanced one period per frame, so each
//! frame crosses a SYNC0 edge in `dc` (the drives latch their targets there) and carries 1 ms of
//! drive dynamics and contact in both.
//!
//! `cargo bench -p ecat-sim --bench dc_turnaround -- --warm-up-time 1 --measurement-time 3`

#[path = "../tests/common/mod.rs"]
mod common;

use std::future::Future;
use std::hint::black_box;
use std::time::Duration;

use common::{
    MAX_FRAMES, MAX_PDU_DATA, MAX_SUBDEVICES, PDI_LEN, PDU_STORAGE, now_ns, run, run_observed,
};
use criterion::{Criterion, criterion_group, criterion_main};
use ecat_sim::config::Config;
use ecat_sim::frame::{Command, datagrams};
use ecat_sim::{Bus, Outcome, VirtualClock};
use ethercrab::subdevice_group::{DcConfiguration, HasPdi};
use ethercrab::{DcSync, MainDevice, MainDeviceConfig, PduRx, PduStorage, PduTx, Timeouts};

/// The cycle period (SYNC0's in `dc`).
const PERIOD: Duration = Duration::from_millis(1);
/// Cycles run before the frame is captured: OP reached, the enable sequence done.
const SETTLE_CYCLES: u32 = 200;
/// The storage of the free-run line's MainDevice; the DC line's takes the shared one.
static FREE_RUN_STORAGE: PduStorage<MAX_FRAMES, MAX_PDU_DATA> = PduStorage::new();

type Group<S, D> = ethercrab::SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, ethercrab::DefaultLock, S, D>;

/// The two ends of a MainDevice's PDU loop, with the arm they carry frames to.
struct Line<'a> {
    tx: PduTx<'a>,
    rx: PduRx<'a>,
    bus: Bus,
    clock: VirtualClock,
}

impl<'a> Line<'a> {
    /// The arm from the default configuration on a virtual clock, and a MainDevice for it.
    fn new(storage: &'a PduStorage<MAX_FRAMES, MAX_PDU_DATA>) -> (MainDevice<'a>, Self) {
        let config = Config::from_toml("clock = \"virtual\"").unwrap();
        let (bus, clock) = config.build_bus().unwrap();
        let (tx, rx, pdu_loop) = storage.try_split().expect("split once");
        let timeouts = Timeouts {
            eeprom: Duration::from_millis(500),
            pdu: Duration::from_millis(500),
            ..Timeouts::default()
        };
        let config = MainDeviceConfig {
            dc_static_sync_iterations: 1_000,
            ..MainDeviceConfig::default()
        };
        let line = Line {
            tx,
            rx,
            bus,
            clock: clock.unwrap(),
        };
        (MainDevice::new(pdu_loop, timeouts, config), line)
    }

    fn run<F: Future>(&mut self, fut: F) -> F::Output {
        run(fut, &mut self.bus, &mut self.tx, &mut self.rx)
    }

    /// The one frame `fut` sends (passed through the bus, its reply back to ethercrab).
    fn capture<F: Future>(&mut self, fut: F) -> Vec<u8> {
        let mut frames = Vec::new();
        let sent = |f: &[u8]| frames.push(f.to_vec());
        run_observed(fut, &mut self.bus, &mut self.tx, &mut self.rx, sent);
        assert_eq!(frames.len(), 1, "one frame per cycle");
        frames.remove(0)
    }
}

/// Every drive's RxPDO: shutdown → switch on → enable operation over the first cycles, the
/// target its position as read then (held), mode 8 (CSP).
fn write_outputs<S: HasPdi, D>(
    group: &Group<S, D>,
    md: &MainDevice<'_>,
    cycle: u32,
    hold: &mut [i32; 7],
) {
    for (k, sd) in group.iter(md).enumerate().take(7) {
        if cycle < 40 {
            hold[k] = i32::from_le_bytes(sd.inputs_raw()[2..6].try_into().unwrap());
        }
        let word: u16 = match cycle {
            0..=29 => 0x06,
            30..=39 => 0x07,
            _ => 0x0F,
        };
        let mut o = sd.outputs_raw_mut();
        o[..2].copy_from_slice(&word.to_le_bytes());
        o[2..6].copy_from_slice(&hold[k].to_le_bytes());
        o[6] = 8;
    }
}

fn assert_enabled<S: HasPdi, D>(group: &Group<S, D>, md: &MainDevice<'_>) {
    for sd in group.iter(md).take(7) {
        let sw = u16::from_le_bytes(sd.inputs_raw()[..2].try_into().unwrap());
        assert_eq!(sw & 0x6F, 0x27, "{}: operation enabled, {sw:#x}", sd.name());
    }
}

/// The arm brought up free-run, and its cyclic frame (`tx_rx`).
fn free_run_line() -> (Line<'static>, Vec<u8>) {
    let (md, mut line) = Line::new(&FREE_RUN_STORAGE);
    let group = line
        .run(md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now_ns))
        .expect("init");
    let group = line.run(group.into_op(&md)).expect("op");
    let mut hold = [0; 7];
    for cycle in 0..SETTLE_CYCLES {
        write_outputs(&group, &md, cycle, &mut hold);
        line.clock.advance(PERIOD.as_nanos() as u64);
        line.run(group.tx_rx(&md)).expect("tx_rx");
    }
    let frame = line.capture(group.tx_rx(&md));
    assert_enabled(&group, &md);
    (line, frame)
}

/// The arm brought up DC-synchronous (SYNC0 on every drive), and its cyclic frame
/// (`tx_rx_dc`), captured on a SYNC0 period's boundary.
fn dc_line() -> (Line<'static>, Vec<u8>) {
    let (md, mut line) = Line::new(&PDU_STORAGE);
    let mut group = line
        .run(md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now_ns))
        .expect("init");
    for mut sd in group.iter_mut(&md).take(7) {
        sd.set_dc_sync(DcSync::Sync0);
    }
    let group = line.run(group.into_pre_op_pdi(&md)).expect("pre-op");
    let dc = DcConfiguration {
        start_delay: Duration::from_millis(10),
        sync0_period: PERIOD,
        sync0_shift: PERIOD / 4,
    };
    let group = line.run(group.configure_dc_sync(&md, dc)).expect("dc");
    let group = line.run(group.into_safe_op(&md)).expect("safe-op");
    let group = line.run(group.request_into_op(&md)).expect("op");
    let mut hold = [0; 7];
    for cycle in 0..SETTLE_CYCLES {
        write_outputs(&group, &md, cycle, &mut hold);
        let r = line.run(group.tx_rx_dc(&md)).expect("tx_rx_dc");
        line.clock
            .advance(r.extra.next_cycle_wait.as_nanos() as u64);
    }
    let frame = line.capture(group.tx_rx_dc(&md));
    assert_enabled(&group, &md);
    (line, frame)
}

/// One replay of the frame a period on: the datagrams' command codes and the LRW's working
/// counter in the reply.
fn replay_once(line: &mut Line<'_>, template: &[u8], buf: &mut Vec<u8>) -> (Vec<u8>, u16) {
    buf.clear();
    buf.extend_from_slice(template);
    line.clock.advance(PERIOD.as_nanos() as u64);
    assert_eq!(line.bus.process(buf), Outcome::Reply);
    let ds: Vec<_> = datagrams(&buf[14..]).collect();
    let lrw = ds
        .iter()
        .find(|d| d.command == Command::Lrw as u8)
        .expect("an LRW");
    (ds.iter().map(|d| d.command).collect(), lrw.wkc)
}

fn bench(c: &mut Criterion) {
    let mut lines = [
        ("lrw_free_run", free_run_line()),
        ("lrw_dc_sync0_frmw", dc_line()),
    ];
    for (name, (line, template)) in &mut lines {
        let mut buf = Vec::with_capacity(1600);
        let (commands, wkc) = replay_once(line, template, &mut buf);
        assert_eq!(wkc, 7 * 3 + 1, "{name}: every device exchanged");
        // ethercrab packs the AL status reads of all eight devices behind the LRW; DC puts the
        // system time's FRMW in front.
        let mut expected = vec![Command::Lrw as u8];
        expected.extend([Command::Fprd as u8; 8]);
        if *name == "lrw_dc_sync0_frmw" {
            expected.insert(0, Command::Frmw as u8);
        }
        assert_eq!(commands, expected, "{name}");
        c.bench_function(name, |b| {
            b.iter(|| {
                line.clock.advance(PERIOD.as_nanos() as u64);
                buf.clear();
                buf.extend_from_slice(template);
                black_box(line.bus.process(black_box(&mut buf)))
            })
        });
        let (_, wkc) = replay_once(line, template, &mut buf);
        assert_eq!(
            wkc, 22,
            "{name}: still in OP after the runs (no sync error, no watchdog)"
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
