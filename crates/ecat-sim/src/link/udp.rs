//! EtherCAT over UDP (ETG.1000.4 §5.3, port 34980): each datagram's payload is an EtherCAT
//! header and datagram chain; the reply goes back to the sender.

use std::io;
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::Duration;

use crate::bus::{Bus, Outcome};
use crate::esc::frame::MAX_FRAME_LEN;
use crate::link::{LinkCounters, LinkStats, StopFlag};
use crate::pcap::PcapWriter;

/// Bind a UDP socket at `addr` for serving (100 ms receive time-out so the loop sees `stop`).
pub fn bind(addr: impl ToSocketAddrs) -> io::Result<UdpSocket> {
    let s = UdpSocket::bind(addr)?;
    s.set_read_timeout(Some(Duration::from_millis(100)))?;
    Ok(s)
}

/// Serve `bus` on `socket` until `stop` is raised, recording to `pcap` if given.
pub fn serve<W: io::Write>(
    bus: &mut Bus,
    socket: &UdpSocket,
    stop: &StopFlag,
    pcap: Option<&mut PcapWriter<W>>,
) -> io::Result<LinkStats> {
    let counters = LinkCounters::new();
    serve_counted(bus, socket, stop, pcap, &counters)?;
    Ok(counters.snapshot())
}

/// [`serve`], counting into `counters` as it goes (another thread may read them).
pub fn serve_counted<W: io::Write>(
    bus: &mut Bus,
    socket: &UdpSocket,
    stop: &StopFlag,
    mut pcap: Option<&mut PcapWriter<W>>,
    counters: &LinkCounters,
) -> io::Result<()> {
    let mut buf = vec![0u8; MAX_FRAME_LEN];
    while !stop.is_stopped() {
        let (n, from) = match socket.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                continue;
            }
            Err(e) => return Err(e),
        };
        counters.count(None);
        let payload = &mut buf[..n];
        if let Some(p) = pcap.as_deref_mut() {
            p.write_ecat_payload(payload, false)?;
        }
        let outcome = bus.process_ecat(payload);
        // Counted before the reply leaves, so a MainDevice that has its reply sees it counted.
        counters.count(Some(outcome));
        if outcome == Outcome::Reply {
            if let Some(p) = pcap.as_deref_mut() {
                p.write_ecat_payload(payload, true)?;
            }
            socket.send_to(payload, from)?;
        }
    }
    if let Some(p) = pcap {
        p.flush()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::esc::frame::{Command, FrameBuilder, datagrams};

    #[test]
    fn serves_ethercat_over_udp_until_stopped() {
        let sock = bind("127.0.0.1:0").unwrap();
        let addr = sock.local_addr().unwrap();
        let stop = StopFlag::new();
        let server = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                // The bus lives on the serving thread (applications need not be Send).
                let (mut bus, _) = Config::reference_io().build_bus().unwrap();
                let mut pcap = PcapWriter::new(Vec::new()).unwrap();
                let stats = serve(&mut bus, &sock, &stop, Some(&mut pcap)).unwrap();
                (stats, pcap.into_inner().len())
            })
        };
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let req = FrameBuilder::udp()
            .physical(Command::Brd, 9, 0, 0x0000, &[0; 2])
            .build();
        let mut buf = [0u8; 1600];
        for _ in 0..3 {
            client.send_to(&req, addr).unwrap();
            let (n, _) = client.recv_from(&mut buf).unwrap();
            let d = datagrams(&buf[..n]).next().unwrap();
            assert_eq!((d.index, d.wkc, d.data), (9, 3, &[0x11u8, 0x02][..]));
        }
        // A malformed payload gets no answer; the next good one does.
        client.send_to(&[0x01, 0x10, 0xFF], addr).unwrap();
        client.send_to(&req, addr).unwrap();
        let (n, _) = client.recv_from(&mut buf).unwrap();
        assert_eq!(datagrams(&buf[..n]).next().unwrap().wkc, 3);
        stop.stop();
        let (stats, pcap_len) = server.join().unwrap();
        assert_eq!(
            (stats.received, stats.replied, stats.malformed, stats.lost),
            (5, 4, 1, 0)
        );
        // Global header; per record 16 bytes + a 14-byte synthetic Ethernet header + payload:
        // 4 good requests and their 4 replies, and the 3-byte malformed request.
        assert_eq!(pcap_len, 24 + 8 * (16 + 14 + req.len()) + (16 + 14 + 3));
    }
}
