//! Raw Ethernet on a named Linux interface: an `AF_PACKET` socket bound to EtherType 0x88A4, the
//! one both ends open — the engine's link to a network card and the emulator serving the far
//! end of the cable.
//!
//! What is shared is the opening (the interface looked up by name, the socket bound to it for
//! EtherCAT only, receives either non-blocking or with a time-out) and the plain receive and
//! send. How each side waits for a frame (the engine spins and polls to a deadline; the
//! emulator blocks up to its time-out to see its stop flag) stays with it.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

/// EtherCAT's EtherType (ETG.1000.4 §5.1).
pub const ETHERTYPE_ETHERCAT: u16 = 0x88A4;

/// How [`PacketSocket::recv`] waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Receive {
    /// Never: a receive with nothing queued returns at once (`SOCK_NONBLOCK`).
    NonBlocking,
    /// Up to this long (`SO_RCVTIMEO`; more than zero).
    Timeout(Duration),
}

/// An `AF_PACKET` socket that sends and receives the EtherCAT frames of one interface.
#[derive(Debug)]
pub struct PacketSocket {
    fd: OwnedFd,
}

fn cvt(r: libc::c_int) -> io::Result<libc::c_int> {
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(r)
    }
}

impl PacketSocket {
    /// Opens a raw socket for EtherType 0x88A4 and binds it to `interface` (needs
    /// `CAP_NET_RAW`).
    ///
    /// # Errors
    /// [`io::ErrorKind::InvalidInput`] for a name with a NUL byte or a zero time-out,
    /// [`io::ErrorKind::NotFound`] ("no such network interface") for an interface that does not
    /// exist; the operating system's error when the socket cannot be opened, bound or set up
    /// (`PermissionDenied` without the capability).
    pub fn open(interface: &str, receive: Receive) -> io::Result<Self> {
        let name = CString::new(interface).map_err(|_| {
            io::Error::new(io::ErrorKind::InvalidInput, "interface name contains NUL")
        })?;
        if receive == Receive::Timeout(Duration::ZERO) {
            // SO_RCVTIMEO of zero means "wait forever", the opposite of what was asked.
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "a receive time-out must be more than zero",
            ));
        }
        // SAFETY: if_nametoindex reads a NUL-terminated string we own.
        let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if index == 0 {
            return Err(io::Error::new(
                io::ErrorKind::NotFound,
                "no such network interface",
            ));
        }
        let proto = ETHERTYPE_ETHERCAT.to_be();
        let flags = match receive {
            Receive::NonBlocking => libc::SOCK_RAW | libc::SOCK_NONBLOCK | libc::SOCK_CLOEXEC,
            Receive::Timeout(_) => libc::SOCK_RAW | libc::SOCK_CLOEXEC,
        };
        // SAFETY: plain socket(2) call; the result is checked.
        let raw = cvt(unsafe { libc::socket(libc::AF_PACKET, flags, libc::c_int::from(proto)) })?;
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
        if let Receive::Timeout(timeout) = receive {
            let tv = libc::timeval {
                tv_sec: timeout.as_secs() as _,
                // At least 1 µs: a sub-microsecond time-out must not round to "forever".
                tv_usec: timeout
                    .subsec_micros()
                    .max(u32::from(timeout.as_secs() == 0)) as _,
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
        }
        Ok(Self { fd })
    }

    /// Receives one frame that arrived on the interface into `buf` (frames this host sent are
    /// skipped); its length, or `Ok(None)` when nothing came (nothing queued on a non-blocking
    /// socket, the time-out, a signal). Does not allocate.
    ///
    /// # Errors
    /// Any other error of `recvfrom(2)`.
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
                    io::ErrorKind::WouldBlock
                    | io::ErrorKind::TimedOut
                    | io::ErrorKind::Interrupted => Ok(None),
                    _ => Err(e),
                };
            }
            if from.sll_pkttype == libc::PACKET_OUTGOING {
                continue;
            }
            return Ok(Some(n as usize));
        }
    }

    /// Sends one frame (a complete Ethernet frame); the bytes sent.
    ///
    /// # Errors
    /// The error of `send(2)`.
    pub fn send(&self, frame: &[u8]) -> io::Result<usize> {
        // SAFETY: frame is valid for its length.
        let n = unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if n < 0 {
            Err(io::Error::last_os_error())
        } else {
            Ok(n as usize)
        }
    }
}

impl AsRawFd for PacketSocket {
    fn as_raw_fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }
}

impl AsFd for PacketSocket {
    fn as_fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// A socket on `lo`, or None where raw sockets are not permitted (outside CI, where the
    /// suite runs as root and must not skip).
    fn on_loopback(receive: Receive) -> Option<PacketSocket> {
        match PacketSocket::open("lo", receive) {
            Ok(s) => Some(s),
            Err(e)
                if e.kind() == io::ErrorKind::PermissionDenied
                    && !std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true")) =>
            {
                eprintln!("skipped: a raw socket needs CAP_NET_RAW ({e})");
                None
            }
            Err(e) => panic!("raw socket on lo: {e}"),
        }
    }

    #[test]
    fn bad_names_and_time_outs_are_refused_before_any_socket() {
        let err = PacketSocket::open("iaac-none0", Receive::NonBlocking).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        assert_eq!(err.to_string(), "no such network interface");
        let err = PacketSocket::open("l\0o", Receive::NonBlocking).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        let err = PacketSocket::open("lo", Receive::Timeout(Duration::ZERO)).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn a_frame_sent_on_loopback_comes_back_and_an_empty_socket_times_out() {
        let Some(rx) = on_loopback(Receive::Timeout(Duration::from_millis(20))) else {
            return;
        };
        let tx = on_loopback(Receive::NonBlocking).expect("permitted once");
        let mut buf = [0u8; 64];
        // Other processes may speak EtherCAT on lo meanwhile: a receive either returns their
        // frame or, with nothing queued, "nothing" after the time-out.
        let timed_out = (0..50).any(|_| {
            let t0 = Instant::now();
            let got = rx.recv(&mut buf).unwrap();
            got.is_none() && t0.elapsed() >= Duration::from_millis(15)
        });
        assert!(timed_out, "the time-out never showed");
        while tx.recv(&mut buf).unwrap().is_some() {}
        assert_eq!(tx.recv(&mut buf).unwrap(), None, "non-blocking");
        let mut frame = [0u8; 60];
        frame[6..12].copy_from_slice(&[0x10; 6]);
        frame[12..14].copy_from_slice(&ETHERTYPE_ETHERCAT.to_be_bytes());
        frame[20..24].copy_from_slice(&std::process::id().to_le_bytes());
        assert_eq!(tx.send(&frame).unwrap(), 60);
        // The receiving socket sees it arrive (the sender's own outgoing copy is skipped).
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut seen = false;
        while !seen && Instant::now() < deadline {
            if let Some(n) = rx.recv(&mut buf).unwrap() {
                seen = buf[..n] == frame;
            }
        }
        assert!(seen, "the frame did not come back on lo");
        assert!(rx.as_raw_fd() >= 0 && rx.as_fd().as_raw_fd() == rx.as_raw_fd());
    }
}
