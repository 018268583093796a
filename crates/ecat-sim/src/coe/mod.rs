//! CAN application protocol over EtherCAT (CoE, ETG.1000.6 §5.6) and the mailbox it travels
//! in: the mailbox layer ([`mailbox`]), the CoE header (here), the SDO server ([`sdo`]) with its
//! abort codes ([`abort`]), and the object dictionary it reads and writes ([`od`]).

pub mod endpoint;
pub mod mailbox;
pub mod objects;
pub mod od;
pub mod sdo;

/// CoE service numbers (the top 4 bits of the 2-byte CoE header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoeService {
    /// Emergency (1).
    Emergency,
    /// SDO request (2).
    SdoRequest,
    /// SDO response (3).
    SdoResponse,
    /// TxPDO (4).
    TxPdo,
    /// RxPDO (5).
    RxPdo,
    /// TxPDO remote request (6).
    TxPdoRemoteRequest,
    /// RxPDO remote request (7).
    RxPdoRemoteRequest,
    /// SDO information (8).
    SdoInformation,
    /// A reserved service code.
    Other(u8),
}

impl CoeService {
    /// The 4-bit code.
    pub fn code(self) -> u8 {
        match self {
            CoeService::Emergency => 1,
            CoeService::SdoRequest => 2,
            CoeService::SdoResponse => 3,
            CoeService::TxPdo => 4,
            CoeService::RxPdo => 5,
            CoeService::TxPdoRemoteRequest => 6,
            CoeService::RxPdoRemoteRequest => 7,
            CoeService::SdoInformation => 8,
            CoeService::Other(c) => c & 0x0F,
        }
    }

    /// The service of a 4-bit code.
    pub fn from_code(code: u8) -> Self {
        match code & 0x0F {
            1 => CoeService::Emergency,
            2 => CoeService::SdoRequest,
            3 => CoeService::SdoResponse,
            4 => CoeService::TxPdo,
            5 => CoeService::RxPdo,
            6 => CoeService::TxPdoRemoteRequest,
            7 => CoeService::RxPdoRemoteRequest,
            8 => CoeService::SdoInformation,
            c => CoeService::Other(c),
        }
    }
}

/// The 2-byte CoE header: a 9-bit number (0 for SDOs, the PDO number for PDO services), 3
/// reserved bits and the 4-bit service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoeHeader {
    /// PDO number or 0.
    pub number: u16,
    /// The service.
    pub service: CoeService,
}

impl CoeHeader {
    /// Length in bytes on the wire.
    pub const LEN: usize = 2;

    /// Parses the first two bytes; `None` if fewer are given.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        let raw = u16::from_le_bytes([*bytes.first()?, *bytes.get(1)?]);
        Some(CoeHeader {
            number: raw & 0x01FF,
            service: CoeService::from_code((raw >> 12) as u8),
        })
    }

    /// The two bytes of the header.
    pub fn to_bytes(self) -> [u8; 2] {
        ((self.number & 0x01FF) | (u16::from(self.service.code()) << 12)).to_le_bytes()
    }
}

/// SDO abort codes (ETG.1000.6 Table 41) the server sends, and the neighbours it does not.
#[allow(dead_code)]
pub mod abort {
    /// Toggle bit not changed.
    pub const TOGGLE_BIT: u32 = 0x0503_0000;
    /// SDO protocol timeout.
    pub const TIMEOUT: u32 = 0x0504_0000;
    /// Client/server command specifier not valid or unknown.
    pub const INVALID_COMMAND: u32 = 0x0504_0001;
    /// Out of memory.
    pub const OUT_OF_MEMORY: u32 = 0x0504_0005;
    /// Unsupported access to an object (e.g. complete access).
    pub const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: u32 = 0x0601_0001;
    /// Attempt to write a read-only object.
    pub const READ_ONLY: u32 = 0x0601_0002;
    /// Subindex cannot be written, subindex 0 must be 0 for write access.
    pub const SUB0_MUST_BE_ZERO: u32 = 0x0601_0003;
    /// The object does not exist in the object dictionary.
    pub const NO_OBJECT: u32 = 0x0602_0000;
    /// The object cannot be mapped into the PDO.
    pub const CANNOT_MAP: u32 = 0x0604_0041;
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_TOO_LONG: u32 = 0x0604_0042;
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: u32 = 0x0607_0010;
    /// Data type does not match, length of service parameter too high.
    pub const LENGTH_TOO_HIGH: u32 = 0x0607_0012;
    /// Data type does not match, length of service parameter too low.
    pub const LENGTH_TOO_LOW: u32 = 0x0607_0013;
    /// Subindex does not exist.
    pub const NO_SUBINDEX: u32 = 0x0609_0011;
    /// Value range of parameter exceeded (only for write access).
    pub const VALUE_RANGE: u32 = 0x0609_0030;
    /// General error.
    pub const GENERAL: u32 = 0x0800_0000;
    /// Data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: u32 = 0x0800_0022;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coe_header_round_trips_and_places_the_service_in_the_top_nibble() {
        let h = CoeHeader {
            number: 0,
            service: CoeService::SdoRequest,
        };
        assert_eq!(h.to_bytes(), [0x00, 0x20]);
        assert_eq!(
            CoeHeader::parse(&[0x00, 0x30]).unwrap().service,
            CoeService::SdoResponse
        );
        let h = CoeHeader {
            number: 0x1FF,
            service: CoeService::Emergency,
        };
        assert_eq!(CoeHeader::parse(&h.to_bytes()), Some(h));
        assert_eq!(CoeHeader::parse(&[0x00]), None);
        assert_eq!(CoeService::from_code(0xC), CoeService::Other(0xC));
    }
}
