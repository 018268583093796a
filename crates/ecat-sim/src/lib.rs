//! # ecat-sim
//!
//! A frame-level EtherCAT SubDevice emulator of the iaac arm: seven CiA 402 drives in cyclic
//! synchronous position mode and a six-axis force/torque sensor, coupled through a simulated
//! 7-DOF SRS arm touching a surface.

#![deny(missing_docs)]

mod app;
mod arm;
mod bus;
mod clock;
mod coe;
pub mod config;
mod drive;
mod error;
mod esc;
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

pub use app::{AlState, AppFault, Application, FtFault};
pub use arm::{ArmDevice, arm_devices, arm_devices_with_encoder};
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
pub use server::{Endpoint, Server, StartError};
pub use subdevice::SubDevice;
pub use testdev::{IoDevice, IoSpec, build_sii};
pub use world::{ArmModel, Jacobian, Plane, ProfileSurface, Scene, SurfaceModel, World, paper_arm};
