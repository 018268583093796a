//! The EtherCAT mailbox layer (ETG.1000.6 §5.3): the 6-byte mailbox header, the mailbox error
//! reply, the counter that tells a repeated request from a new one, and a fixed-capacity queue of
//! replies waiting for SM1.

/// Mailbox protocol types (the low nibble of header byte 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MailboxType {
    /// Mailbox error reply (0).
    Error,
    /// ADS over EtherCAT (1).
    AoE,
    /// Ethernet over EtherCAT (2).
    EoE,
    /// CAN application protocol over EtherCAT (3).
    CoE,
    /// File access over EtherCAT (4).
    FoE,
    /// Servo profile over EtherCAT (5).
    SoE,
    /// Vendor specific (15).
    VoE,
    /// A reserved code.
    Other(u8),
}

impl MailboxType {
    /// The 4-bit code.
    pub fn code(self) -> u8 {
        match self {
            MailboxType::Error => 0,
            MailboxType::AoE => 1,
            MailboxType::EoE => 2,
            MailboxType::CoE => 3,
            MailboxType::FoE => 4,
            MailboxType::SoE => 5,
            MailboxType::VoE => 15,
            MailboxType::Other(c) => c & 0x0F,
        }
    }

    /// The type of a 4-bit code.
    pub fn from_code(code: u8) -> Self {
        match code & 0x0F {
            0 => MailboxType::Error,
            1 => MailboxType::AoE,
            2 => MailboxType::EoE,
            3 => MailboxType::CoE,
            4 => MailboxType::FoE,
            5 => MailboxType::SoE,
            15 => MailboxType::VoE,
            c => MailboxType::Other(c),
        }
    }
}

/// The mailbox header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MailboxHeader {
    /// Length of the data after the header, in bytes.
    pub length: u16,
    /// Station address of the originator (0 from a MainDevice).
    pub address: u16,
    /// Channel (6 bits, 0).
    pub channel: u8,
    /// Priority (2 bits).
    pub priority: u8,
    /// The protocol.
    pub kind: MailboxType,
    /// The counter (3 bits): 0 on the first message, then 1..=7 cycling.
    pub counter: u8,
}

impl MailboxHeader {
    /// Length of the header on the wire.
    pub const LEN: usize = 6;

    /// Parses the header at the start of `bytes`; `None` if fewer than 6 bytes are given.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        let b = bytes.get(..Self::LEN)?;
        Some(MailboxHeader {
            length: u16::from_le_bytes([b[0], b[1]]),
            address: u16::from_le_bytes([b[2], b[3]]),
            channel: b[4] & 0x3F,
            priority: b[4] >> 6,
            kind: MailboxType::from_code(b[5]),
            counter: (b[5] >> 4) & 0x07,
        })
    }

    /// The six header bytes.
    pub fn to_bytes(self) -> [u8; 6] {
        let l = self.length.to_le_bytes();
        let a = self.address.to_le_bytes();
        [
            l[0],
            l[1],
            a[0],
            a[1],
            (self.channel & 0x3F) | (self.priority << 6),
            self.kind.code() | ((self.counter & 0x07) << 4),
        ]
    }
}

/// Detail codes of a mailbox error reply (ETG.1000.4 Table 30), the whole table: the ones the
/// emulator never sends stay beside those it does.
#[allow(dead_code)]
pub mod error_detail {
    /// Syntax of the 6-byte header is wrong.
    pub const SYNTAX: u16 = 0x0001;
    /// The protocol is not supported.
    pub const UNSUPPORTED_PROTOCOL: u16 = 0x0002;
    /// The channel field is not 0.
    pub const INVALID_CHANNEL: u16 = 0x0003;
    /// The service in the protocol is not supported.
    pub const SERVICE_NOT_SUPPORTED: u16 = 0x0004;
    /// The protocol header is not correct.
    pub const INVALID_HEADER: u16 = 0x0005;
    /// The mailbox data is too short.
    pub const SIZE_TOO_SHORT: u16 = 0x0006;
    /// Not enough memory.
    pub const NO_MEMORY: u16 = 0x0007;
    /// The length is inconsistent.
    pub const INVALID_SIZE: u16 = 0x0008;
}

/// What [`Mailbox::accept`] made of a message written into SM0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accepted<'a> {
    /// A new request: its header and its body (the `length` bytes after the header).
    Request(MailboxHeader, &'a [u8]),
    /// The same counter as the previous request: a repeat the SubDevice must not execute twice
    /// (a second SDO download segment would otherwise break the toggle sequence).
    Repeat,
    /// A header that cannot be served; a mailbox error reply with this detail has been queued.
    Refused(u16),
}

/// Replies the application can hold before SM1 is read: enough for one reply per request plus an
/// emergency; a MainDevice never has more than one request outstanding.
pub const QUEUE_DEPTH: usize = 4;

/// The SubDevice side of one mailbox: request decoding and the reply queue, all buffers sized at
/// construction.
#[derive(Debug, Clone)]
pub struct Mailbox {
    size: usize,
    bufs: [Vec<u8>; QUEUE_DEPTH],
    lens: [usize; QUEUE_DEPTH],
    head: usize,
    count: usize,
    reply_counter: u8,
    last_request_counter: Option<u8>,
}

impl Mailbox {
    /// A mailbox whose send SM (SM1) holds `size` bytes (header included). `size` is at least the
    /// header plus an SDO abort (16 bytes).
    pub fn new(size: usize) -> Self {
        let size = size.max(16);
        Mailbox {
            size,
            bufs: std::array::from_fn(|_| vec![0u8; size]),
            lens: [0; QUEUE_DEPTH],
            head: 0,
            count: 0,
            reply_counter: 0,
            last_request_counter: None,
        }
    }

    /// The most body bytes one reply can carry.
    pub fn max_body(&self) -> usize {
        self.size - MailboxHeader::LEN
    }

    /// Decodes a message written into SM0. A header whose length runs past the message, or a
    /// channel other than 0, queues a mailbox error reply.
    pub fn accept<'a>(&mut self, message: &'a [u8]) -> Accepted<'a> {
        let Some(h) = MailboxHeader::parse(message) else {
            self.push_error(error_detail::SIZE_TOO_SHORT);
            return Accepted::Refused(error_detail::SIZE_TOO_SHORT);
        };
        let end = MailboxHeader::LEN + usize::from(h.length);
        if end > message.len() {
            self.push_error(error_detail::INVALID_SIZE);
            return Accepted::Refused(error_detail::INVALID_SIZE);
        }
        if h.channel != 0 {
            self.push_error(error_detail::INVALID_CHANNEL);
            return Accepted::Refused(error_detail::INVALID_CHANNEL);
        }
        // Counter 0 means "no counter semantics" (first message after INIT); 1..=7 repeat only
        // on a retry.
        if h.counter != 0 && self.last_request_counter == Some(h.counter) {
            return Accepted::Repeat;
        }
        self.last_request_counter = Some(h.counter);
        Accepted::Request(h, &message[MailboxHeader::LEN..end])
    }

    /// Queues a reply whose body `fill` writes into the given buffer (at most [`Self::max_body`]
    /// bytes) and returns the body length. Returns false when the queue is full (the reply is
    /// dropped, as a SubDevice out of mailbox memory would).
    pub fn push_with(&mut self, kind: MailboxType, fill: impl FnOnce(&mut [u8]) -> usize) -> bool {
        if self.count == QUEUE_DEPTH {
            return false;
        }
        let at = (self.head + self.count) % QUEUE_DEPTH;
        let buf = &mut self.bufs[at];
        let body = fill(&mut buf[MailboxHeader::LEN..]).min(self.size - MailboxHeader::LEN);
        // Reply counters run 1..=7 independently of the requests'.
        self.reply_counter = if self.reply_counter >= 7 {
            1
        } else {
            self.reply_counter + 1
        };
        let h = MailboxHeader {
            length: body as u16,
            address: 0,
            channel: 0,
            priority: 0,
            kind,
            counter: self.reply_counter,
        };
        buf[..MailboxHeader::LEN].copy_from_slice(&h.to_bytes());
        self.lens[at] = MailboxHeader::LEN + body;
        self.count += 1;
        true
    }

    /// Queues a mailbox error reply (type 0, service 0x0001, the detail code).
    pub fn push_error(&mut self, detail: u16) -> bool {
        self.push_with(MailboxType::Error, |b| {
            b[..2].copy_from_slice(&0x0001u16.to_le_bytes());
            b[2..4].copy_from_slice(&detail.to_le_bytes());
            4
        })
    }

    /// The oldest queued reply (header and body).
    pub fn front(&self) -> Option<&[u8]> {
        (self.count > 0).then(|| &self.bufs[self.head][..self.lens[self.head]])
    }

    /// Drops the oldest queued reply (it has been read out of SM1).
    pub fn pop(&mut self) {
        if self.count > 0 {
            self.head = (self.head + 1) % QUEUE_DEPTH;
            self.count -= 1;
        }
    }

    /// Number of queued replies.
    pub fn queued(&self) -> usize {
        self.count
    }

    /// Forgets every queued reply and the counters (the AL state went back to INIT).
    pub fn reset(&mut self) {
        self.count = 0;
        self.head = 0;
        self.reply_counter = 0;
        self.last_request_counter = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trips_bit_for_bit() {
        let h = MailboxHeader {
            length: 10,
            address: 0,
            channel: 0,
            priority: 0,
            kind: MailboxType::CoE,
            counter: 3,
        };
        assert_eq!(h.to_bytes(), [10, 0, 0, 0, 0, 0x33]);
        assert_eq!(MailboxHeader::parse(&h.to_bytes()), Some(h));
        let h = MailboxHeader {
            length: 0xFFFF,
            address: 0x1001,
            channel: 0x3F,
            priority: 3,
            kind: MailboxType::VoE,
            counter: 7,
        };
        assert_eq!(MailboxHeader::parse(&h.to_bytes()), Some(h));
        assert_eq!(MailboxHeader::parse(&[1, 2, 3]), None);
    }

    #[test]
    fn repeated_counter_is_a_repeat_and_replies_count_1_to_7() {
        let mut m = Mailbox::new(128);
        let msg = |c: u8| {
            let mut v = MailboxHeader {
                length: 2,
                address: 0,
                channel: 0,
                priority: 0,
                kind: MailboxType::CoE,
                counter: c,
            }
            .to_bytes()
            .to_vec();
            v.extend_from_slice(&[0xAA, 0xBB, 0xCC]); // one byte of SM padding past `length`
            v
        };
        let a = msg(1);
        match m.accept(&a) {
            Accepted::Request(h, body) => {
                assert_eq!(h.counter, 1);
                assert_eq!(body, &[0xAA, 0xBB]);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(m.accept(&msg(1)), Accepted::Repeat);
        assert!(matches!(m.accept(&msg(2)), Accepted::Request(..)));
        let mut counters = Vec::new();
        for _ in 0..9 {
            assert!(m.push_with(MailboxType::CoE, |b| {
                b[0] = 1;
                1
            }));
            counters.push(MailboxHeader::parse(m.front().unwrap()).unwrap().counter);
            m.pop();
        }
        assert_eq!(counters, vec![1, 2, 3, 4, 5, 6, 7, 1, 2]);
    }

    #[test]
    fn bad_headers_queue_mailbox_errors() {
        let mut m = Mailbox::new(128);
        assert_eq!(
            m.accept(&[1, 2]),
            Accepted::Refused(error_detail::SIZE_TOO_SHORT)
        );
        let long = MailboxHeader {
            length: 50,
            address: 0,
            channel: 0,
            priority: 0,
            kind: MailboxType::CoE,
            counter: 1,
        }
        .to_bytes();
        assert_eq!(
            m.accept(&long),
            Accepted::Refused(error_detail::INVALID_SIZE)
        );
        let chan = MailboxHeader {
            length: 0,
            address: 0,
            channel: 1,
            priority: 0,
            kind: MailboxType::CoE,
            counter: 1,
        }
        .to_bytes();
        assert_eq!(
            m.accept(&chan),
            Accepted::Refused(error_detail::INVALID_CHANNEL)
        );
        assert_eq!(m.queued(), 3);
        let r = m.front().unwrap();
        assert_eq!(MailboxHeader::parse(r).unwrap().kind, MailboxType::Error);
        assert_eq!(&r[6..10], &[0x01, 0x00, 0x06, 0x00]);
        // The queue is bounded: a fifth reply is refused, not allocated.
        assert!(m.push_error(1));
        assert!(!m.push_error(1));
        m.reset();
        assert_eq!(m.front(), None);
    }
}
