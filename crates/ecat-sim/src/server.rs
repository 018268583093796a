//! A configured line served on a socket from its own native thread: what the standalone binary
//! and the Python binding (`iaac sim`) run. The serving thread applies its real-time options
//! (`iaac sim --fifo`, the engine's own [`iaac_proto::rt`]), then binds the socket, creates the
//! pcap file and reports back before [`Server::start`] returns, so every error surfaces there;
//! the bus itself is built on the serving thread (applications need not be `Send`) and never
//! leaves it.

use std::fs::File;
use std::io::{self, BufWriter};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;

use crate::bus::Observer;
use crate::config::{ClockKind, Config, ConfigError};
use crate::link::{self, LinkCounters, LinkStats, StopFlag};
use crate::pcap::PcapWriter;
use iaac_proto::rt::RtOptions;

/// Where to serve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// Raw Ethernet on this Linux interface (needs CAP_NET_RAW).
    Iface(String),
    /// EtherCAT over UDP at this address (`host:port`; port 0 picks one).
    Udp(String),
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The configuration is invalid (the error names the key).
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// The socket could not be opened or bound.
    #[error("cannot serve on {endpoint}: {source}")]
    Bind {
        /// The endpoint, as given.
        endpoint: String,
        /// The OS error.
        source: io::Error,
    },
    /// The kernel refused a real-time option of the serving thread (a priority without
    /// `CAP_SYS_NICE`, a CPU that is not online), or one was out of range; nothing was opened.
    #[error("cannot set up the serving thread: {0}")]
    Rt(iaac_proto::rt::Error),
    /// The pcap file could not be created.
    #[error("pcap file {path}: {source}")]
    Pcap {
        /// The path.
        path: String,
        /// The OS error.
        source: io::Error,
    },
}

enum Socket {
    Raw(iaac_proto::PacketSocket),
    Udp(std::net::UdpSocket),
}

/// How a line is served, beyond where: all optional, the default asks for nothing.
#[derive(Default)]
pub struct ServeOptions {
    /// Record every frame in and out to this pcap file.
    pub pcap: Option<PathBuf>,
    /// Installed on the bus ([`crate::bus::Bus::observe`]).
    pub observer: Option<Observer>,
    /// Real-time setup of the serving thread (`SCHED_FIFO`, CPUs, `mlockall`), applied on it
    /// before the socket is opened, so a refusal touches no network.
    pub rt: Option<RtOptions>,
}

/// Stack pre-faulted when the serving thread runs real-time (far more than one frame touches).
const PREFAULT_STACK: usize = 256 * 1024;

/// The serving thread's real-time setup as `--fifo PRIO` and `--cpu N` ask for it (the binary
/// and `iaac sim`): `SCHED_FIFO` at PRIO with the process's memory locked, pinned to CPU N; None
/// when neither is given.
pub fn serving_rt(fifo_priority: Option<i32>, cpu: Option<usize>) -> Option<RtOptions> {
    (fifo_priority.is_some() || cpu.is_some()).then(|| RtOptions {
        fifo_priority,
        cpus: cpu.map(|c| vec![c]),
        lock_memory: fifo_priority.map(|_| PREFAULT_STACK),
        timer_slack_ns: None,
    })
}

/// Which of [`serving_rt`]'s two options a refusal belongs to: `"cpu"` for the affinity,
/// `"fifo"` for the priority and the memory lock.
pub fn refused_option(error: &iaac_proto::rt::Error) -> &'static str {
    use iaac_proto::rt::Error;
    match error {
        Error::Os { call, .. } | Error::NotPermitted { call, .. }
            if *call == "sched_setaffinity" =>
        {
            "cpu"
        }
        Error::Core(iaac_core::Error::OutOfRange {
            parameter: "cpus", ..
        }) => "cpu",
        _ => "fifo",
    }
}

/// A line being served on a native thread.
#[derive(Debug)]
pub struct Server {
    stop: StopFlag,
    counters: Arc<LinkCounters>,
    thread: Option<JoinHandle<io::Result<()>>>,
    udp_addr: Option<SocketAddr>,
    devices: usize,
}

/// What the serving thread reports once it is set up: the bound UDP address, or why not.
type Ready = Result<Option<SocketAddr>, StartError>;

impl Server {
    /// Validate `config`, bind `endpoint`, create `pcap` if given, and start serving. The
    /// configuration must use the real clock (a virtual one has nobody to advance it here).
    pub fn start(
        config: Config,
        endpoint: &Endpoint,
        pcap: Option<PathBuf>,
    ) -> Result<Server, StartError> {
        let options = ServeOptions {
            pcap,
            ..ServeOptions::default()
        };
        Self::start_with(config, endpoint, options)
    }

    /// As [`Server::start`], with `observer` installed on the bus ([`crate::bus::Bus::observe`]).
    pub fn start_observed(
        config: Config,
        endpoint: &Endpoint,
        pcap: Option<PathBuf>,
        observer: Option<Observer>,
    ) -> Result<Server, StartError> {
        let options = ServeOptions {
            pcap,
            observer,
            rt: None,
        };
        Self::start_with(config, endpoint, options)
    }

    /// As [`Server::start`], with every [`ServeOptions`]. The serving thread is set up in the
    /// order real-time options → socket → bus, and this returns once it is serving or with
    /// the first refusal: a real-time option out of range before any thread starts, one the
    /// kernel refuses ([`StartError::Rt`]) before the socket is opened.
    pub fn start_with(
        config: Config,
        endpoint: &Endpoint,
        options: ServeOptions,
    ) -> Result<Server, StartError> {
        check_config(&config)?;
        let ServeOptions { pcap, observer, rt } = options;
        if let Some(rt) = &rt {
            rt.check().map_err(StartError::Rt)?;
        }
        let stop = StopFlag::new();
        let counters = Arc::new(LinkCounters::new());
        let devices = config.device_count();
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Ready>(1);
        let thread = {
            let (stop, counters, endpoint) =
                (stop.clone(), Arc::clone(&counters), endpoint.clone());
            std::thread::Builder::new()
                .name("ecat-sim".into())
                .spawn(move || {
                    let (socket, pcap) = match set_up(rt.as_ref(), &endpoint, pcap) {
                        Ok((socket, addr, pcap)) => {
                            let _ = ready_tx.send(Ok(addr));
                            (socket, pcap)
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(e));
                            return Ok(());
                        }
                    };
                    serve(config, socket, pcap, &stop, &counters, observer)
                })
                .map_err(|source| StartError::Bind {
                    endpoint: "a serving thread".into(),
                    source,
                })?
        };
        // The thread always reports before it serves or ends; a closed channel is a panic.
        let udp_addr = match ready_rx.recv() {
            Ok(Ok(addr)) => addr,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => {
                let _ = thread.join();
                return Err(StartError::Bind {
                    endpoint: "a serving thread".into(),
                    source: io::Error::other("the serving thread panicked while setting up"),
                });
            }
        };
        Ok(Server {
            stop,
            counters,
            thread: Some(thread),
            udp_addr,
            devices,
        })
    }

    /// The bound UDP address (None on a raw interface).
    pub fn udp_addr(&self) -> Option<SocketAddr> {
        self.udp_addr
    }

    /// Number of SubDevices on the line.
    pub fn devices(&self) -> usize {
        self.devices
    }

    /// The counters so far.
    pub fn stats(&self) -> LinkStats {
        self.counters.snapshot()
    }

    /// Whether the serving thread is still running (it ends on [`Server::stop`] or an I/O
    /// error of the socket or the pcap, which `stop` then returns; never because of what a
    /// frame carries or where it came from, see [`crate::link`]).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stop serving (within the sockets' 100 ms receive time-out), flush the pcap and return
    /// the final counters, or the I/O error that ended the serving thread. Idempotent.
    pub fn stop(&mut self) -> io::Result<LinkStats> {
        self.stop.stop();
        if let Some(t) = self.thread.take() {
            t.join()
                .map_err(|_| io::Error::other("the serving thread panicked"))??;
        }
        Ok(self.stats())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

fn check_config(config: &Config) -> Result<(), StartError> {
    config.validate()?;
    if config.clock() != ClockKind::Realtime {
        return Err(ConfigError::Invalid {
            key: "clock".into(),
            value: "\"virtual\"".into(),
            expected: "\"realtime\" when serving on a socket",
        }
        .into());
    }
    Ok(())
}

fn create_pcap(path: PathBuf) -> Result<PcapWriter<BufWriter<File>>, StartError> {
    File::create(&path)
        .and_then(|f| PcapWriter::new(BufWriter::new(f)))
        .map_err(|source| StartError::Pcap {
            path: path.display().to_string(),
            source,
        })
}

/// The serving thread set up: its socket, the bound address when it is UDP, the pcap file.
type SetUp = (
    Socket,
    Option<SocketAddr>,
    Option<PcapWriter<BufWriter<File>>>,
);

/// On the serving thread: the real-time options first (nothing on the network yet), then the
/// socket, then the pcap file (so a refusal leaves no file behind).
fn set_up(
    rt: Option<&RtOptions>,
    endpoint: &Endpoint,
    pcap: Option<PathBuf>,
) -> Result<SetUp, StartError> {
    if let Some(rt) = rt {
        iaac_proto::rt::apply(rt).map_err(StartError::Rt)?;
    }
    let bind_err = |source| StartError::Bind {
        endpoint: match endpoint {
            Endpoint::Iface(i) => format!("interface {i}"),
            Endpoint::Udp(a) => format!("UDP {a}"),
        },
        source,
    };
    let socket = match endpoint {
        Endpoint::Iface(i) => Socket::Raw(link::raw::bind(i).map_err(bind_err)?),
        Endpoint::Udp(a) => Socket::Udp(link::udp::bind(a.as_str()).map_err(bind_err)?),
    };
    let addr = match &socket {
        Socket::Udp(s) => Some(s.local_addr().map_err(bind_err)?),
        Socket::Raw(_) => None,
    };
    Ok((socket, addr, pcap.map(create_pcap).transpose()?))
}

fn serve(
    config: Config,
    socket: Socket,
    mut pcap: Option<PcapWriter<BufWriter<File>>>,
    stop: &StopFlag,
    counters: &LinkCounters,
    observer: Option<Observer>,
) -> io::Result<()> {
    let (mut bus, _) = config.build_bus().map_err(io::Error::other)?;
    if let Some(o) = observer {
        bus.observe(o);
    }
    match &socket {
        Socket::Raw(s) => link::raw::serve_counted(&mut bus, s, stop, pcap.as_mut(), counters),
        Socket::Udp(s) => link::udp::serve_counted(&mut bus, s, stop, pcap.as_mut(), counters),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::esc::frame::{Command, FrameBuilder, datagrams};
    use std::net::UdpSocket;
    use std::time::Duration;

    #[test]
    fn serves_the_arm_over_udp_counts_and_stops() {
        let mut s = Server::start(
            Config::default(),
            &Endpoint::Udp("127.0.0.1:0".into()),
            None,
        )
        .unwrap();
        assert_eq!(s.devices(), 8);
        assert!(s.is_running());
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let req = FrameBuilder::udp()
            .physical(Command::Brd, 4, 0, 0x0130, &[0; 2])
            .build();
        let mut buf = [0u8; 1600];
        client.send_to(&req, s.udp_addr().unwrap()).unwrap();
        let (n, _) = client.recv_from(&mut buf).unwrap();
        let d = datagrams(&buf[..n]).next().unwrap();
        assert_eq!((d.wkc, d.data), (8, &[1u8, 0][..]), "eight devices in INIT");
        client.send_to(&[1, 2, 3], s.udp_addr().unwrap()).unwrap();
        client.send_to(&req, s.udp_addr().unwrap()).unwrap();
        client.recv_from(&mut buf).unwrap();
        let stats = s.stop().unwrap();
        assert!(!s.is_running());
        assert_eq!(
            stats,
            LinkStats {
                received: 3,
                replied: 2,
                malformed: 1,
                lost: 0,
                oversized: 0,
                send_failed: 0,
            }
        );
        assert_eq!(s.stop().unwrap(), stats, "idempotent");
    }

    #[test]
    fn refuses_a_virtual_clock_a_bad_config_and_a_bad_address() {
        let c = Config::from_toml("clock = \"virtual\"").unwrap();
        let e = Server::start(c, &Endpoint::Udp("127.0.0.1:0".into()), None).unwrap_err();
        assert!(e.to_string().contains("`clock`"), "{e}");
        let mut c = Config::default();
        c.faults.drop_rate = 2.0;
        let e = Server::start(c, &Endpoint::Udp("127.0.0.1:0".into()), None).unwrap_err();
        assert!(e.to_string().contains("faults.drop_rate"), "{e}");
        let e =
            Server::start(Config::default(), &Endpoint::Udp("nonsense".into()), None).unwrap_err();
        assert!(matches!(e, StartError::Bind { .. }), "{e}");
        let e = Server::start(
            Config::default(),
            &Endpoint::Udp("127.0.0.1:0".into()),
            Some("/nonexistent/dir/x.pcap".into()),
        )
        .unwrap_err();
        assert!(matches!(e, StartError::Pcap { .. }), "{e}");
    }

    fn start_rt(rt: RtOptions, endpoint: &Endpoint) -> Result<Server, StartError> {
        let options = ServeOptions {
            rt: Some(rt),
            ..ServeOptions::default()
        };
        Server::start_with(Config::default(), endpoint, options)
    }

    #[test]
    fn real_time_options_are_refused_before_the_socket_is_opened() {
        // An interface that does not exist: a refusal that names it would mean the socket
        // was tried first.
        let nowhere = Endpoint::Iface("no-such-if0".into());
        let e = start_rt(
            RtOptions {
                fifo_priority: Some(100),
                ..RtOptions::default()
            },
            &nowhere,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("`fifo_priority` = 100") && e.to_string().contains("1 to 99"),
            "{e}"
        );
        // CPU 1023 fits a cpu_set_t but is not online: the kernel's EINVAL, on the thread,
        // before the socket and the pcap file.
        let pcap = std::env::temp_dir().join(format!("ecat-sim-rt-{}.pcap", std::process::id()));
        let options = ServeOptions {
            pcap: Some(pcap.clone()),
            rt: Some(RtOptions {
                cpus: Some(vec![1023]),
                ..RtOptions::default()
            }),
            ..ServeOptions::default()
        };
        let e = Server::start_with(Config::default(), &nowhere, options).unwrap_err();
        assert!(!pcap.exists(), "no capture left behind");
        assert!(
            matches!(
                e,
                StartError::Rt(iaac_proto::rt::Error::Os {
                    call: "sched_setaffinity",
                    errno: libc::EINVAL
                })
            ),
            "{e}"
        );
    }

    #[test]
    fn the_serving_thread_is_pinned_and_serves() {
        let udp = Endpoint::Udp("127.0.0.1:0".into());
        let pinned = RtOptions {
            cpus: Some(vec![0]),
            ..RtOptions::default()
        };
        let mut s = start_rt(pinned, &udp).unwrap();
        assert!(s.is_running());
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let req = FrameBuilder::udp()
            .physical(Command::Brd, 4, 0, 0x0130, &[0; 2])
            .build();
        client.send_to(&req, s.udp_addr().unwrap()).unwrap();
        let mut buf = [0u8; 1600];
        let (n, _) = client.recv_from(&mut buf).unwrap();
        assert_eq!(datagrams(&buf[..n]).next().unwrap().wkc, 8);
        assert_eq!(s.stop().unwrap().replied, 1);
    }
}
