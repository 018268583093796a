//! # iaac-proto
//!
//! The words the iaac MainDevice (crates/iaac-engine) and the emulated SubDevices
//! (crates/ecat-sim) share, written once:
//!
//! - [`cia402`]: the CiA 402 drive profile as the project uses it — the object indices
//!   ([`cia402::object`]), cyclic synchronous position mode ([`cia402::MODE_CSP`]), the
//!   controlword's bits and commands kept apart ([`cia402::controlword::bit`],
//!   [`cia402::controlword::command`]), the statusword's bits ([`cia402::statusword`]), the
//!   power state they encode ([`PowerState::from_statusword`]) and the error codes;
//! - [`ethercat`]: the AL status codes and the ETG.1020 synchronisation objects (0x1C32,
//!   0x1C33, 0x10F1) with their subindices and sync types;
//! - [`emergency`]: the CoE emergency message (ETG.1000.6 §5.6.4) — the CiA 301 error code,
//!   the error register 0x1001 and five manufacturer bytes — as the devices send it and the
//!   engine reads it, with the CiA 301 meaning of a code;
//! - [`ft`]: the iaac force/torque sensor's own objects and status bits;
//! - [`identity`]: the vendor id and product codes of the arm's devices;
//! - [`FaultFlags`]: the fault and warning bits of a telemetry sample, with their names as a
//!   table ([`FAULT_BITS`]) for the Python side;
//! - [`StopKind`]: the kinds of stop a run ends with, by name ([`STOP_KINDS`]);
//! - [`Command`] and [`AxisGains`]: what the supervisor sends the cycle, with
//!   [`Command::check`];
//! - [`PacketSocket`]: the `AF_PACKET` socket bound to EtherCAT on one interface, opened the
//!   same way by the engine and by the emulator;
//! - [`rt`]: `SCHED_FIFO` priority, CPU affinity, timer slack and `mlockall` for the calling
//!   thread — the engine's cycle thread and the emulator's serving thread, set up alike.
//!
//! ## Checked against the standard, not against itself
//!
//! The engine and the emulator used to carry a copy each of the CiA 402 words, so a wrong
//! constant on one side showed up as the two sides disagreeing. With one copy that check is
//! gone; it lives on as tests of this crate against the CiA 402 tables written out as literal
//! data — the statusword patterns of every state as the standard prints them
//! (`xxxx xxxx x01x 0111`), the command codings (`0xxx x110`), the numbered transitions — so
//! a wrong constant fails a test written independently of its definition.
//!
//! ## Dependencies
//!
//! - **iaac-core**: [`Command::SetForceProfile`] carries an
//!   [`iaac_core::profile::InlineProfile`], and [`Command::check`] refuses with iaac-core's
//!   parameter checks and error. iaac-core depends on nothing in the workspace, and both the
//!   engine and the emulator stand on it already, so this adds no edge between them: the engine
//!   still never depends on ecat-sim.
//! - **libc**: the calls behind [`PacketSocket`] and [`rt`].
//! - **thiserror**: [`rt::Error`]'s messages, as the other crates write theirs.

#![deny(missing_docs)]

pub mod cia402;
mod command;
pub mod emergency;
pub mod ethercat;
mod fault;
pub mod ft;
pub mod identity;
pub mod rt;
mod socket;
mod stop;

pub use cia402::PowerState;
pub use command::{AxisGains, Command};
pub use fault::{FAULT_BITS, FaultBit, FaultFlags};
pub use socket::{ETHERTYPE_ETHERCAT, PacketSocket, Receive};
pub use stop::{STOP_KINDS, StopKind};
