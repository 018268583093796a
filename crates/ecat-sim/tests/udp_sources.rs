//! EtherCAT over UDP against what a network can deliver: datagrams longer than an EtherCAT
//! frame, datagrams from a source no reply can reach (port 0, a broadcast address), and a seeded
//! fuzz of both mixed with ordinary frames. Serving never stops, every probe interleaved is
//! answered, and the counters say what was dropped and why.
//!
//! A source no reply can reach cannot be bound by a UDP socket: those datagrams are forged with a
//! raw IP socket (`IPPROTO_RAW`, the header written here) on loopback, which needs root. The
//! tests that do are skipped when not root, unless `CI=true`, where they must run. Every forged
//! source is one whose reply stays on this machine or is refused by the socket: a loopback
//! address, with port 0 or a port of a socket this test holds, or a broadcast address.
//!
//! `UDP_FUZZ_DATAGRAMS=N` and `UDP_FUZZ_SEED=S` change the fuzz's count and seed.

use std::io::{self, BufRead, BufReader, Read};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use ecat_sim::config::Config;
use ecat_sim::frame::{self, Command, FrameBuilder};
use ecat_sim::link::{LinkStats, udp::MAX_PAYLOAD};
use ecat_sim::{Endpoint, Server};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const BIN: &str = env!("CARGO_BIN_EXE_ecat-sim");
/// How long any one expected event may take.
const DEADLINE: Duration = Duration::from_secs(5);
/// The largest UDP payload IPv4 can carry.
const MAX_UDP: usize = 65_507;

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"))
}

/// `None` with the reason printed when the test cannot run here (a panic under `CI=true`).
fn unavailable<T>(reason: String) -> Option<T> {
    assert!(!in_ci(), "CI=true but {reason}");
    eprintln!("skipped: {reason}");
    None
}

/// A raw IPv4 socket that sends UDP datagrams with any source address and port.
struct Forger(OwnedFd);

impl Forger {
    /// `None` (skipped) when not root.
    fn open() -> Option<Forger> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return unavailable("not root: cannot open a raw IP socket to forge sources".into());
        }
        // SAFETY: plain socket(2) call; the result is checked. IPPROTO_RAW implies IP_HDRINCL.
        let fd = unsafe { libc::socket(libc::AF_INET, libc::SOCK_RAW, libc::IPPROTO_RAW) };
        if fd < 0 {
            return unavailable(format!("raw IP socket: {}", io::Error::last_os_error()));
        }
        // SAFETY: a fresh descriptor we own.
        Some(Forger(unsafe { OwnedFd::from_raw_fd(fd) }))
    }

    /// Send `payload` as a UDP datagram from `src` to `dst` (no UDP checksum, which IPv4 allows;
    /// the kernel fills in the IP checksum and identification).
    fn send(&self, src: SocketAddrV4, dst: SocketAddrV4, payload: &[u8]) {
        let total = 20 + 8 + payload.len();
        let mut p = Vec::with_capacity(total);
        p.extend_from_slice(&[0x45, 0]);
        p.extend_from_slice(&(total as u16).to_be_bytes());
        p.extend_from_slice(&[0, 0, 0, 0, 64, libc::IPPROTO_UDP as u8, 0, 0]);
        p.extend_from_slice(&src.ip().octets());
        p.extend_from_slice(&dst.ip().octets());
        p.extend_from_slice(&src.port().to_be_bytes());
        p.extend_from_slice(&dst.port().to_be_bytes());
        p.extend_from_slice(&((8 + payload.len()) as u16).to_be_bytes());
        p.extend_from_slice(&[0, 0]);
        p.extend_from_slice(payload);
        let to = libc::sockaddr_in {
            sin_family: libc::AF_INET as libc::sa_family_t,
            sin_port: 0,
            sin_addr: libc::in_addr {
                s_addr: u32::from(*dst.ip()).to_be(),
            },
            sin_zero: [0; 8],
        };
        // SAFETY: p and to are valid for the lengths passed.
        let n = unsafe {
            libc::sendto(
                self.0.as_raw_fd(),
                p.as_ptr().cast(),
                p.len(),
                0,
                (&raw const to).cast(),
                std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t,
            )
        };
        assert_eq!(
            n,
            total as isize,
            "forged send: {}",
            io::Error::last_os_error()
        );
    }
}

/// The probe: a BRD of the ESC type register, read-only, answered by all eight SubDevices.
fn probe_frame(index: u8) -> Vec<u8> {
    FrameBuilder::udp()
        .physical(Command::Brd, index, 0, 0x0000, &[0; 2])
        .build()
}

/// A socket that probes the server and checks the answer.
struct Prober {
    sock: UdpSocket,
    to: SocketAddr,
    sent: u64,
}

impl Prober {
    fn new(to: SocketAddr) -> Prober {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(DEADLINE)).unwrap();
        Prober { sock, to, sent: 0 }
    }

    /// Probe and require the right answer within the deadline: the readiness signal, and the
    /// proof that serving goes on.
    fn probe(&mut self) {
        let index = (self.sent % 251) as u8;
        let req = probe_frame(index);
        self.sock.send_to(&req, self.to).unwrap();
        self.sent += 1;
        let mut buf = [0u8; 2048];
        let (n, _) = self
            .sock
            .recv_from(&mut buf)
            .unwrap_or_else(|e| panic!("probe {} unanswered: {e}", self.sent));
        assert_eq!(n, req.len(), "a reply is the request, processed in place");
        let d = frame::datagrams(&buf[..n]).next().unwrap();
        assert_eq!(
            (d.index, d.wkc, d.data[0]),
            (index, 8, 0x11),
            "eight ESCs of type 0x11"
        );
    }
}

/// Wait until the server has received `n` frames (the datagrams sent before a probe may arrive
/// after it: two sockets), then return the counters.
fn received(server: &Server, n: u64) -> LinkStats {
    let end = Instant::now() + DEADLINE;
    loop {
        let s = server.stats();
        if s.received >= n {
            return s;
        }
        assert!(Instant::now() < end, "only {s:?} of {n} frames received");
        std::thread::yield_now();
    }
}

fn serve() -> (Server, SocketAddrV4) {
    let server = Server::start(
        Config::default(),
        &Endpoint::Udp("127.0.0.1:0".into()),
        None,
    )
    .unwrap();
    let SocketAddr::V4(addr) = server.udp_addr().unwrap() else {
        unreachable!("bound on 127.0.0.1")
    };
    (server, addr)
}

/// The longest payload answered: one BRD whose data fills it.
fn longest_frame() -> Vec<u8> {
    let data = vec![0u8; MAX_PAYLOAD - 2 - 10 - 2];
    let f = FrameBuilder::udp()
        .physical(Command::Brd, 7, 0, 0x1000, &data)
        .build();
    assert_eq!(f.len(), MAX_PAYLOAD);
    f
}

#[test]
fn datagrams_longer_than_an_ethercat_frame_are_dropped_and_counted() {
    let (mut server, addr) = serve();
    let mut p = Prober::new(addr.into());
    p.probe();
    let longest = longest_frame();
    p.sock.send_to(&longest, addr).unwrap();
    let mut buf = vec![0u8; MAX_UDP];
    let (n, _) = p.sock.recv_from(&mut buf).unwrap();
    assert_eq!(n, MAX_PAYLOAD, "the longest frame is answered whole");
    assert_eq!(frame::datagrams(&buf[..n]).next().unwrap().wkc, 8);
    // The same frame with trailing bytes: its first MAX_PAYLOAD bytes are a valid frame, so a
    // server reading only those would answer it.
    let sizes = [MAX_PAYLOAD + 1, 1600, 9000, MAX_UDP];
    for len in sizes {
        let mut d = longest.clone();
        d.resize(len, 0xA5);
        p.sock.send_to(&d, addr).unwrap();
        // The next datagram on this socket is the probe's reply, not a reply to `d`.
        p.probe();
    }
    let want = 1 + 1 + 2 * sizes.len() as u64;
    let stats = received(&server, want);
    assert!(server.is_running());
    assert_eq!(stats, server.stop().unwrap());
    assert_eq!(
        stats,
        LinkStats {
            received: want,
            replied: 2 + sizes.len() as u64,
            oversized: sizes.len() as u64,
            ..LinkStats::default()
        }
    );
}

/// Sources whose reply the socket refuses: port 0 (EINVAL), a broadcast address without
/// SO_BROADCAST (EACCES). `sink` is the port of a socket the test holds.
fn unreachable_sources(sink: u16) -> [SocketAddrV4; 5] {
    [
        SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
        SocketAddrV4::new(Ipv4Addr::BROADCAST, sink),
        SocketAddrV4::new(Ipv4Addr::BROADCAST, 0),
        SocketAddrV4::new(Ipv4Addr::new(127, 255, 255, 255), sink),
        // The kernel writes 127.0.0.1 for a source of 0.0.0.0: port 0 again.
        SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0),
    ]
}

#[test]
fn replies_to_unreachable_sources_are_dropped_and_counted() {
    let Some(forger) = Forger::open() else { return };
    let (mut server, addr) = serve();
    let mut p = Prober::new(addr.into());
    p.probe();
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    sink.set_read_timeout(Some(DEADLINE)).unwrap();
    let sink_port = sink.local_addr().unwrap().port();
    let bad = unreachable_sources(sink_port);
    for src in bad {
        forger.send(src, addr, &probe_frame(99));
        p.probe();
    }
    // A forged source the reply can reach: the forged path itself works.
    forger.send(
        SocketAddrV4::new(Ipv4Addr::LOCALHOST, sink_port),
        addr,
        &probe_frame(42),
    );
    let mut buf = [0u8; 2048];
    let (n, _) = sink.recv_from(&mut buf).unwrap();
    assert_eq!(frame::datagrams(&buf[..n]).next().unwrap().index, 42);
    // From an unreachable source, an oversized and a malformed frame count as such.
    let mut long = longest_frame();
    long.push(0);
    forger.send(bad[0], addr, &long);
    forger.send(bad[1], addr, &[0x01, 0x10, 0xFF]);
    p.probe();
    let want = 1 + 2 * bad.len() as u64 + 1 + 2 + 1;
    let stats = received(&server, want);
    assert!(server.is_running());
    assert_eq!(stats, server.stop().unwrap());
    assert_eq!(
        stats,
        LinkStats {
            received: want,
            replied: p.sent + 1,
            malformed: 1,
            lost: 0,
            oversized: 1,
            send_failed: bad.len() as u64,
        }
    );
}

/// The binary: forged sources and oversized datagrams, then SIGTERM; exit 0, counted in the
/// final line.
#[test]
fn the_binary_serves_on_and_counts_in_its_final_line() {
    let Some(forger) = Forger::open() else { return };
    let mut child = Process::new(BIN)
        .args(["--udp", "127.0.0.1:0"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr: SocketAddrV4 = line.trim().rsplit(' ').next().unwrap().parse().unwrap();
    let mut p = Prober::new(addr.into());
    p.probe();
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    let bad = unreachable_sources(sink.local_addr().unwrap().port());
    let mut long = longest_frame();
    long.resize(4000, 0);
    for src in bad {
        forger.send(src, addr, &probe_frame(1));
        p.sock.send_to(&long, addr).unwrap();
        p.probe();
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let status = child.wait().unwrap();
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    assert!(status.success(), "{rest}");
    let n = bad.len();
    let want = format!(
        "{} frames received, {} replied, 0 malformed, 0 lost, {n} oversized, {n} send failed",
        1 + 3 * n,
        1 + n
    );
    assert!(rest.contains(&want), "{rest}");
}

/// What a fuzzed datagram is, and what the server must make of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fate {
    Replied,
    Malformed,
    Oversized,
    SendFailed,
}

fn random_len(rng: &mut Xoshiro256PlusPlus, max: usize) -> usize {
    const EDGES: [usize; 8] = [
        0,
        1,
        2,
        13,
        14,
        MAX_PAYLOAD - 1,
        MAX_PAYLOAD,
        MAX_PAYLOAD + 1,
    ];
    if rng.next_u32().is_multiple_of(8) {
        EDGES[rng.next_u32() as usize % EDGES.len()].min(max)
    } else {
        rng.next_u32() as usize % (max + 1)
    }
}

/// A random read frame of one to three datagrams (reads leave the probe's answer unchanged).
fn read_frame(rng: &mut Xoshiro256PlusPlus) -> Vec<u8> {
    let mut b = FrameBuilder::udp();
    for _ in 0..=rng.next_u32() % 3 {
        let cmd =
            [Command::Brd, Command::Aprd, Command::Fprd, Command::Lrd][rng.next_u32() as usize % 4];
        let data = vec![0u8; rng.next_u32() as usize % 64];
        b = b.raw(cmd as u8, rng.next_u32() as u8, rng.next_u32(), &data);
    }
    b.build()
}

fn fuzz_payload(rng: &mut Xoshiro256PlusPlus) -> Vec<u8> {
    match rng.next_u32() % 6 {
        // Random bytes.
        0 => {
            let mut d = vec![0u8; random_len(rng, MAX_PAYLOAD + 64)];
            rng.fill_bytes(&mut d);
            d
        }
        // A read frame.
        1 => read_frame(rng),
        // A read frame with trailing bytes, up to and past the limit.
        2 => {
            let mut d = read_frame(rng);
            let len = random_len(rng, MAX_PAYLOAD + 64).max(d.len());
            d.resize(len, rng.next_u32() as u8);
            d
        }
        // A read frame cut short.
        3 => {
            let mut d = read_frame(rng);
            d.truncate(rng.next_u32() as usize % d.len());
            d
        }
        // A read frame with a few bytes flipped (a write may come out of it: the probe reads
        // a read-only register).
        4 => {
            let mut d = read_frame(rng);
            for _ in 0..=rng.next_u32() % 3 {
                let i = rng.next_u32() as usize % d.len();
                d[i] ^= 1 << (rng.next_u32() % 8);
            }
            d
        }
        // Oversized: a valid frame padded far past the limit, now and then to the most UDP
        // carries.
        _ => {
            let mut d = read_frame(rng);
            let len = if rng.next_u32().is_multiple_of(16) {
                MAX_UDP - rng.next_u32() as usize % 64
            } else {
                MAX_PAYLOAD + 1 + rng.next_u32() as usize % 3000
            };
            d.resize(len, 0);
            d
        }
    }
}

#[test]
fn a_seeded_fuzz_with_odd_sources_never_stops_serving() {
    let Some(forger) = Forger::open() else { return };
    let count: usize = std::env::var("UDP_FUZZ_DATAGRAMS").map_or(3000, |v| v.parse().unwrap());
    let seed: u64 = std::env::var("UDP_FUZZ_SEED").map_or(20_261_214, |v| v.parse().unwrap());
    let start = Instant::now();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let (mut server, addr) = serve();
    let mut p = Prober::new(addr.into());
    p.probe();
    // Replies to ordinary and reachable forged sources land here (unread: the kernel drops what
    // does not fit).
    let fuzz = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sink_port = fuzz.local_addr().unwrap().port();
    let bad = unreachable_sources(sink_port);
    let reachable = |rng: &mut Xoshiro256PlusPlus| {
        // Anywhere in 127/8 on the fuzz socket's port: nothing else on the host holds that port.
        let ip = Ipv4Addr::new(127, rng.next_u32() as u8, rng.next_u32() as u8, 1);
        SocketAddrV4::new(ip, sink_port)
    };
    let mut fates = [0u64; 4];
    let mut sent = 0usize;
    while sent < count {
        // A batch, then a probe. A batch is a few datagrams of at most a few kB, or ends with
        // its first larger one: it always fits the server's receive buffer, so none is lost.
        for _ in 0..1 + rng.next_u32() % 8 {
            let d = fuzz_payload(&mut rng);
            let big = d.len() > 5000;
            let source = rng.next_u32() % 4;
            let fate = if d.len() > MAX_PAYLOAD {
                Fate::Oversized
            } else if frame::validate(&d).is_err() {
                Fate::Malformed
            } else if source == 0 {
                Fate::SendFailed
            } else {
                Fate::Replied
            };
            match source {
                0 => forger.send(bad[rng.next_u32() as usize % bad.len()], addr, &d),
                1 => forger.send(reachable(&mut rng), addr, &d),
                _ => {
                    fuzz.send_to(&d, addr).unwrap();
                }
            }
            fates[fate as usize] += 1;
            sent += 1;
            if big {
                break;
            }
        }
        p.probe();
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{sent} datagrams took too long"
        );
    }
    let total = sent as u64 + p.sent;
    let stats = received(&server, total);
    assert!(server.is_running());
    assert_eq!(stats, server.stop().unwrap());
    let [replied, malformed, oversized, send_failed] = fates;
    eprintln!(
        "{sent} fuzzed datagrams and {} probes in {:?}: {stats:?}",
        p.sent,
        start.elapsed()
    );
    assert_eq!(
        stats,
        LinkStats {
            received: total,
            replied: replied + p.sent,
            malformed,
            lost: 0,
            oversized,
            send_failed,
        }
    );
    assert!(
        oversized > 0 && send_failed > 0 && malformed > 0,
        "{stats:?}"
    );
}
