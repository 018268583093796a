//! The CoE emergencies the devices send (ETG.1000.6 §5.6.4), read by a mailbox poll beside the
//! cycle and recorded with their device and bus time.
//!
//! # Why a poll of its own
//! ethercrab 0.7.1 reads a device's mailbox only inside an SDO transfer: before the request it
//! reads and discards whatever waits in SM1 (an emergency there is dropped), and a reply that
//! turns out to be an emergency fails an assertion in its SDO path. It has no emergency
//! service. The engine does no SDO transfer once the bus is in OP, so in OP the poll here is the
//! only reader of SM1, and every emergency sent in OP reaches it.
//!
//! # The poll
//! Every [`POLL_INTERVAL_NS`] of cycles, after the cycle's work (its exchange, the law, the
//! outputs and the telemetry sample are done), one BRD frame reads SM1's status byte of every
//! device at once (a broadcast read ORs them: bit 3 set if any mailbox holds a message). Only
//! when it is set, the following cycles visit one device each: an FPRD of its SM1 status, and if
//! full an FPRD of the whole SM1 area (reading its last byte hands the mailbox back to the
//! device, ETG.1000.4 §6.7.2). So a quiet bus costs one small frame per interval, and a message
//! at most two frames per cycle. Each frame goes through the link once, lock-step, like the
//! cycle's own ([`LinkDriver::cycle`]); a lost one is simply read again at the next visit.
//! Nothing here allocates (the events' list is reserved before the cycle), locks or logs.
//!
//! During bring-up ethercrab reads SM1 itself, in its SDO transfers; the emergencies it would
//! take for a reply are set aside on the way ([`aside`]) and recorded at bus time 0.
//!
//! The reaction stays where it was: a drive in fault stops the arm through its statusword
//! (crates/iaac-engine/src/safety.rs); an emergency is a record, never a stop.

pub mod aside;

use ethercrab::{Command, MainDevice};
use iaac_proto::emergency::{COE_SERVICE, Emergency};
use iaac_proto::ethercat::sync_manager;

use crate::bringup::{BusLayout, OpGroup};
use crate::bus::{CycleOutcome, LinkDriver};

/// How often the BRD of the SM1 status goes out, ns of cycle time (at least every cycle).
pub const POLL_INTERVAL_NS: u64 = 10_000_000;

/// The emergencies a run keeps (the first ones); the count goes on beyond.
pub const MAX_EMERGENCY_EVENTS: usize = 64;

/// Largest SM1 area the poll reads, bytes (the mailboxes of the arm's devices hold 128).
pub const MAX_MAILBOX: usize = 512;

/// The mailbox type of CoE in a mailbox header (ETG.1000.4 Table 29).
const MAILBOX_TYPE_COE: u8 = 3;

/// What a device is on the arm's bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    /// The drive of this joint (0-based).
    Joint(usize),
    /// The F/T sensor.
    Sensor,
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Device::Joint(j) => write!(f, "drive of joint {}", j + 1),
            Device::Sensor => f.write_str("F/T sensor"),
        }
    }
}

/// Where one device's mailbox out is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MailboxOut {
    /// The device's position in the line (its group index).
    pub position: usize,
    /// The device.
    pub device: Device,
    /// The device's configured station address.
    pub address: u16,
    /// SM1's physical start address in the device's memory.
    pub start: u16,
    /// SM1's length, bytes.
    pub len: u16,
}

/// One emergency as the poll read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmergencyEvent {
    /// The device's position in the line (its group index), 0-based.
    pub position: usize,
    /// The device.
    pub device: Device,
    /// Bus time the poll read it, ns since the first cycle (the clock of the stop's `at_ns`).
    pub at_ns: u64,
    /// What it said.
    pub emergency: Emergency,
}

/// The poll's state and what it found.
#[derive(Debug)]
pub struct MailboxPoll {
    devices: Vec<MailboxOut>,
    every: u64,
    /// The next device to visit after a BRD found a full mailbox.
    visiting: Option<usize>,
    buf: [u8; MAX_MAILBOX],
    events: Vec<EmergencyEvent>,
    count: u32,
}

impl MailboxPoll {
    /// A poll of `devices` (in line order) for a cycle of `period_ns`.
    pub fn new(devices: Vec<MailboxOut>, period_ns: u64) -> Self {
        MailboxPoll {
            devices,
            every: (POLL_INTERVAL_NS / period_ns.max(1)).max(1),
            visiting: None,
            buf: [0; MAX_MAILBOX],
            events: Vec::with_capacity(MAX_EMERGENCY_EVENTS),
            count: 0,
        }
    }

    /// The emergencies kept, in the order they were read.
    pub fn events(&self) -> &[EmergencyEvent] {
        &self.events
    }

    /// How many were read in all (kept or not).
    pub fn count(&self) -> u32 {
        self.count
    }

    /// One step of the poll in cycle `cycle` at bus time `now_ns`: the BRD when due, or the
    /// visit of one device after a BRD that found a message.
    pub fn poll(
        &mut self,
        driver: &mut LinkDriver<'_>,
        md: &MainDevice<'_>,
        cycle: u64,
        now_ns: u64,
    ) {
        match self.visiting {
            Some(i) => {
                self.visit(driver, md, i, now_ns);
                self.visiting = (i + 1 < self.devices.len()).then_some(i + 1);
            }
            None if cycle.is_multiple_of(self.every) && !self.devices.is_empty() => {
                let status = sync_manager::status(sync_manager::MAILBOX_OUT);
                let read = Command::brd(status).ignore_wkc().receive::<u8>(md);
                if let CycleOutcome::Done(Ok(s)) = driver.cycle(read)
                    && s & sync_manager::STATUS_MAILBOX_FULL != 0
                {
                    self.visiting = Some(0);
                }
            }
            None => {}
        }
    }

    /// The emergencies set aside during bring-up ([`aside`]), recorded at bus time 0 (before
    /// the first cycle) in the order they came; a station not in the poll is left out.
    pub fn note_set_aside(&mut self, found: &[aside::SetAside]) {
        for (station, emergency) in found {
            if let Some(dev) = self.devices.iter().find(|d| d.address == *station) {
                let event = EmergencyEvent {
                    position: dev.position,
                    device: dev.device,
                    at_ns: 0,
                    emergency: *emergency,
                };
                self.record(event);
            }
        }
    }

    /// After the cycle, before the bus goes down: every device visited once, so what was sent in
    /// the last cycles (a quick stop ends a run within a poll interval) is read too, stamped
    /// `now_ns`.
    pub fn sweep(&mut self, driver: &mut LinkDriver<'_>, md: &MainDevice<'_>, now_ns: u64) {
        for i in 0..self.devices.len() {
            self.visit(driver, md, i, now_ns);
        }
        self.visiting = None;
    }

    /// Reads device `i`'s mailbox out if it is full and records an emergency found there.
    fn visit(&mut self, driver: &mut LinkDriver<'_>, md: &MainDevice<'_>, i: usize, now_ns: u64) {
        let dev = self.devices[i];
        let status = sync_manager::status(sync_manager::MAILBOX_OUT);
        let read = Command::fprd(dev.address, status).receive::<u8>(md);
        match driver.cycle(read) {
            CycleOutcome::Done(Ok(s)) if s & sync_manager::STATUS_MAILBOX_FULL != 0 => {}
            _ => return,
        }
        let len = usize::from(dev.len).min(MAX_MAILBOX);
        let buf = &mut self.buf;
        let read = async {
            let pdu = Command::fprd(dev.address, dev.start)
                .receive_slice(md, len as u16)
                .await?;
            let n = pdu.len().min(len);
            buf[..n].copy_from_slice(&pdu[..n]);
            Ok::<usize, ethercrab::error::Error>(n)
        };
        let CycleOutcome::Done(Ok(n)) = driver.cycle(read) else {
            return;
        };
        if let Some(emergency) = parse(&self.buf[..n]) {
            self.record(EmergencyEvent {
                position: dev.position,
                device: dev.device,
                at_ns: now_ns,
                emergency,
            });
        }
    }

    fn record(&mut self, event: EmergencyEvent) {
        self.count = self.count.saturating_add(1);
        if self.events.len() < MAX_EMERGENCY_EVENTS {
            self.events.push(event);
        }
    }
}

/// Every device's mailbox out, read from its SM1 registers (0x0808 start, 0x080A length) after
/// bring-up, before the cycle; a device whose registers do not answer is left out of the poll.
pub fn mailboxes(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    group: &OpGroup,
    layout: &BusLayout,
    budget: std::time::Duration,
) -> Vec<MailboxOut> {
    let mut roles: Vec<(usize, Device)> = (0..crate::JOINTS)
        .map(|j| (layout.drive_index[j], Device::Joint(j)))
        .collect();
    roles.push((layout.sensor_index, Device::Sensor));
    roles.sort_by_key(|r| r.0);
    let read = async {
        let mut out = Vec::with_capacity(roles.len());
        let sm1 = sync_manager::channel(sync_manager::MAILBOX_OUT);
        for &(index, device) in &roles {
            let Ok(sd) = group.subdevice(md, index) else {
                continue;
            };
            let (Ok(start), Ok(len)) = (
                sd.register_read::<u16>(sm1).await,
                sd.register_read::<u16>(sm1 + 2).await,
            ) else {
                continue;
            };
            if len > 0 {
                out.push(MailboxOut {
                    position: index,
                    device,
                    address: sd.configured_address(),
                    start,
                    len,
                });
            }
        }
        out
    };
    driver.block_on(read, budget).unwrap_or_default()
}

/// The emergency in a mailbox message (6-byte mailbox header, 2-byte CoE header of service 1,
/// its eight bytes), or `None` for any other message.
pub fn parse(message: &[u8]) -> Option<Emergency> {
    let kind = *message.get(5)? & 0x0F;
    let coe = u16::from_le_bytes([*message.get(6)?, *message.get(7)?]);
    let length = usize::from(u16::from_le_bytes([message[0], message[1]]));
    if kind != MAILBOX_TYPE_COE || (coe >> 12) as u8 != COE_SERVICE || length < 10 {
        return None;
    }
    Emergency::parse(message.get(8..)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_coe_emergency_parses() {
        let mut m = [0u8; 16];
        m[..6].copy_from_slice(&[10, 0, 0, 0, 0, 0x13]);
        m[6..8].copy_from_slice(&[0x00, 0x10]);
        m[8..16].copy_from_slice(&[0x11, 0x86, 0x01, 1, 2, 3, 4, 5]);
        let e = parse(&m).unwrap();
        assert_eq!((e.code, e.register, e.data), (0x8611, 1, [1, 2, 3, 4, 5]));
        let mut sdo = m;
        sdo[7] = 0x30; // an SDO response
        assert_eq!(parse(&sdo), None);
        let mut eoe = m;
        eoe[5] = 0x12;
        assert_eq!(parse(&eoe), None);
        assert_eq!(parse(&m[..9]), None);
    }

    #[test]
    fn the_brd_goes_out_every_interval() {
        assert_eq!(MailboxPoll::new(Vec::new(), 1_000_000).every, 10);
        assert_eq!(MailboxPoll::new(Vec::new(), 125_000).every, 80);
        assert_eq!(MailboxPoll::new(Vec::new(), 50_000_000).every, 1);
    }
}
