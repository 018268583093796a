//! Standalone EtherCAT SubDevice emulator.
//!
//! `ecat-sim (--iface IFACE | --udp ADDR) [--config FILE] [--pcap FILE] [--fifo PRIO] [--cpu N]`
//! `ecat-sim --esi DIR`
//!
//! With `--esi DIR` it writes the arm's devices' ESI file (ETG.2000, `DIR/IAAC-arm.xml`) and
//! exits: 0 when written, 2 with a one-line error for a missing, non-directory or unwritable DIR.
//!
//! Serves the configured line (default: the arm — seven CiA 402 drives and the F/T sensor, see
//! `ecat_sim::config` and docs/ecat-sim.md) on a raw Ethernet interface or on a UDP address until
//! SIGINT or SIGTERM. `--fifo PRIO` runs the serving thread at `SCHED_FIFO` PRIO (1–99) with the
//! process's memory locked, `--cpu N` pins it to CPU N (the engine's own real-time setup,
//! `iaac_proto::rt`). Exit 0 on a clean stop, 2 on bad arguments or configuration or a real-time
//! option the kernel refuses (before the network is touched), 1 on an I/O error while serving
//! (the socket or the pcap failing; a frame it cannot answer — too long, from a source no reply
//! can reach — is dropped and counted in the final line).

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use ecat_sim::config::Config;
use ecat_sim::{Endpoint, ServeOptions, Server, StartError, refused_option, serving_rt};
use iaac_proto::rt::{self, MAX_FIFO_PRIORITY, MIN_FIFO_PRIORITY};

static SIGNALLED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    SIGNALLED.store(true, Ordering::SeqCst);
}

const USAGE: &str = "usage: ecat-sim (--iface IFACE | --udp ADDR) [--config FILE] [--pcap FILE] \
                     [--fifo PRIO] [--cpu N] | --esi DIR";

enum Command {
    Serve(Args),
    Esi(String),
}

struct Args {
    link: Endpoint,
    config: Option<String>,
    pcap: Option<String>,
    fifo: Option<i32>,
    cpu: Option<usize>,
}

fn parse_fifo(text: &str) -> Result<i32, String> {
    text.parse::<i32>()
        .ok()
        .filter(|p| (MIN_FIFO_PRIORITY..=MAX_FIFO_PRIORITY).contains(p))
        .ok_or_else(|| {
            format!(
                "ecat-sim: --fifo {text:?}: a SCHED_FIFO priority is an integer from \
                 {MIN_FIFO_PRIORITY} to {MAX_FIFO_PRIORITY}"
            )
        })
}

fn parse_cpu(text: &str) -> Result<usize, String> {
    let allowed = rt::affinity().unwrap_or_default();
    let list = allowed
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    text.parse::<usize>()
        .ok()
        .filter(|c| allowed.contains(c))
        .ok_or_else(|| {
            format!("ecat-sim: --cpu {text:?}: allowed: a CPU this process may run on ({list})")
        })
}

fn parse_args() -> Result<Command, String> {
    let mut it = std::env::args().skip(1);
    let (mut link, mut config, mut pcap, mut esi) = (None, None, None, None);
    let (mut fifo, mut cpu) = (None, None);
    while let Some(a) = it.next() {
        let mut val = |name: &str| {
            it.next()
                .ok_or_else(|| format!("{name} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--iface" => link = Some(Endpoint::Iface(val("--iface")?)),
            "--udp" => link = Some(Endpoint::Udp(val("--udp")?)),
            "--config" => config = Some(val("--config")?),
            "--pcap" => pcap = Some(val("--pcap")?),
            "--fifo" => fifo = Some(parse_fifo(&val("--fifo")?)?),
            "--cpu" => cpu = Some(parse_cpu(&val("--cpu")?)?),
            "--esi" => esi = Some(val("--esi")?),
            "-h" | "--help" => return Err(USAGE.to_owned()),
            other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
        }
    }
    if let Some(dir) = esi {
        if link.is_some() || config.is_some() || pcap.is_some() || fifo.is_some() || cpu.is_some() {
            return Err(format!("--esi takes no other option\n{USAGE}"));
        }
        return Ok(Command::Esi(dir));
    }
    let link = link.ok_or_else(|| format!("one of --iface or --udp is required\n{USAGE}"))?;
    Ok(Command::Serve(Args {
        link,
        config,
        pcap,
        fifo,
        cpu,
    }))
}

/// `--esi DIR`: writes the ESI file and says where.
fn write_esi(dir: &str) -> ExitCode {
    match ecat_sim::esi::write_esi(std::path::Path::new(dir)) {
        Ok(path) => {
            eprintln!("ecat-sim: ESI written to {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ecat-sim: {e}");
            ExitCode::from(2)
        }
    }
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(Command::Serve(a)) => a,
        Ok(Command::Esi(dir)) => return write_esi(&dir),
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
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let options = ServeOptions {
        pcap: args.pcap.clone().map(Into::into),
        observer: None,
        rt: serving_rt(args.fifo, args.cpu),
    };
    let mut server = match Server::start_with(config, &args.link, options) {
        Ok(s) => s,
        Err(e @ StartError::Config(_)) => {
            eprintln!("ecat-sim: {e}");
            return ExitCode::from(2);
        }
        Err(StartError::Rt(e)) => {
            let option = match refused_option(&e) {
                "cpu" => format!("--cpu {}", args.cpu.unwrap_or_default()),
                _ => format!("--fifo {}", args.fifo.unwrap_or_default()),
            };
            eprintln!("ecat-sim: {option}: {e}");
            return ExitCode::from(2);
        }
        Err(e) => {
            eprintln!("ecat-sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    // Announced once the socket is bound: from here on no frame is missed.
    let n = server.devices();
    match server.udp_addr() {
        Some(a) => eprintln!("ecat-sim: {n} SubDevices on UDP {a}"),
        None => {
            if let Endpoint::Iface(i) = &args.link {
                eprintln!("ecat-sim: {n} SubDevices on interface {i}");
            }
        }
    }
    while !SIGNALLED.load(Ordering::SeqCst) && server.is_running() {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    match server.stop() {
        Ok(stats) => {
            eprintln!(
                "ecat-sim: stopped: {} frames received, {} replied, {} malformed, {} lost, \
                 {} oversized, {} send failed",
                stats.received,
                stats.replied,
                stats.malformed,
                stats.lost,
                stats.oversized,
                stats.send_failed
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ecat-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
