//! The daemon's engine on a raw socket, over a veth pair whose other end is in a network
//! namespace where the emulated arm (this crate's emulator, on real time) is served by
//! ecat-sim's raw-socket link — the same serve loop the `ecat-sim --iface` binary runs.
//!
//! The engine waits for a cyclic reply its default time, ¾ of the period; 20 lost frames in a
//! row are tolerated, so a descheduled emulator thread on a loaded 2-core machine costs frames,
//! not the run. The second test holds back one reply until the next frame arrives: that late
//! reply must cost one cycle, not the rest of the run (as it did over ethercrab's own raw-socket
//! task, which stopped at the first reply it could not match: 1253 of 1285 cycles lost), and
//! the link must count it late, not lost. The third holds back four in a row: the run stops, and
//! its stop says the replies came late (a host stall), not that frames were lost.
//!
//! Needs root (network namespaces, raw sockets). Skipped when not root, unless `CI=true`, where
//! it must run.

use std::process::Command;
use std::time::Duration;

use ecat_sim::Outcome;
use ecat_sim::link::{self, StopFlag};
use iaac_daemon::RunConfig;
use iaac_engine::cycle::StopReason;
use iaac_engine::engine::BusFinal;
use iaac_engine::safety::Reason;
use iaac_proto::FaultFlags;

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"))
}

/// `Err` with the reason when the test cannot run here.
fn unavailable(reason: String) -> Result<(), String> {
    if in_ci() {
        panic!("CI=true but {reason}");
    }
    eprintln!("skipped: {reason}");
    Err(reason)
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The namespace and veth pair, removed on drop.
struct Line {
    ns: String,
    host: String,
}

impl Drop for Line {
    fn drop(&mut self) {
        let _ = ip(&["link", "del", &self.host]);
        let _ = ip(&["netns", "del", &self.ns]);
    }
}

fn line() -> Result<(Line, String), String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        unavailable("not root: cannot create network namespaces".into())?;
    }
    // Unique per line: the tests of this file run in parallel in one process.
    static LINES: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = LINES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tag = format!("{:x}{n}", std::process::id() & 0xffff);
    let ns = format!("iaacd{tag}");
    let host = format!("iah{tag}");
    let peer = format!("iap{tag}");
    if let Err(e) = ip(&["netns", "add", &ns]) {
        unavailable(e)?;
    }
    let line = Line {
        ns: ns.clone(),
        host: host.clone(),
    };
    let setup: [&[&str]; 4] = [
        &["link", "add", &host, "type", "veth", "peer", "name", &peer],
        &["link", "set", &peer, "netns", &ns],
        &["link", "set", &host, "up"],
        &["-n", &ns, "link", "set", &peer, "up"],
    ];
    for args in setup {
        if let Err(e) = ip(args) {
            unavailable(e)?;
        }
    }
    Ok((line, peer))
}

/// Enters the network namespace `ns` (this thread only).
fn enter(ns: &str) -> std::io::Result<()> {
    let f = std::fs::File::open(format!("/run/netns/{ns}"))?;
    use std::os::fd::AsRawFd;
    // SAFETY: a valid namespace fd; CLONE_NEWNET affects only the calling thread.
    if unsafe { libc::setns(f.as_raw_fd(), libc::CLONE_NEWNET) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// What a serve loop gets: the emulated bus, its socket in the namespace, the stop flag.
type ServeFn = fn(&mut ecat_sim::Bus, &iaac_proto::PacketSocket, &StopFlag) -> Result<u64, String>;

/// Runs `toml` (a run file) on the host end of a fresh line while `serve` answers in the
/// namespace with the configured emulator on real time; the run and what `serve` returned.
/// `None` when the line cannot be made here (skipped).
fn run_served(toml: &str, serve: ServeFn) -> Option<(iaac_daemon::run::Finished, u64)> {
    // One real-time run at a time: the harness runs tests in parallel, and two of these on 2
    // cores would measure each other.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let Ok((line, peer)) = line() else {
        return None;
    };
    let run_cfg = RunConfig::from_toml(toml).unwrap();
    let emu = run_cfg.emulator_config().unwrap();
    let stop = StopFlag::new();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let server = {
        let stop = stop.clone();
        let ns = line.ns.clone();
        std::thread::spawn(move || -> Result<u64, String> {
            enter(&ns).map_err(|e| format!("setns: {e}"))?;
            let (mut bus, _) = emu.build_bus().map_err(|e| e.to_string())?;
            let sock = link::raw::bind(&peer).map_err(|e| format!("bind {peer}: {e}"))?;
            let _ = ready_tx.send(());
            serve(&mut bus, &sock, &stop)
        })
    };
    if ready_rx.recv_timeout(Duration::from_secs(10)).is_err() {
        let e = server.join().unwrap().unwrap_err();
        panic!("the emulator did not come up: {e}");
    }
    let mut changes = toml::Table::new();
    let mut bus = toml::Table::new();
    bus.insert("interface".into(), line.host.clone().into());
    changes.insert("bus".into(), bus.into());
    let cfg = run_cfg.with_changes(changes).unwrap();
    let done = iaac_daemon::run::start(&cfg).unwrap().join();
    stop.stop();
    let served = server.join().unwrap().unwrap();
    Some((done.unwrap_or_else(|e| panic!("engine: {e}")), served))
}

/// The approach onto a level surface 2 mm under the probe, then a 3 N hold, at 250 Hz: a reply
/// is awaited until 3 ms after the cycle's deadline, wider than most of this VM's host stalls
/// (at 500 Hz, 1.5 ms, a noisy host lost 4 to 40 % of the frames in five runs of these tests,
/// 0.1 to 2 % at 250 Hz in the same hour).
fn short_task(max_lost_frames: u32) -> String {
    format!(
        r#"
[cycle]
rate_hz = 250.0
[controller.filter]       # the default FIR delays a 250 Hz loop past any stable ki
kind = "first_order"
cutoff_hz = 30.0
[safety]
max_lost_frames = {max_lost_frames}
watchdog_timeout = 60.0   # no supervisor feeds it here
[bus.emulator.world.surface]
kind = "plane"
height = -0.002
[[task.phases]]
kind = "approach"
direction = [0, 0, -1]
speed = 0.02
contact_force = 1
timeout = 1
[[task.phases]]
kind = "hold"
duration = 1.0
fd = 3
"#
    )
}

#[test]
fn the_engine_runs_the_arm_over_a_veth_pair_on_a_raw_socket() {
    let json = short_task(20);
    let serve: ServeFn = |bus, sock, stop| {
        let stats =
            link::raw::serve::<std::io::Sink>(bus, sock, stop, None).map_err(|e| e.to_string())?;
        Ok(stats.replied)
    };
    let Some((done, replied)) = run_served(&json, serve) else {
        return;
    };
    let r = &done.report;
    let s = r.stop.unwrap();
    eprintln!(
        "veth: {} cycles, {} lost frames, {} frames replied; stop: {}",
        r.stats.cycles, r.stats.lost_frames, replied, s.reason
    );
    assert_eq!(s.reason, StopReason::Completed, "{}", s.reason);
    assert_eq!(r.bus_final, BusFinal::Init);
    assert!(done.emulator.is_none());
    // Measured on an idle machine: 0. Tolerated: a few under load (real time on 2 shared cores).
    assert!(
        r.stats.lost_frames * 20 < r.stats.cycles,
        "{} lost in {} cycles",
        r.stats.lost_frames,
        r.stats.cycles
    );
    assert!(r.contact_ns.is_some());
    let hold = r.phases[1];
    eprintln!(
        "veth hold: {} cycles, mean {:.3} N, max |e| {:.3} N, max force {:.3} N",
        hold.cycles,
        hold.mean(),
        hold.max_abs,
        hold.max_force
    );
    assert!(hold.cycles >= 249, "{}", hold.cycles); // 1 s at 250 Hz
    // 3 N held: no steady error. The step from the 1 N contact overshoots (4.3 to 5.0 N
    // measured: the FIR's 28 ms delay at 250 Hz; 5.9 N in a CI run where frames were lost at
    // the step); bounded far below the 50 N force limit, so a runaway still fails.
    assert!(hold.mean().abs() < 0.2, "{}", hold.mean());
    assert!(
        hold.max_force > 2.0 && hold.max_force < 8.0,
        "{}",
        hold.max_force
    );
    assert!(replied >= r.stats.cycles, "{replied} < {}", r.stats.cycles);
}

/// The LRW frame (the cyclic exchange's command) whose reply the server holds back.
const LATE_LRW: u64 = 150;

/// Serves like link::raw::serve, except that the replies to LRW frames `first` to
/// `first + count - 1` are each sent only when the next frame has come in, just before that
/// frame's own reply (or held in turn) — late replies, each a period or two after its frame.
/// Returns how many replies went out late.
/// Whether an Ethernet frame's EtherCAT datagrams include an LRW (the cycle's process data; in
/// DC mode it follows the FRMW of the system time).
fn carries_lrw(frame: &[u8]) -> bool {
    let mut at = 16;
    while at + 10 <= frame.len() {
        if frame[at] == 0x0C {
            return true;
        }
        let word = u16::from_le_bytes([frame[at + 6], frame[at + 7]]);
        if word & 0x8000 == 0 {
            return false;
        }
        at += 10 + usize::from(word & 0x07FF) + 2;
    }
    false
}

fn serve_late(
    bus: &mut ecat_sim::Bus,
    sock: &iaac_proto::PacketSocket,
    stop: &StopFlag,
    first: u64,
    count: u64,
) -> Result<u64, String> {
    let mut buf = vec![0u8; 2048];
    let (mut lrw, mut held, mut late) = (0u64, None::<Vec<u8>>, 0u64);
    while !stop.is_stopped() {
        let Some(n) = sock.recv(&mut buf).map_err(|e| e.to_string())? else {
            continue;
        };
        let frame = &mut buf[..n];
        if frame.len() < 18 || frame[6] & 0x02 != 0 {
            continue; // a reply seen on the wire, not a request
        }
        let is_lrw = carries_lrw(frame);
        if bus.process(frame) != Outcome::Reply {
            continue;
        }
        if let Some(old) = held.take() {
            sock.send(&old).map_err(|e| e.to_string())?;
            late += 1;
        }
        if is_lrw {
            lrw += 1;
            if (first..first + count).contains(&lrw) {
                held = Some(frame.to_vec());
                continue;
            }
        }
        sock.send(frame).map_err(|e| e.to_string())?;
    }
    Ok(late)
}

#[test]
fn one_late_reply_costs_one_cycle() {
    let json = short_task(3);
    let serve: ServeFn = |bus, sock, stop| serve_late(bus, sock, stop, LATE_LRW, 1);
    let Some((done, late)) = run_served(&json, serve) else {
        return;
    };
    let r = &done.report;
    let s = r.stop.unwrap();
    eprintln!(
        "late reply: {} cycles, {} lost frames, {} late replies sent; stop: {}",
        r.stats.cycles, r.stats.lost_frames, late, s.reason
    );
    assert_eq!(late, 1, "the run ended before the held reply went out");
    assert_eq!(s.reason, StopReason::Completed, "{}", s.reason);
    // The link saw the held reply come: late, not lost.
    assert!(r.stats.late_replies >= 1, "{:?}", r.stats);
    // The held frame is lost (its reply came two periods late); the frames after it are not
    // (over ethercrab's own raw-socket task nearly every later one was: 1253 of 1285). Other
    // replies may come late on a loaded 2-core machine (real time, debug build), each costing
    // its cycle: measured idle, 1 lost; loaded, up to 5 (1 to 3 of them in a row); with the
    // host stalling the VM, 1 to 18 of ~740 at 250 Hz. At most a tenth: ten times below the
    // failure this test is for.
    let mut telemetry = done.telemetry;
    let (mut lost, mut late_seen) = (Vec::new(), 0);
    while let Some(sample) = telemetry.pop() {
        lost.push(sample.faults & FaultFlags::FRAME_LOST.bits() != 0);
        late_seen += usize::from(sample.faults & FaultFlags::REPLY_LATE.bits() != 0);
    }
    assert!(late_seen >= 1, "a cycle flags the late reply");
    assert_eq!(lost.len() as u64, r.stats.cycles, "every cycle's sample");
    let n_lost = lost.iter().filter(|l| **l).count();
    let in_a_row = lost.windows(2).filter(|w| w[0] && w[1]).count();
    assert!(n_lost >= 1, "the held reply was late");
    assert!(
        n_lost * 10 <= lost.len(),
        "{n_lost} lost in {} cycles ({in_a_row} followed by another)",
        lost.len()
    );
    assert!(r.stats.cycles > LATE_LRW, "{}", r.stats.cycles);
}

#[test]
fn replies_late_in_a_row_stop_the_run_as_late_not_lost() {
    // Four replies in a row come a period late (a far end that stalled): more than the three
    // missing replies tolerated, so the run stops — and says the replies were late.
    let json = short_task(3);
    let serve: ServeFn = |bus, sock, stop| serve_late(bus, sock, stop, LATE_LRW, 4);
    let Some((done, late)) = run_served(&json, serve) else {
        return;
    };
    let r = &done.report;
    let s = r.stop.unwrap();
    let message = s.to_string();
    eprintln!(
        "late replies in a row: {} cycles, {} lost frames, {} late replies ({} sent late); \
         stop: {message}",
        r.stats.cycles, r.stats.lost_frames, r.stats.late_replies, late
    );
    // Measured with the machine loaded (load average 6 on 2 cores): replies a fraction of a
    // millisecond late in 102 of 278 cycles besides the four held back, none lost — what the
    // engine counted as lost frames before it told the two apart. The run may stop on such a
    // run of late replies before the held ones: its stop says the same.
    match s.reason {
        StopReason::Safety(Reason::FramesLost {
            consecutive,
            late,
            last_late_ns,
            ..
        }) => {
            assert!(consecutive >= 4, "{message}");
            assert_eq!(late, consecutive, "{message}");
            assert!(last_late_ns > 0, "{message}");
        }
        other => panic!("{other}"),
    }
    assert!(
        message.contains(" replies in a row came late (the last ")
            && message.contains(" ms after its deadline): host stalls, not a lost link"),
        "{message}"
    );
    assert!(r.stats.late_replies >= 4, "{:?}", r.stats);
    assert_eq!(r.bus_final, BusFinal::Init);
}
