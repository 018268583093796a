//! CAN application protocol over EtherCAT (CoE, ETG.1000.6 §5.6) and the mailbox it travels
//! in: the mailbox layer ([`mailbox`]), the CoE header (here), the emergencies a device sends
//! on its own ([`emergency`]), the SDO server ([`sdo`]) with its abort codes ([`abort`]), the
//! object dictionary it reads and writes ([`od`]), the synchronisation objects 0x1C32/0x1C33
//! with the sync mode they select ([`sync`]), and SDO Information describing the dictionary
//! ([`info`]).

pub mod abort;
pub mod emergency;
pub mod endpoint;
pub mod info;
pub mod mailbox;
pub mod objects;
pub mod od;
pub mod sdo;
pub mod sync;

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
