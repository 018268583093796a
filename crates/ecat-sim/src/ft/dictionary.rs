//! What the F/T sensor shows the MainDevice: its object dictionary (the CiA 301 communication
//! objects, the TxPDO mapping and assignment, its own vendor-specific objects), the handles of
//! the objects it touches every cycle, and the SII image describing the same process data.
//!
//! Identity: vendor 0x000A1AAC, product 0x00000006, revision 1, serial 0, "IAAC-FT6
//! force/torque sensor". TxPDO 0x1A00 (SM2 at 0x1100, inputs, 28 bytes; the sensor has no
//! outputs SM, so its assignment object is 0x1C12): 0x6000:01..06 Fx Fy Fz Tx Ty Tz i32 counts,
//! 0x6010 status u16, 0x6020 sample counter u16.

use iaac_proto::ft::object;
use iaac_proto::identity::FT_PRODUCT;

use super::FtParams;
use crate::coe::info::unit;
use crate::coe::objects::{assignment_object, communication_objects, mapping_object};
use crate::coe::od::{Access, DataType, Entry, ObjectDictionary, PdoMapping, Slot};
use crate::error::AppError;
use crate::esc::sii::{FmmuUsage, SiiImage, SiiSyncManager, SmKind};
use crate::layout::{PD_FIRST_START, base_image, bytes_of, sii_pdo};

/// Name of the F/T sensor.
pub const FT_NAME: &str = "IAAC-FT6 force/torque sensor";

/// The TxPDO 0x1A00.
const FT_TX: [(u16, u8, DataType); 8] = [
    (object::WRENCH, 1, DataType::I32),
    (object::WRENCH, 2, DataType::I32),
    (object::WRENCH, 3, DataType::I32),
    (object::WRENCH, 4, DataType::I32),
    (object::WRENCH, 5, DataType::I32),
    (object::WRENCH, 6, DataType::I32),
    (object::STATUS, 0, DataType::U16),
    (object::SAMPLE_COUNTER, 0, DataType::U16),
];

/// The SII image of the F/T sensor.
pub fn ft_sii() -> Vec<u16> {
    ft_sii_image().build().expect("the F/T SII image is valid")
}

/// The contents of the sensor's SII image (what [`ft_sii`] builds and the ESI describes).
pub(crate) fn ft_sii_image() -> SiiImage {
    let mut i = base_image(FT_PRODUCT, FT_NAME);
    i.sync_managers.push(SiiSyncManager {
        start: PD_FIRST_START,
        len: bytes_of(&FT_TX),
        kind: SmKind::Inputs,
    });
    i.fmmus = vec![FmmuUsage::Inputs, FmmuUsage::SyncManagerStatus];
    let od = dictionary(&FtParams::default()).expect("the F/T dictionary is valid");
    i.tx_pdos = vec![sii_pdo(0x1A00, 2, &FT_TX, &od)];
    i
}

/// The sensor's object dictionary: the communication objects, its TxPDO mapping and
/// assignment, and its own objects, with `p`'s values.
pub(super) fn dictionary(p: &FtParams) -> Result<ObjectDictionary, AppError> {
    let mut od = ObjectDictionary::new();
    // No device profile: a vendor-specific measuring device.
    communication_objects(&mut od, 0, FT_NAME, FT_PRODUCT, &[1, 2, 4])?;
    od.set_assignment_direction(0x1C12, PdoMapping::Tx);
    mapping_object(&mut od, 0x1A00, "TxPDO 1 mapping", &FT_TX)?;
    assignment_object(&mut od, 0x1C12, 0x1A00)?;
    let (ro, rw) = (Access::ReadOnly, Access::ReadWrite);
    use DataType::*;
    let mut cal = Vec::new();
    for r in 0..6 {
        for c in 0..6 {
            cal.push(Entry::real32(
                0,
                0,
                "calibration coefficient",
                rw,
                if r == c { 1.0 } else { 0.0 },
            ));
        }
    }
    od.insert_array(
        object::CALIBRATION,
        "calibration matrix (row-major)",
        ro,
        cal,
    )?;
    od.insert(
        Entry::new(
            object::COUNTS_PER_NEWTON,
            0,
            "counts per N",
            U32,
            rw,
            i64::from(p.counts_per_newton),
        )
        .with_range(1, 1_000_000),
    )?;
    od.insert(
        Entry::new(
            object::COUNTS_PER_NEWTON_METRE,
            0,
            "counts per Nm",
            U32,
            rw,
            i64::from(p.counts_per_newton_metre),
        )
        .with_range(1, 1_000_000),
    )?;
    od.insert(
        Entry::new(
            object::BIAS_COMMAND,
            0,
            "bias command (1 tare, 0 clear)",
            U8,
            Access::WriteOnly,
            0,
        )
        .with_range(0, 1),
    )?;
    od.insert(Entry::new(object::TARE_ACTIVE, 0, "tare active", U8, ro, 0))?;
    od.insert_array(
        object::TARE_VALUE,
        "tare value",
        ro,
        (0..6)
            .map(|_| Entry::real32(0, 0, "tare", ro, 0.0))
            .collect(),
    )?;
    od.insert(
        Entry::real32(
            object::FORCE_RANGE,
            0,
            "rated force range, N",
            ro,
            p.force_range as f32,
        )
        .with_unit(unit::NEWTON),
    )?;
    od.insert(Entry::real32(
        object::TORQUE_RANGE,
        0,
        "rated torque range, Nm",
        ro,
        p.torque_range as f32,
    ))?;
    od.insert_array(
        object::WRENCH,
        "wrench (Fx Fy Fz Tx Ty Tz), counts",
        ro,
        (0..6)
            .map(|_| Entry::new(0, 0, "channel", I32, ro, 0).mappable(PdoMapping::Tx))
            .collect(),
    )?;
    od.insert(Entry::new(object::STATUS, 0, "status", U16, ro, 0).mappable(PdoMapping::Tx))?;
    od.insert(
        Entry::new(object::SAMPLE_COUNTER, 0, "sample counter", U16, ro, 0)
            .mappable(PdoMapping::Tx),
    )?;
    Ok(od)
}

/// The OD handles the sensor touches every cycle.
#[derive(Debug, Clone, Copy)]
pub(super) struct FtSlots {
    pub(super) counts: [Slot; 6],
    pub(super) status: Slot,
    pub(super) counter: Slot,
    pub(super) calibration: [Slot; 36],
    pub(super) counts_per_newton: Slot,
    pub(super) counts_per_newton_metre: Slot,
    pub(super) bias_command: Slot,
    pub(super) tare: [Slot; 6],
    pub(super) tare_active: Slot,
    pub(super) error_register: Slot,
}

impl FtSlots {
    /// The handles of the objects in `od` (the sensor's dictionary).
    pub(super) fn find(od: &ObjectDictionary) -> Result<Self, AppError> {
        let mut slots = FtSlots {
            counts: [od.slot(object::WRENCH, 1)?; 6],
            status: od.slot(object::STATUS, 0)?,
            counter: od.slot(object::SAMPLE_COUNTER, 0)?,
            calibration: [od.slot(object::CALIBRATION, 1)?; 36],
            counts_per_newton: od.slot(object::COUNTS_PER_NEWTON, 0)?,
            counts_per_newton_metre: od.slot(object::COUNTS_PER_NEWTON_METRE, 0)?,
            bias_command: od.slot(object::BIAS_COMMAND, 0)?,
            tare: [od.slot(object::TARE_VALUE, 1)?; 6],
            tare_active: od.slot(object::TARE_ACTIVE, 0)?,
            error_register: od.slot(0x1001, 0)?,
        };
        for i in 0..6 {
            slots.counts[i] = od.slot(object::WRENCH, i as u8 + 1)?;
            slots.tare[i] = od.slot(object::TARE_VALUE, i as u8 + 1)?;
        }
        for i in 0..36 {
            slots.calibration[i] = od.slot(object::CALIBRATION, i as u8 + 1)?;
        }
        Ok(slots)
    }
}
