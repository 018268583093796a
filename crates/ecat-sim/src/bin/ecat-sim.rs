//! Standalone EtherCAT SubDevice emulator.
//!
//! `ecat-sim (--iface IFACE | --udp ADDR) [--config FILE] [--pcap FILE]`
//!
//! Serves the configured line (default: three reference devices, see `ecat_sim::config`) on a
//! raw Ethernet interface or on a UDP address until SIGINT or SIGTERM, from this native thread.

use std::fs::File;
use std::io::BufWriter;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use ecat_sim::config::Config;
use ecat_sim::link::{self, StopFlag};
use ecat_sim::pcap::PcapWriter;

static SIGNALLED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    SIGNALLED.store(true, Ordering::SeqCst);
}

const USAGE: &str = "usage: ecat-sim (--iface IFACE | --udp ADDR) [--config FILE] [--pcap FILE]";

enum Link {
    Iface(String),
    Udp(String),
}

struct Args {
    link: Link,
    config: Option<String>,
    pcap: Option<String>,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let (mut link, mut config, mut pcap) = (None, None, None);
    while let Some(a) = it.next() {
        let mut val = |name: &str| {
            it.next()
                .ok_or_else(|| format!("{name} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--iface" => link = Some(Link::Iface(val("--iface")?)),
            "--udp" => link = Some(Link::Udp(val("--udp")?)),
            "--config" => config = Some(val("--config")?),
            "--pcap" => pcap = Some(val("--pcap")?),
            "-h" | "--help" => return Err(USAGE.to_owned()),
            other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
        }
    }
    let link = link.ok_or_else(|| format!("one of --iface or --udp is required\n{USAGE}"))?;
    Ok(Args { link, config, pcap })
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let config = match &args.config {
        Some(path) => match Config::from_file(path) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("ecat-sim: {e}");
                return ExitCode::from(2);
            }
        },
        None => Config::default(),
    };
    if config.clock != ecat_sim::config::ClockKind::Real {
        eprintln!(
            "ecat-sim: config key `clock` = virtual: the standalone binary serves in real time only"
        );
        return ExitCode::from(2);
    }
    let (mut bus, _) = config.build_bus();
    let mut pcap = match &args.pcap {
        Some(path) => match File::create(path).and_then(|f| PcapWriter::new(BufWriter::new(f))) {
            Ok(p) => Some(p),
            Err(e) => {
                eprintln!("ecat-sim: pcap file {path}: {e}");
                return ExitCode::from(2);
            }
        },
        None => None,
    };
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let stop = StopFlag::new();
    let watcher = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !SIGNALLED.load(Ordering::SeqCst) {
                std::thread::park_timeout(std::time::Duration::from_millis(50));
            }
            stop.stop();
        })
    };
    let n = bus.devices().len();
    let result = match &args.link {
        Link::Iface(iface) => match link::raw::bind(iface) {
            Ok(sock) => {
                // Announced once the socket is bound: from here on no frame is missed.
                eprintln!("ecat-sim: {n} SubDevices on interface {iface}");
                link::raw::serve(&mut bus, &sock, &stop, pcap.as_mut())
            }
            Err(e) => Err(e),
        },
        Link::Udp(addr) => match link::udp::bind(addr.as_str()) {
            Ok(sock) => {
                eprintln!(
                    "ecat-sim: {n} SubDevices on UDP {}",
                    sock.local_addr().map(|a| a.to_string()).unwrap_or_default()
                );
                link::udp::serve(&mut bus, &sock, &stop, pcap.as_mut())
            }
            Err(e) => Err(e),
        },
    };
    SIGNALLED.store(true, Ordering::SeqCst);
    let _ = watcher.join();
    match result {
        Ok(stats) => {
            eprintln!(
                "ecat-sim: stopped: {} frames received, {} replied, {} dropped",
                stats.received, stats.replied, stats.dropped
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ecat-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
