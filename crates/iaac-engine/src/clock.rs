//! Cycle clocks: when the next cycle starts.
//!
//! A [`CycleClock`] hands out one [`Tick`] per cycle. Two implementations:
//!
//! - [`MonotonicClock`] — real time. Deadlines are absolute instants on `CLOCK_MONOTONIC`,
//!   `start + n·T`, and the thread sleeps to each with `clock_nanosleep(TIMER_ABSTIME)`. Because
//!   each deadline is computed from the start and never from the previous wake, the period does
//!   not drift however late a wake-up is.
//! - [`VirtualClock`] — lock-step. Time advances exactly one period per cycle without sleeping,
//!   so a run is deterministic and as fast as the machine goes (tests, reproduction).
//!
//! Overrun policy (both clocks): when the next deadline has already passed at the time of
//! [`CycleClock::wait`], the cycle does not run late and does not try to catch up with a burst;
//! it skips to the first deadline still in the future, and the tick counts the skipped ones in
//! [`Tick::missed`]. [`next_deadline`] is that rule as a pure function.

use crate::error::{Error, last_errno};

/// Nanoseconds per second.
pub const NANOS_PER_SEC: u64 = 1_000_000_000;
/// Slowest supported rate, Hz.
pub const MIN_RATE_HZ: f64 = 1.0;
/// Fastest supported rate, Hz (a 50 µs period): a handful of drives on a 100 Mbit/s line take 10
/// to 20 kHz (a 322-byte frame is about 26 µs on the wire).
pub const MAX_RATE_HZ: f64 = 20_000.0;
/// Shortest supported period, ns (`1 / MAX_RATE_HZ`).
pub const MIN_PERIOD_NS: u64 = 50_000;
/// Longest supported period, ns (`1 / MIN_RATE_HZ`).
pub const MAX_PERIOD_NS: u64 = NANOS_PER_SEC;

/// A validated cycle period, a whole number of nanoseconds in
/// [`MIN_PERIOD_NS`]..=[`MAX_PERIOD_NS`] (1 Hz to 20 kHz).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Period(u64);

impl Period {
    /// The period of `rate_hz` cycles per second, rounded to the nearest nanosecond (exact for
    /// 1, 2, 4 and 8 kHz; a 3 kHz rate runs at 1/333 333 ns).
    ///
    /// # Errors
    /// [`Error::NotFinite`] or [`Error::OutOfRange`] naming `rate_hz` outside 1 to 20 000 Hz.
    pub fn from_hz(rate_hz: f64) -> crate::Result<Self> {
        let rate_hz = crate::error::finite("rate_hz", rate_hz)?;
        if !(MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate_hz) {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "rate_hz",
                value: rate_hz,
                allowed: "1 to 20000 Hz",
            }));
        }
        Ok(Self((NANOS_PER_SEC as f64 / rate_hz).round() as u64))
    }

    /// A period of `period_ns` nanoseconds.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] naming `period_ns` outside 50 000 to 1 000 000 000 ns.
    pub fn from_nanos(period_ns: u64) -> crate::Result<Self> {
        crate::error::in_range_u64(
            "period_ns",
            period_ns,
            MIN_PERIOD_NS,
            MAX_PERIOD_NS,
            "50000 to 1000000000 ns (1 Hz to 20 kHz)",
        )
        .map(Self)
    }

    /// The period in nanoseconds.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// The period in seconds.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / NANOS_PER_SEC as f64
    }

    /// The rate in Hz.
    pub fn rate_hz(self) -> f64 {
        NANOS_PER_SEC as f64 / self.0 as f64
    }
}

/// One cycle as the clock saw it. All times are nanoseconds since the clock's start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Tick {
    /// Index of the deadline this cycle runs at: deadline `n` is `start + n·T`, the first is 1.
    /// With overruns it jumps by `1 + missed`.
    pub cycle: u64,
    /// The deadline, `cycle · T`.
    pub deadline_ns: u64,
    /// When the thread actually woke (equal to the deadline on the virtual clock).
    pub wake_ns: u64,
    /// Deadlines skipped since the previous tick because they had passed already (0 normally).
    pub missed: u64,
}

impl Tick {
    /// Wake-up jitter `|wake − deadline|`, ns.
    pub const fn jitter_ns(&self) -> u64 {
        self.wake_ns.abs_diff(self.deadline_ns)
    }
}

/// A source of cycle deadlines.
pub trait CycleClock {
    /// The cycle period.
    fn period(&self) -> Period;

    /// Waits for the next deadline (sleeping on a real-time clock, advancing on a virtual one)
    /// and returns its tick. Deadlines that have passed already are skipped and counted in
    /// [`Tick::missed`]. Allocates nothing; never panics.
    fn wait(&mut self) -> Tick;

    /// Time since the clock's start, ns.
    fn now_ns(&self) -> u64;
}

/// The overrun rule: given the next scheduled deadline index `next` (deadline `next·T`), the
/// current time `now_ns` and the period, returns the deadline index to wait for and how many
/// were skipped. If `next·T` is still ahead (or exactly now), nothing is skipped; otherwise the
/// result is the first index whose deadline lies strictly after `now_ns`.
pub const fn next_deadline(next: u64, now_ns: u64, period: Period) -> (u64, u64) {
    let t = period.as_nanos();
    let deadline = next.saturating_mul(t);
    if now_ns <= deadline {
        (next, 0)
    } else {
        // Index of the first deadline strictly after now: floor(now / T) + 1.
        let target = now_ns / t + 1;
        (target, target - next)
    }
}

/// Reads `CLOCK_MONOTONIC` in nanoseconds (the same time base a second force source stamps its
/// samples with; see the ring module's latest-value slot).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so the
    // call cannot fail (and if it did, `ts` stays zero rather than being garbage).
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * NANOS_PER_SEC + ts.tv_nsec as u64
}

/// Real-time cycle clock on `CLOCK_MONOTONIC`, sleeping to absolute deadlines.
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    period: Period,
    /// `CLOCK_MONOTONIC` at construction, ns; deadline `n` is `start + n·T`.
    start_ns: u64,
    /// Index of the next deadline to wait for.
    next: u64,
}

impl MonotonicClock {
    /// A clock whose first deadline is one period from now.
    ///
    /// # Errors
    /// [`Error::Os`] naming `clock_gettime` if `CLOCK_MONOTONIC` cannot be read.
    pub fn new(period: Period) -> crate::Result<Self> {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec.
        if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } != 0 {
            return Err(Error::Os {
                call: "clock_gettime",
                errno: last_errno(),
            });
        }
        let start_ns = ts.tv_sec as u64 * NANOS_PER_SEC + ts.tv_nsec as u64;
        Ok(Self {
            period,
            start_ns,
            next: 1,
        })
    }

    /// `CLOCK_MONOTONIC` at the clock's start, ns: add it to a tick's times for absolute ones.
    pub const fn start_monotonic_ns(&self) -> u64 {
        self.start_ns
    }

    /// Moves every deadline from the next on by `ns` (negative: earlier) — the phase of the
    /// cycle, locked onto another clock (the DC system time, [`crate::dc::DcLock`]); ticks keep
    /// their times relative to the moved start.
    pub fn slew(&mut self, ns: i64) {
        self.start_ns = self.start_ns.saturating_add_signed(ns);
    }

    /// Sleeps until the absolute `CLOCK_MONOTONIC` instant `abs_ns`, resuming after signals.
    fn sleep_until(abs_ns: u64) {
        let ts = libc::timespec {
            tv_sec: (abs_ns / NANOS_PER_SEC) as libc::time_t,
            tv_nsec: (abs_ns % NANOS_PER_SEC) as libc::c_long,
        };
        loop {
            // SAFETY: `ts` is a valid timespec; with TIMER_ABSTIME the remainder pointer is
            // unused, so null is allowed.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    core::ptr::null_mut(),
                )
            };
            // clock_nanosleep returns the error number instead of setting errno. EINTR: a
            // signal arrived; sleeping again to the same absolute instant loses nothing. Any
            // other error (EINVAL cannot happen with a normalized timespec) ends the wait
            // rather than spinning; the tick then shows the real wake time.
            if rc != libc::EINTR {
                break;
            }
        }
    }
}

impl CycleClock for MonotonicClock {
    fn period(&self) -> Period {
        self.period
    }

    fn wait(&mut self) -> Tick {
        let now = self.now_ns();
        let (cycle, missed) = next_deadline(self.next, now, self.period);
        let deadline_ns = cycle * self.period.as_nanos();
        Self::sleep_until(self.start_ns + deadline_ns);
        let wake_ns = self.now_ns();
        self.next = cycle + 1;
        Tick {
            cycle,
            deadline_ns,
            wake_ns,
            missed,
        }
    }

    fn now_ns(&self) -> u64 {
        monotonic_ns().saturating_sub(self.start_ns)
    }
}

/// Deterministic lock-step clock: every [`wait`](CycleClock::wait) advances time by exactly one
/// period, and the tick wakes exactly on its deadline.
///
/// [`stall`](VirtualClock::stall) lets a test or a reproduction model a cycle whose work took
/// longer than its period; the next `wait` then applies the same overrun policy as the real
/// clock.
#[derive(Debug, Clone)]
pub struct VirtualClock {
    period: Period,
    now_ns: u64,
    next: u64,
}

impl VirtualClock {
    /// A clock at time 0 whose first deadline is one period ahead.
    pub const fn new(period: Period) -> Self {
        Self {
            period,
            now_ns: 0,
            next: 1,
        }
    }

    /// Advances virtual time by `ns` within the current cycle, as if the cycle's work took that
    /// long.
    pub const fn stall(&mut self, ns: u64) {
        self.now_ns = self.now_ns.saturating_add(ns);
    }
}

impl CycleClock for VirtualClock {
    fn period(&self) -> Period {
        self.period
    }

    fn wait(&mut self) -> Tick {
        let (cycle, missed) = next_deadline(self.next, self.now_ns, self.period);
        let deadline_ns = cycle * self.period.as_nanos();
        self.now_ns = deadline_ns;
        self.next = cycle + 1;
        Tick {
            cycle,
            deadline_ns,
            wake_ns: deadline_ns,
            missed,
        }
    }

    fn now_ns(&self) -> u64 {
        self.now_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn periods_cover_1_hz_to_20_khz_and_refuse_the_rest() {
        assert_eq!(Period::from_hz(1000.0).unwrap().as_nanos(), 1_000_000);
        assert_eq!(Period::from_hz(8000.0).unwrap().as_nanos(), 125_000);
        assert_eq!(Period::from_hz(1.0).unwrap().as_nanos(), NANOS_PER_SEC);
        assert_eq!(Period::from_hz(20_000.0).unwrap().as_nanos(), MIN_PERIOD_NS);
        assert_eq!(Period::from_hz(3000.0).unwrap().as_nanos(), 333_333);
        for bad in [0.0, 0.5, 20_001.0, -1000.0] {
            let e = Period::from_hz(bad).unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::Core(iaac_core::Error::OutOfRange {
                        parameter: "rate_hz",
                        ..
                    })
                ),
                "{e}"
            );
        }
        assert!(matches!(
            Period::from_hz(f64::NAN),
            Err(Error::Core(iaac_core::Error::NotFinite {
                parameter: "rate_hz",
                ..
            }))
        ));
        assert!(Period::from_nanos(49_999).is_err());
        assert!(Period::from_nanos(NANOS_PER_SEC + 1).is_err());
        let e = Period::from_nanos(10).unwrap_err();
        assert!(e.to_string().contains("`period_ns` = 10"), "{e}");
        assert_eq!(Period::from_nanos(250_000).unwrap().rate_hz(), 4000.0);
        assert_eq!(Period::from_nanos(250_000).unwrap().as_secs_f64(), 250e-6);
    }

    #[test]
    fn virtual_clock_advances_exactly_one_period_per_cycle() {
        let p = Period::from_hz(8000.0).unwrap();
        let mut c = VirtualClock::new(p);
        for n in 1..=10_000u64 {
            let t = c.wait();
            assert_eq!(
                t,
                Tick {
                    cycle: n,
                    deadline_ns: n * 125_000,
                    wake_ns: n * 125_000,
                    missed: 0
                }
            );
            assert_eq!(c.now_ns(), n * 125_000);
        }
    }

    #[test]
    fn virtual_clock_skips_to_the_next_future_deadline_and_counts_the_missed() {
        let p = Period::from_nanos(1_000_000).unwrap();
        let mut c = VirtualClock::new(p);
        assert_eq!(c.wait().cycle, 1); // t = 1 ms
        c.stall(3_500_000); // the cycle's work took 3.5 periods: t = 4.5 ms
        let t = c.wait();
        // Deadlines 2, 3 and 4 ms passed; the next future one is 5 ms.
        assert_eq!((t.cycle, t.deadline_ns, t.missed), (5, 5_000_000, 3));
        assert_eq!(c.wait().missed, 0);
        // A cycle that ends exactly on the next deadline is on time, not an overrun.
        c.stall(1_000_000);
        let t = c.wait();
        assert_eq!((t.cycle, t.missed), (7, 0));
    }

    proptest! {
        #[test]
        fn next_deadline_is_the_first_future_one(next in 1u64..1_000_000, now in 0u64..2_000_000_000_000, t in MIN_PERIOD_NS..=MAX_PERIOD_NS) {
            let p = Period::from_nanos(t).unwrap();
            let (target, missed) = next_deadline(next, now, p);
            prop_assert!(target >= next);
            prop_assert_eq!(target - next, missed);
            // The chosen deadline is not in the past ...
            prop_assert!(target * t >= now);
            // ... and every skipped one is.
            if missed > 0 {
                prop_assert!((target - 1) * t <= now);
                prop_assert!(target * t > now);
            }
        }
    }

    #[test]
    fn monotonic_clock_sleeps_to_absolute_deadlines_without_drift() {
        for (rate, n) in [(1000.0, 50u64), (8000.0, 400)] {
            let p = Period::from_hz(rate).unwrap();
            let t = p.as_nanos();
            let mut c = MonotonicClock::new(p).unwrap();
            let mut last_cycle = 0;
            let mut missed = 0;
            for _ in 0..n {
                let tick = c.wait();
                // Deadlines are start + n·T exactly, never derived from the previous wake.
                assert_eq!(tick.deadline_ns, tick.cycle * t);
                // An absolute sleep never wakes before its deadline.
                assert!(tick.wake_ns >= tick.deadline_ns, "{tick:?}");
                assert_eq!(tick.cycle, last_cycle + 1 + tick.missed);
                last_cycle = tick.cycle;
                missed += tick.missed;
            }
            // Cycle k's wake is at least start + k·T, so the run lasted at least (n + missed) T.
            assert!(monotonic_ns() - c.start_monotonic_ns() >= (n + missed) * t);
            assert_eq!(last_cycle, n + missed);
        }
    }

    #[test]
    fn monotonic_clock_detects_an_overrun() {
        let p = Period::from_hz(1000.0).unwrap();
        let mut c = MonotonicClock::new(p).unwrap();
        let first = c.wait();
        // Work for 3.5 periods (busy, on the clock itself: this is the thing under test).
        let until = first.wake_ns + 3_500_000;
        while c.now_ns() < until {
            std::hint::spin_loop();
        }
        let t = c.wait();
        // At least deadlines first+1 ..= first+3 are in the past; the count may be higher on a
        // loaded machine, never lower.
        assert!(t.missed >= 3, "{t:?}");
        assert_eq!(t.cycle, first.cycle + 1 + t.missed);
        assert!(t.wake_ns >= t.deadline_ns);
    }
}
