//! Links between a MainDevice and the emulated [`Bus`](crate::bus::Bus): in-process (the bus
//! itself, [`crate::bus::Bus::process`]), raw Ethernet on a Linux interface (AF_PACKET,
//! EtherType 0x88A4) and EtherCAT over UDP (port 34980). The socket links serve from the calling
//! thread until a stop flag is raised; run them on a dedicated native thread.
//!
//! Nothing a frame carries ends serving: a frame too long to be an EtherCAT frame is dropped and
//! counted ([`LinkStats::oversized`]), a reply the socket refuses to send is dropped and counted
//! ([`LinkStats::send_failed`]). Serving ends on the stop flag, or when receiving fails (the
//! socket itself: the interface gone) or the pcap file cannot be written; the error says which.

pub mod raw;
pub mod udp;

use std::io;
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

/// Counters of a serving link. Every frame received ends in exactly one of the other five, so
/// once serving has stopped `received == replied + malformed + lost + oversized + send_failed`.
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
    /// Frames longer than an EtherCAT frame can be, dropped unprocessed (no reply, not in the
    /// pcap): over UDP a payload over [`udp::MAX_PAYLOAD`] bytes, on a raw interface a frame over
    /// [`crate::frame::MAX_TAGGED_FRAME_LEN`] bytes.
    pub oversized: u64,
    /// Replies the socket refused to send (a source address no reply can reach, such as port 0
    /// or a broadcast address; an interface that refuses the frame): the frame went through the
    /// line, its reply is dropped (not in the pcap) and serving goes on.
    pub send_failed: u64,
}

impl LinkStats {
    /// Frames that got no reply.
    pub fn dropped(&self) -> u64 {
        self.malformed + self.lost + self.oversized + self.send_failed
    }
}

/// The counters of a serving link, readable from another thread while it serves (relaxed
/// atomics: each counter is exact, a snapshot of all of them may straddle one frame; a reply
/// is counted in `replied` before it leaves and moved to `send_failed` if it could not).
#[derive(Debug, Default)]
pub struct LinkCounters {
    received: AtomicU64,
    replied: AtomicU64,
    malformed: AtomicU64,
    lost: AtomicU64,
    oversized: AtomicU64,
    send_failed: AtomicU64,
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
            oversized: self.oversized.load(Ordering::Relaxed),
            send_failed: self.send_failed.load(Ordering::Relaxed),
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

    /// A received frame was too long to be an EtherCAT frame.
    pub(crate) fn count_oversized(&self) {
        self.oversized.fetch_add(1, Ordering::Relaxed);
    }

    /// A reply already counted in `replied` could not be sent.
    pub(crate) fn count_send_failed(&self) {
        self.replied.fetch_sub(1, Ordering::Relaxed);
        self.send_failed.fetch_add(1, Ordering::Relaxed);
    }
}

/// `e` with what was being done when it happened (the message that ends serving).
pub(crate) fn context(what: &'static str) -> impl FnOnce(io::Error) -> io::Error {
    move |e| io::Error::new(e.kind(), format!("{what}: {e}"))
}

/// Whether `send` succeeded, retried while a signal interrupts it.
pub(crate) fn sent(mut send: impl FnMut() -> io::Result<usize>) -> bool {
    loop {
        match send() {
            Ok(_) => return true,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) => return false,
        }
    }
}
