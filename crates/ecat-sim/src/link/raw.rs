//! Raw Ethernet on a named Linux interface: an AF_PACKET socket bound to EtherType 0x88A4.
//! Every EtherCAT frame arriving on the interface is processed by the bus and sent back out of
//! the same interface (the emulated line is the far end of the cable).
//!
//! A frame longer than [`MAX_TAGGED_FRAME_LEN`] is dropped (read into a buffer longer than that,
//! so a truncated one shows), and a reply the interface refuses to send (longer than its MTU, no
//! buffer space) is dropped; both are counted and serving goes on. A receive error (the
//! interface gone) ends serving.

use std::io;
use std::time::Duration;

use iaac_proto::{PacketSocket, Receive};

use crate::bus::{Bus, Outcome};
use crate::esc::frame::MAX_TAGGED_FRAME_LEN;
use crate::link::{LinkCounters, LinkStats, StopFlag, context, sent};
use crate::pcap::PcapWriter;

/// Open `iface` for serving: iaac-proto's [`PacketSocket`] with a 100 ms receive time-out, so the
/// serving loop sees its stop flag (needs `CAP_NET_RAW`).
pub fn bind(iface: &str) -> io::Result<PacketSocket> {
    PacketSocket::open(iface, Receive::Timeout(Duration::from_millis(100)))
}

/// Serve `bus` on `sock` until `stop` is raised, recording to `pcap` if given.
pub fn serve<W: io::Write>(
    bus: &mut Bus,
    sock: &PacketSocket,
    stop: &StopFlag,
    pcap: Option<&mut PcapWriter<W>>,
) -> io::Result<LinkStats> {
    let counters = LinkCounters::new();
    serve_counted(bus, sock, stop, pcap, &counters)?;
    Ok(counters.snapshot())
}

/// [`serve`], counting into `counters` as it goes (another thread may read them).
pub fn serve_counted<W: io::Write>(
    bus: &mut Bus,
    sock: &PacketSocket,
    stop: &StopFlag,
    mut pcap: Option<&mut PcapWriter<W>>,
    counters: &LinkCounters,
) -> io::Result<()> {
    // Longer than any frame accepted: one that fills it was longer (and was cut by the kernel).
    let mut buf = vec![0u8; MAX_TAGGED_FRAME_LEN + 64];
    while !stop.is_stopped() {
        let Some(n) = sock
            .recv(&mut buf)
            .map_err(context("receiving on the interface"))?
        else {
            continue;
        };
        let frame = &mut buf[..n];
        // Frames already marked by an ESC (source MAC bit 1) are replies, not requests.
        if frame.len() >= 12 && frame[6] & 0x02 != 0 {
            continue;
        }
        counters.count(None);
        if n > MAX_TAGGED_FRAME_LEN {
            counters.count_oversized();
            continue;
        }
        if let Some(p) = pcap.as_deref_mut() {
            p.write_ethernet(frame)
                .map_err(context("writing the pcap"))?;
        }
        let outcome = bus.process(frame);
        // Counted before the reply leaves, so a MainDevice that has its reply sees it counted.
        counters.count(Some(outcome));
        if outcome == Outcome::Reply {
            // A refused send concerns this frame only; the interface gone shows on the next
            // receive (ENETDOWN), which ends serving.
            if !sent(|| sock.send(frame)) {
                counters.count_send_failed();
            } else if let Some(p) = pcap.as_deref_mut() {
                p.write_ethernet(frame)
                    .map_err(context("writing the pcap"))?;
            }
        }
    }
    if let Some(p) = pcap {
        p.flush().map_err(context("writing the pcap"))?;
    }
    Ok(())
}
