//! EtherCAT over UDP (ETG.1000.4 §5.3, port 34980): each datagram's payload is an EtherCAT
//! header and datagram chain; the reply goes back to the sender.
//!
//! A payload longer than [`MAX_PAYLOAD`] is dropped (read into a buffer one byte longer, so a
//! longer datagram shows as filling it rather than being answered from its first bytes). A
//! reply that cannot be sent — its source is port 0, a broadcast address, anything the socket
//! refuses — is dropped; both are counted and serving goes on.

use std::io;
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::Duration;

use crate::bus::{Bus, Outcome};
use crate::esc::frame::MAX_FRAME_LEN;
use crate::link::{LinkCounters, LinkStats, StopFlag, context, sent};
use crate::pcap::PcapWriter;

/// The longest payload answered: an EtherCAT frame's longest, [`MAX_FRAME_LEN`] bytes
/// (crates/ecat-sim/docs/esc.md). A longer datagram is counted in
/// [`LinkStats::oversized`] and dropped.
pub const MAX_PAYLOAD: usize = MAX_FRAME_LEN;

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
    // One byte over the limit: a datagram that fills it was longer than the limit (the rest of
    // a datagram longer than the buffer is discarded by the kernel, unseen).
    let mut buf = vec![0u8; MAX_PAYLOAD + 1];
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
            Err(e) => return Err(context("receiving on the UDP socket")(e)),
        };
        counters.count(None);
        if n > MAX_PAYLOAD {
            counters.count_oversized();
            continue;
        }
        let payload = &mut buf[..n];
        if let Some(p) = pcap.as_deref_mut() {
            p.write_ecat_payload(payload, false)
                .map_err(context("writing the pcap"))?;
        }
        let outcome = bus.process_ecat(payload);
        // Counted before the reply leaves, so a MainDevice that has its reply sees it counted.
        counters.count(Some(outcome));
        if outcome == Outcome::Reply {
            // Whatever the socket says to this one reply concerns this reply only (EINVAL for
            // port 0, EACCES for a broadcast source, EHOSTUNREACH, ...): a failure of the socket
            // itself shows on the next receive.
            if !sent(|| socket.send_to(payload, from)) {
                counters.count_send_failed();
            } else if let Some(p) = pcap.as_deref_mut() {
                p.write_ecat_payload(payload, true)
                    .map_err(context("writing the pcap"))?;
            }
        }
    }
    if let Some(p) = pcap {
        p.flush().map_err(context("writing the pcap"))?;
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
        assert_eq!((stats.oversized, stats.send_failed), (0, 0));
        // Global header; per record 16 bytes + a 14-byte synthetic Ethernet header + payload:
        // 4 good requests and their 4 replies, and the 3-byte malformed request.
        assert_eq!(pcap_len, 24 + 8 * (16 + 14 + req.len()) + (16 + 14 + 3));
    }
}
