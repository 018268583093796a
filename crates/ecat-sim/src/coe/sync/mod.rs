//! Synchronisation of a device's application with the bus (ETG.1020 §"Synchronization"): the
//! sync manager parameter objects 0x1C32 (outputs) and 0x1C33 (inputs), the error settings
//! 0x10F1, and the state that follows from them — free run (outputs taken as the frame passes),
//! SM-synchronous, or DC-synchronous with SYNC0: outputs applied at SYNC0 plus the output shift
//! (0x1C32:03), inputs sampled at SYNC0 plus the input shift (0x1C33:03), and every SYNC0 that
//! passes without new outputs counted (0x1C32:0B) into the sync error counter (+3 for a miss,
//! −1 for a good cycle) whose passing the limit 0x10F1:02 is a fatal sync error (AL status
//! 0x002C).
//!
//! The objects are writable in PRE-OP. Sync type 0x1C32:01 written by the MainDevice is the
//! mode asked for; left alone, it follows the sync unit (SYNC0 active → DC, else free run), as
//! masters that only program the ESC's registers (SOEM's `dc_sync`, ethercrab's
//! `configure_dc_sync`) expect. Nothing here allocates after construction.

use iaac_proto::ethercat::{
    ERROR_SETTINGS, SM_INPUT_PARAMETER, SM_OUTPUT_PARAMETER, al_status, error_settings,
    sm_parameter as sub, sync_error_counter, sync_supported, sync_type,
};

use crate::app::SyncSetup;
use crate::coe::info::unit;
use crate::coe::od::{Access, DataType, Entry, ObjectCode, ObjectDictionary, SUB0_NAME, Slot};
use crate::error::AppError;

/// The shortest SYNC0 cycle the devices accept, ns (20 kHz).
pub const MIN_CYCLE_NS: u32 = 50_000;
/// The time the application needs from SYNC0 to outputs valid / from the sample to inputs
/// ready, ns (reported in 0x1C32:06 / 0x1C33:06).
pub const CALC_AND_COPY_NS: u32 = 10_000;
/// Default sync error counter limit (0x10F1:02): five SYNC0 edges in a row without new outputs,
/// or a lasting loss of more than one cycle in four.
pub const DEFAULT_SYNC_ERROR_LIMIT: u16 = 15;

/// 0x1C32:04/0x1C33:04: free run, SM-synchronous, DC SYNC0, shifts by the local timer.
pub const SUPPORTED: u16 = sync_supported::FREE_RUN
    | sync_supported::SM_SYNCHRON
    | sync_supported::DC_SYNC0
    | sync_supported::SHIFT_LOCAL_TIMER;

/// The sync types 0x1C32:01/0x1C33:01 accept.
const SYNC_TYPES: [i64; 3] = [
    sync_type::FREE_RUN as i64,
    sync_type::SM_SYNCHRON as i64,
    sync_type::DC_SYNC0 as i64,
];

/// Handles of one parameter object's entries.
#[derive(Debug, Clone, Copy)]
struct Side {
    sync_type: Slot,
    cycle: Slot,
    shift: Slot,
    supported: Slot,
    min_cycle: Slot,
    sync0_cycle: Slot,
    missed: Slot,
    too_small: Slot,
    error: Slot,
}

/// Adds 0x1C32 (if the device has `outputs`), 0x1C33 and 0x10F1 to `od`.
pub fn insert_objects(od: &mut ObjectDictionary, outputs: bool) -> Result<(), AppError> {
    for (index, name, present) in [
        (SM_OUTPUT_PARAMETER, "SM output parameter", outputs),
        (SM_INPUT_PARAMETER, "SM input parameter", true),
    ] {
        if !present {
            continue;
        }
        let (ro, pre) = (Access::ReadOnly, Access::ReadWritePreOp);
        use DataType::*;
        od.declare(index, name, ObjectCode::Record, 0)?;
        od.insert(Entry::new(
            index,
            0,
            SUB0_NAME,
            U8,
            ro,
            i64::from(sub::SYNC_ERROR),
        ))?;
        let entries = [
            Entry::new(index, sub::SYNC_TYPE, "synchronization type", U16, pre, 0)
                .with_values(&SYNC_TYPES),
            Entry::new(index, sub::CYCLE_TIME, "cycle time", U32, pre, 0),
            Entry::new(index, sub::SHIFT_TIME, "shift time", U32, pre, 0),
            Entry::new(
                index,
                sub::SYNC_TYPES_SUPPORTED,
                "synchronization types supported",
                U16,
                ro,
                i64::from(SUPPORTED),
            ),
            Entry::new(
                index,
                sub::MIN_CYCLE_TIME,
                "minimum cycle time",
                U32,
                ro,
                i64::from(MIN_CYCLE_NS),
            ),
            Entry::new(
                index,
                sub::CALC_AND_COPY_TIME,
                "calc and copy time",
                U32,
                ro,
                i64::from(CALC_AND_COPY_NS),
            ),
            Entry::new(index, sub::DELAY_TIME, "delay time", U32, ro, 0),
            Entry::new(index, sub::SYNC0_CYCLE_TIME, "sync0 cycle time", U32, ro, 0),
            Entry::new(index, sub::SM_EVENT_MISSED, "SM-event missed", U16, ro, 0),
            Entry::new(
                index,
                sub::CYCLE_TIME_TOO_SMALL,
                "cycle time too small",
                U16,
                ro,
                0,
            ),
            Entry::new(index, sub::SYNC_ERROR, "sync error", Bool, ro, 0),
        ];
        let in_ns = [
            sub::CYCLE_TIME,
            sub::SHIFT_TIME,
            sub::MIN_CYCLE_TIME,
            sub::CALC_AND_COPY_TIME,
            sub::DELAY_TIME,
            sub::SYNC0_CYCLE_TIME,
        ];
        for e in entries {
            let e = if in_ns.contains(&e.sub) {
                e.with_unit(unit::NANOSECOND)
            } else {
                e
            };
            od.insert(e)?;
        }
    }
    od.declare(ERROR_SETTINGS, "error settings", ObjectCode::Record, 0)?;
    od.insert(Entry::new(
        ERROR_SETTINGS,
        0,
        SUB0_NAME,
        DataType::U8,
        Access::ReadOnly,
        i64::from(error_settings::SYNC_ERROR_COUNTER_LIMIT),
    ))?;
    od.insert(Entry::new(
        ERROR_SETTINGS,
        error_settings::LOCAL_ERROR_REACTION,
        "local error reaction",
        DataType::U32,
        Access::ReadOnly,
        0,
    ))?;
    od.insert(Entry::new(
        ERROR_SETTINGS,
        error_settings::SYNC_ERROR_COUNTER_LIMIT,
        "sync error counter limit",
        DataType::U16,
        Access::ReadWritePreOp,
        i64::from(DEFAULT_SYNC_ERROR_LIMIT),
    ))?;
    Ok(())
}

/// A timed action of the application in DC mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Apply the outputs received before the SYNC0 edge.
    ApplyOutputs,
    /// Sample the inputs.
    LatchInputs,
}

/// The synchronisation state of one device.
#[derive(Debug, Clone)]
pub struct Sync {
    outputs: Option<Side>,
    inputs: Option<Side>,
    limit: Slot,
    /// 0x1C32:01 (or 0x1C33:01 on an input-only device) was written by SDO.
    explicit: bool,
    /// 0x1C32:02 and 0x1C33:02 (outputs, inputs) were written by SDO: the MainDevice's cycle
    /// time, which SYNC0's must then equal. The device's own settling of those objects at
    /// SAFE-OP does not count, so a later MainDevice may run at another cycle without writing
    /// them.
    cycle_written: [bool; 2],
    mode: u16,
    armed: bool,
    fresh: bool,
    counter: u16,
    apply_at: Option<u64>,
    latch_at: Option<u64>,
}

fn side(od: &ObjectDictionary, index: u16) -> Result<Option<Side>, AppError> {
    if od.slot(index, 0).is_err() {
        return Ok(None);
    }
    Ok(Some(Side {
        sync_type: od.slot(index, sub::SYNC_TYPE)?,
        cycle: od.slot(index, sub::CYCLE_TIME)?,
        shift: od.slot(index, sub::SHIFT_TIME)?,
        supported: od.slot(index, sub::SYNC_TYPES_SUPPORTED)?,
        min_cycle: od.slot(index, sub::MIN_CYCLE_TIME)?,
        sync0_cycle: od.slot(index, sub::SYNC0_CYCLE_TIME)?,
        missed: od.slot(index, sub::SM_EVENT_MISSED)?,
        too_small: od.slot(index, sub::CYCLE_TIME_TOO_SMALL)?,
        error: od.slot(index, sub::SYNC_ERROR)?,
    }))
}

impl Sync {
    /// The state for a dictionary [`insert_objects`] has filled (free run).
    pub fn new(od: &ObjectDictionary) -> Result<Self, AppError> {
        Ok(Sync {
            outputs: side(od, SM_OUTPUT_PARAMETER)?,
            inputs: side(od, SM_INPUT_PARAMETER)?,
            limit: od.slot(ERROR_SETTINGS, error_settings::SYNC_ERROR_COUNTER_LIMIT)?,
            explicit: false,
            cycle_written: [false; 2],
            mode: sync_type::FREE_RUN,
            armed: false,
            fresh: false,
            counter: 0,
            apply_at: None,
            latch_at: None,
        })
    }

    /// The side whose sync type is the device's (outputs if it has them).
    fn main(&self) -> Option<Side> {
        self.outputs.or(self.inputs)
    }

    /// An SDO download wrote `index:sub`.
    pub fn written(&mut self, index: u16, subindex: u8) {
        let main = if self.outputs.is_some() {
            SM_OUTPUT_PARAMETER
        } else {
            SM_INPUT_PARAMETER
        };
        if index == main && subindex == sub::SYNC_TYPE {
            self.explicit = true;
        }
        if subindex == sub::CYCLE_TIME {
            match index {
                SM_OUTPUT_PARAMETER => self.cycle_written[0] = true,
                SM_INPUT_PARAMETER => self.cycle_written[1] = true,
                _ => {}
            }
        }
    }

    /// Whether the device runs DC-synchronous (from SAFE-OP on).
    pub fn is_dc(&self) -> bool {
        self.mode == sync_type::DC_SYNC0
    }

    /// The sync type in force.
    pub fn mode(&self) -> u16 {
        self.mode
    }

    /// The sync error counter.
    pub fn counter(&self) -> u16 {
        self.counter
    }

    /// PRE-OP → SAFE-OP with the sync unit's `setup`: settles the mode and the cycle objects, or
    /// refuses with 0x0030 (SYNC0 on without DC mode asked for or the other way round, a zero
    /// cycle, a shift not inside the cycle) or 0x0035 (a cycle below 0x1C32:05, or a cycle time
    /// 0x1C32:02 written that is not SYNC0's).
    pub fn check(&mut self, od: &mut ObjectDictionary, setup: &SyncSetup) -> Result<(), u16> {
        self.reset_cycle();
        self.mode = sync_type::FREE_RUN;
        let Some(main) = self.main() else {
            return Ok(());
        };
        let sync0 = setup.cyclic && setup.sync0 && !setup.pdi_controlled;
        let asked = if self.explicit {
            od.value(main.sync_type) as u16
        } else if sync0 {
            sync_type::DC_SYNC0
        } else {
            sync_type::FREE_RUN
        };
        if sync0 && od.value(main.supported) as u16 & sync_supported::DC_SYNC0 == 0 {
            return Err(al_status::INVALID_DC_SYNC_CONFIG);
        }
        if (asked == sync_type::DC_SYNC0) != sync0 {
            return Err(al_status::INVALID_DC_SYNC_CONFIG);
        }
        let sides = [self.outputs, self.inputs];
        if asked == sync_type::DC_SYNC0 {
            let cycle = setup.sync0_cycle_ns;
            if cycle == 0 {
                return Err(al_status::INVALID_DC_SYNC_CONFIG);
            }
            for (s, written_by_sdo) in sides.iter().zip(self.cycle_written) {
                let Some(s) = s else { continue };
                let written = if written_by_sdo {
                    od.value(s.cycle) as u32
                } else {
                    0
                };
                if cycle < od.value(s.min_cycle) as u32 || (written != 0 && written != cycle) {
                    let n = od.value(s.too_small);
                    od.set_value(s.too_small, (n + 1).min(i64::from(u16::MAX)));
                    return Err(al_status::DC_INVALID_SYNC_CYCLE_TIME);
                }
                if od.value(s.shift) as u32 >= cycle {
                    return Err(al_status::INVALID_DC_SYNC_CONFIG);
                }
            }
            for s in sides.iter().flatten() {
                od.set_value(s.cycle, i64::from(cycle));
                od.set_value(s.sync0_cycle, i64::from(cycle));
            }
        }
        for s in sides.iter().flatten() {
            od.set_value(s.sync_type, i64::from(asked));
            od.set_value(s.missed, 0);
            od.set_value(s.error, 0);
        }
        self.mode = asked;
        Ok(())
    }

    fn reset_cycle(&mut self) {
        self.armed = false;
        self.fresh = false;
        self.counter = 0;
        self.apply_at = None;
        self.latch_at = None;
    }

    /// The device leaves SAFE-OP/OP (or falls out of it).
    pub fn leave(&mut self) {
        self.reset_cycle();
    }

    /// New outputs arrived (SAFE-OP or OP): in DC mode they wait for the next SYNC0.
    pub fn outputs_written(&mut self) {
        self.fresh = true;
        self.armed = true;
    }

    /// `count` SYNC0 edges, the last at bus time `bus_ns`: schedules the outputs and the input
    /// sample, counts the misses; `Err(0x002C)` when the sync error counter passes its limit
    /// (0x1C32:20 then reads TRUE).
    pub fn edges(&mut self, od: &mut ObjectDictionary, bus_ns: u64, count: u64) -> Result<(), u16> {
        if !self.is_dc() || count == 0 {
            return Ok(());
        }
        if let Some(s) = self.inputs {
            self.latch_at = Some(bus_ns + od.value(s.shift) as u64);
        }
        if !self.armed {
            return Ok(());
        }
        let mut missed = count - 1;
        if self.fresh {
            let shift = self.outputs.map_or(0, |s| od.value(s.shift) as u64);
            self.apply_at = Some(bus_ns + shift);
            self.fresh = false;
            self.counter = self.counter.saturating_sub(sync_error_counter::GOOD);
        } else {
            missed += 1;
        }
        if missed == 0 {
            return Ok(());
        }
        let add = u16::try_from(missed)
            .unwrap_or(u16::MAX)
            .saturating_mul(sync_error_counter::MISSED);
        self.counter = self.counter.saturating_add(add);
        if let Some(s) = self.main() {
            let n = od.value(s.missed) + missed.min(u64::from(u16::MAX)) as i64;
            od.set_value(s.missed, n.min(i64::from(u16::MAX)));
        }
        if self.counter > od.value(self.limit) as u16 {
            for s in [self.outputs, self.inputs].iter().flatten() {
                od.set_value(s.error, 1);
            }
            self.reset_cycle();
            return Err(al_status::FATAL_SYNC_ERROR);
        }
        Ok(())
    }

    /// The earliest scheduled action due by bus time `now_ns`, taken off the schedule.
    pub fn next_due(&mut self, now_ns: u64) -> Option<(u64, Action)> {
        let apply = self.apply_at.filter(|t| *t <= now_ns);
        let latch = self.latch_at.filter(|t| *t <= now_ns);
        match (apply, latch) {
            (Some(a), Some(l)) if l < a => {
                self.latch_at = None;
                Some((l, Action::LatchInputs))
            }
            (Some(a), _) => {
                self.apply_at = None;
                Some((a, Action::ApplyOutputs))
            }
            (None, Some(l)) => {
                self.latch_at = None;
                Some((l, Action::LatchInputs))
            }
            (None, None) => None,
        }
    }
}

#[cfg(test)]
mod tests;
