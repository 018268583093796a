//! Issue 4 item 7: the daemon's engine on a raw socket, over a veth pair whose other end is in a
//! network namespace where the emulated arm (this crate's emulator, on real time) is served by
//! ecat-sim's raw-socket link — the same serve loop the `ecat-sim --iface` binary runs.
//!
//! The reply time-out is 50 ms (`pdu_timeout_ms`) and 20 lost frames in a row are tolerated,
//! so a descheduled emulator thread on a loaded 2-core machine costs frames, not the run; not
//! the engine's default time-out of ¾ period: with
//! the default, once one reply over the veth pair came late, most of the following cyclic
//! frames were reported lost too (measured: 1253 of 1285 cycles at 500 Hz, every other cycle
//! from the first late one on; with 2, 5 or 20 ms: none in 1012 cycles) — an engine-side
//! finding, reported, not hidden: this test proves the transport, not the time-out policy.
//!
//! Needs root (network namespaces, raw sockets). Skipped when not root, unless `CI=true`, where
//! it must run.

use std::process::Command;
use std::time::Duration;

use ecat_sim::link::{self, StopFlag};
use iaac_daemon::RunConfig;
use iaac_daemon::config::{Bus, Clock};
use iaac_engine::cycle::StopReason;
use iaac_engine::engine::BusFinal;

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
    let tag = format!("{:x}", std::process::id() & 0xffff);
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

#[test]
fn the_engine_runs_the_arm_over_a_veth_pair_on_a_raw_socket() {
    let Ok((line, peer)) = line() else { return };
    let run_cfg = RunConfig::from_json(
        r#"{"clock": "realtime", "rate_hz": 500, "pdu_timeout_ms": 50,
            "safety": {"max_lost_frames": 20},
            "emulator": {"surface": {"kind": "flat", "gap": 0.002}},
            "task": [{"kind": "approach", "direction": [0,0,-1], "speed": 0.02, "contact_force": 1, "timeout": 1},
                     {"kind": "hold", "duration": 0.5, "fd": 3}]}"#,
    )
    .unwrap();
    // The emulator, on real time, in the namespace.
    let emu = run_cfg.emulator.clone();
    let arm = run_cfg.arm.clone();
    let stop = StopFlag::new();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let server = {
        let stop = stop.clone();
        let ns = line.ns.clone();
        std::thread::spawn(move || -> Result<u64, String> {
            enter(&ns).map_err(|e| format!("setns: {e}"))?;
            let (mut bus, _) = emu
                .build_bus(&arm, Clock::Realtime)
                .map_err(|e| e.to_string())?;
            let sock = link::raw::bind(&peer).map_err(|e| format!("bind {peer}: {e}"))?;
            let _ = ready_tx.send(());
            let stats = link::raw::serve::<std::io::Sink>(&mut bus, &sock, &stop, None)
                .map_err(|e| e.to_string())?;
            Ok(stats.replied)
        })
    };
    if ready_rx.recv_timeout(Duration::from_secs(10)).is_err() {
        let e = server.join().unwrap().unwrap_err();
        panic!("the emulator did not come up: {e}");
    }
    let mut cfg = run_cfg;
    cfg.bus = Bus::Interface(line.host.clone());
    let done = iaac_daemon::run::start(&cfg).unwrap().join();
    stop.stop();
    let replied = server.join().unwrap().unwrap();
    let done = done.unwrap_or_else(|e| panic!("engine: {e}"));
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
        "veth hold: {} cycles, mean {:.3} N, max |e| {:.3} N",
        hold.cycles,
        hold.mean(),
        hold.max_abs
    );
    assert!(hold.cycles >= 249, "{}", hold.cycles); // 0.5 s at 500 Hz
    assert!(
        hold.max_force > 2.0 && hold.max_force < 4.5,
        "{}",
        hold.max_force
    );
    assert!(replied >= r.stats.cycles, "{replied} < {}", r.stats.cycles);
}
