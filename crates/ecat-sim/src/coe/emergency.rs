//! CoE emergencies (ETG.1000.6 §5.6.4) as a device sends them: when the fault code it shows
//! changes — a fault appears, another replaces it, or it is cleared (code 0x0000, "error reset
//! or no error", as CiA 301 §7.2.7.3.2 has a device say) — one emergency message goes into the
//! mailbox queue towards SM1, where the MainDevice finds it the next time it reads the mailbox.
//!
//! # Interleaving with SDO transfers
//! Every message in the queue is whole: an emergency goes between two mailbox messages, never
//! inside one, so a segmented SDO transfer in progress only sees its next segment one read
//! later. The devices report after they have served a request (never between a request and
//! its reply), so the reply to the request in progress is ahead of the emergency its service
//! may have caused.
//!
//! # The bounded queue
//! The mailbox queue holds [`QUEUE_DEPTH`] messages. Emergencies may fill all but one of them:
//! the last place is kept for the reply to the MainDevice's outstanding request, so a burst of
//! faults never costs an SDO its reply. An emergency that finds no place is dropped (the newest
//! is lost, the older ones stay in order) and counted ([`EmergencyState::dropped`]); the fault
//! itself still shows in 0x603F/0x1001 or the status word. In INIT the mailbox does not run:
//! a fault there is remembered, not sent.

use iaac_proto::emergency::{Emergency, error_register};

use crate::app::AlState;
use crate::coe::endpoint::CoeEndpoint;
use crate::coe::mailbox::{MailboxType, QUEUE_DEPTH};
use crate::coe::{CoeHeader, CoeService};

/// Length of an emergency's mailbox body: the CoE header and the eight emergency bytes.
pub const BODY_LEN: usize = CoeHeader::LEN + Emergency::LEN;

/// What a device has reported by emergency so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmergencyState {
    /// The fault code the last emergency said (0x0000 at power-on).
    pub reported: u16,
    /// Emergencies queued.
    pub sent: u64,
    /// Emergencies dropped because the queue was full.
    pub dropped: u64,
}

/// The mailbox body of `e`: the CoE header (service 1, number 0) and its eight bytes.
pub fn frame(e: &Emergency, body: &mut [u8]) -> usize {
    let header = CoeHeader {
        number: 0,
        service: CoeService::Emergency,
    };
    body[..CoeHeader::LEN].copy_from_slice(&header.to_bytes());
    body[CoeHeader::LEN..BODY_LEN].copy_from_slice(&e.to_bytes());
    BODY_LEN
}

impl CoeEndpoint {
    /// The device shows fault `code` now (0: none): when that differs from what it last
    /// reported, an emergency with the code, the error register it implies and the
    /// manufacturer bytes `data` is queued. Returns whether one was queued.
    pub(crate) fn report_fault(&mut self, code: u16, data: [u8; 5]) -> bool {
        if code == self.emergency.reported {
            return false;
        }
        self.emergency.reported = code;
        if self.state == AlState::Init {
            return false;
        }
        if self.mailbox.queued() + 1 >= QUEUE_DEPTH {
            self.emergency.dropped += 1;
            return false;
        }
        let e = Emergency {
            code,
            register: error_register(code),
            data,
        };
        let queued = self.mailbox.push_with(MailboxType::CoE, |b| frame(&e, b));
        self.emergency.sent += u64::from(queued);
        queued
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_is_the_coe_header_of_service_1_and_the_eight_bytes() {
        let e = Emergency {
            code: 0x8611,
            register: 0x01,
            data: [0xAA, 0xBB, 0xCC, 0xDD, 0x06],
        };
        let mut body = [0xFFu8; 16];
        assert_eq!(frame(&e, &mut body), 10);
        assert_eq!(
            body[..10],
            [0x00, 0x10, 0x11, 0x86, 0x01, 0xAA, 0xBB, 0xCC, 0xDD, 0x06]
        );
        assert_eq!(body[10], 0xFF, "nothing written past the body");
    }
}
