//! A configured line served on a socket from its own native thread: what the standalone binary
//! and the Python binding (`iaac sim`) run. The socket is bound and the pcap file created by
//! [`Server::start`] on the caller's thread, so every error surfaces there; the bus itself is
//! built on the serving thread (applications need not be `Send`) and never leaves it.

use std::fs::File;
use std::io::{self, BufWriter};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;

use crate::bus::Observer;
use crate::config::{ClockKind, Config, ConfigError};
use crate::link::{self, LinkCounters, LinkStats, StopFlag};
use crate::pcap::PcapWriter;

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

/// A line being served on a native thread.
#[derive(Debug)]
pub struct Server {
    stop: StopFlag,
    counters: Arc<LinkCounters>,
    thread: Option<JoinHandle<io::Result<()>>>,
    udp_addr: Option<SocketAddr>,
    devices: usize,
}

impl Server {
    /// Validate `config`, bind `endpoint`, create `pcap` if given, and start serving. The
    /// configuration must use the real clock (a virtual one has nobody to advance it here).
    pub fn start(
        config: Config,
        endpoint: &Endpoint,
        pcap: Option<PathBuf>,
    ) -> Result<Server, StartError> {
        Self::start_observed(config, endpoint, pcap, None)
    }

    /// As [`Server::start`], with `observer` installed on the bus ([`crate::bus::Bus::observe`]).
    pub fn start_observed(
        config: Config,
        endpoint: &Endpoint,
        pcap: Option<PathBuf>,
        observer: Option<Observer>,
    ) -> Result<Server, StartError> {
        config.validate()?;
        if config.clock() != ClockKind::Realtime {
            return Err(ConfigError::Invalid {
                key: "clock".into(),
                value: "\"virtual\"".into(),
                expected: "\"realtime\" when serving on a socket",
            }
            .into());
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
        let udp_addr = match &socket {
            Socket::Udp(s) => Some(s.local_addr().map_err(bind_err)?),
            Socket::Raw(_) => None,
        };
        let pcap = match pcap {
            Some(path) => Some(
                File::create(&path)
                    .and_then(|f| PcapWriter::new(BufWriter::new(f)))
                    .map_err(|source| StartError::Pcap {
                        path: path.display().to_string(),
                        source,
                    })?,
            ),
            None => None,
        };
        let stop = StopFlag::new();
        let counters = Arc::new(LinkCounters::new());
        let devices = config.device_count();
        let thread = {
            let (stop, counters) = (stop.clone(), Arc::clone(&counters));
            std::thread::Builder::new()
                .name("ecat-sim".into())
                .spawn(move || serve(config, socket, pcap, &stop, &counters, observer))
                .map_err(|source| StartError::Bind {
                    endpoint: "a serving thread".into(),
                    source,
                })?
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
}
