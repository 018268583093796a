//! # ecat-sim
//!
//! A frame-level EtherCAT SubDevice emulator of the iaac arm: seven CiA 402 drives in cyclic
//! synchronous position mode and a six-axis force/torque sensor, coupled through a simulated
//! 7-DOF SRS arm touching a surface.

pub mod al;
pub mod bus;
pub mod clock;
pub mod config;
pub mod dc;
pub mod device;
pub mod eeprom;
pub mod esc;
pub mod fault;
pub mod fmmu;
pub mod frame;
pub mod link;
pub mod pcap;
pub mod sm;
pub mod subdevice;
pub mod testdev;
pub mod world;
