//! The DC sync unit (ETG.1000.4 §6.8.5, the ESC datasheets' "SYNC/LATCH" section): the
//! cyclic unit control 0x0980 and activation 0x0981 (written together as the AssignActivate
//! word), the pulse length 0x0982 (0: acknowledge mode), the start time 0x0990, the SYNC0/SYNC1 cycle times 0x09A0/0x09A4, the activation
//! status 0x0984 and the SYNC0/SYNC1 status 0x098E/0x098F (acknowledge mode: set by a pulse,
//! cleared by reading). Pulses come from the device's system time; [`SyncUnit::due`] hands the
//! ESC every SYNC0 edge the system time has passed.

use super::get_u32;
use crate::app::SyncSetup;

/// Cyclic Unit Control (8 bit; bit 0 = the PDI, not EtherCAT, drives the cyclic unit).
pub const CYCLIC_UNIT_CONTROL: usize = 0x0980;
/// Activation (8 bit).
pub const ACTIVATION: usize = 0x0981;
/// Activation Status (8 bit).
pub const ACTIVATION_STATUS: usize = 0x0984;
/// SYNC0 Status (8 bit).
pub const SYNC0_STATUS: usize = 0x098E;
/// SYNC1 Status (8 bit).
pub const SYNC1_STATUS: usize = 0x098F;
/// Start Time Cyclic Operation (64 bit; reads as the next SYNC0 pulse while active).
pub const START_TIME_CYCLIC_OPERATION: usize = 0x0990;
/// Next SYNC1 Pulse (64 bit, read only).
pub const NEXT_SYNC1_PULSE: usize = 0x0998;
/// SYNC0 Cycle Time (32 bit, ns; 0 = a single shot).
pub const SYNC0_CYCLE_TIME: usize = 0x09A0;
/// SYNC1 Cycle Time (32 bit, ns).
pub const SYNC1_CYCLE_TIME: usize = 0x09A4;

/// 0x0981 bit 0: cyclic operation enabled.
pub const ACTIVATE_CYCLIC: u8 = 0x01;
/// 0x0981 bit 1: SYNC0 generation activated.
pub const ACTIVATE_SYNC0: u8 = 0x02;
/// 0x0981 bit 2: SYNC1 generation activated.
pub const ACTIVATE_SYNC1: u8 = 0x04;
/// 0x0984 bit 0: SYNC0 activation state; bit 1: SYNC1.
pub const STATUS_SYNC0_ACTIVE: u8 = 0x01;
/// 0x0984 bit 1.
pub const STATUS_SYNC1_ACTIVE: u8 = 0x02;
/// 0x0984 bit 2: the start time lay in the past at activation (the unit started at the next
/// whole cycle instead).
pub const STATUS_START_IN_PAST: u8 = 0x04;

/// More SYNC0 edges than this behind the system time (a stalled host) are handed to the
/// application as one lump, so catching up never takes longer than this many calls.
pub const MAX_EDGES_PER_ADVANCE: u64 = 64;

/// The sync unit's running state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SyncUnit {
    /// SYNC0 pulses are being generated.
    active: bool,
    /// System time of the next SYNC0 pulse.
    next: u64,
    /// SYNC0 cycle in force.
    cycle: u64,
    /// SYNC0 pulses generated since activation.
    pulses: u64,
}

/// SYNC0 edges the system time has passed: the system time of the first, how many there are
/// (consecutive, one cycle apart) — more than one only when the device was not advanced for a
/// while.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edges {
    /// System time of the first edge.
    pub first: u64,
    /// Number of edges.
    pub count: u64,
    /// The cycle between them.
    pub cycle: u64,
}

impl SyncUnit {
    /// Whether SYNC0 pulses are generated.
    pub fn active(&self) -> bool {
        self.active
    }

    /// SYNC0 pulses generated since activation.
    pub fn pulses(&self) -> u64 {
        self.pulses
    }

    /// System time of the next SYNC0 pulse (while active).
    pub fn next(&self) -> u64 {
        self.next
    }

    /// The setup the registers hold (what the application checks before SAFE-OP).
    pub fn setup(mem: &[u8]) -> SyncSetup {
        let a = mem[ACTIVATION];
        SyncSetup {
            pdi_controlled: mem[CYCLIC_UNIT_CONTROL] & 0x01 != 0,
            cyclic: a & ACTIVATE_CYCLIC != 0,
            sync0: a & ACTIVATE_SYNC0 != 0,
            sync1: a & ACTIVATE_SYNC1 != 0,
            sync0_cycle_ns: get_u32(mem, SYNC0_CYCLE_TIME),
            sync1_cycle_ns: get_u32(mem, SYNC1_CYCLE_TIME),
        }
    }

    /// 0x0981 was written; `system_now` is the device's system time.
    pub fn activation_written(&mut self, mem: &mut [u8], system_now: u64) {
        let s = Self::setup(mem);
        let want = s.cyclic && s.sync0 && !s.pdi_controlled;
        if !want {
            *self = SyncUnit::default();
            mem[ACTIVATION_STATUS] = 0;
            return;
        }
        if self.active {
            return;
        }
        let start = super::get_u64(mem, START_TIME_CYCLIC_OPERATION);
        let cycle = u64::from(s.sync0_cycle_ns);
        let mut status = STATUS_SYNC0_ACTIVE | if s.sync1 { STATUS_SYNC1_ACTIVE } else { 0 };
        let next = if start >= system_now {
            start
        } else {
            status |= STATUS_START_IN_PAST;
            if cycle == 0 {
                system_now
            } else {
                start.saturating_add((system_now - start).div_ceil(cycle).saturating_mul(cycle))
            }
        };
        *self = SyncUnit {
            active: true,
            next,
            cycle,
            pulses: 0,
        };
        mem[ACTIVATION_STATUS] = status;
        self.show_next(mem);
    }

    /// The edges due by `system_now`, and the unit moved past them (a single shot ends the
    /// generation). Sets the SYNC0/SYNC1 status bits.
    pub fn due(&mut self, mem: &mut [u8], system_now: u64) -> Option<Edges> {
        if !self.active || self.next > system_now {
            return None;
        }
        let first = self.next;
        let count = match (system_now - first).checked_div(self.cycle) {
            Some(behind) => {
                let n = behind + 1;
                self.next = first.saturating_add(n.saturating_mul(self.cycle));
                n
            }
            None => {
                // A zero cycle: a single shot.
                self.active = false;
                mem[ACTIVATION_STATUS] &= !(STATUS_SYNC0_ACTIVE | STATUS_SYNC1_ACTIVE);
                1
            }
        };
        self.pulses += count;
        mem[SYNC0_STATUS] |= 0x01;
        if mem[ACTIVATION_STATUS] & STATUS_SYNC1_ACTIVE != 0 {
            mem[SYNC1_STATUS] |= 0x01;
        }
        self.show_next(mem);
        Some(Edges {
            first,
            count,
            cycle: self.cycle,
        })
    }

    /// 0x0990 and 0x0998 show the next pulses while the unit runs.
    fn show_next(&self, mem: &mut [u8]) {
        if !self.active {
            return;
        }
        mem[START_TIME_CYCLIC_OPERATION..START_TIME_CYCLIC_OPERATION + 8]
            .copy_from_slice(&self.next.to_le_bytes());
        let s1 = self
            .next
            .saturating_add(u64::from(get_u32(mem, SYNC1_CYCLE_TIME)));
        mem[NEXT_SYNC1_PULSE..NEXT_SYNC1_PULSE + 8].copy_from_slice(&s1.to_le_bytes());
    }
}
