//! How the engine reaches the bus: a [`FrameLink`] that answers a frame synchronously, driven by
//! [`LinkDriver`] on the cycle thread — the in-process emulator (composed by whoever owns both
//! crates), or a network card ([`Transport::RawSocket`], a [`crate::rawlink::RawLink`]).
//!
//! # The executor
//! ethercrab's futures only build frames and wait for their replies; something else must take
//! the sendable frames out of [`PduTx`] and hand replies to [`PduRx`]. [`LinkDriver`] does that
//! between polls, on the calling thread, with a no-op waker: poll the future, pass every
//! sendable frame through the link (the reply is handed to `PduRx` only after `send_blocking`
//! has returned — inside the closure the frame is not yet marked sent), poll again. Everything
//! happens in program order, so a run is deterministic and works with a virtual clock.
//!
//! - [`LinkDriver::block_on`] runs a bring-up future to completion (many frames, ethercrab's own
//!   time-outs on real time).
//! - [`LinkDriver::cycle`] runs one cyclic `tx_rx` lock-step: its frame goes through the link
//!   once; if the link loses it, the future is dropped (ethercrab releases the frame slot on
//!   drop) and the cycle reports a lost frame at once instead of waiting for the PDU time-out.
//!
//! Frames are copied into a fixed buffer owned by the driver, so an exchange allocates nothing.
//! ethercrab registers each frame's PDU time-out with async-io's timer reactor: a push onto a
//! preallocated lock-free queue and an eventfd write per frame; the reactor's own thread does
//! the bookkeeping.

use std::future::Future;
use std::pin::pin;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use ethercrab::{PduRx, PduTx};

use crate::emergency::aside::{SetAside, set_aside};

/// Largest Ethernet frame the driver passes through (standard MTU plus header, no FCS).
pub const MAX_FRAME: usize = 1536;

/// A link that answers an EtherCAT frame synchronously, in place. It lives on the cycle thread
/// (built there by a [`LinkFactory`]), so it need not be `Send`.
pub trait FrameLink {
    /// Passes `frame` (a whole Ethernet frame) along the line. On `true` the buffer holds the
    /// reply (same length); on `false` the frame was lost.
    fn exchange(&mut self, frame: &mut [u8]) -> bool;

    /// Time passes on the link's side: `ns` of bus time (a virtual clock advances by it; a link
    /// on real time ignores it). The engine calls it once per cycle with the period, and per
    /// frame during bring-up.
    fn advance(&mut self, ns: u64) {
        let _ = ns;
    }

    /// The engine tells the link when the cyclic exchange begins (`true`, after bring-up) and
    /// ends (`false`, before the way down): a network link then waits for a reply only up to
    /// its cyclic time-out, so a late reply costs one cycle.
    fn set_cyclic(&mut self, cyclic: bool) {
        let _ = cyclic;
    }

    /// The engine tells the link, each real-time cycle, the instant (`CLOCK_MONOTONIC`, ns) after
    /// which this cycle's reply is of no use: the cycle must still compute and finish before
    /// its next deadline. A network link stops waiting then even if its cyclic time-out is
    /// longer, so a lost reply costs its own cycle and never the next deadline too.
    fn reply_by(&mut self, deadline_ns: u64) {
        let _ = deadline_ns;
    }

    /// The replies that arrived after the link had given their frame up (a frame reported lost
    /// whose reply came later: late, not lost), since the last call. A link whose exchange
    /// cannot be late (in-process, virtual time) has none, the default.
    fn take_late_replies(&mut self) -> LateReplies {
        LateReplies::default()
    }
}

/// Replies a link saw after their frame's wait had ended ([`FrameLink::take_late_replies`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LateReplies {
    /// How many.
    pub count: u32,
    /// How long after its wait ended the last of them was seen, ns (0 when `count` is 0).
    pub last_after_ns: u64,
    /// The longest any of them came after its wait ended, ns.
    pub max_after_ns: u64,
}

impl LateReplies {
    /// Adds `other`'s (a later batch): the counts add up, its last one is the last.
    pub fn add(&mut self, other: Self) {
        if other.count > 0 {
            self.count = self.count.saturating_add(other.count);
            self.last_after_ns = other.last_after_ns;
            self.max_after_ns = self.max_after_ns.max(other.max_after_ns);
        }
    }
}

/// Builds the in-process link on the cycle thread (an emulator need not be `Send`).
pub type LinkFactory = Box<dyn FnOnce() -> Box<dyn FrameLink> + Send>;

/// Where the bus is.
pub enum Transport {
    /// A synchronous link on the cycle thread (the emulator in-process), built there by the
    /// factory.
    InProcess(LinkFactory),
    /// A Linux network interface (raw socket, needs `CAP_NET_RAW`): a [`crate::rawlink::RawLink`]
    /// on the cycle thread.
    RawSocket {
        /// Interface name, e.g. `eth0`.
        interface: String,
    },
}

impl std::fmt::Debug for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::InProcess(_) => f.write_str("InProcess"),
            Self::RawSocket { interface } => write!(f, "RawSocket({interface})"),
        }
    }
}

/// Why a future driven by [`LinkDriver::block_on`] did not finish.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stalled {
    /// Its real-time budget ran out.
    Budget,
    /// One of its frames got no reply within the link's time-out (ethercrab times no PDU
    /// itself here, see [`timed_by_the_link`]).
    FrameLost,
}

impl std::fmt::Display for Stalled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Budget => "the step did not complete",
            Self::FrameLost => "a frame got no reply within the PDU time-out",
        })
    }
}

/// ethercrab's time-outs for a MainDevice driven by a [`LinkDriver`]: `timeouts` with no PDU
/// time-out of ethercrab's own.
///
/// Every frame here is exchanged synchronously by the link, which waits for the reply itself
/// (a [`crate::rawlink::RawLink`] its PDU time-out, the in-process emulator not at all), and a
/// lost frame is reported at once (a cycle's by [`LinkDriver::cycle`], a bring-up step's by
/// [`Stalled::FrameLost`]). ethercrab's own PDU timer would only repeat that — at a cost in the
/// cycle: under its `std` feature every PDU timer is an `async_io::Timer`, registered with a
/// reactor whose helper thread is woken by a system call, and whose queue, when that thread
/// falls behind, is drained under a lock with allocation by whoever registers next. A PDU
/// time-out too long to be an instant makes that timer one that never fires and is never
/// registered. The state-transition, mailbox and EEPROM time-outs are kept.
#[must_use]
pub fn timed_by_the_link(timeouts: ethercrab::Timeouts) -> ethercrab::Timeouts {
    ethercrab::Timeouts {
        pdu: Duration::MAX,
        ..timeouts
    }
}

/// What one lock-step exchange gave.
#[derive(Debug)]
pub enum CycleOutcome<T> {
    /// The future completed.
    Done(T),
    /// The link lost a frame; the future was dropped.
    Lost,
}

/// Drives ethercrab's futures through a [`FrameLink`] on the calling thread.
pub struct LinkDriver<'sto> {
    tx: PduTx<'sto>,
    rx: PduRx<'sto>,
    link: Box<dyn FrameLink>,
    buf: [u8; MAX_FRAME],
    /// The re-reads of [`crate::emergency::aside`] during bring-up.
    scratch: [u8; MAX_FRAME],
    /// The emergencies set aside during bring-up, in order.
    set_aside: Vec<SetAside>,
    frame_ns: u64,
    frames: u64,
    lost: u64,
}

impl<'sto> LinkDriver<'sto> {
    /// A driver over `link`; during [`block_on`](Self::block_on) each frame advances the link's
    /// time by `frame_ns`.
    pub fn new(tx: PduTx<'sto>, rx: PduRx<'sto>, link: Box<dyn FrameLink>, frame_ns: u64) -> Self {
        Self {
            tx,
            rx,
            link,
            buf: [0; MAX_FRAME],
            scratch: [0; MAX_FRAME],
            set_aside: Vec::new(),
            frame_ns,
            frames: 0,
            lost: 0,
        }
    }

    /// Frames passed through the link so far.
    pub const fn frames(&self) -> u64 {
        self.frames
    }

    /// Frames the link lost so far.
    pub const fn lost(&self) -> u64 {
        self.lost
    }

    /// The link (for a composer that wants it back).
    pub fn link_mut(&mut self) -> &mut dyn FrameLink {
        self.link.as_mut()
    }

    /// Advances the link's time by `ns` (a no-op on a real link).
    pub fn advance(&mut self, ns: u64) {
        self.link.advance(ns);
    }

    /// Tells the link whether the cyclic exchange runs ([`FrameLink::set_cyclic`]).
    pub fn set_cyclic(&mut self, cyclic: bool) {
        self.link.set_cyclic(cyclic);
    }

    /// Tells the link when this cycle's reply stops being of use ([`FrameLink::reply_by`]).
    pub fn reply_by(&mut self, deadline_ns: u64) {
        self.link.reply_by(deadline_ns);
    }

    /// The late replies the link saw since the last call ([`FrameLink::take_late_replies`]).
    pub fn take_late_replies(&mut self) -> LateReplies {
        self.link.take_late_replies()
    }

    /// The emergencies [`block_on`](Self::block_on) set aside so far (station address, what it
    /// said), taken out.
    pub fn take_set_aside(&mut self) -> Vec<SetAside> {
        std::mem::take(&mut self.set_aside)
    }

    /// Passes every sendable frame through the link; with `aside` (bring-up), the emergencies in
    /// its answer are set aside ([`crate::emergency::aside`]). Returns (frames sent, frames
    /// answered).
    fn serve(&mut self, advance_ns: u64, aside: bool) -> (u32, u32) {
        let (mut sent, mut answered) = (0, 0);
        while let Some(frame) = self.tx.next_sendable_frame() {
            let buf = &mut self.buf;
            let mut len = 0;
            let ok = frame
                .send_blocking(|bytes| {
                    // A frame longer than the buffer cannot come from a PduStorage sized for
                    // one MTU; it is reported as lost rather than truncated.
                    if bytes.len() <= buf.len() {
                        buf[..bytes.len()].copy_from_slice(bytes);
                        len = bytes.len();
                    }
                    Ok(bytes.len())
                })
                .is_ok();
            sent += 1;
            self.frames += 1;
            if advance_ns > 0 {
                self.link.advance(advance_ns);
            }
            // The frame is marked sent now; only now may its reply be handed over.
            let answered_by_link = ok && len > 0 && self.link.exchange(&mut self.buf[..len]);
            if answered_by_link && aside {
                let link = &mut self.link;
                set_aside(
                    &mut self.buf[..len],
                    &mut self.scratch,
                    &mut |f| link.exchange(f),
                    &mut self.set_aside,
                );
            }
            if answered_by_link && self.rx.receive_frame(&self.buf[..len]).is_ok() {
                answered += 1;
            } else {
                self.lost += 1;
            }
        }
        (sent, answered)
    }

    /// Polls `fut` to completion, serving frames between polls, within `budget` of real time.
    ///
    /// # Errors
    /// [`Stalled::Budget`] when the budget ran out, [`Stalled::FrameLost`] as soon as a frame
    /// got no reply (the future is dropped).
    pub fn block_on<F: Future>(&mut self, fut: F, budget: Duration) -> Result<F::Output, Stalled> {
        let mut fut = pin!(fut);
        let mut cx = Context::from_waker(Waker::noop());
        let deadline = Instant::now() + budget;
        loop {
            if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
                return Ok(v);
            }
            let (sent, answered) = self.serve(self.frame_ns, true);
            if answered < sent {
                return Err(Stalled::FrameLost);
            }
            if sent == 0 {
                // ethercrab waits on one of its timers (a state poll interval or a time-out):
                // let real time pass, and bus time with it.
                self.link.advance(self.frame_ns);
                std::thread::yield_now();
            }
            if Instant::now() > deadline {
                return Err(Stalled::Budget);
            }
        }
    }

    /// One lock-step exchange: polls `fut`, passes its frames through the link, polls again,
    /// until it completes or a frame is lost. Allocation-free.
    pub fn cycle<F: Future>(&mut self, fut: F) -> CycleOutcome<F::Output> {
        let mut fut = pin!(fut);
        let mut cx = Context::from_waker(Waker::noop());
        loop {
            if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
                return CycleOutcome::Done(v);
            }
            let (sent, answered) = self.serve(0, false);
            if sent == 0 || answered < sent {
                // Nothing left to send and not complete, or a reply missing: the frame is lost
                // for this cycle. Dropping the future releases its frame slot.
                return CycleOutcome::Lost;
            }
        }
    }
}
