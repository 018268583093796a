//! The rings between the cycle and the supervisor, and the latest-value slot of a second force
//! source.
//!
//! - Telemetry: the cycle pushes one [`TelemetrySample`] per cycle into a fixed-capacity SPSC
//!   ring ([`telemetry_ring`]); the supervisor drains it. Overflow policy: when the supervisor
//!   falls behind and the ring is full, the sample is dropped and counted
//!   ([`TelemetryProducer::dropped`]); the cycle never blocks and never overwrites queued samples.
//! - Commands: the supervisor sends [`Command`]s ([`command_ring`]; the command itself is
//!   iaac-proto's, re-exported here); the cycle takes what is queued at the start of each
//!   cycle. Commands are validated on the sending side, so the cycle only ever sees well-formed
//!   ones; a full ring is an error for the sender, never a wait.
//! - Latest value: [`latest_slot`] carries the newest sample of a second force source (the CAN
//!   F/T sensor thread) with its timestamp and sequence number; the cycle reads the
//!   newest complete sample wait-free, and judges its age.
//!
//! Every cycle-side operation (`push`, `try_recv`, `latest`) is wait-free: a few atomic loads and
//! stores, no allocation, no lock, no system call.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::JOINTS;
use crate::error::Error;

pub use iaac_proto::{AxisGains, Command};

/// Largest ring capacity accepted (2^22 items; a telemetry ring that size is ≈ 1.9 GB).
pub const MAX_CAPACITY: usize = 1 << 22;

/// One cycle's telemetry. A plain `#[repr(C)]` struct without padding (728 bytes), so the
/// supervisor can view a block of samples as a NumPy structured array with the same field
/// order. Cartesian vectors are in the task frame, ordered x, y, z, rx, ry, rz (forces fx … tz).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct TelemetrySample {
    /// Deadline index of the cycle ([`crate::clock::Tick::cycle`]).
    pub cycle: u64,
    /// The cycle's deadline, ns since the clock's start: the sample's time.
    pub time_ns: u64,
    /// When the cycle actually woke, ns since the clock's start.
    pub wake_ns: u64,
    /// How long the cycle's work took from wake to this sample, ns.
    pub busy_ns: u64,
    /// Deadlines skipped just before this cycle ([`crate::clock::Tick::missed`]).
    pub missed: u32,
    /// Fault and warning bits of this cycle ([`crate::safety::FaultFlags`]).
    pub faults: u32,
    /// Measured joint positions, rad.
    pub q: [f64; JOINTS],
    /// Commanded joint positions (CSP targets sent), rad.
    pub q_cmd: [f64; JOINTS],
    /// Wrench as read from the sensor, N and N·m, before bias, sign and filtering.
    pub wrench_raw: [f64; 6],
    /// Wrench after calibration and filtering, in the task frame — the `f` of the law.
    pub wrench_filtered: [f64; 6],
    /// Desired wrench `fd`.
    pub fd: [f64; 6],
    /// Admittance offset `ex = xr − xd` (eq. (11)).
    pub ex: [f64; 6],
    /// Desired pose `xd`.
    pub xd: [f64; 6],
    /// Reference pose `xr = xd + ex`, sent to the inverse kinematics.
    pub xr: [f64; 6],
    /// Statuswords: the seven drives, then the F/T sensor's status.
    pub statuswords: [u16; 8],
    /// Age of the external force sample used this cycle (cycle wake − its stamp), ns;
    /// `u64::MAX` when there is none (the EtherCAT sensor, or nothing published yet).
    pub force_age_ns: u64,
    /// Task phase of the cycle: −1 before the task started, then the running phase's index; the
    /// number of phases once the task completed; a stop keeps the phase it interrupted.
    pub phase: i64,
    /// The contact stiffness estimated on each guarded axis, N/m (NaN: no estimate yet, or the
    /// axis is not guarded; docs/design.md §2.10), as of the guard's last check (it and the
    /// band RMS are held between checks).
    pub ke_estimate: [f64; 6],
    /// Its standard deviation, N/m (NaN as `ke_estimate`).
    pub ke_sigma: [f64; 6],
    /// The damping b in force on each axis this cycle (the law's; placeholder on axes without
    /// force control).
    pub gains_b: [f64; 6],
    /// The integral gain ki in force on each axis this cycle.
    pub gains_ki: [f64; 6],
    /// The oscillation detector's band RMS of the force error on each guarded axis, N (0
    /// elsewhere).
    pub oscillation_rms: [f64; 6],
    /// The gain guard's changes so far.
    pub guard_events: u32,
    /// Bit i: the estimate on axis i is confident.
    pub ke_confident: u32,
    /// DC mode: where this cycle's frame passed the reference clock, against its place after
    /// SYNC0 (`bus.dc_shift`), ns — positive late; 0 in free run ([`crate::dc::DcLock`]).
    pub dc_offset_ns: i64,
}

/// One field of [`TelemetrySample`] as a NumPy structured dtype describes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name, as in the struct.
    pub name: &'static str,
    /// NumPy type string of one element (`<u8`, `<u4`, `<f8`, `<u2`: little-endian).
    pub dtype: &'static str,
    /// Elements (1 for a scalar).
    pub count: usize,
    /// Byte offset in the struct.
    pub offset: usize,
}

impl TelemetrySample {
    /// Size of one sample, bytes (no padding).
    pub const SIZE: usize = core::mem::size_of::<Self>();

    /// The field layout, in order, so the bindings build the NumPy dtype from the struct
    /// itself instead of a second hand-kept copy. Offsets come from `offset_of!`.
    pub const LAYOUT: [FieldLayout; 25] = {
        use core::mem::offset_of;
        macro_rules! f {
            ($name:ident, $dtype:literal, $count:expr) => {
                FieldLayout {
                    name: stringify!($name),
                    dtype: $dtype,
                    count: $count,
                    offset: offset_of!(TelemetrySample, $name),
                }
            };
        }
        [
            f!(cycle, "<u8", 1),
            f!(time_ns, "<u8", 1),
            f!(wake_ns, "<u8", 1),
            f!(busy_ns, "<u8", 1),
            f!(missed, "<u4", 1),
            f!(faults, "<u4", 1),
            f!(q, "<f8", JOINTS),
            f!(q_cmd, "<f8", JOINTS),
            f!(wrench_raw, "<f8", 6),
            f!(wrench_filtered, "<f8", 6),
            f!(fd, "<f8", 6),
            f!(ex, "<f8", 6),
            f!(xd, "<f8", 6),
            f!(xr, "<f8", 6),
            f!(statuswords, "<u2", 8),
            f!(force_age_ns, "<u8", 1),
            f!(phase, "<i8", 1),
            f!(ke_estimate, "<f8", 6),
            f!(ke_sigma, "<f8", 6),
            f!(gains_b, "<f8", 6),
            f!(gains_ki, "<f8", 6),
            f!(oscillation_rms, "<f8", 6),
            f!(guard_events, "<u4", 1),
            f!(ke_confident, "<u4", 1),
            f!(dc_offset_ns, "<i8", 1),
        ]
    };

    /// The sample's bytes, in memory order (little-endian on every target this runs on), for
    /// handing a block to NumPy or a recorder without a per-field copy.
    pub fn as_bytes(&self) -> &[u8; Self::SIZE] {
        // SAFETY: TelemetrySample is repr(C), made of u64/i64/u32/f64/u16 fields only, and has no
        // padding (asserted at compile time below), so all SIZE bytes are initialized; the
        // returned reference borrows `self`, and u8 has alignment 1.
        unsafe { &*(self as *const Self).cast::<[u8; Self::SIZE]>() }
    }
}

// No padding: the fields' sizes add up to the struct's size.
const _: () = {
    let mut sum = 0;
    let mut i = 0;
    while i < TelemetrySample::LAYOUT.len() {
        let f = TelemetrySample::LAYOUT[i];
        let elem = match f.dtype.as_bytes()[2] {
            b'8' => 8,
            b'4' => 4,
            _ => 2,
        };
        sum += elem * f.count;
        i += 1;
    }
    assert!(sum == TelemetrySample::SIZE, "TelemetrySample has padding");
    // The dtypes say little-endian ("<"), which is what `as_bytes` gives only there.
    assert!(
        cfg!(target_endian = "little"),
        "the telemetry layout assumes little-endian"
    );
};

/// Creates the telemetry ring with room for `capacity` samples.
///
/// # Errors
/// [`Error::Core`] (`OutOfRange`) naming `capacity` outside 1 to 2^22.
pub fn telemetry_ring(capacity: usize) -> crate::Result<(TelemetryProducer, TelemetryConsumer)> {
    let capacity = check_capacity(capacity)?;
    let (tx, rx) = rtrb::RingBuffer::new(capacity);
    let dropped = Arc::new(AtomicU64::new(0));
    Ok((
        TelemetryProducer {
            tx,
            dropped: 0,
            shared: Arc::clone(&dropped),
        },
        TelemetryConsumer { rx, dropped },
    ))
}

/// Refuses a ring capacity outside 1 to [`MAX_CAPACITY`].
///
/// # Errors
/// [`Error::Core`] (`OutOfRange`) naming `capacity`.
pub fn check_capacity(capacity: usize) -> crate::Result<usize> {
    if (1..=MAX_CAPACITY).contains(&capacity) {
        Ok(capacity)
    } else {
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter: "capacity",
            value: capacity as f64,
            allowed: "1 to 4194304 items",
        }))
    }
}

/// The cycle's end of the telemetry ring.
#[derive(Debug)]
pub struct TelemetryProducer {
    tx: rtrb::Producer<TelemetrySample>,
    /// Samples dropped so far; this side is the only writer of `shared`.
    dropped: u64,
    shared: Arc<AtomicU64>,
}

impl TelemetryProducer {
    /// Queues `sample`; returns `false` (and counts it as dropped) when the ring is full.
    /// Wait-free; never blocks, never allocates.
    #[inline]
    pub fn push(&mut self, sample: &TelemetrySample) -> bool {
        match self.tx.push(*sample) {
            Ok(()) => true,
            Err(rtrb::PushError::Full(_)) => {
                self.dropped += 1;
                // Single writer: a plain store publishes the count without a read-modify-write.
                self.shared.store(self.dropped, Ordering::Relaxed);
                false
            }
        }
    }

    /// Samples dropped because the ring was full.
    pub const fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Free slots right now.
    pub fn free(&self) -> usize {
        self.tx.slots()
    }

    /// The ring's capacity.
    pub fn capacity(&self) -> usize {
        self.tx.buffer().capacity()
    }
}

/// The supervisor's end of the telemetry ring.
#[derive(Debug)]
pub struct TelemetryConsumer {
    rx: rtrb::Consumer<TelemetrySample>,
    dropped: Arc<AtomicU64>,
}

impl TelemetryConsumer {
    /// The oldest queued sample, if any.
    pub fn pop(&mut self) -> Option<TelemetrySample> {
        self.rx.pop().ok()
    }

    /// Moves up to `max` queued samples, oldest first, to the end of `out`; returns how many.
    pub fn drain_into(&mut self, out: &mut Vec<TelemetrySample>, max: usize) -> usize {
        let n = self.rx.slots().min(max);
        if n == 0 {
            return 0;
        }
        match self.rx.read_chunk(n) {
            Ok(chunk) => {
                let (a, b) = chunk.as_slices();
                out.extend_from_slice(a);
                out.extend_from_slice(b);
                chunk.commit_all();
                n
            }
            // `n` never exceeds the available slots, so this arm is not reached.
            Err(_) => 0,
        }
    }

    /// Samples queued right now.
    pub fn len(&self) -> usize {
        self.rx.slots()
    }

    /// Whether nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.rx.is_empty()
    }

    /// Samples the cycle dropped because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Whether the cycle's end is gone (the cycle thread ended); what is queued can still be
    /// drained.
    pub fn is_abandoned(&self) -> bool {
        self.rx.is_abandoned()
    }
}

/// Creates the command ring with room for `capacity` commands.
///
/// # Errors
/// [`Error::Core`] (`OutOfRange`) naming `capacity` outside 1 to 2^22.
pub fn command_ring(capacity: usize) -> crate::Result<(CommandSender, CommandReceiver)> {
    let capacity = check_capacity(capacity)?;
    let (tx, rx) = rtrb::RingBuffer::new(capacity);
    Ok((CommandSender { tx }, CommandReceiver { rx }))
}

/// The supervisor's end of the command ring.
#[derive(Debug)]
pub struct CommandSender {
    tx: rtrb::Producer<Command>,
}

impl CommandSender {
    /// Validates `command` ([`Command::check`]) and queues it.
    ///
    /// # Errors
    /// The validation error, or [`Error::RingFull`] when the cycle has not taken the queued
    /// commands yet; in both cases nothing is queued.
    pub fn send(&mut self, command: Command) -> crate::Result<()> {
        command.check()?;
        self.tx.push(command).map_err(|_| Error::RingFull {
            ring: "command",
            capacity: self.tx.buffer().capacity(),
        })
    }

    /// Whether the cycle's end is gone.
    pub fn is_abandoned(&self) -> bool {
        self.tx.is_abandoned()
    }
}

/// The cycle's end of the command ring.
#[derive(Debug)]
pub struct CommandReceiver {
    rx: rtrb::Consumer<Command>,
}

impl CommandReceiver {
    /// The oldest queued command, if any. Wait-free.
    #[inline]
    pub fn try_recv(&mut self) -> Option<Command> {
        self.rx.pop().ok()
    }

    /// Whether the supervisor's end is gone (it crashed or shut down without a `Shutdown`).
    pub fn is_abandoned(&self) -> bool {
        self.rx.is_abandoned()
    }
}

/// A value with its sequence number (1 for the first published, 0 never) and timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stamped<T> {
    /// Publication number, starting at 1; 0 means nothing was published yet.
    pub seq: u64,
    /// When the value was acquired, ns, on the time base both sides agree on
    /// (`CLOCK_MONOTONIC`, [`crate::clock::monotonic_ns`], in a real-time run).
    pub time_ns: u64,
    /// The value.
    pub value: T,
}

impl<T> Stamped<T> {
    /// Age of the value at `now_ns`, ns (0 when stamped in the future); `None` if nothing was
    /// published.
    pub const fn age_ns(&self, now_ns: u64) -> Option<u64> {
        if self.seq == 0 {
            None
        } else {
            Some(now_ns.saturating_sub(self.time_ns))
        }
    }
}

/// One reading of a second force source.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ForceSample {
    /// Wrench, N and N·m, in the sensor frame, as the source delivers it.
    pub wrench: [f64; 6],
    /// The source's own sample counter (for the CAN sensor the frame's sequence counter; it
    /// may wrap). The cycle takes a sample as new only when this moved.
    pub counter: u64,
    /// The source's own status (for the CAN sensor its status byte; 0 = valid).
    pub status: u32,
}

/// Creates a latest-value slot: one writer publishes, one reader always gets the newest
/// complete value. Both sides are wait-free (a triple buffer: one atomic swap each).
pub fn latest_slot<T: Copy + Send + Default>() -> (LatestWriter<T>, LatestReader<T>) {
    let (input, output) = triple_buffer::triple_buffer(&Stamped::<T>::default());
    (LatestWriter { input, seq: 0 }, LatestReader { output })
}

/// The writing end of a [`latest_slot`] (the sensor thread).
#[derive(Debug)]
pub struct LatestWriter<T: Copy + Send> {
    input: triple_buffer::Input<Stamped<T>>,
    seq: u64,
}

impl<T: Copy + Send> LatestWriter<T> {
    /// Publishes `value` acquired at `time_ns`; returns its sequence number.
    pub fn publish(&mut self, time_ns: u64, value: T) -> u64 {
        self.seq += 1;
        self.input.write(Stamped {
            seq: self.seq,
            time_ns,
            value,
        });
        self.seq
    }
}

/// The reading end of a [`latest_slot`] (the cycle).
#[derive(Debug)]
pub struct LatestReader<T: Copy + Send> {
    output: triple_buffer::Output<Stamped<T>>,
}

impl<T: Copy + Send> LatestReader<T> {
    /// The newest published value with its stamp (`seq == 0`: nothing yet). Wait-free.
    #[inline]
    pub fn latest(&mut self) -> Stamped<T> {
        *self.output.read()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{offset_of, size_of};
    use proptest::prelude::*;
    use std::collections::VecDeque;

    fn sample(cycle: u64) -> TelemetrySample {
        TelemetrySample {
            cycle,
            time_ns: cycle * 1000,
            q: [cycle as f64; 7],
            ..Default::default()
        }
    }

    #[test]
    fn telemetry_sample_has_no_padding_and_a_fixed_layout() {
        assert_eq!(size_of::<TelemetrySample>(), 728);
        assert_eq!(offset_of!(TelemetrySample, missed), 32);
        assert_eq!(offset_of!(TelemetrySample, faults), 36);
        assert_eq!(offset_of!(TelemetrySample, q), 40);
        assert_eq!(offset_of!(TelemetrySample, q_cmd), 96);
        assert_eq!(offset_of!(TelemetrySample, wrench_raw), 152);
        assert_eq!(offset_of!(TelemetrySample, xr), 392);
        assert_eq!(offset_of!(TelemetrySample, statuswords), 440);
        assert_eq!(offset_of!(TelemetrySample, force_age_ns), 456);
        assert_eq!(offset_of!(TelemetrySample, phase), 464);
        assert_eq!(offset_of!(TelemetrySample, ke_estimate), 472);
        assert_eq!(offset_of!(TelemetrySample, ke_sigma), 520);
        assert_eq!(offset_of!(TelemetrySample, gains_b), 568);
        assert_eq!(offset_of!(TelemetrySample, gains_ki), 616);
        assert_eq!(offset_of!(TelemetrySample, oscillation_rms), 664);
        assert_eq!(offset_of!(TelemetrySample, guard_events), 712);
        assert_eq!(offset_of!(TelemetrySample, ke_confident), 716);
        assert_eq!(offset_of!(TelemetrySample, dc_offset_ns), 720);
        // The descriptor is contiguous and in order: each field starts where the last ended.
        let mut end = 0;
        for f in TelemetrySample::LAYOUT {
            assert_eq!(f.offset, end, "{}", f.name);
            let elem: usize = f.dtype[2..].parse().unwrap();
            end += elem * f.count;
        }
        assert_eq!(end, TelemetrySample::SIZE);
        let s = TelemetrySample {
            cycle: 0x0102,
            statuswords: [0, 0, 0, 0, 0, 0, 0, 0xBEEF],
            ..Default::default()
        };
        let b = s.as_bytes();
        assert_eq!((b[0], b[1]), (0x02, 0x01));
        assert_eq!((b[454], b[455]), (0xEF, 0xBE));
    }

    #[test]
    fn capacities_are_validated() {
        assert!(matches!(
            telemetry_ring(0),
            Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "capacity",
                ..
            }))
        ));
        assert!(command_ring(MAX_CAPACITY + 1).is_err());
        let (p, _c) = telemetry_ring(16).unwrap();
        assert_eq!((p.capacity(), p.free()), (16, 16));
    }

    #[test]
    fn a_full_telemetry_ring_drops_and_counts_without_overwriting() {
        let (mut p, mut c) = telemetry_ring(4).unwrap();
        for i in 0..10 {
            assert_eq!(p.push(&sample(i)), i < 4);
        }
        assert_eq!((p.dropped(), c.dropped()), (6, 6));
        // The queued ones are the first four, untouched.
        let mut out = Vec::new();
        assert_eq!(c.drain_into(&mut out, 100), 4);
        assert_eq!(
            out.iter().map(|s| s.cycle).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
        assert!(c.is_empty());
        assert!(p.push(&sample(10)));
        assert_eq!(c.pop().unwrap(), sample(10));
        assert!(!c.is_abandoned());
        drop(p);
        assert!(c.is_abandoned());
    }

    proptest! {
        /// Against a queue model: below capacity nothing is lost or reordered; at capacity the
        /// new item is dropped and counted.
        #[test]
        fn telemetry_ring_never_loses_or_reorders_below_capacity(
            cap in 1usize..64,
            ops in prop::collection::vec((any::<bool>(), 1usize..8), 1..200),
        ) {
            let (mut p, mut c) = telemetry_ring(cap).unwrap();
            let mut model = VecDeque::new();
            let mut next = 0u64;
            let mut dropped = 0u64;
            let mut out = Vec::new();
            for (push, n) in ops {
                if push {
                    for _ in 0..n {
                        let ok = p.push(&sample(next));
                        prop_assert_eq!(ok, model.len() < cap);
                        if ok { model.push_back(next) } else { dropped += 1 }
                        next += 1;
                    }
                } else {
                    out.clear();
                    let got = c.drain_into(&mut out, n);
                    prop_assert_eq!(got, n.min(model.len()));
                    for s in &out {
                        prop_assert_eq!(s, &sample(model.pop_front().unwrap()));
                    }
                }
            }
            prop_assert_eq!(p.dropped(), dropped);
            prop_assert_eq!(c.dropped(), dropped);
            prop_assert_eq!(c.len(), model.len());
        }
    }

    #[test]
    fn telemetry_across_threads_keeps_order_and_accounts_for_every_sample() {
        const N: u64 = 100_000;
        for cap in [N as usize, 64] {
            let (mut p, mut c) = telemetry_ring(cap).unwrap();
            let producer = std::thread::spawn(move || {
                for i in 0..N {
                    p.push(&sample(i));
                }
                p.dropped()
            });
            let mut received = 0u64;
            let mut last: Option<u64> = None;
            loop {
                let abandoned = c.is_abandoned();
                while let Some(s) = c.pop() {
                    assert_eq!(s, sample(s.cycle), "torn sample");
                    assert!(last.is_none_or(|l| s.cycle > l), "reordered");
                    last = Some(s.cycle);
                    received += 1;
                }
                if abandoned {
                    break;
                }
                std::thread::yield_now();
            }
            let dropped = producer.join().unwrap();
            assert_eq!(received + dropped, N);
            assert_eq!(c.dropped(), dropped);
            if cap == N as usize {
                assert_eq!(dropped, 0, "below capacity nothing is lost");
            }
        }
    }

    fn gains() -> AxisGains {
        AxisGains {
            m: 1.0,
            b: 300.0,
            k: 0.0,
            ki: 20.0,
            u_max: f64::INFINITY,
        }
    }

    #[test]
    fn commands_arrive_in_order_and_invalid_ones_are_refused_unqueued() {
        let (mut tx, mut rx) = command_ring(4).unwrap();
        tx.send(Command::SetForce {
            fd: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
        })
        .unwrap();
        tx.send(Command::SetGains {
            axis: 2,
            gains: gains(),
        })
        .unwrap();
        let bad = [
            (
                Command::SetForce {
                    fd: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0],
                },
                "fd[1]",
            ),
            (
                Command::SetGains {
                    axis: 6,
                    gains: gains(),
                },
                "axis",
            ),
            (
                Command::SetGains {
                    axis: 0,
                    gains: AxisGains { m: 0.0, ..gains() },
                },
                "m",
            ),
            (
                Command::SetGains {
                    axis: 0,
                    gains: AxisGains { b: -1.0, ..gains() },
                },
                "b",
            ),
            (
                Command::SetGains {
                    axis: 0,
                    gains: AxisGains { k: -1.0, ..gains() },
                },
                "k",
            ),
            (
                Command::SetGains {
                    axis: 0,
                    gains: AxisGains {
                        ki: f64::INFINITY,
                        ..gains()
                    },
                },
                "ki",
            ),
            (
                Command::SetGains {
                    axis: 0,
                    gains: AxisGains {
                        u_max: 0.0,
                        ..gains()
                    },
                },
                "u_max",
            ),
        ];
        for (cmd, field) in bad {
            let e = tx.send(cmd).unwrap_err();
            assert!(
                e.to_string().contains(&format!("`{field}`")),
                "{field}: {e}"
            );
        }
        tx.send(Command::Heartbeat { seq: 7 }).unwrap();
        tx.send(Command::Start).unwrap();
        assert_eq!(
            tx.send(Command::Stop).unwrap_err(),
            Error::RingFull {
                ring: "command",
                capacity: 4
            }
        );
        assert!(matches!(rx.try_recv(), Some(Command::SetForce { fd }) if fd[2] == 5.0));
        assert!(matches!(
            rx.try_recv(),
            Some(Command::SetGains { axis: 2, .. })
        ));
        assert_eq!(rx.try_recv(), Some(Command::Heartbeat { seq: 7 }));
        assert_eq!(rx.try_recv(), Some(Command::Start));
        assert_eq!(rx.try_recv(), None);
        for c in [Command::Pause, Command::Stop, Command::Shutdown] {
            tx.send(c).unwrap();
            assert_eq!(rx.try_recv(), Some(c));
        }
        assert!(!rx.is_abandoned());
        drop(tx);
        assert!(rx.is_abandoned());
    }

    #[test]
    fn latest_slot_reports_nothing_then_the_newest_value_and_its_age() {
        let (mut w, mut r) = latest_slot::<ForceSample>();
        let s = r.latest();
        assert_eq!((s.seq, s.age_ns(1_000)), (0, None));
        let f = |z| ForceSample {
            wrench: [0.0, 0.0, z, 0.0, 0.0, 0.0],
            counter: 0,
            status: 0,
        };
        assert_eq!(w.publish(1_000, f(1.0)), 1);
        assert_eq!(w.publish(2_000, f(2.0)), 2);
        let s = r.latest();
        assert_eq!((s.seq, s.time_ns, s.value), (2, 2_000, f(2.0)));
        assert_eq!(s.age_ns(5_000), Some(3_000));
        assert_eq!(
            s.age_ns(1_500),
            Some(0),
            "a stamp ahead of the reader's clock is age 0"
        );
        // Reading again without a new publication gives the same value (it does not go away).
        assert_eq!(r.latest().seq, 2);
    }

    #[test]
    fn latest_slot_across_threads_is_never_torn_and_never_goes_back() {
        const N: u64 = 200_000;
        let (mut w, mut r) = latest_slot::<ForceSample>();
        let writer = std::thread::spawn(move || {
            for i in 1..=N {
                let v = i as f64;
                w.publish(
                    i * 10,
                    ForceSample {
                        wrench: [v; 6],
                        counter: i,
                        status: i as u32,
                    },
                );
            }
        });
        let mut last = 0;
        let mut check = |r: &mut LatestReader<ForceSample>| {
            let s = r.latest();
            assert!(s.seq >= last, "went back from {last} to {}", s.seq);
            if s.seq > 0 {
                // Every field belongs to the same publication.
                assert_eq!(s.time_ns, s.seq * 10);
                assert_eq!(s.value.wrench, [s.seq as f64; 6]);
                assert_eq!(u64::from(s.value.status), s.seq);
                assert_eq!(s.value.counter, s.seq);
            }
            last = s.seq;
            last
        };
        while !writer.is_finished() {
            check(&mut r);
        }
        writer.join().unwrap();
        // After the join, the very next read must see the writer's last value.
        assert_eq!(check(&mut r), N);
    }
}
