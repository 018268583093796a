//! Links between a MainDevice and the emulated [`Bus`](crate::bus::Bus): in-process (the bus
//! itself, [`crate::bus::Bus::process`]), raw Ethernet on a Linux interface (AF_PACKET,
//! EtherType 0x88A4) and EtherCAT over UDP (port 34980). The socket links serve from the calling
//! thread until a stop flag is raised; run them on a dedicated native thread.

pub mod raw;
pub mod udp;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag that stops a serving link (set it from a signal handler or another thread).
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A lowered flag.
    pub fn new() -> Self {
        Self::default()
    }
    /// Raise it.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Whether it is raised.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// Counters of a serving link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Frames received.
    pub received: u64,
    /// Replies sent.
    pub replied: u64,
    /// Frames dropped (malformed or by injected faults).
    pub dropped: u64,
}
