//! EtherCAT over UDP (ETG.1000.4 §5.3, port 34980): each datagram's payload is an EtherCAT
//! header and datagram chain; the reply goes back to the sender.

use std::io;
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::Duration;

use crate::bus::{Bus, Outcome};
use crate::frame::MAX_FRAME_LEN;
use crate::link::{LinkStats, StopFlag};
use crate::pcap::PcapWriter;

/// Bind a UDP socket at `addr` for serving (100 ms receive time-out so the loop sees `stop`).
pub fn bind(addr: impl ToSocketAddrs) -> io::Result<UdpSocket> {
    let s = UdpSocket::bind(addr)?;
    s.set_read_timeout(Some(Duration::from_millis(100)))?;
    Ok(s)
}

/// Serve `bus` on `socket` until `stop` is raised, recording to `pcap` if given.
pub fn serve<W: io::Write>(bus: &mut Bus, socket: &UdpSocket, stop: &StopFlag, mut pcap: Option<&mut PcapWriter<W>>) -> io::Result<LinkStats> {
    let mut buf = vec![0u8; MAX_FRAME_LEN];
    let mut stats = LinkStats::default();
    while !stop.is_stopped() {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted) => continue,
            Err(e) => return Err(e),
        };
        stats.received += 1;
        let payload = &mut buf[..n];
        if let Some(p) = pcap.as_deref_mut() {
            p.write_ecat_payload(payload, false)?;
        }
        match bus.process_ecat(payload) {
            Outcome::Reply => {
                if let Some(p) = pcap.as_deref_mut() {
                    p.write_ecat_payload(payload, true)?;
                }
                socket.send_to(payload, from)?;
                stats.replied += 1;
            }
            Outcome::Malformed(_) | Outcome::Lost => stats.dropped += 1,
        }
    }
    if let Some(p) = pcap {
        p.flush()?;
    }
    Ok(stats)
}
