//! The raw-socket link against what an interface can refuse: a frame longer than an EtherCAT
//! frame can be is dropped and counted, and a reply the interface will not send (here a queue
//! discipline that holds nothing, so every send fails with ENOBUFS) is dropped and counted —
//! serving goes on, and answers again once the interface takes frames. What does end serving is
//! the socket itself failing: the interface deleted, with the reason in one line.
//!
//! Both ends of a veth pair live in a network namespace the test creates (nothing of the host's
//! is touched): the master's socket and the served line are opened from a thread that entered
//! it. Needs root and iproute2 (`ip`, `tc`). Skipped when not root, unless `CI=true`, where it
//! must run.

use std::process::Command as Process;
use std::time::{Duration, Instant};

use ecat_sim::config::Config;
use ecat_sim::frame::{self, Command, FrameBuilder, MAX_TAGGED_FRAME_LEN};
use ecat_sim::link::LinkStats;
use ecat_sim::{Endpoint, Server};
use iaac_proto::{PacketSocket, Receive};

const DEADLINE: Duration = Duration::from_secs(5);
/// The veth pair's ends in the namespace: the master's and the served line's.
const MASTER: &str = "ecm";
const LINE: &str = "ecs";

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"))
}

fn unavailable<T>(reason: String) -> Option<T> {
    assert!(!in_ci(), "CI=true but {reason}");
    eprintln!("skipped: {reason}");
    None
}

fn run(tool: &str, args: &[&str]) -> Result<(), String> {
    let out = Process::new(tool)
        .args(args)
        .output()
        .map_err(|e| format!("{tool}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{tool} {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// A namespace holding a veth pair [`MASTER`] – [`LINE`], jumbo MTU on
/// both so an oversized frame arrives; deleted (with the pair) on drop.
struct Namespace(String);

impl Drop for Namespace {
    fn drop(&mut self) {
        let _ = run("ip", &["netns", "del", &self.0]);
    }
}

fn namespace() -> Option<Namespace> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return unavailable("not root: cannot create network namespaces".into());
    }
    // Unique per test: the tests of this file run in parallel in one process.
    static MADE: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let k = MADE.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = format!("ecsraw{:x}x{k}", std::process::id());
    if let Err(e) = run("ip", &["netns", "add", &name]) {
        return unavailable(e);
    }
    let ns = Namespace(name);
    let n = ns.0.as_str();
    let setup: [&[&str]; 3] = [
        &[
            "-n", n, "link", "add", "name", MASTER, "type", "veth", "peer", "name", LINE,
        ],
        &["-n", n, "link", "set", "dev", MASTER, "mtu", "9000", "up"],
        &["-n", n, "link", "set", "dev", LINE, "mtu", "9000", "up"],
    ];
    for args in setup {
        if let Err(e) = run("ip", args) {
            return unavailable(e);
        }
    }
    Some(ns)
}

/// Opens the master's socket and starts the line, both in `ns` (from a thread of their own: the
/// namespace is entered by that thread only, the sockets stay in it).
fn open_in(ns: &str) -> (PacketSocket, Server) {
    let path = format!("/run/netns/{ns}");
    std::thread::spawn(move || {
        let f = std::fs::File::open(&path).unwrap();
        // SAFETY: a valid namespace fd; CLONE_NEWNET affects only the calling thread.
        let r = unsafe { libc::setns(std::os::fd::AsRawFd::as_raw_fd(&f), libc::CLONE_NEWNET) };
        assert_eq!(r, 0, "setns: {}", std::io::Error::last_os_error());
        let master =
            PacketSocket::open(MASTER, Receive::Timeout(Duration::from_millis(50))).unwrap();
        let server = Server::start(Config::default(), &Endpoint::Iface(LINE.into()), None).unwrap();
        (master, server)
    })
    .join()
    .unwrap()
}

/// The probe: a BRD of the ESC type register, answered by all eight SubDevices.
fn probe_frame() -> Vec<u8> {
    FrameBuilder::ethernet()
        .physical(Command::Brd, 5, 0, 0x0000, &[0; 2])
        .build()
}

/// The reply to the frame just sent within the deadline, or None.
fn reply(master: &PacketSocket) -> Option<Vec<u8>> {
    let end = Instant::now() + DEADLINE;
    let mut buf = vec![0u8; 10_000];
    while Instant::now() < end {
        if let Some(n) = master.recv(&mut buf).unwrap() {
            return Some(buf[..n].to_vec());
        }
    }
    None
}

fn probe(master: &PacketSocket) {
    let req = probe_frame();
    master.send(&req).unwrap();
    let r = reply(master).expect("the probe is answered");
    assert_eq!(r.len(), req.len());
    assert_eq!(r[6] & 0x02, 0x02, "marked by the ESCs on the way back");
    let d = frame::datagrams(&r[frame::ETH_HEADER_LEN..])
        .next()
        .unwrap();
    assert_eq!((d.index, d.wkc, d.data[0]), (5, 8, 0x11));
}

/// The counters once `n` frames have been received.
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

#[test]
fn frames_it_cannot_take_or_send_are_counted_and_serving_goes_on() {
    let Some(ns) = namespace() else { return };
    let (master, mut server) = open_in(&ns.0);
    probe(&master);
    // Oversized: a valid frame padded past the longest (tagged) frame; never answered.
    for len in [MAX_TAGGED_FRAME_LEN + 1, 4000, 9000 + 14] {
        let mut f = probe_frame();
        f.resize(len, 0);
        master.send(&f).unwrap();
        probe(&master);
    }
    // Every send fails while the line's end holds no queue.
    run(
        "tc",
        &[
            "-n", &ns.0, "qdisc", "add", "dev", LINE, "root", "pfifo", "limit", "0",
        ],
    )
    .unwrap();
    const REFUSED: u64 = 5;
    for _ in 0..REFUSED {
        master.send(&probe_frame()).unwrap();
    }
    let s = received(&server, 1 + 3 * 2 + REFUSED);
    let end = Instant::now() + DEADLINE;
    while server.stats().send_failed < REFUSED {
        assert!(Instant::now() < end, "{:?}", server.stats());
        std::thread::yield_now();
    }
    assert!(server.is_running(), "{s:?}");
    run("tc", &["-n", &ns.0, "qdisc", "del", "dev", LINE, "root"]).unwrap();
    probe(&master);
    let stats = received(&server, 1 + 3 * 2 + REFUSED + 1);
    assert!(server.is_running());
    assert_eq!(stats, server.stop().unwrap());
    assert_eq!(
        stats,
        LinkStats {
            received: 1 + 3 * 2 + REFUSED + 1,
            replied: 1 + 3 + 1,
            malformed: 0,
            lost: 0,
            oversized: 3,
            send_failed: REFUSED,
        }
    );
}

#[test]
fn the_interface_going_away_ends_serving_with_the_reason() {
    let Some(ns) = namespace() else { return };
    let (master, mut server) = open_in(&ns.0);
    probe(&master);
    run("ip", &["-n", &ns.0, "link", "del", "dev", LINE]).unwrap();
    let end = Instant::now() + DEADLINE;
    while server.is_running() {
        assert!(Instant::now() < end, "still serving on a deleted interface");
        std::thread::yield_now();
    }
    let e = server.stop().unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::NetworkDown, "{e}");
    assert!(
        e.to_string().starts_with("receiving on the interface: "),
        "{e}"
    );
    assert!(!e.to_string().contains('\n'), "one line: {e}");
}
