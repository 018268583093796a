//! A network card as a [`FrameLink`]: an `AF_PACKET` raw socket bound to EtherType 0x88A4 on one
//! interface, exchanging one frame at a time on the cycle thread.
//!
//! # Why not ethercrab's `tx_rx_task`
//! ethercrab's own raw-socket task ends (returns an error) on the first received frame it
//! cannot match to a frame in flight. A reply that arrives after its PDU time-out is exactly
//! that: the time-out released the frame slot, so the late reply is unmatched, the task stops,
//! and every later cyclic frame is queued but never sent — each one then "lost" at its time-out.
//! One late reply over a veth pair cost the rest of the run (measured: 1253 of 1285 cycles).
//!
//! Here a reply is taken only if it answers the frame just sent (same length, same first PDU
//! command and index — ethercrab gives every PDU a fresh index); anything else on the wire (a
//! late reply to an earlier frame, another protocol's traffic the filter let through) is
//! dropped. So a late reply costs its own cycle only.
//!
//! # Late, not lost
//! A cyclic frame whose reply did not come by the end of its wait is reported lost to its cycle
//! — but the link remembers it (the last [`GIVEN_UP`] such frames). A reply that shows up later
//! answering one of them (same length, command and index) is a *late* reply: counted in
//! [`RawLink::late`] and handed to the engine by [`FrameLink::take_late_replies`] with how long
//! after the end of its wait it was seen, so a host stall (replies late) is told from a lost
//! link (no replies at all). Anything else received is counted in [`RawLink::stale`]. Frames
//! are received before each send as well, so a late reply is seen at the start of the next
//! exchange at the latest, not only after the next frame went out.
//!
//! Exchanging synchronously on the cycle thread also takes the helper thread, its async
//! reactor and a cross-thread wake-up per frame out of the cycle's latency.
//!
//! In the cycle the reply is first awaited by spinning on a non-blocking receive, for at most
//! [`SPIN_NS`] (as SOEM does for the whole wait): a reply comes within tens of µs, and a thread
//! put to sleep adds its wake-up latency to every cycle. Past that the thread sleeps in
//! `ppoll(2)`, so a slow far end does not cost a CPU that it may itself need (a 2-core machine
//! without real-time priorities), but only until [`SPIN_TO_DEADLINE_NS`] before the deadline:
//! the last stretch is spun, so the wait ends at its deadline and not a wake-up latency after
//! it. During bring-up it sleeps at once (the last stretch alike). Nothing here allocates after
//! [`RawLink::open`].
//!
//! The cyclic wait ends at the time-out or at the cycle's [`FrameLink::reply_by`] instant,
//! whichever comes first: the time-out counts from the send, but what matters is that the cycle
//! still finishes before its next deadline. Measured at 8 kHz over veth before this bound, each
//! lost reply also made the cycle miss the next deadline (a 100 µs time-out after a send ~5 µs
//! into the cycle, then ~20 µs of work: past the 125 µs period).

use std::io;
use std::os::fd::AsRawFd;
use std::time::Duration;

use iaac_proto::{ETHERTYPE_ETHERCAT, PacketSocket, Receive};

use crate::bus::{FrameLink, LateReplies, MAX_FRAME};
use crate::clock::monotonic_ns;

/// Offset of the first PDU's command byte (Ethernet header 14 + EtherCAT header 2).
const FIRST_PDU_COMMAND: usize = 16;
/// Offset of the first PDU's index byte.
const FIRST_PDU_INDEX: usize = 17;

/// Longest spin for a cyclic reply before the thread sleeps, ns.
pub const SPIN_NS: u64 = 50_000;

/// The last stretch of any wait is spun, not slept, ns: a thread woken from a sleep can be tens
/// of µs late (more on a virtual machine), and a wait that overshoots its deadline makes the
/// cycle miss the next one. Measured at 8 kHz over veth before: every lost reply slept to the
/// bound, woke 10–30 µs after it (and now and then 850 µs), and the cycle overran.
pub const SPIN_TO_DEADLINE_NS: u64 = 100_000;

/// Cyclic frames given up (no reply by the end of their wait) that the link remembers, so a
/// reply arriving later is recognised as late. ethercrab's PDU index is one byte: a remembered
/// frame older than [`GIVEN_UP_MAX_AGE`] exchanges is forgotten before its index comes round.
pub const GIVEN_UP: usize = 16;
/// Exchanges after which a given-up frame is forgotten (a reply later than this is stale).
pub const GIVEN_UP_MAX_AGE: u64 = 64;

/// What identifies the reply to a frame: its length, our source MAC (a reply carries another)
/// and its first PDU's command and index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct FrameKey {
    len: usize,
    source: [u8; 6],
    command: u8,
    index: u8,
}

impl FrameKey {
    /// The key of a frame we send (`None` for one too short to carry a PDU).
    fn of(frame: &[u8]) -> Option<Self> {
        (frame.len() > FIRST_PDU_INDEX).then(|| {
            let mut source = [0; 6];
            source.copy_from_slice(&frame[6..12]);
            Self {
                len: frame.len(),
                source,
                command: frame[FIRST_PDU_COMMAND],
                index: frame[FIRST_PDU_INDEX],
            }
        })
    }

    /// Whether `reply` answers the frame: same length, EtherCAT, another source MAC (the first
    /// SubDevice sets the locally-administered bit; an unchanged one is our own frame looped
    /// back, as on `lo` or a switch mirroring it), same first PDU command and index.
    fn answered_by(&self, reply: &[u8]) -> bool {
        reply.len() == self.len
            && reply.len() > FIRST_PDU_INDEX
            && reply[6..12] != self.source
            && reply[12..14] == ETHERTYPE_ETHERCAT.to_be_bytes()
            && reply[FIRST_PDU_COMMAND] == self.command
            && reply[FIRST_PDU_INDEX] == self.index
    }
}

/// A cyclic frame given up: its key, the exchange it was sent in and when its wait ended.
#[derive(Debug, Clone, Copy)]
struct GivenUp {
    key: FrameKey,
    exchange: u64,
    ended_ns: u64,
}

/// How long the link waits for a reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplyTimeouts {
    /// During bring-up and shutdown (mailbox and EEPROM traffic; a slow reply costs time, not
    /// a cycle).
    pub bringup: Duration,
    /// During the cyclic exchange (under the period, so a lost reply costs one cycle).
    pub cyclic: Duration,
}

/// An `AF_PACKET` socket on one interface (iaac-proto's [`PacketSocket`], non-blocking),
/// answering frames synchronously.
#[derive(Debug)]
pub struct RawLink {
    socket: PacketSocket,
    timeouts: ReplyTimeouts,
    cyclic: bool,
    buf: [u8; MAX_FRAME],
    stale: u64,
    timed_out: u64,
    late: u64,
    /// [`FrameLink::reply_by`]: no cyclic reply is awaited past this instant (`u64::MAX`: none).
    reply_by_ns: u64,
    /// Cyclic frames given up, oldest overwritten first.
    given_up: [Option<GivenUp>; GIVEN_UP],
    given_up_next: usize,
    /// Cyclic exchanges so far.
    exchanges: u64,
    /// Late replies not yet taken by the engine.
    pending_late: LateReplies,
}

impl RawLink {
    /// Opens and binds a raw socket on `interface` (needs `CAP_NET_RAW`).
    ///
    /// # Errors
    /// No such interface, or the socket could not be opened or bound (permissions).
    pub fn open(interface: &str, timeouts: ReplyTimeouts) -> io::Result<Self> {
        let socket = PacketSocket::open(interface, Receive::NonBlocking)?;
        Ok(Self {
            socket,
            timeouts,
            cyclic: false,
            buf: [0; MAX_FRAME],
            stale: 0,
            timed_out: 0,
            late: 0,
            reply_by_ns: u64::MAX,
            given_up: [None; GIVEN_UP],
            given_up_next: 0,
            exchanges: 0,
            pending_late: LateReplies::default(),
        })
    }

    /// Frames received that answered neither the frame in flight nor a remembered given-up one
    /// (a reply later than [`GIVEN_UP_MAX_AGE`] exchanges, another sender's traffic), so far.
    pub const fn stale(&self) -> u64 {
        self.stale
    }

    /// Replies that answered a cyclic frame after its wait had ended (late, not lost), so far.
    pub const fn late(&self) -> u64 {
        self.late
    }

    /// Remembers a cyclic frame given up at `ended_ns`.
    fn give_up(&mut self, key: FrameKey, ended_ns: u64) {
        self.given_up[self.given_up_next] = Some(GivenUp {
            key,
            exchange: self.exchanges,
            ended_ns,
        });
        self.given_up_next = (self.given_up_next + 1) % GIVEN_UP;
    }

    /// Files a received frame (in the scratch buffer, `len` bytes) that did not answer the
    /// frame in flight: a late reply to a remembered given-up frame, or stale.
    fn file_unmatched(&mut self, len: usize) {
        let now = monotonic_ns();
        let (exchanges, buf) = (self.exchanges, &self.buf[..len]);
        let hit = self.given_up.iter_mut().find(|g| {
            g.is_some_and(|g| {
                exchanges.saturating_sub(g.exchange) <= GIVEN_UP_MAX_AGE && g.key.answered_by(buf)
            })
        });
        match hit {
            Some(slot) => {
                let ended_ns = slot.map_or(now, |g| g.ended_ns);
                *slot = None;
                self.late += 1;
                let after = now.saturating_sub(ended_ns);
                self.pending_late.add(LateReplies {
                    count: 1,
                    last_after_ns: after,
                    max_after_ns: after,
                });
            }
            None => self.stale += 1,
        }
    }

    /// Frames whose reply did not come within the time-out, so far.
    pub const fn timed_out(&self) -> u64 {
        self.timed_out
    }

    /// Sleeps until the socket is readable or `deadline_ns` (monotonic) passes.
    fn wait_readable(&self, deadline_ns: u64) {
        loop {
            let now = monotonic_ns();
            if now >= deadline_ns {
                return;
            }
            let left = deadline_ns - now;
            let ts = libc::timespec {
                tv_sec: (left / 1_000_000_000) as _,
                tv_nsec: (left % 1_000_000_000) as _,
            };
            let mut pfd = libc::pollfd {
                fd: self.socket.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
            let r = unsafe { libc::ppoll(&raw mut pfd, 1, &raw const ts, std::ptr::null()) };
            if r > 0 {
                return;
            }
            // r == 0: time-out (checked against the deadline above); r < 0: EINTR, retry.
        }
    }

    /// Receives one incoming frame (not one we sent) into the scratch buffer; its length, or
    /// `None` when nothing is queued. Any error counts as no reply (the frame is reported lost,
    /// the safety monitor judges the rest).
    fn recv(&mut self) -> Option<usize> {
        self.socket.recv(&mut self.buf).ok().flatten()
    }
}

/// Whether `reply` answers `sent` ([`FrameKey::answered_by`]).
fn answers(sent: &[u8], reply: &[u8]) -> bool {
    FrameKey::of(sent).is_some_and(|k| k.answered_by(reply))
}

impl FrameLink for RawLink {
    fn exchange(&mut self, frame: &mut [u8]) -> bool {
        // What came since the last exchange: late replies are seen now, not after this send.
        while let Some(len) = self.recv() {
            self.file_unmatched(len);
        }
        if self.cyclic {
            self.exchanges += 1;
        }
        if self.socket.send(frame).ok() != Some(frame.len()) {
            return false;
        }
        let timeout = if self.cyclic {
            self.timeouts.cyclic
        } else {
            self.timeouts.bringup
        };
        let sent_ns = monotonic_ns();
        let mut deadline = sent_ns.saturating_add(timeout.as_nanos() as u64);
        if self.cyclic {
            deadline = deadline.min(self.reply_by_ns);
        }
        let spin_until = if self.cyclic {
            sent_ns.saturating_add(SPIN_NS).min(deadline)
        } else {
            sent_ns
        };
        loop {
            while let Some(len) = self.recv() {
                if answers(frame, &self.buf[..len]) {
                    frame.copy_from_slice(&self.buf[..len]);
                    return true;
                }
                self.file_unmatched(len);
            }
            let now = monotonic_ns();
            if now >= deadline {
                self.timed_out += 1;
                if self.cyclic
                    && let Some(key) = FrameKey::of(frame)
                {
                    self.give_up(key, now);
                }
                return false;
            }
            if now < spin_until || deadline - now <= SPIN_TO_DEADLINE_NS {
                std::hint::spin_loop();
            } else {
                // Readable or not, the loop looks again; the sleep ends early enough that a late
                // wake-up from it does not carry the wait past its deadline.
                self.wait_readable(deadline - SPIN_TO_DEADLINE_NS);
            }
        }
    }

    fn set_cyclic(&mut self, cyclic: bool) {
        self.cyclic = cyclic;
        if !cyclic {
            self.reply_by_ns = u64::MAX;
        }
        // Late replies are the cycle's: neither bring-up's frames nor the way down's count.
        self.given_up = [None; GIVEN_UP];
    }

    fn reply_by(&mut self, deadline_ns: u64) {
        self.reply_by_ns = deadline_ns;
    }

    fn take_late_replies(&mut self) -> LateReplies {
        core::mem::take(&mut self.pending_late)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(command: u8, index: u8, len: usize) -> Vec<u8> {
        let mut f = vec![0u8; len];
        f[6..12].copy_from_slice(&[0x10; 6]);
        f[12..14].copy_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        f[FIRST_PDU_COMMAND] = command;
        f[FIRST_PDU_INDEX] = index;
        f
    }

    #[test]
    fn a_reply_answers_only_the_frame_with_its_pdu_index_command_and_length() {
        let sent = frame(0x0C, 7, 60);
        let reply = |command, index, len| {
            let mut r = frame(command, index, len);
            r[6] |= 0x02; // the first SubDevice marks the source MAC
            r
        };
        assert!(answers(&sent, &reply(0x0C, 7, 60)));
        assert!(!answers(&sent, &sent.clone()), "our own frame looped back");
        assert!(
            !answers(&sent, &frame(0x0C, 6, 60)),
            "a late reply to the previous frame"
        );
        assert!(!answers(&sent, &frame(0x04, 7, 60)), "another command");
        assert!(!answers(&sent, &frame(0x0C, 7, 64)), "another length");
        let mut other = frame(0x0C, 7, 60);
        other[12..14].copy_from_slice(&0x0800u16.to_be_bytes());
        assert!(!answers(&sent, &other), "not EtherCAT");
    }

    /// A raw socket on `lo`, or None where raw sockets are not permitted (outside CI, where the
    /// suite runs as root and must not skip).
    fn on_loopback(timeouts: ReplyTimeouts) -> Option<RawLink> {
        match RawLink::open("lo", timeouts) {
            Ok(link) => Some(link),
            Err(e)
                if e.kind() == io::ErrorKind::PermissionDenied
                    && !std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true")) =>
            {
                eprintln!("skipped: a raw socket needs CAP_NET_RAW ({e})");
                None
            }
            Err(e) => panic!("raw socket on lo: {e}"),
        }
    }

    #[test]
    fn a_cyclic_wait_ends_at_the_cycles_reply_by_instant() {
        // Nothing answers on lo (our own frame comes back with our MAC): the wait ends at the
        // first of the time-out (5 s) and the cycle's reply-by instant (20 ms away).
        let timeouts = ReplyTimeouts {
            bringup: Duration::from_millis(50),
            cyclic: Duration::from_secs(5),
        };
        let Some(mut link) = on_loopback(timeouts) else {
            return;
        };
        link.set_cyclic(true);
        let start = monotonic_ns();
        link.reply_by(start + 20_000_000);
        assert!(
            !link.exchange(&mut frame(0x0C, 1, 60)),
            "nothing answers on lo"
        );
        let waited = monotonic_ns() - start;
        assert!(
            waited >= 20_000_000,
            "gave up after {waited} ns, before the bound"
        );
        assert!(
            waited < 2_000_000_000,
            "waited {waited} ns: the time-out, not the bound"
        );
        assert_eq!(link.timed_out(), 1);
        // Out of the cyclic exchange the bound no longer applies: bring-up waits its own 50 ms
        // even though the last reply-by instant has passed.
        link.set_cyclic(false);
        let start = monotonic_ns();
        assert!(!link.exchange(&mut frame(0x0C, 2, 60)));
        let waited = monotonic_ns() - start;
        assert!(waited >= 50_000_000, "bring-up gave up after {waited} ns");
    }

    #[test]
    fn a_reply_after_its_wait_is_counted_late_not_lost() {
        let timeouts = ReplyTimeouts {
            bringup: Duration::from_millis(50),
            cyclic: Duration::from_millis(5),
        };
        let Some(mut link) = on_loopback(timeouts) else {
            return;
        };
        let far_end = PacketSocket::open("lo", Receive::NonBlocking).unwrap();
        link.set_cyclic(true);
        // Frame 41 gets no reply within its 5 ms: lost, as far as its cycle knows.
        let mut sent = frame(0x0C, 41, 60);
        assert!(!link.exchange(&mut sent));
        // Its reply comes 2 ms later (the far end marks the source MAC).
        std::thread::sleep(Duration::from_millis(2));
        let mut reply = sent.clone();
        reply[6] |= 0x02;
        far_end.send(&reply).unwrap();
        // Another sender's frame, or a reply to a frame never sent: stale, not late.
        let mut other = frame(0x0C, 77, 60);
        other[6] |= 0x02;
        far_end.send(&other).unwrap();
        std::thread::sleep(Duration::from_millis(1));
        // The next exchange sees both before it sends (nothing answers frame 42 either).
        assert!(!link.exchange(&mut frame(0x0C, 42, 60)));
        let late = link.take_late_replies();
        assert_eq!(late.count, 1, "{late:?}");
        assert!(
            (2_000_000..1_000_000_000).contains(&late.last_after_ns),
            "{late:?}"
        );
        assert_eq!(late.max_after_ns, late.last_after_ns);
        assert_eq!(link.late(), 1);
        assert!(link.stale() >= 1, "the unknown reply is stale");
        assert_eq!(
            link.take_late_replies(),
            LateReplies::default(),
            "taken once"
        );
        // The same reply again (a duplicate) answers nothing remembered any more.
        far_end.send(&reply).unwrap();
        std::thread::sleep(Duration::from_millis(1));
        assert!(!link.exchange(&mut frame(0x0C, 43, 60)));
        assert_eq!(link.take_late_replies().count, 0);
    }

    #[test]
    fn a_missing_interface_is_not_found() {
        let timeouts = ReplyTimeouts {
            bringup: Duration::from_millis(1),
            cyclic: Duration::from_millis(1),
        };
        let err = RawLink::open("iaac-none0", timeouts).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
    }
}
