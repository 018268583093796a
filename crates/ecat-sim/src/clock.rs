//! The emulator's clocks: real time (what a deployment sees) and a virtual lock-step clock the
//! caller advances (deterministic, faster than real time, for tests and reproduction).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// A source of bus time in nanoseconds since the emulator started.
pub trait Clock: Send {
    /// The current bus time.
    fn now_ns(&self) -> u64;
}

/// Real (monotonic) time.
#[derive(Debug, Clone, Copy)]
pub struct RealClock {
    start: Instant,
}

impl RealClock {
    /// A clock reading 0 now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
        }
    }
}

impl Default for RealClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for RealClock {
    fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }
}

/// A virtual clock: time moves only when a holder of a handle advances it. Clones share the
/// same time, so a test can keep one handle and give another to the bus.
#[derive(Debug, Clone, Default)]
pub struct VirtualClock {
    now: Arc<AtomicU64>,
}

impl VirtualClock {
    /// A virtual clock at 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Move time forward by `ns`.
    pub fn advance(&self, ns: u64) {
        self.now.fetch_add(ns, Ordering::SeqCst);
    }

    /// Set the time (it may not go backwards: earlier values are ignored).
    pub fn set(&self, ns: u64) {
        self.now.fetch_max(ns, Ordering::SeqCst);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_clock_moves_only_when_advanced_and_shares_time() {
        let c = VirtualClock::new();
        let d = c.clone();
        assert_eq!(d.now_ns(), 0);
        c.advance(1_000);
        assert_eq!(d.now_ns(), 1_000);
        c.set(500);
        assert_eq!(d.now_ns(), 1_000);
        c.set(5_000);
        assert_eq!(d.now_ns(), 5_000);
    }

    #[test]
    fn real_clock_is_monotonic() {
        let c = RealClock::new();
        let a = c.now_ns();
        let b = c.now_ns();
        assert!(b >= a);
    }
}
