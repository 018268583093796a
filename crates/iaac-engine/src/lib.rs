//! # iaac-engine
//!
//! The iaac real-time engine: ethercrab as the EtherCAT MainDevice, the bus brought up to OP,
//! and integral adaptive admittance control of the 7-DOF arm in a cycle on its own thread.
//!
//! The engine proper:
//!
//! - [`bus`]: how the engine reaches the bus — a [`bus::FrameLink`] answering frames in-process
//!   (the emulator, plugged in by whoever composes the crates; the engine never depends on it),
//!   driven lock-step on the cycle thread, or a Linux raw socket ([`rawlink`]) driven the same
//!   way;
//! - [`bringup`]: discovery, identities, CSP and the interpolation period by SDO in PRE-OP, the
//!   PDO mapping and unit scales read by CoE, SAFE-OP, OP with valid outputs;
//! - [`pdi`]: the process images laid out from that mapping, decoded and encoded per cycle;
//! - [`task`]: a task as phases (approach until contact, hold a force, move along a line);
//! - [`cycle`]: one control cycle as a [`cycle::Controller`] — safety, kinematics, wrench to the
//!   task frame, filter, IAAC, inverse kinematics with limits, CSP targets, telemetry, and the
//!   stop reactions;
//! - [`emergency`]: the devices' CoE emergencies, read by a mailbox poll beside the cycle and
//!   recorded with their device and bus time in the run's report;
//! - [`engine`]: [`engine::Engine`], the thread that owns it all, with its configuration and
//!   [`engine::RunReport`].
//!
//! The runtime pieces they stand on, each usable alone:
//!
//! - [`clock`]: the cycle clock — real time on `CLOCK_MONOTONIC`, sleeping to absolute deadlines,
//!   with overrun detection, and a virtual lock-step clock for deterministic runs;
//! - [`rt`]: `SCHED_FIFO` priority, CPU affinity, timer slack and `mlockall` for the calling
//!   thread (iaac-proto's, which the emulator's serving thread uses too);
//! - [`stats`]: cycle statistics (period, jitter histogram, percentiles, overruns, lost frames,
//!   working-counter errors) without allocation per cycle;
//! - [`stage`]: the time of each stage of the cycle's work (exchange, decode, kinematics,
//!   filter, safety, setpoint, law, encode) and of the whole work, per cycle into fixed-bin
//!   statistics;
//! - [`histogram`]: the fixed-bin histogram with percentiles both keep;
//! - [`ring`]: the telemetry ring and the command ring between the cycle and the supervisor, and
//!   the latest-value slot for a second force source;
//! - [`limiter`]: the bound on the reference's speed and acceleration, whatever the law asks;
//! - [`safety`]: the safety monitor as pure per-cycle logic, from the cycle's inputs to a verdict;
//! - [`cia402`]: enabling CiA 402 drives from their statuswords (MainDevice side), on
//!   iaac-proto's CiA 402 words.
//!
//! ## How the runtime pieces fit together
//!
//! A sketch of one cycle on the virtual clock, without the bus (which the composition adds):
//!
//! ```
//! use iaac_engine::cia402::{DriveEnabler, Goal, Progress};
//! use iaac_engine::clock::{CycleClock, Period, VirtualClock};
//! use iaac_engine::ring::{Command, TelemetrySample, command_ring, latest_slot, telemetry_ring};
//! use iaac_engine::safety::{BusStatus, SafetyConfig, SafetyInputs, SafetyMonitor, Verdict};
//! use iaac_engine::stats::{CycleStats, StatsSnapshot};
//!
//! let period = Period::from_hz(1000.0)?;
//! let mut clock = VirtualClock::new(period);
//! let mut stats = CycleStats::new(period.as_nanos());
//! let (mut telemetry, mut drain) = telemetry_ring(4096)?;
//! let (mut send, mut commands) = command_ring(64)?;
//! let (mut publish_stats, mut read_stats) = latest_slot::<StatsSnapshot>();
//! let mut monitor = SafetyMonitor::new(SafetyConfig {
//!     max_lost_frames: 3,
//!     max_wkc_errors: 3,
//!     force_limit: [50.0, 50.0, 50.0, 5.0, 5.0, 5.0],
//!     sensor_range: [500.0, 500.0, 500.0, 20.0, 20.0, 20.0],
//!     stuck_samples: None,
//!     sensor_counter_timeout_cycles: None,
//!     joint_lower: [-2.8; 7],
//!     joint_upper: [2.8; 7],
//!     watchdog_ns: Some(200_000_000),
//!     source_max_age_ns: None,
//! })?;
//! let mut drives: [DriveEnabler; 7] = std::array::from_fn(|_| DriveEnabler::new(2000).unwrap());
//! drives.iter_mut().for_each(|d| d.set_goal(Goal::Enable));
//!
//! send.send(Command::Heartbeat { seq: 1 })?; // the supervisor side
//! let mut last_heartbeat_ns = 0;
//! for _ in 0..100 {
//!     let tick = clock.wait();
//!     stats.record(&tick);
//!     while let Some(command) = commands.try_recv() {
//!         if let Command::Heartbeat { .. } = command {
//!             last_heartbeat_ns = tick.deadline_ns;
//!         }
//!     }
//!     // ... exchange process data: here every drive answers "switch on disabled" ...
//!     let statuswords = [0x0250u16; 7];
//!     let steps = std::array::from_fn::<_, 7, _>(|j| drives[j].step(statuswords[j]));
//!     assert_eq!(Progress::combine(&steps), Progress::Pending);
//!     let verdict = monitor.check(&SafetyInputs {
//!         bus: BusStatus::Ok,
//!         statuswords,
//!         expect_enabled: false, // still enabling
//!         resetting_faults: true, // a drive in fault is reset by its enabler
//!         q: [0.0; 7],
//!         wrench_raw: [0.0; 6],
//!         wrench_fresh: true,
//!         sensor_counter: None,
//!         wrench: [0.0; 6],
//!         sensor_status: 0,
//!         heartbeat_age_ns: tick.deadline_ns - last_heartbeat_ns,
//!         source_age_ns: None,
//!         late_replies: Default::default(),
//!     });
//!     assert_eq!(verdict, Verdict::Ok);
//!     telemetry.push(&TelemetrySample {
//!         cycle: tick.cycle,
//!         time_ns: tick.deadline_ns,
//!         faults: monitor.flags().bits(),
//!         ..Default::default()
//!     });
//!     if tick.cycle % 50 == 0 {
//!         publish_stats.publish(tick.deadline_ns, stats.snapshot());
//!     }
//! }
//! assert_eq!(drain.len(), 100);
//! assert_eq!(read_stats.latest().value.cycles, 100);
//! # Ok::<(), iaac_engine::Error>(())
//! ```
//!
//! Nothing on a per-cycle path here allocates, locks, logs, blocks (apart from the clock's sleep to
//! its deadline, which is the point of it) or panics.
//!
//! ## Why these dependencies
//!
//! - **rtrb** (0.4) carries both rings. It is a maintained single-producer single-consumer ring
//!   whose `push` and `pop` are wait-free (one acquire load and one release store each, no CAS
//!   loop), allocates its storage once at construction and never after, and works on `Copy` items
//!   without `unsafe` in this crate. The cycle is the only producer of telemetry and the only
//!   consumer of commands, so SPSC is exactly the shape needed; an MPMC queue would add contention
//!   for nothing.
//! - **triple_buffer** (9) backs the latest-value slot. A triple buffer is wait-free for *both*
//!   the writer and the reader (one atomic swap each), which a seqlock is not (its reader retries
//!   while the writer is mid-write, so a writer preempted at the wrong moment stalls the cycle).
//!   The reader always sees the newest complete value, never a torn one, which is the contract a
//!   force sample with its timestamp needs.
//! - **libc** gives `clock_gettime`/`clock_nanosleep` with `TIMER_ABSTIME`, `sched_setscheduler`,
//!   `sched_setaffinity` and `mlockall`, which std does not expose.
//! - **thiserror** derives the typed error, as in iaac-core.
//! - **ethercrab** (0.7.1) is the MainDevice (docs/design.md §4); **futures-lite** (already in the tree
//!   through ethercrab's async-io) gives the parking `block_on` the cycle thread uses when a raw
//!   socket task, not the cycle itself, answers the frames.
//! - **iaac-core** and **nalgebra**: the law, filters, profiles and kinematics, on fixed-size
//!   types.
//! - **iaac-proto**: the words the engine shares with the devices — the CiA 402 objects,
//!   command words, statusword decoding ([`cia402::PowerState`]), the fault flags
//!   ([`safety::FaultFlags`]), the supervisor's [`ring::Command`] and the raw socket under
//!   [`rawlink`] — written once for the engine and the emulator, re-exported where the engine's
//!   API showed them before. It depends on iaac-core only: the engine still never depends on
//!   ecat-sim.

pub mod bringup;
pub mod bus;
pub mod cia402;
pub mod clock;
pub mod cycle;
pub mod dc;
pub mod emergency;
pub mod engine;
pub mod error;
pub mod histogram;
pub mod limiter;
pub mod pdi;
pub mod rawlink;
mod refusal;
pub mod ring;
/// Real-time setup of the calling thread, shared with the emulator's serving thread (it lives in
/// iaac-proto, which both crates stand on).
pub use iaac_proto::rt;
pub mod safety;
pub mod stage;
pub mod stats;
pub mod task;

pub use error::Error;

/// Number of joints of the arm (the 7-DOF SRS arm of the paper).
pub const JOINTS: usize = 7;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;
