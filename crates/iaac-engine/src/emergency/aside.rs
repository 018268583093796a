//! Emergencies set aside during bring-up, before ethercrab sees them.
//!
//! ethercrab 0.7.1 reads SM1 only inside an SDO transfer, and takes what it finds for the reply:
//! an emergency there fails the transfer (its header does not decode as an SDO's) or trips an
//! assertion (it does). During bring-up, frames pass through [`set_aside`] after the link
//! answered them: an FPRD whose data is a CoE emergency is recorded, and the same area is read
//! again at once (its first read handed the mailbox back to the device, ETG.1000.4 §6.7.2) until
//! it holds something else — the reply behind the emergency, which then takes its place in the
//! answer ethercrab gets — or nothing, in which case the datagram's working counter is set to 0
//! and ethercrab reports an error instead of reading an emergency as a reply. The cycle's own
//! frames never pass here.

use iaac_proto::emergency::Emergency;
use iaac_proto::ethercat::PROCESS_MEMORY;
use iaac_proto::ethercat::command::FPRD;
use iaac_proto::ethercat::frame::{
    DATAGRAM_HEADER_LEN as DATAGRAM_HEADER, ECAT_HEADER_LEN as ECAT_HEADER, ECAT_TYPE_DLPDU,
    ETH_HEADER_LEN as ETHERNET_HEADER, MAX_DATAGRAM_DATA, MORE_FOLLOWS, WKC_LEN,
};

use super::parse;

/// An area shorter than this is a register, not a mailbox.
const MIN_MAILBOX: usize = 16;
/// Reads of one area at most (the devices' mailbox queue depth).
const MAX_REREADS: usize = 4;

/// One emergency found in a bring-up frame: the station address it came from, what it said.
pub type SetAside = (u16, Emergency);

/// Every datagram of the answered `frame`; the FPRDs of emergencies are handled as the module
/// says, `exchange` passing the re-reads through the link, `found` receiving what they said.
pub fn set_aside(
    frame: &mut [u8],
    scratch: &mut [u8],
    exchange: &mut dyn FnMut(&mut [u8]) -> bool,
    found: &mut Vec<SetAside>,
) {
    let mut at = ETHERNET_HEADER + ECAT_HEADER;
    while at + DATAGRAM_HEADER + WKC_LEN <= frame.len() {
        let flags = u16::from_le_bytes([frame[at + 6], frame[at + 7]]);
        let len = usize::from(flags) & MAX_DATAGRAM_DATA;
        let data = at + DATAGRAM_HEADER;
        let wkc = data + len;
        if wkc + WKC_LEN > frame.len() {
            return;
        }
        let count = u16::from_le_bytes([frame[wkc], frame[wkc + 1]]);
        // A mailbox lies in the process memory; the registers below it are never one (the DC
        // receive times at 0x0900 are 16 bytes of timestamps that may read as a CoE header).
        let offset = u16::from_le_bytes([frame[at + 4], frame[at + 5]]);
        if frame[at] == FPRD
            && count == 1
            && len >= MIN_MAILBOX
            && offset >= PROCESS_MEMORY
            && let Some(e) = parse(&frame[data..wkc])
        {
            let station = u16::from_le_bytes([frame[at + 2], frame[at + 3]]);
            found.push((station, e));
            reread(frame, at, len, scratch, exchange, found, station);
        }
        if flags & MORE_FOLLOWS == 0 {
            return;
        }
        at = wkc + WKC_LEN;
    }
}

/// Reads the datagram at `at` (an FPRD of `len` bytes) again until its area holds something
/// other than an emergency, which replaces the datagram's data; its working counter becomes 0
/// when the area is empty, a re-read is lost, or emergencies keep coming.
fn reread(
    frame: &mut [u8],
    at: usize,
    len: usize,
    scratch: &mut [u8],
    exchange: &mut dyn FnMut(&mut [u8]) -> bool,
    found: &mut Vec<SetAside>,
    station: u16,
) {
    let data = at + DATAGRAM_HEADER;
    let n = ETHERNET_HEADER + ECAT_HEADER + DATAGRAM_HEADER + len + WKC_LEN;
    for _ in 0..MAX_REREADS {
        if n > scratch.len() {
            break;
        }
        let read = &mut scratch[..n];
        read[..ETHERNET_HEADER].copy_from_slice(&frame[..ETHERNET_HEADER]);
        // EtherCAT header: the length of one datagram, type 1 (EtherCAT commands).
        let ecat = (DATAGRAM_HEADER + len + WKC_LEN) as u16 | u16::from(ECAT_TYPE_DLPDU) << 12;
        read[ETHERNET_HEADER..ETHERNET_HEADER + ECAT_HEADER].copy_from_slice(&ecat.to_le_bytes());
        let d = ETHERNET_HEADER + ECAT_HEADER;
        read[d..d + DATAGRAM_HEADER].copy_from_slice(&frame[at..data]);
        read[d + 7] &= 0x7F; // the only datagram: no "more" bit
        read[d + DATAGRAM_HEADER..].fill(0);
        if !exchange(read) {
            break;
        }
        let got = &read[d + DATAGRAM_HEADER..d + DATAGRAM_HEADER + len];
        if u16::from_le_bytes([read[n - 2], read[n - 1]]) != 1 {
            break;
        }
        match parse(got) {
            Some(e) => found.push((station, e)),
            None => {
                frame[data..data + len].copy_from_slice(got);
                return;
            }
        }
    }
    frame[data + len..data + len + WKC_LEN].copy_from_slice(&0u16.to_le_bytes());
}

#[cfg(test)]
mod tests;
