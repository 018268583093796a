//! The engine: the control cycle on its own thread, from bring-up to a bus left in INIT.
//!
//! [`Engine::start`] validates the configuration (before anything touches the bus), spawns the
//! cycle thread and returns the supervisor's handle: the command ring in, the telemetry ring and
//! the latest statistics out, and [`Engine::join`] for the [`RunReport`] (final statistics, the
//! stop reason, per-phase force errors, how the bus was left).
//!
//! On the thread: real-time options ([`crate::rt`]) if configured → ethercrab's PDU storage,
//! on the thread's stack (so several engines can run in one process) → bring-up to OP
//! ([`crate::bringup`]) → the cycle loop → after the controller finished (drives disabled), the
//! bus is taken OP → SAFE-OP → PRE-OP → INIT.
//!
//! The loop, per cycle: wait for the deadline (MonotonicClock: absolute deadlines in real time;
//! VirtualClock: lock-step, as fast as the machine goes, the link's time advancing one period per
//! cycle) → commands out of the ring → exchange (the outputs computed last cycle go out: the
//! one-sample delay of docs/design.md §2.4) → working-counter check → decode → [`Controller::step`] →
//! encode → telemetry into the ring → one step of the mailbox poll ([`crate::emergency`], after
//! the cycle's work). Each stage of that work is timed on `CLOCK_MONOTONIC` into the statistics
//! ([`crate::stage`]); the whole work is the sample's `busy_ns`. The supervisor heartbeat feeds
//! the safety monitor's watchdog. If the supervisor's handle is dropped, the engine shuts down
//! as if told to.

use std::future::Future;
use std::pin::Pin;
use std::task::{Context, Waker};
use std::thread::JoinHandle;
use std::time::Duration;

use ethercrab::{MainDevice, MainDeviceConfig, PduStorage, Timeouts};

use crate::bringup::{
    BusConfig, BusLayout, DC_STATIC_SYNC_ITERATIONS, OpGroup, SyncMode, bring_up,
};
use crate::bus::{CycleOutcome, FrameLink, LinkDriver, Transport, timed_by_the_link};
use crate::cia402::Progress;
use crate::clock::{CycleClock, MonotonicClock, Period, VirtualClock, monotonic_ns};
use crate::cycle::{
    Controller, CycleConfig, CycleInputs, CycleState, ExternalInput, ForceSource, PhaseStats,
    StopRecord,
};
use crate::dc::DcLock;
use crate::emergency::{EmergencyEvent, MailboxPoll};
use crate::rawlink::{RawLink, ReplyTimeouts};
use crate::ring::{
    Command, CommandReceiver, CommandSender, ForceSample, LatestReader, LatestWriter,
    TelemetryConsumer, TelemetryProducer, command_ring, latest_slot, telemetry_ring,
};
use crate::rt::RtOptions;
use crate::safety::BusStatus;
use crate::stage::{Stage, StageLaps};
use crate::stats::{CycleStats, StatsSnapshot};
use crate::task::Task;
use crate::{Error, JOINTS};

/// Frames ethercrab's PDU storage holds.
const MAX_FRAMES: usize = 16;
/// Bytes of one frame's PDU data (fits a standard MTU).
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

/// Which clock paces the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// Real time on `CLOCK_MONOTONIC`, sleeping to absolute deadlines.
    RealTime,
    /// Lock-step virtual time: deterministic, as fast as possible.
    Virtual,
}

/// Everything the engine needs, as plain Rust (the Python supervisor builds it from TOML).
///
/// Times the cycle judges (the supervisor watchdog, the stop ramps, the task's profiles) run on
/// the cycle's clock: on [`ClockMode::Virtual`] that is virtual time, which runs much faster
/// than the supervisor's, so a watchdog there only makes sense for a supervisor that is silent
/// on purpose (the tests) — leave `safety.watchdog_ns` at `None` for virtual runs driven by a
/// real-time supervisor. The stuck-sensor count (`safety.stuck_samples`) is in cycles; at rates
/// above the sensor's own it must exceed the number of cycles each sample is repeated.
#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// The cycle (period, arm, gains, filter, sensor, limits, safety).
    pub cycle: CycleConfig,
    /// The task.
    pub task: Task,
    /// The expected bus.
    pub bus: BusConfig,
    /// The clock.
    pub clock: ClockMode,
    /// Real-time options for the cycle thread (`None`: leave it as spawned).
    pub rt: Option<RtOptions>,
    /// Telemetry ring capacity, samples.
    pub telemetry_capacity: usize,
    /// Command ring capacity.
    pub command_capacity: usize,
    /// Stop after this many cycles (the run's duration: a controlled stop recorded as
    /// [`crate::cycle::StopReason::Duration`]); `None` for no bound.
    pub max_cycles: Option<u64>,
    /// Link time per frame during bring-up, ns (a virtual-clock link advances by it).
    pub bringup_frame_ns: u64,
    /// Statistics are published every this many cycles (≥ 1).
    pub stats_every: u64,
}

pub use crate::clock::MAX_RATE_HZ;

impl EngineConfig {
    /// Checks the whole configuration: everything [`Engine::start`] would refuse before it
    /// spawns the cycle thread (the cycle, the period's encoding, the rings, the real-time
    /// options as far as they can be judged without asking the kernel), nothing started.
    ///
    /// # Errors
    /// The first refused parameter, by name.
    pub fn validate(&self) -> crate::Result<()> {
        self.cycle.validate()?;
        crate::bringup::interpolation_period(self.cycle.period_ns)?;
        crate::ring::check_capacity(self.telemetry_capacity)?;
        crate::ring::check_capacity(self.command_capacity)?;
        if let Some(rt) = &self.rt {
            rt.check()?;
        }
        crate::error::in_range_u64("stats_every", self.stats_every, 1, u64::MAX, "at least 1")?;
        if self.bus.op_timeout_cycles == 0 {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "bus.op_timeout_cycles",
                value: 0.0,
                allowed: "at least 1 cycle",
            }));
        }
        if self.cycle.force_source == ForceSource::External && self.clock == ClockMode::Virtual {
            return Err(Error::Core(iaac_core::Error::Conflict {
                parameter: "force_source",
                other: "clock",
                reason: "an external source's sample age cannot be judged against virtual time",
            }));
        }
        Ok(())
    }
}

/// How the bus was left.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusFinal {
    /// Every device in INIT.
    Init,
    /// The way down failed at this step; the devices' SM watchdogs make their outputs safe.
    Failed {
        /// The state that was not reached.
        state: &'static str,
        /// What ethercrab reported.
        detail: String,
    },
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Why and how the cycle stopped (`None` only if it ran out of cycles without a stop).
    pub stop: Option<StopRecord>,
    /// How the drives' final disable went.
    pub disable: Option<Progress>,
    /// Cycle statistics.
    pub stats: StatsSnapshot,
    /// Force-error statistics per task phase.
    pub phases: Vec<PhaseStats>,
    /// Bus time of the detected contact, ns since the first cycle.
    pub contact_ns: Option<u64>,
    /// The tare (sensor frame, N and N·m).
    pub bias: [f64; 6],
    /// Telemetry samples dropped because the ring was full.
    pub telemetry_dropped: u64,
    /// Inverse-kinematics failures.
    pub ik_failures: u64,
    /// What the reference limit and the fd clamp did, and the gain changes the cycle refused.
    pub limits: crate::cycle::LimitCounts,
    /// The gain guard's changes (the first [`crate::cycle::MAX_GUARD_EVENTS`]), in order.
    pub guard_events: Vec<crate::cycle::GuardEvent>,
    /// How many changes the guard made in all.
    pub guard_event_count: u32,
    /// The working counter a healthy cycle returns.
    pub expected_wkc: u16,
    /// The interpolation period written to the drives (value, power of ten).
    pub interpolation: (u8, i8),
    /// How the drives were synchronised.
    pub sync: SyncMode,
    /// The devices that had left their state with an error when the cycle ended (AL status bit
    /// 4), with their AL status code — e.g. a drive's fatal sync error (0x002C) or SM watchdog
    /// (0x001B). Read after the cycle, before the bus goes down.
    pub al_errors: Vec<AlError>,
    /// DC mode: the exchange's shift after SYNC0 and the drives' system time difference at
    /// bring-up (the cycle's deviation and the frames after SYNC0 are in `stats`).
    pub dc: Option<crate::bringup::DcBringUp>,
    /// The CoE emergencies the devices sent (the first
    /// [`crate::emergency::MAX_EMERGENCY_EVENTS`]): those set aside during bring-up (bus time
    /// 0), then those the mailbox poll read, in order.
    pub emergencies: Vec<EmergencyEvent>,
    /// How many emergencies were read in all.
    pub emergency_count: u32,
    /// How the bus was left.
    pub bus_final: BusFinal,
}

/// The supervisor's handle on a running engine.
pub struct Engine {
    commands: CommandSender,
    telemetry: TelemetryConsumer,
    stats: LatestReader<StatsSnapshot>,
    state: LatestReader<CycleState>,
    thread: Option<JoinHandle<crate::Result<RunReport>>>,
}

struct Rings {
    telemetry: TelemetryProducer,
    commands: CommandReceiver,
    stats: LatestWriter<StatsSnapshot>,
    state: LatestWriter<CycleState>,
    force: Option<LatestReader<ForceSample>>,
}

impl Engine {
    /// Validates `config` and starts the cycle thread on `transport`, with the force from the
    /// EtherCAT sensor.
    ///
    /// # Errors
    /// A refused configuration (nothing was started; [`ForceSource::External`] is refused
    /// here, it needs [`Engine::start_with_source`]), or [`Error::Thread`] if the thread could
    /// not be spawned.
    pub fn start(config: EngineConfig, transport: Transport) -> crate::Result<Self> {
        Self::spawn(config, transport, None)
    }

    /// As [`Engine::start`], with the force from an external source: the cycle reads the
    /// newest sample of `source` (the reading end of a [`latest_slot`] whose writer the
    /// source's thread keeps; stamps on `CLOCK_MONOTONIC`) every cycle.
    ///
    /// # Errors
    /// As [`Engine::start`]; a configuration without [`ForceSource::External`] is refused.
    pub fn start_with_source(
        config: EngineConfig,
        transport: Transport,
        source: LatestReader<ForceSample>,
    ) -> crate::Result<Self> {
        Self::spawn(config, transport, Some(source))
    }

    fn spawn(
        config: EngineConfig,
        transport: Transport,
        force: Option<LatestReader<ForceSample>>,
    ) -> crate::Result<Self> {
        config.validate()?;
        let external = config.cycle.force_source == ForceSource::External;
        if external != force.is_some() {
            return Err(Error::Core(iaac_core::Error::Conflict {
                parameter: "force_source",
                other: "source",
                reason: if external {
                    "an external force source needs its slot (Engine::start_with_source)"
                } else {
                    "a source slot is read only with force_source = external"
                },
            }));
        }
        let (tele_tx, tele_rx) = telemetry_ring(config.telemetry_capacity)?;
        let (cmd_tx, cmd_rx) = command_ring(config.command_capacity)?;
        let (stats_w, stats_r) = latest_slot::<StatsSnapshot>();
        let (state_w, state_r) = latest_slot::<CycleState>();
        let rings = Rings {
            telemetry: tele_tx,
            commands: cmd_rx,
            stats: stats_w,
            state: state_w,
            force,
        };
        let thread = std::thread::Builder::new()
            .name("iaac-cycle".into())
            .spawn(move || run(config, transport, rings))
            .map_err(|e| Error::Thread {
                detail: e.to_string(),
            })?;
        Ok(Self {
            commands: cmd_tx,
            telemetry: tele_rx,
            stats: stats_r,
            state: state_r,
            thread: Some(thread),
        })
    }

    /// Sends a command (validated here, so the cycle only sees well-formed ones).
    ///
    /// # Errors
    /// The command's own check, or [`Error::RingFull`].
    pub fn send(&mut self, command: Command) -> crate::Result<()> {
        command.check()?;
        self.commands.send(command)
    }

    /// The telemetry ring's consumer end.
    pub fn telemetry(&mut self) -> &mut TelemetryConsumer {
        &mut self.telemetry
    }

    /// The newest published statistics.
    pub fn stats(&mut self) -> StatsSnapshot {
        self.stats.latest().value
    }

    /// Where the cycle stands (mode, pause, phase progress), as of its newest cycle: published
    /// every cycle, wait-free on both sides (the default before the first cycle).
    pub fn state(&mut self) -> CycleState {
        self.state.latest().value
    }

    /// Whether the cycle thread has ended.
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Waits for the cycle thread and returns its report, with the telemetry ring (still holding
    /// what was not drained).
    ///
    /// # Errors
    /// What stopped the engine before its cycle ran (bring-up, configuration), or
    /// [`Error::Thread`] if the thread panicked.
    pub fn join(mut self) -> crate::Result<(RunReport, TelemetryConsumer)> {
        let thread = self.thread.take().ok_or_else(|| Error::Thread {
            detail: "already joined".into(),
        })?;
        let report = thread.join().map_err(|_| Error::Thread {
            detail: "the cycle thread panicked".into(),
        })??;
        Ok((report, self.telemetry))
    }
}

/// Starts async-io's reactor thread before the cycle thread becomes real-time.
///
/// The cycle registers no timer ([`timed_by_the_link`]), but bring-up does (ethercrab's state
/// polls and its mailbox and EEPROM time-outs, `async_io::Timer`s under its `std` feature), and
/// the first timer starts the reactor's helper thread, `async-io`. Started from the cycle thread
/// after it took SCHED_FIFO, that thread inherited the cycle's priority and CPUs: a second
/// thread at the cycle's priority on its CPU, which FIFO would not preempt at a deadline (seen
/// with ftrace at 8 kHz while PDU timers still ran in the cycle: a switch to it after every
/// exchange). It is started at normal priority and, see [`start_timer_reactor_off`], off the
/// cycle's CPUs. The reactor is one per process: a second engine finds it running.
fn start_timer_reactor() {
    let mut timer = async_io::Timer::after(Duration::from_secs(3600));
    let mut cx = Context::from_waker(Waker::noop());
    // Registering the timer starts the reactor; dropping it deregisters the timer.
    let _ = Pin::new(&mut timer).poll(&mut cx);
}

/// Starts the timer reactor ([`start_timer_reactor`]) from this thread standing on the CPUs
/// other than `cycle_cpus`, so the reactor's thread, which inherits them, never runs on the
/// cycle's: a normal thread there can delay the cycle's wake-ups (this kernel does not preempt
/// everywhere in kernel code), which is why README asks for the cycle's CPU to be isolated. On
/// the cycle's CPUs only when they are all the process may use.
fn start_timer_reactor_off(cycle_cpus: Option<&[usize]>) -> crate::Result<()> {
    if let Some(cycle) = cycle_cpus {
        let others: Vec<usize> = crate::rt::affinity()?
            .into_iter()
            .filter(|c| !cycle.contains(c))
            .collect();
        if !others.is_empty() {
            crate::rt::set_affinity(&others)?;
        }
    }
    start_timer_reactor();
    Ok(())
}

fn run(config: EngineConfig, transport: Transport, rings: Rings) -> crate::Result<RunReport> {
    if let Some(rt) = &config.rt {
        start_timer_reactor_off(rt.cpus.as_deref())?;
        crate::rt::apply(rt)?;
    }
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let (tx, rx, pdu_loop) = storage.try_split().map_err(|()| Error::Thread {
        detail: "PDU storage already split".into(),
    })?;
    // A raw socket waits for a cyclic reply up to the configured PDU time-out, else ¾ of the
    // period (so a lost frame costs one cycle); bring-up frames up to ethercrab's PDU time-out.
    let cyclic_reply = config.bus.timeouts.map_or(
        Duration::from_nanos((config.cycle.period_ns * 3 / 4).max(100_000)),
        |t| t.pdu,
    );
    let timeouts = config.bus.timeouts.unwrap_or(match transport {
        Transport::InProcess(_) => Timeouts {
            state_transition: config.bus.state_transition(),
            pdu: Duration::from_secs(1),
            eeprom: Duration::from_secs(1),
            wait_loop_delay: Duration::ZERO,
            mailbox_echo: Duration::from_secs(1),
            mailbox_response: Duration::from_secs(5),
        },
        Transport::RawSocket { .. } => config.bus.raw_socket_timeouts(),
    });
    // Free run: the drives run on the cycle's frames (CSP with the interpolation period), no
    // drift compensation; DC: ethercrab's static drift compensation at discovery.
    let md_config = MainDeviceConfig {
        dc_static_sync_iterations: match config.bus.sync {
            SyncMode::Dc => DC_STATIC_SYNC_ITERATIONS,
            SyncMode::FreeRun => 0,
        },
        ..MainDeviceConfig::default()
    };
    let md = MainDevice::new(pdu_loop, timed_by_the_link(timeouts), md_config);
    // On real time the line runs on its own clock (a network card, or the emulator on its real
    // clock): the DC lock moves the wake-ups. A link on virtual time is where the engine
    // advances it: the lock moves that time too (see `session`).
    let slew_wakeups = config.clock == ClockMode::RealTime;
    let mut config = config;
    config.bus.host_epoch = matches!(transport, Transport::RawSocket { .. });
    let link: Box<dyn FrameLink> = match transport {
        Transport::InProcess(make) => make(),
        Transport::RawSocket { interface } => {
            let reply = ReplyTimeouts {
                bringup: timeouts.pdu,
                cyclic: cyclic_reply,
            };
            Box::new(RawLink::open(&interface, reply).map_err(|e| Error::Bus {
                during: "opening the network interface",
                detail: format!("{interface}: {e}"),
            })?)
        }
    };
    let mut driver = LinkDriver::new(tx, rx, link, config.bringup_frame_ns);
    session(&mut driver, &md, config, rings, slew_wakeups)
}

enum Clock {
    Real(MonotonicClock),
    Virtual(VirtualClock),
}

impl Clock {
    fn wait(&mut self) -> crate::clock::Tick {
        match self {
            Self::Real(c) => c.wait(),
            Self::Virtual(c) => c.wait(),
        }
    }

    /// Moves the next deadlines (the DC lock); a virtual clock's deadlines stay, its link's
    /// time takes the correction instead.
    fn slew(&mut self, ns: i64) {
        if let Self::Real(c) = self {
            c.slew(ns);
        }
    }
}

fn session(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    config: EngineConfig,
    mut rings: Rings,
    slew_wakeups: bool,
) -> crate::Result<RunReport> {
    let period = Period::from_nanos(config.cycle.period_ns)?;
    let period_ns = period.as_nanos();
    let (group, layout) = bring_up(driver, md, &config.bus, period_ns)?;
    let mut ctl = Controller::new(config.cycle.clone(), layout.scales, config.task.clone())?;
    let budget = Duration::from_millis(config.bus.step_timeout_ms);
    let mut poll = MailboxPoll::new(
        crate::emergency::mailboxes(driver, md, &group, &layout, budget),
        period_ns,
    );
    poll.note_set_aside(&driver.take_set_aside());
    driver.set_cyclic(true);
    let mut clock = match config.clock {
        ClockMode::RealTime => Clock::Real(MonotonicClock::new(period)?),
        ClockMode::Virtual => Clock::Virtual(VirtualClock::new(period)),
    };
    // Ticks are relative to the clock's start; an external sample is stamped on
    // CLOCK_MONOTONIC (an external source runs on the real-time clock only, see validate).
    let mut stats = CycleStats::new(period_ns);
    let mut laps = StageLaps::new();
    let mut inputs = CycleInputs::default();
    let mut start_ns = None;
    let mut shutdown_sent = false;
    let mut cycles = 0u64;
    let mut last_wake_ns = None;
    let mut dc_lock = layout.dc.map(|d| DcLock::new(period_ns, d.shift_ns));
    let mut dc_adjust = 0i64;
    let mut last_now: u64;
    loop {
        let tick = clock.wait();
        laps.start(monotonic_ns());
        // The clock's start on CLOCK_MONOTONIC, as of this tick (the DC lock moves it).
        let clock_origin_ns = match &clock {
            Clock::Real(c) => c.start_monotonic_ns(),
            Clock::Virtual(_) => 0,
        };
        stats.record(&tick);
        let start = *start_ns.get_or_insert(tick.deadline_ns);
        let now = tick.deadline_ns - start;
        last_now = now;
        // A wake-to-wake interval far beyond the period: the thread stood still (a host stall).
        if let Some(last) = last_wake_ns.replace(tick.wake_ns) {
            let beyond = tick.wake_ns.saturating_sub(last).saturating_sub(period_ns);
            if beyond > period_ns * crate::cycle::STALL_MIN_PERIODS {
                ctl.note_stall(now, beyond);
            }
        }
        if let Some(force) = &mut rings.force {
            let s = force.latest();
            inputs.external = ExternalInput {
                publications: s.seq,
                stamp_ns: s.time_ns,
                wake_ns: clock_origin_ns + tick.wake_ns,
                sample: s.value,
            };
        }
        // Commands: the controller sees them at the start of the cycle.
        while let Some(c) = rings.commands.try_recv() {
            ctl.command(c);
        }
        let bound = config.max_cycles.is_some_and(|m| cycles >= m);
        if bound && !shutdown_sent {
            ctl.reach_duration();
            shutdown_sent = true;
        } else if rings.commands.is_abandoned() && !shutdown_sent {
            ctl.command(Command::Shutdown);
            shutdown_sent = true;
        }
        // Lock-step: the link's time moves with the cycle's, one period per cycle and the
        // deadlines missed too (no-op on real links).
        // In DC mode the lock's correction moves this cycle's exchange onto its place after
        // SYNC0: on the link's time (in-process; a network card's link ignores it) or on the
        // wake-ups (a network card).
        driver.advance(
            period_ns
                .saturating_mul(1 + tick.missed)
                .saturating_add_signed(dc_adjust),
        );
        if let Clock::Real(_) = clock {
            // The reply is of use until ¾ of the period after this cycle's deadline: the last
            // quarter is the cycle's own work after the exchange, so a lost frame costs this
            // cycle and not the next deadline as well.
            driver.reply_by(clock_origin_ns + tick.deadline_ns + period_ns * 3 / 4);
        }
        let mut dc_time = None;
        laps.mark();
        inputs.bus = exchange(driver, md, &group, &layout, &mut stats, &mut dc_time);
        let mut after_sync0 = false;
        let dc_offset = match (&mut dc_lock, dc_time) {
            (Some(lock), Some(t)) => {
                let before = lock.frames_after_sync0();
                let late = tick.wake_ns.saturating_sub(tick.deadline_ns);
                dc_adjust = lock.update(t, late, tick.missed);
                after_sync0 = lock.frames_after_sync0() > before;
                if slew_wakeups {
                    clock.slew(dc_adjust);
                }
                stats.record_dc(lock.offset_max_ns(), lock.frames_after_sync0());
                lock.offset_ns()
            }
            _ => {
                dc_adjust = 0;
                0
            }
        };
        inputs.late_replies = driver.take_late_replies();
        stats.record_late_replies(inputs.late_replies.count, inputs.late_replies.max_after_ns);
        laps.lap(Stage::Exchange);
        if inputs.bus == BusStatus::Ok {
            decode(md, &group, &layout, &mut inputs);
        }
        laps.lap(Stage::Decode);
        let result = ctl.step_timed(now, tick.cycle, &inputs, &mut laps);
        encode(md, &group, &layout, &result.outputs);
        laps.lap(Stage::Encode);
        stats.record_stages(&laps);
        let mut sample = result.sample;
        sample.wake_ns = tick.wake_ns.saturating_sub(start);
        sample.missed = tick.missed.min(u64::from(u32::MAX)) as u32;
        sample.busy_ns = laps.work_ns();
        sample.dc_offset_ns = dc_offset;
        if after_sync0 {
            sample.faults |= iaac_proto::FaultFlags::AFTER_SYNC0.bits();
        }
        rings.telemetry.push(&sample);
        rings.state.publish(now, ctl.state());
        poll.poll(driver, md, tick.cycle, now);
        cycles += 1;
        if cycles.is_multiple_of(config.stats_every) {
            rings.stats.publish(now, stats.snapshot());
        }
        if ctl.finished() {
            break;
        }
    }
    rings.stats.publish(0, stats.snapshot());
    driver.set_cyclic(false);
    poll.sweep(driver, md, last_now);
    let group_sync = group.sync();
    let al_errors = match &group {
        OpGroup::FreeRun(g) => read_al_errors(driver, md, g, &config.bus),
        OpGroup::Dc(g) => read_al_errors(driver, md, g, &config.bus),
    };
    let bus_final = match group {
        OpGroup::FreeRun(g) => bring_down(driver, md, g, &config.bus),
        OpGroup::Dc(g) => bring_down(driver, md, g, &config.bus),
    };
    Ok(RunReport {
        stop: ctl.stop_record(),
        disable: ctl.disable_result(),
        stats: stats.snapshot(),
        phases: ctl.phase_stats().to_vec(),
        contact_ns: ctl.contact_ns(),
        bias: ctl.bias(),
        telemetry_dropped: rings.telemetry.dropped(),
        ik_failures: ctl.ik_failures(),
        limits: ctl.limit_counts(),
        guard_events: ctl.guard_events().collect(),
        guard_event_count: ctl.guard_event_count(),
        expected_wkc: layout.expected_wkc,
        interpolation: layout.interpolation,
        sync: group_sync,
        dc: layout.dc,
        al_errors,
        emergencies: poll.events().to_vec(),
        emergency_count: poll.count(),
        bus_final,
    })
}

/// One exchange and its working-counter check (a lost frame or a wrong working counter is
/// counted in `stats`); in DC mode `dc_time` gets the reference clock's system time as the
/// frame passed it. Allocation-free on an in-process link.
pub fn exchange(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    group: &OpGroup,
    layout: &BusLayout,
    stats: &mut CycleStats,
    dc_time: &mut Option<u64>,
) -> BusStatus {
    let out = driver.cycle(group.exchange(md));
    if let CycleOutcome::Done(Ok(r)) = &out {
        *dc_time = r.dc_system_time;
    }
    match out {
        CycleOutcome::Done(Ok(r)) if r.working_counter == layout.expected_wkc => BusStatus::Ok,
        CycleOutcome::Done(Ok(r)) => {
            stats.record_wkc_error();
            BusStatus::WkcError {
                wkc: r.working_counter,
                expected: layout.expected_wkc,
            }
        }
        CycleOutcome::Done(Err(_)) | CycleOutcome::Lost => {
            stats.record_lost_frame();
            BusStatus::FrameLost
        }
    }
}

/// Decodes every device's inputs into `inputs` (called only after a good exchange).
pub fn decode(md: &MainDevice<'_>, group: &OpGroup, layout: &BusLayout, inputs: &mut CycleInputs) {
    for j in 0..JOINTS {
        if let Ok(sd) = group.subdevice(md, layout.drive_index[j]) {
            inputs.drives[j] = layout.drives[j].decode(&sd.inputs_raw());
        }
    }
    if let Ok(sd) = group.subdevice(md, layout.sensor_index) {
        inputs.sensor = layout.sensor.decode(&sd.inputs_raw());
    }
}

/// Encodes the controller's outputs into the drives' images for the next exchange.
pub fn encode(
    md: &MainDevice<'_>,
    group: &OpGroup,
    layout: &BusLayout,
    outputs: &crate::cycle::CycleOutputs,
) {
    for j in 0..JOINTS {
        if let Ok(sd) = group.subdevice(md, layout.drive_index[j]) {
            layout.drives[j].encode(
                &mut sd.outputs_raw_mut(),
                outputs.controlword[j],
                outputs.target[j],
            );
        }
    }
}

/// A device in an error state, read back after the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AlError {
    /// Line position, 0-based.
    pub position: usize,
    /// The AL state it shows (1 INIT, 2 PRE-OP, 4 SAFE-OP, 8 OP).
    pub state: u8,
    /// AL status code (0x0134), ETG.1000.6's (`iaac_proto::ethercat::al_status`).
    pub code: u16,
}

/// Every device's AL status (0x0130) and code (0x0134), for those with the error flag set; a
/// device that does not answer is left out (the bring-down reports the bus).
fn read_al_errors<DC>(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    group: &ethercrab::SubDeviceGroup<
        { crate::bringup::MAX_SUBDEVICES },
        { crate::bringup::PDI_LEN },
        ethercrab::DefaultLock,
        ethercrab::subdevice_group::Op,
        DC,
    >,
    bus: &BusConfig,
) -> Vec<AlError> {
    let read = async {
        let mut out = Vec::new();
        for (position, sd) in group.iter(md).enumerate() {
            let Ok(status) = sd
                .register_read::<u16>(ethercrab::RegisterAddress::AlStatus)
                .await
            else {
                continue;
            };
            if status & 0x0010 == 0 {
                continue;
            }
            if let Ok(code) = sd
                .register_read::<u16>(ethercrab::RegisterAddress::AlStatusCode)
                .await
            {
                out.push(AlError {
                    position,
                    state: (status & 0x0F) as u8,
                    code,
                });
            }
        }
        out
    };
    driver
        .block_on(read, Duration::from_millis(bus.step_timeout_ms))
        .unwrap_or_default()
}

/// OP → SAFE-OP → PRE-OP → INIT, each within the bus step budget.
fn bring_down<DC>(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    group: ethercrab::SubDeviceGroup<
        { crate::bringup::MAX_SUBDEVICES },
        { crate::bringup::PDI_LEN },
        ethercrab::DefaultLock,
        ethercrab::subdevice_group::Op,
        DC,
    >,
    bus: &BusConfig,
) -> BusFinal {
    let budget = Duration::from_millis(bus.step_timeout_ms);
    let fail = |state: &'static str, detail: String| BusFinal::Failed { state, detail };
    let group = match driver.block_on(group.into_safe_op(md), budget) {
        Ok(Ok(g)) => g,
        Ok(Err(e)) => return fail("SAFE-OP", e.to_string()),
        Err(why) => return fail("SAFE-OP", why.to_string()),
    };
    let group = match driver.block_on(group.into_pre_op(md), budget) {
        Ok(Ok(g)) => g,
        Ok(Err(e)) => return fail("PRE-OP", e.to_string()),
        Err(why) => return fail("PRE-OP", why.to_string()),
    };
    match driver.block_on(group.into_init(md), budget) {
        Ok(Ok(_)) => BusFinal::Init,
        Ok(Err(e)) => fail("INIT", e.to_string()),
        Err(why) => fail("INIT", why.to_string()),
    }
}
