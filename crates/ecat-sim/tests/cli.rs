//! The standalone binary: argument and configuration errors, and serving over UDP until SIGTERM.

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::Duration;

use ecat_sim::frame::{self, FrameBuilder};

const BIN: &str = env!("CARGO_BIN_EXE_ecat-sim");

#[test]
fn bad_arguments_and_configs_exit_2_with_a_message() {
    let out = Command::new(BIN).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--iface or --udp"));
    let out = Command::new(BIN)
        .args(["--udp", "127.0.0.1:0", "--bogus"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let dir = std::env::temp_dir().join(format!("ecat-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[[device]]\nkind = \"io\"\ninputs = 9999\n").unwrap();
    let out = Command::new(BIN)
        .args(["--udp", "127.0.0.1:0", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("device[0].inputs"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The arm's keys are named too.
    std::fs::write(&cfg, "[world]\nke = -1.0\n").unwrap();
    let out = Command::new(BIN)
        .args(["--udp", "127.0.0.1:0", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("world.ke"));
}

/// The binary's exit status and stderr for `args`, served on UDP.
fn refusal(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(BIN)
        .args(["--udp", "127.0.0.1:0"])
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_real_time_options_exit_2_in_one_line_naming_the_option() {
    for (args, says) in [
        (
            &["--fifo", "0"][..],
            "--fifo \"0\": a SCHED_FIFO priority is an integer from 1 to 99",
        ),
        (
            &["--fifo", "100"],
            "--fifo \"100\": a SCHED_FIFO priority is an integer from 1 to 99",
        ),
        (
            &["--fifo", "high"],
            "--fifo \"high\": a SCHED_FIFO priority is an integer from 1 to 99",
        ),
        (
            &["--cpu", "4096"],
            "--cpu \"4096\": allowed: a CPU this process may run on (",
        ),
        (
            &["--cpu", "-1"],
            "--cpu \"-1\": allowed: a CPU this process may run on (",
        ),
    ] {
        let (code, err) = refusal(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(
            err.starts_with(&format!("ecat-sim: {says}")),
            "{args:?}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn a_refused_priority_exits_2_naming_the_option_and_the_privilege() {
    // Without CAP_SYS_NICE (root's dropped from the bounding set, so the exec'd binary lacks
    // it) and RLIMIT_RTPRIO 0, the kernel refuses SCHED_FIFO; without root there is nothing to
    // drop, and RLIMIT_RTPRIO decides alone.
    // SAFETY: geteuid(2) has no preconditions and cannot fail.
    let (code, err) = if unsafe { libc::geteuid() } == 0 {
        let out = Command::new("setpriv")
            .args(["--bounding-set=-sys_nice", BIN, "--udp", "127.0.0.1:0"])
            .args(["--fifo", "50"])
            .output();
        match out {
            Ok(o) => (
                o.status.code(),
                String::from_utf8_lossy(&o.stderr).into_owned(),
            ),
            Err(e) => return eprintln!("setpriv unavailable ({e}): not checked"),
        }
    } else {
        refusal(&["--fifo", "50"])
    };
    if code == Some(0) || err.contains("SubDevices on") {
        return eprintln!("this process may use SCHED_FIFO 50 (RLIMIT_RTPRIO): not checked");
    }
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.starts_with("ecat-sim: --fifo 50: pthread_setschedparam not permitted")
            && err.contains("CAP_SYS_NICE"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn serves_udp_and_stops_on_sigterm() {
    let dir = std::env::temp_dir().join(format!("ecat-sim-udp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pcap = dir.join("udp.pcap");
    let mut child = Command::new(BIN)
        .args(["--udp", "127.0.0.1:0", "--pcap"])
        .arg(&pcap)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    // "ecat-sim: 8 SubDevices on UDP 127.0.0.1:PORT" — the arm by default.
    let addr = line.trim().rsplit(' ').next().unwrap().to_owned();
    assert!(line.contains("8 SubDevices"), "{line}");
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let req = FrameBuilder::udp()
        .physical(frame::Command::Brd, 3, 0, 0x0130, &[0; 2])
        .build();
    let mut buf = [0u8; 1500];
    for _ in 0..10 {
        sock.send_to(&req, &addr).unwrap();
        let (n, _) = sock.recv_from(&mut buf).unwrap();
        let d = frame::datagrams(&buf[..n]).next().unwrap();
        assert_eq!((d.wkc, d.data), (8, &[1u8, 0][..]));
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let status = child.wait().unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(status.success(), "{rest}");
    assert!(
        rest.contains("10 frames received, 10 replied, 0 malformed, 0 lost"),
        "{rest}"
    );
    let len = std::fs::metadata(&pcap).unwrap().len() as usize;
    assert_eq!(len, 24 + 20 * (16 + 14 + req.len()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn esi_writes_the_file_or_exits_2_with_one_line_for_a_bad_directory() {
    let dir = std::env::temp_dir().join(format!("ecat-sim-esi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(BIN).arg("--esi").arg(&dir).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let xml = std::fs::read_to_string(dir.join(ecat_sim::esi::ESI_FILE_NAME)).unwrap();
    assert!(xml.contains("<EtherCATInfo"));
    for bad in [dir.join("missing"), dir.join(ecat_sim::esi::ESI_FILE_NAME)] {
        let out = Command::new(BIN).arg("--esi").arg(&bad).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(&bad.display().to_string()), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
