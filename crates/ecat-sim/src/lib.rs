//! # ecat-sim
//!
//! A frame-level EtherCAT SubDevice emulator of the iaac arm: seven CiA 402 drives in cyclic
//! synchronous position mode and a six-axis force/torque sensor, coupled through a simulated
//! 7-DOF SRS arm touching a surface.

pub mod al;
pub mod app_error;
pub mod bus;
pub mod cia402;
pub mod clock;
pub mod coe;
pub mod config;
pub mod dc;
pub mod device;
pub mod devices;
pub mod eeprom;
pub mod esc;
pub mod fault;
pub mod fmmu;
pub mod frame;
pub mod ft_sensor;
pub mod link;
pub mod mailbox;
pub mod od;
pub mod pcap;
pub mod server;
pub mod sii;
pub mod sm;
pub mod subdevice;
pub mod testdev;
pub mod world;
