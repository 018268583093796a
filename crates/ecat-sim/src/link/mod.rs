//! Links between a MainDevice and the emulated [`Bus`](crate::bus::Bus): in-process (the bus
//! itself, [`crate::bus::Bus::process`]), raw Ethernet on a Linux interface (AF_PACKET,
//! EtherType 0x88A4) and EtherCAT over UDP (port 34980). The socket links serve from the calling
//! thread until a stop flag is raised; run them on a dedicated native thread.

pub mod raw;
pub mod udp;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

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
    /// Frames received (EtherCAT requests; our own replies are not counted).
    pub received: u64,
    /// Replies sent.
    pub replied: u64,
    /// Frames refused as malformed (no reply, as from a real ESC).
    pub malformed: u64,
    /// Frames lost to injected faults (drops, link down).
    pub lost: u64,
}

impl LinkStats {
    /// Frames that got no reply.
    pub fn dropped(&self) -> u64 {
        self.malformed + self.lost
    }
}

/// The counters of a serving link, readable from another thread while it serves (relaxed
/// atomics: each counter is exact, a snapshot of all four may straddle one frame).
#[derive(Debug, Default)]
pub struct LinkCounters {
    received: AtomicU64,
    replied: AtomicU64,
    malformed: AtomicU64,
    lost: AtomicU64,
}

impl LinkCounters {
    /// All zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current values.
    pub fn snapshot(&self) -> LinkStats {
        LinkStats {
            received: self.received.load(Ordering::Relaxed),
            replied: self.replied.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            lost: self.lost.load(Ordering::Relaxed),
        }
    }

    pub(crate) fn count(&self, outcome: Option<crate::bus::Outcome>) {
        use crate::bus::Outcome;
        let c = match outcome {
            None => &self.received,
            Some(Outcome::Reply) => &self.replied,
            Some(Outcome::Malformed(_)) => &self.malformed,
            Some(Outcome::Lost) => &self.lost,
        };
        c.fetch_add(1, Ordering::Relaxed);
    }
}
