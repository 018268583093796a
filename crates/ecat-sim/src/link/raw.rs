//! Raw Ethernet on a named Linux interface: an AF_PACKET socket bound to EtherType 0x88A4.
//! Every EtherCAT frame arriving on the interface is processed by the bus and sent back out of
//! the same interface (the emulated line is the far end of the cable).

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::time::Duration;

use crate::bus::{Bus, Outcome};
use crate::frame::{ETHERTYPE_ETHERCAT, MAX_FRAME_LEN};
use crate::link::{LinkCounters, LinkStats, StopFlag};
use crate::pcap::PcapWriter;

/// An AF_PACKET socket for EtherCAT frames on one interface.
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
}

fn cvt(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

impl RawSocket {
    /// Open and bind to `iface` (needs CAP_NET_RAW). Receives time out after `timeout` so a
    /// serving loop can check its stop flag.
    pub fn open(iface: &str, timeout: Duration) -> io::Result<Self> {
        let name = std::ffi::CString::new(iface).map_err(|_| {
            io::Error::new(io::ErrorKind::InvalidInput, "interface name contains NUL")
        })?;
        // SAFETY: if_nametoindex reads a NUL-terminated string we own.
        let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if index == 0 {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                format!("no interface named {iface}"),
            ));
        }
        let proto = ETHERTYPE_ETHERCAT.to_be();
        // SAFETY: plain socket(2) call; the result is checked.
        let raw = cvt(unsafe {
            libc::socket(libc::AF_PACKET, libc::SOCK_RAW, libc::c_int::from(proto))
        })?;
        // SAFETY: `raw` is a fresh descriptor we own.
        let fd = unsafe { OwnedFd::from_raw_fd(raw) };
        // SAFETY: sockaddr_ll is plain old data; zeroed is a valid value.
        let mut addr: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        addr.sll_family = libc::AF_PACKET as u16;
        addr.sll_protocol = proto;
        addr.sll_ifindex = index as i32;
        // SAFETY: addr is a valid sockaddr_ll of the length passed.
        cvt(unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&raw const addr).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        })?;
        let tv = libc::timeval {
            tv_sec: timeout.as_secs() as _,
            tv_usec: timeout.subsec_micros() as _,
        };
        // SAFETY: tv is a valid timeval of the length passed.
        cvt(unsafe {
            libc::setsockopt(
                fd.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RCVTIMEO,
                (&raw const tv).cast(),
                std::mem::size_of::<libc::timeval>() as u32,
            )
        })?;
        Ok(Self { fd })
    }

    /// Receive one frame arriving on the interface (frames we sent ourselves are skipped).
    /// `Ok(None)` on time-out.
    pub fn recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        loop {
            // SAFETY: zeroed sockaddr_ll is valid.
            let mut from: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
            let mut len = std::mem::size_of::<libc::sockaddr_ll>() as libc::socklen_t;
            // SAFETY: buf and from are valid for the lengths given.
            let n = unsafe {
                libc::recvfrom(
                    self.fd.as_raw_fd(),
                    buf.as_mut_ptr().cast(),
                    buf.len(),
                    0,
                    (&raw mut from).cast(),
                    &mut len,
                )
            };
            if n < 0 {
                let e = io::Error::last_os_error();
                return match e.kind() {
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => Ok(None),
                    io::ErrorKind::Interrupted => Ok(None),
                    _ => Err(e),
                };
            }
            if from.sll_pkttype == libc::PACKET_OUTGOING {
                continue;
            }
            return Ok(Some(n as usize));
        }
    }

    /// Send one frame.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        // SAFETY: frame is valid for its length.
        let n = unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if n < 0 {
            Err(io::Error::last_os_error())
        } else {
            Ok(())
        }
    }
}

/// Open `iface` for serving (100 ms receive time-out so the loop sees its stop flag).
pub fn bind(iface: &str) -> io::Result<RawSocket> {
    RawSocket::open(iface, Duration::from_millis(100))
}

/// Serve `bus` on `sock` until `stop` is raised, recording to `pcap` if given.
pub fn serve<W: io::Write>(
    bus: &mut Bus,
    sock: &RawSocket,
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
    sock: &RawSocket,
    stop: &StopFlag,
    mut pcap: Option<&mut PcapWriter<W>>,
    counters: &LinkCounters,
) -> io::Result<()> {
    let mut buf = vec![0u8; MAX_FRAME_LEN + 64];
    while !stop.is_stopped() {
        let Some(n) = sock.recv(&mut buf)? else {
            continue;
        };
        let frame = &mut buf[..n];
        // Frames already marked by an ESC (source MAC bit 1) are replies, not requests.
        if frame.len() >= 12 && frame[6] & 0x02 != 0 {
            continue;
        }
        counters.count(None);
        if let Some(p) = pcap.as_deref_mut() {
            p.write_ethernet(frame)?;
        }
        let outcome = bus.process(frame);
        // Counted before the reply leaves, so a MainDevice that has its reply sees it counted.
        counters.count(Some(outcome));
        if outcome == Outcome::Reply {
            if let Some(p) = pcap.as_deref_mut() {
                p.write_ethernet(frame)?;
            }
            sock.send(frame)?;
        }
    }
    if let Some(p) = pcap {
        p.flush()?;
    }
    Ok(())
}
