//! # ecat-sim
//!
//! A frame-level EtherCAT SubDevice emulator of the iaac arm: seven CiA 402 drives in cyclic
//! synchronous position mode and a six-axis force/torque sensor, coupled through a simulated
//! 7-DOF SRS arm touching a surface.

pub mod app_error;
pub mod cia402;
pub mod coe;
pub mod device;
pub mod devices;
pub mod ft_sensor;
pub mod mailbox;
pub mod od;
pub mod sii;
pub mod world;
