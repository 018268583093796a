//! The control cycle makes no heap allocation, on the EtherCAT sensor and on an external force
//! source: ethercrab's `tx_rx` through the lock-step link
//! driver, the working-counter check, decode, the controller (safety, kinematics, filter, IAAC,
//! inverse kinematics, task), encode, each stage's timing and the telemetry push — from enabling
//! through tare, approach, contact and the force-controlled hold; and the mailbox poll beside
//! it, reading the emergencies of a drive that faults.
//!
//! A counting global allocator tallies allocations of the calling thread; the emulator behind
//! the link is not the engine, so counting pauses while a frame is inside it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, Timeouts};
use iaac_core::filter::Window;
use iaac_core::profile::{InlineProfile, Profile};
use iaac_engine::bringup::{BusConfig, SyncMode, bring_up};
use iaac_engine::bus::{FrameLink, LinkDriver, Transport, timed_by_the_link};
use iaac_engine::clock::monotonic_ns;
use iaac_engine::cycle::{
    Controller, CycleInputs, ExternalInput, FilterConfig, ForceSource, GuardAction, GuardConfig,
    Mode,
};
use iaac_engine::dc::DcLock;
use iaac_engine::emergency::{MailboxPoll, mailboxes};
use iaac_engine::engine::{decode, encode, exchange};
use iaac_engine::ring::{AxisGains, Command, ForceSample, latest_slot, telemetry_ring};
use iaac_engine::safety::BusStatus;
use iaac_engine::stage::{Stage, StageLaps};
use iaac_engine::stats::CycleStats;
use iaac_engine::task::Task;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static PAUSED: Cell<bool> = const { Cell::new(false) };
}

struct Counting;

fn count() {
    let _ = PAUSED.try_with(|p| {
        if !p.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: defers every operation to the system allocator; only counts on the side.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The emulator with allocation counting paused while it handles a frame.
struct Paused(Box<dyn FrameLink>);

impl FrameLink for Paused {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        PAUSED.with(|p| p.set(true));
        let ok = self.0.exchange(frame);
        PAUSED.with(|p| p.set(false));
        ok
    }
    fn advance(&mut self, ns: u64) {
        PAUSED.with(|p| p.set(true));
        self.0.advance(ns);
        PAUSED.with(|p| p.set(false));
    }
}

#[test]
fn the_cycle_does_not_allocate() {
    counted_cycles(ForceSource::EtherCat, false);
}

/// The same with the gain guard on, on a surface ten times stiffer than the gains were made
/// for: the estimate, the judgements, the searches for a lower ki or a higher b and their ramps
/// all run within the counted cycles.
#[test]
fn the_cycle_with_the_guard_acting_does_not_allocate() {
    counted_cycles(ForceSource::EtherCat, true);
}

/// The same with the force from an external source: the slot's read every cycle (and, on the
/// source's side, its publication — wait-free too) included in the count.
#[test]
fn the_cycle_on_an_external_source_does_not_allocate() {
    counted_cycles(ForceSource::External, false);
}

/// 2500 counted cycles through contact and the force-controlled hold on `source`; the
/// external source publishes what the EtherCAT sensor read, so both runs make contact.
fn counted_cycles(source: ForceSource, guard: bool) {
    let mut cfg = common::config(Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap());
    cfg.cycle.force_source = source;
    let mut sim = common::Sim::default();
    if guard {
        cfg.cycle.filter = FilterConfig::Fir {
            cutoff_hz: 50.0,
            taps: 15,
            window: Window::Hamming,
        };
        cfg.cycle.guard = GuardConfig {
            enabled: true,
            fraction: 0.5,
            b_ratio: 10.0,
            check_period_s: 0.01,
            ramp_s: 0.05,
            oscillation_rms: 0.5,
            oscillation_persist_s: 0.5,
            loop_delay: 1,
        };
        sim.ke = 270_000.0;
        sim.counts_per_rev = Some(1 << 24);
    }
    if source == ForceSource::External {
        cfg.cycle.safety.source_max_age_ns = Some(5_000_000);
    }
    let (mut publish, mut slot) = latest_slot::<ForceSample>();
    let (Transport::InProcess(make), _end) = sim.transport() else {
        unreachable!()
    };
    let storage = PduStorage::<16, { PduStorage::element_size(1100) }>::new();
    let (tx, rx, pdu_loop) = storage.try_split().unwrap();
    let timeouts = Timeouts {
        eeprom: Duration::from_secs(1),
        mailbox_response: Duration::from_secs(5),
        ..Timeouts::default()
    };
    let md = MainDevice::new(
        pdu_loop,
        // As the engine builds it: no ethercrab PDU timer in the cycle (whose registration with
        // async-io's reactor could allocate when the reactor's thread falls behind).
        timed_by_the_link(timeouts),
        MainDeviceConfig {
            dc_static_sync_iterations: 0,
            ..MainDeviceConfig::default()
        },
    );
    let mut driver = LinkDriver::new(tx, rx, Box::new(Paused(make())), 50_000);
    let (group, layout) = bring_up(&mut driver, &md, &BusConfig::default(), 1_000_000).unwrap();
    let mut ctl = Controller::new(cfg.cycle.clone(), layout.scales, cfg.task.clone()).unwrap();
    let mut stats = CycleStats::new(1_000_000);
    let mut laps = StageLaps::new();
    let (mut telemetry, mut drain) = telemetry_ring(1 << 14).unwrap();
    let mut inputs = CycleInputs::default();
    let mut cycle = 0u64;
    // DC-synchronous (the default): the lock's update is part of the counted cycle.
    assert_eq!(group.sync(), SyncMode::Dc);
    let mut lock = layout.dc.map(|d| DcLock::new(1_000_000, d.shift_ns));
    let mut adjust = 0i64;
    let mut one = |ctl: &mut Controller| {
        laps.start(monotonic_ns());
        driver.advance(1_000_000u64.saturating_add_signed(adjust));
        let mut dc_time = None;
        inputs.bus = exchange(&mut driver, &md, &group, &layout, &mut stats, &mut dc_time);
        assert_eq!(inputs.bus, BusStatus::Ok);
        if let (Some(l), Some(t)) = (&mut lock, dc_time) {
            adjust = l.update(t, 0, 0);
        }
        laps.lap(Stage::Exchange);
        decode(&md, &group, &layout, &mut inputs);
        laps.lap(Stage::Decode);
        // CLOCK_MONOTONIC of this cycle's wake, on a test clock starting at 1 s.
        let wake_ns = 1_000_000_000 + cycle * 1_000_000;
        publish.publish(
            wake_ns,
            ForceSample {
                wrench: layout.scales.wrench(&inputs.sensor.counts),
                counter: cycle,
                status: 0,
            },
        );
        let s = slot.latest();
        inputs.external = ExternalInput {
            publications: s.seq,
            stamp_ns: s.time_ns,
            wake_ns,
            sample: s.value,
        };
        let r = ctl.step_timed(cycle * 1_000_000, cycle, &inputs, &mut laps);
        encode(&md, &group, &layout, &r.outputs);
        laps.lap(Stage::Encode);
        stats.record_stages(&laps);
        if cycle.is_multiple_of(10) {
            // The engine publishes its statistics every few cycles.
            std::hint::black_box(stats.snapshot());
        }
        telemetry.push(&r.sample);
        cycle += 1;
    };
    // Warm-up: first uses (thread-locals, lazily built tables) happen once.
    for _ in 0..50 {
        one(&mut ctl);
    }
    // Live commands during the counted cycles: their transitions (fd's ramp, a profile blended
    // in, the gains moving) run every cycle after them, and the state is read every cycle.
    let profile = InlineProfile::new(&Profile::sinusoid(5.0, 1.0, 0.5, 0.0).unwrap()).unwrap();
    let gains = AxisGains {
        m: 1.0,
        b: 300.0,
        k: 0.0,
        ki: 20.0,
        u_max: 50.0,
    };
    let before = ALLOCATIONS.with(Cell::get);
    for i in 0..2500 {
        match i {
            1200 => ctl.command(Command::SetForce {
                fd: [0.0, 0.0, 6.0, 0.0, 0.0, 0.0],
            }),
            1300 => ctl.command(Command::SetGains { axis: 2, gains }),
            1900 => ctl.command(Command::SetForceProfile { axis: 2, profile }),
            _ => {}
        }
        std::hint::black_box(ctl.state());
        one(&mut ctl);
    }
    let made = ALLOCATIONS.with(Cell::get) - before;
    assert_eq!(made, 0, "allocations in 2500 cycles");
    // The counted cycles covered the whole force-controlled path.
    assert_eq!(ctl.mode(), Mode::Running);
    assert!(
        ctl.contact_ns().is_some(),
        "contact made within the counted cycles"
    );
    assert!(ctl.stop_record().is_none(), "{:?}", ctl.stop_record());
    if guard {
        let events: Vec<_> = ctl.guard_events().map(|e| e.action).collect();
        assert!(
            events.contains(&GuardAction::RaiseB),
            "the guard acted within the counted cycles: {events:?}"
        );
    }
    assert!(drain.len() >= 2500);
    drain.pop();
}

#[test]
fn the_mailbox_poll_does_not_allocate_when_it_reads_emergencies() {
    // The elbow drive faults 0.5 s of bus time in (bring-up takes about 0.15 s of it), then is
    // reset by the engine's enabler: an emergency each way, read within the counted cycles.
    let cfg = common::config(Task::paper_surface(5.0, 0.01, -0.02, 1.0).unwrap());
    let sim = common::Sim {
        faults: vec![common::Scheduled {
            device: 3,
            at_ns: 500_000_000,
            fault: ecat_sim::AppFault::DriveFault { code: 0x8611 },
        }],
        ..common::Sim::default()
    };
    let (Transport::InProcess(make), _end) = sim.transport() else {
        unreachable!()
    };
    let storage = PduStorage::<16, { PduStorage::element_size(1100) }>::new();
    let (tx, rx, pdu_loop) = storage.try_split().unwrap();
    let md = MainDevice::new(
        pdu_loop,
        timed_by_the_link(Timeouts::default()),
        MainDeviceConfig {
            dc_static_sync_iterations: 0,
            ..MainDeviceConfig::default()
        },
    );
    let mut driver = LinkDriver::new(tx, rx, Box::new(Paused(make())), 50_000);
    let (group, layout) = bring_up(&mut driver, &md, &BusConfig::default(), 1_000_000).unwrap();
    let found = mailboxes(&mut driver, &md, &group, &layout, Duration::from_secs(1));
    assert_eq!(found.len(), 8, "every device's mailbox out");
    let mut poll = MailboxPoll::new(found, 1_000_000);
    let mut ctl = Controller::new(cfg.cycle.clone(), layout.scales, cfg.task.clone()).unwrap();
    let mut stats = CycleStats::new(1_000_000);
    let mut inputs = CycleInputs::default();
    let mut in_poll = 0;
    for cycle in 0..1500u64 {
        driver.advance(1_000_000);
        let mut dc_time = None;
        inputs.bus = exchange(&mut driver, &md, &group, &layout, &mut stats, &mut dc_time);
        decode(&md, &group, &layout, &mut inputs);
        let r = ctl.step(cycle * 1_000_000, cycle, &inputs);
        encode(&md, &group, &layout, &r.outputs);
        let before = ALLOCATIONS.with(Cell::get);
        poll.poll(&mut driver, &md, cycle, cycle * 1_000_000);
        in_poll += ALLOCATIONS.with(Cell::get) - before;
    }
    assert_eq!(in_poll, 0, "allocations in the poll");
    let codes: Vec<u16> = poll.events().iter().map(|e| e.emergency.code).collect();
    assert_eq!(codes.first(), Some(&0x8611), "{codes:?}");
    assert!(poll.events().iter().all(|e| e.position == 3));
}
