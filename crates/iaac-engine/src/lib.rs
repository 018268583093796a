//! # iaac-engine
//!
//! The runtime pieces of the iaac real-time engine, each standing alone so that the bus bring-up
//! (ethercrab MainDevice) and the composition of the cycle can be built on top of them:
//!
//! - [`clock`]: the cycle clock — real time on `CLOCK_MONOTONIC`, sleeping to absolute deadlines,
//!   with overrun detection, and a virtual lock-step clock for deterministic runs;
//! - [`rt`]: `SCHED_FIFO` priority, CPU affinity and `mlockall` for the calling thread;
//! - [`stats`]: cycle statistics (period, jitter histogram, percentiles, overruns, lost frames,
//!   working-counter errors) without allocation per cycle;
//! - [`ring`]: the telemetry ring and the command ring between the cycle and the supervisor, and
//!   the latest-value slot for a second force source;
//! - [`safety`]: the safety monitor as pure per-cycle logic, from the cycle's inputs to a verdict;
//! - [`cia402`]: enabling CiA 402 drives from their statuswords (MainDevice side).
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

pub mod cia402;
pub mod clock;
pub mod error;
pub mod ring;
pub mod rt;
pub mod safety;
pub mod stats;

pub use error::Error;

/// Number of joints of the arm (the 7-DOF SRS arm of the paper).
pub const JOINTS: usize = 7;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;
