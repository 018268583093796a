//! # ecat-sim
//!
//! A frame-level EtherCAT SubDevice emulator of the iaac arm: seven CiA 402 drives in cyclic
//! synchronous position mode and a six-axis force/torque sensor, coupled through a simulated
//! 7-DOF SRS arm touching a surface.
//!
//! A line is a [`Bus`] of [`SubDevice`]s, each an ESC ([`EscConfig`]) with an [`Application`]
//! behind it; [`arm_devices`] builds the arm's eight on a shared [`World`], [`config::Config`]
//! builds any line from TOML, [`Server`] serves one on a raw interface or UDP ([`link`]).
//!
//! ## Layout
//!
//! The modules are private and follow the concepts of a SubDevice; what users need is
//! re-exported here.
//!
//! - `esc/`: the EtherCAT SubDevice Controller — registers and the SM watchdog, the AL state
//!   machine (`al`), SyncManagers (`sm`), FMMUs (`fmmu`), the SII EEPROM interface (`eeprom`)
//!   and image builder (`sii`), distributed clocks (`dc`), the frames on the wire ([`frame`]);
//! - `app.rs`: what an ESC asks of the application behind it ([`Application`]), the AL states,
//!   and the application faults the scheduler hands it ([`AppFault`], [`FtFault`]);
//! - `coe/`: the mailbox, the CoE header, the SDO server and its abort codes, the object
//!   dictionary, SDO Information (`info`), the CoE endpoint of an application and the CiA 301
//!   objects every device has;
//! - `layout.rs`: the SM layout and SII template both iaac devices share;
//! - `drive/` and `ft/`: the joint drive ([`Drive`]) and the F/T sensor ([`ForceTorqueSensor`]),
//!   each as its model, its dictionary (objects, PDOs, SII) and the application joining them;
//! - [`describe`]: the arm's device types as configuration tools see them (identity, SII,
//!   dictionary listing), from which [`esi`] writes the ESI file (ETG.2000);
//! - `arm.rs`: the line of eight sharing the world ([`ArmDevice`], [`arm_devices`]);
//! - `world.rs`: the simulated arm, the surface and the contact wrench;
//! - `subdevice.rs` (an ESC with its application: datagram addressing, working counter),
//!   `fault.rs` (fault injection), `bus.rs` (the line), `clock.rs`, `testdev.rs` (reference IO
//!   devices);
//! - [`config`] (the line from TOML), `pcap.rs`, [`link`] (raw Ethernet, UDP), `server.rs`.
//!
//! The CiA 402 words, the identities and the F/T sensor's objects are iaac-proto's, shared with
//! the engine.
//!
//! ## Dependency order
//!
//! Each module uses only the ones before it, unit tests included, so no two folders import each
//! other (tests/layering.rs checks it from the source):
//!
//! `error`, `clock`, `world` → `app` → `esc` → `coe` → `layout` → (`testkit`, the unit tests'
//! helpers) → `drive` → `ft` → `describe` → `esi` → `arm` → `subdevice` → `fault` → `testdev` → `bus` → `config` →
//! `pcap` → `link` → `server`.

#![deny(missing_docs)]

mod app;
mod arm;
mod bus;
mod clock;
mod coe;
pub mod config;
pub mod describe;
mod drive;
mod error;
mod esc;
pub mod esi;
mod fault;
mod ft;
mod layout;
pub mod link;
mod pcap;
mod server;
mod subdevice;
mod testdev;
#[cfg(test)]
mod testkit;
mod world;

pub use app::{AlState, AppFault, Application, FtFault, SyncSetup};
pub use arm::{ArmDevice, arm_devices, arm_devices_with_encoder, arm_esc_config};
pub use bus::{Bus, HOP_NS, Observer, Outcome};
pub use clock::{Clock, RealClock, VirtualClock};
pub use drive::{
    COUNTS_PER_REV, COUNTS_PER_REV_RANGE, Cia402Drive, DRIVE_NAME, Drive, DriveSettings,
    JointParams, drive_sii,
};
pub use error::AppError;
pub use esc::EscConfig;
pub use esc::frame;
pub use fault::{FaultEvent, FaultKind, FaultPlan};
pub use ft::{FT_NAME, ForceTorqueSensor, FtParams, FtSensorModel, ft_sii};
pub use pcap::PcapWriter;
pub use server::{Endpoint, ServeOptions, Server, StartError, refused_option, serving_rt};
pub use subdevice::SubDevice;
pub use testdev::{IoDevice, IoSpec, build_sii};
pub use world::{ArmModel, Jacobian, Plane, ProfileSurface, Scene, SurfaceModel, World, paper_arm};
