//! What a joint drive shows the MainDevice: its object dictionary (the CiA 301 communication
//! objects, the PDO mapping and assignment, the CiA 402 objects of CSP), the handles of the
//! objects it touches every cycle, and the SII image describing the same process data.
//!
//! Identity: vendor 0x000A1AAC, product 0x00000402, revision 1, serial 0, "IAAC-JD7 joint
//! drive". RxPDO 0x1600 (SM2 at 0x1100, 7 bytes): 0x6040 controlword u16, 0x607A target
//! position i32, 0x6060 modes of operation i8. TxPDO 0x1A00 (SM3 at 0x1180, 15 bytes): 0x6041
//! statusword u16, 0x6064 position actual i32, 0x606C velocity actual i32, 0x6077 torque actual
//! i16, 0x6061 modes display i8, 0x603F error code u16.

use iaac_proto::cia402::SUPPORTED_MODES_CSP;
use iaac_proto::cia402::object;
use iaac_proto::identity::DRIVE_PRODUCT;

use super::{DriveSettings, JointParams};
use crate::coe::info::unit;
use crate::coe::objects::{assignment_object, communication_objects, mapping_object};
use crate::coe::od::{Access, DataType, Entry, ObjectDictionary, PdoMapping, Slot};
use crate::coe::sync;
use crate::error::AppError;
use crate::esc::sii::{FmmuUsage, SiiDcMode, SiiImage, SiiSyncManager, SmKind};
use crate::layout::{PD_FIRST_START, PD_SECOND_START, base_image, bytes_of, sii_pdo};
use iaac_proto::ethercat::ASSIGN_ACTIVATE_SYNC0;

/// Name of the joint drive.
pub const DRIVE_NAME: &str = "IAAC-JD7 joint drive";

/// The RxPDO 0x1600.
pub(super) const DRIVE_RX: [(u16, u8, DataType); 3] = [
    (object::CONTROLWORD, 0, DataType::U16),
    (object::TARGET_POSITION, 0, DataType::I32),
    (object::MODES_OF_OPERATION, 0, DataType::I8),
];
/// The TxPDO 0x1A00.
const DRIVE_TX: [(u16, u8, DataType); 6] = [
    (object::STATUSWORD, 0, DataType::U16),
    (object::POSITION_ACTUAL_VALUE, 0, DataType::I32),
    (object::VELOCITY_ACTUAL_VALUE, 0, DataType::I32),
    (object::TORQUE_ACTUAL_VALUE, 0, DataType::I16),
    (object::MODES_OF_OPERATION_DISPLAY, 0, DataType::I8),
    (object::ERROR_CODE, 0, DataType::U16),
];
/// The drive's DC op-modes (SII category 60, the ESI's `<Dc>`): free run, and DC-synchronous
/// with SYNC0 at the MainDevice's cycle.
pub fn dc_modes() -> Vec<SiiDcMode> {
    vec![
        SiiDcMode {
            name: "FreeRun".into(),
            description: "free run (no DC)".into(),
            assign_activate: 0,
            cycle_time_sync0: 0,
            shift_time_sync0: 0,
        },
        SiiDcMode {
            name: "DC".into(),
            description: "DC-synchronous: target on SYNC0".into(),
            assign_activate: ASSIGN_ACTIVATE_SYNC0,
            cycle_time_sync0: 0,
            shift_time_sync0: 0,
        },
    ]
}

/// The SII image every drive carries (the same for all seven: SOEM caches SII by identity;
/// a drive's joint index is in object 0x2100).
pub fn drive_sii() -> Vec<u16> {
    // The image is a constant of the build: a failure is a programming error caught by tests.
    drive_sii_image()
        .build()
        .expect("the drive SII image is valid")
}

/// The contents of the drive's SII image (what [`drive_sii`] builds and the ESI describes).
pub(crate) fn drive_sii_image() -> SiiImage {
    let mut i = base_image(DRIVE_PRODUCT, DRIVE_NAME);
    i.sync_managers.push(SiiSyncManager {
        start: PD_FIRST_START,
        len: bytes_of(&DRIVE_RX),
        kind: SmKind::Outputs,
    });
    i.sync_managers.push(SiiSyncManager {
        start: PD_SECOND_START,
        len: bytes_of(&DRIVE_TX),
        kind: SmKind::Inputs,
    });
    i.fmmus = vec![
        FmmuUsage::Outputs,
        FmmuUsage::Inputs,
        FmmuUsage::SyncManagerStatus,
    ];
    // The PDOs are named from the dictionary (names do not depend on the joint's parameters).
    let od = JointParams::of_joint(0)
        .and_then(|p| dictionary(0, &p, &DriveSettings::default()))
        .expect("the drive dictionary is valid");
    i.rx_pdos = vec![sii_pdo(0x1600, 2, &DRIVE_RX, &od)];
    i.tx_pdos = vec![sii_pdo(0x1A00, 3, &DRIVE_TX, &od)];
    i.dc_modes = dc_modes();
    i
}

/// The drive's object dictionary: the communication objects, its PDO mapping and assignment,
/// and the CiA 402 objects it serves, with `p`'s and `s`'s values.
pub(super) fn dictionary(
    joint: usize,
    p: &JointParams,
    s: &DriveSettings,
) -> Result<ObjectDictionary, AppError> {
    let mut od = ObjectDictionary::new();
    // Device type: CiA 402 profile (0x0192), servo drive (type 0x0002).
    communication_objects(
        &mut od,
        0x0002_0192,
        DRIVE_NAME,
        DRIVE_PRODUCT,
        &[1, 2, 3, 4],
    )?;
    mapping_object(&mut od, 0x1600, "RxPDO 1 mapping", &DRIVE_RX)?;
    mapping_object(&mut od, 0x1A00, "TxPDO 1 mapping", &DRIVE_TX)?;
    assignment_object(&mut od, 0x1C12, 0x1600)?;
    assignment_object(&mut od, 0x1C13, 0x1A00)?;
    sync::insert_objects(&mut od, true)?;
    let (ro, rw) = (Access::ReadOnly, Access::ReadWrite);
    use DataType::*;
    od.insert(Entry::new(0x2100, 0, "joint index", U8, ro, joint as i64))?;
    od.insert(
        Entry::new(object::ERROR_CODE, 0, "error code", U16, ro, 0).mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(object::CONTROLWORD, 0, "controlword", U16, rw, 0).mappable(PdoMapping::Rx),
    )?;
    od.insert(
        Entry::new(object::STATUSWORD, 0, "statusword", U16, ro, 0).mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(
            object::QUICK_STOP_OPTION_CODE,
            0,
            "quick stop option code",
            I16,
            rw,
            i64::from(s.quick_stop_option),
        )
        .with_values(&[1, 2, 5, 6]),
    )?;
    od.insert(
        Entry::new(
            object::MODES_OF_OPERATION,
            0,
            "modes of operation",
            I8,
            rw,
            0,
        )
        .mappable(PdoMapping::Rx)
        .with_values(&[0, 8]),
    )?;
    od.insert(
        Entry::new(
            object::MODES_OF_OPERATION_DISPLAY,
            0,
            "modes of operation display",
            I8,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(
            object::POSITION_DEMAND_VALUE,
            0,
            "position demand value",
            I32,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(
            object::POSITION_ACTUAL_VALUE,
            0,
            "position actual value",
            I32,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(Entry::new(
        object::FOLLOWING_ERROR_WINDOW,
        0,
        "following error window",
        U32,
        rw,
        i64::from(s.following_error_window),
    ))?;
    od.insert(
        Entry::new(
            object::FOLLOWING_ERROR_TIME_OUT,
            0,
            "following error time out",
            U16,
            rw,
            i64::from(s.following_error_timeout_ms),
        )
        .with_unit(unit::MILLISECOND),
    )?;
    od.insert(Entry::new(
        object::POSITION_WINDOW,
        0,
        "position window",
        U32,
        rw,
        i64::from(s.position_window),
    ))?;
    od.insert(
        Entry::new(
            object::VELOCITY_ACTUAL_VALUE,
            0,
            "velocity actual value",
            I32,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(
            object::MAX_TORQUE,
            0,
            "max torque",
            U16,
            rw,
            i64::from(s.max_torque_permille),
        )
        .with_range(0, 3000),
    )?;
    od.insert(Entry::new(
        object::MOTOR_RATED_TORQUE,
        0,
        "motor rated torque",
        U32,
        ro,
        (p.rated_torque * 1000.0).round() as i64,
    ))?;
    od.insert(
        Entry::new(
            object::TORQUE_ACTUAL_VALUE,
            0,
            "torque actual value",
            I16,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(
        Entry::new(object::TARGET_POSITION, 0, "target position", I32, rw, 0)
            .mappable(PdoMapping::Rx),
    )?;
    od.insert_array(
        object::SOFTWARE_POSITION_LIMIT,
        "software position limit",
        ro,
        vec![
            Entry::new(
                0,
                0,
                "min position limit",
                I32,
                rw,
                i64::from(s.position_limits.0),
            ),
            Entry::new(
                0,
                0,
                "max position limit",
                I32,
                rw,
                i64::from(s.position_limits.1),
            ),
        ],
    )?;
    od.insert(
        Entry::new(
            object::MAX_MOTOR_SPEED,
            0,
            "max motor speed",
            U32,
            rw,
            i64::from(s.max_motor_speed_rpm),
        )
        .with_range(1, 3000),
    )?;
    od.insert(
        Entry::new(
            object::QUICK_STOP_DECELERATION,
            0,
            "quick stop deceleration",
            U32,
            rw,
            i64::from(s.quick_stop_deceleration),
        )
        .with_range(1, i64::from(u32::MAX)),
    )?;
    // Encoder increments per motor revolutions: counts per output turn = N motor turns.
    od.insert_array(
        object::POSITION_ENCODER_RESOLUTION,
        "position encoder resolution",
        ro,
        vec![
            Entry::new(
                0,
                0,
                "encoder increments",
                U32,
                ro,
                i64::from(p.counts_per_rev),
            ),
            Entry::new(
                0,
                0,
                "motor revolutions",
                U32,
                ro,
                p.gear_ratio.round() as i64,
            ),
        ],
    )?;
    od.insert_array(
        object::GEAR_RATIO,
        "gear ratio",
        ro,
        vec![
            Entry::new(
                0,
                0,
                "motor revolutions",
                U32,
                ro,
                p.gear_ratio.round() as i64,
            ),
            Entry::new(0, 0, "shaft revolutions", U32, ro, 1),
        ],
    )?;
    od.insert_record(
        object::INTERPOLATION_TIME_PERIOD,
        "interpolation time period",
        0,
        ro,
        vec![
            Entry::new(
                0,
                0,
                "interpolation time period value",
                U8,
                rw,
                i64::from(s.interpolation_period.0),
            )
            .with_range(1, 255),
            Entry::new(
                0,
                0,
                "interpolation time index",
                I8,
                rw,
                i64::from(s.interpolation_period.1),
            )
            .with_range(-6, -1),
        ],
    )?;
    od.insert(
        Entry::new(
            object::FOLLOWING_ERROR_ACTUAL_VALUE,
            0,
            "following error actual value",
            I32,
            ro,
            0,
        )
        .mappable(PdoMapping::Tx),
    )?;
    od.insert(Entry::new(
        object::SUPPORTED_DRIVE_MODES,
        0,
        "supported drive modes",
        U32,
        ro,
        i64::from(SUPPORTED_MODES_CSP),
    ))?;
    Ok(od)
}

/// The OD handles a drive touches every cycle.
#[derive(Debug, Clone, Copy)]
pub(super) struct DriveSlots {
    pub(super) error_register: Slot,
    pub(super) error_code: Slot,
    pub(super) controlword: Slot,
    pub(super) statusword: Slot,
    pub(super) quick_stop_option: Slot,
    pub(super) mode: Slot,
    pub(super) mode_display: Slot,
    pub(super) position_demand: Slot,
    pub(super) position_actual: Slot,
    pub(super) following_window: Slot,
    pub(super) following_timeout: Slot,
    pub(super) position_window: Slot,
    pub(super) velocity_actual: Slot,
    pub(super) max_torque: Slot,
    pub(super) torque_actual: Slot,
    pub(super) target: Slot,
    pub(super) limit_min: Slot,
    pub(super) limit_max: Slot,
    pub(super) max_speed: Slot,
    pub(super) quick_stop_decel: Slot,
    pub(super) interp_value: Slot,
    pub(super) interp_index: Slot,
    pub(super) following_actual: Slot,
}

impl DriveSlots {
    /// The handles of the objects in `od` (the drive's dictionary).
    pub(super) fn find(od: &ObjectDictionary) -> Result<Self, AppError> {
        Ok(DriveSlots {
            error_register: od.slot(0x1001, 0)?,
            error_code: od.slot(object::ERROR_CODE, 0)?,
            controlword: od.slot(object::CONTROLWORD, 0)?,
            statusword: od.slot(object::STATUSWORD, 0)?,
            quick_stop_option: od.slot(object::QUICK_STOP_OPTION_CODE, 0)?,
            mode: od.slot(object::MODES_OF_OPERATION, 0)?,
            mode_display: od.slot(object::MODES_OF_OPERATION_DISPLAY, 0)?,
            position_demand: od.slot(object::POSITION_DEMAND_VALUE, 0)?,
            position_actual: od.slot(object::POSITION_ACTUAL_VALUE, 0)?,
            following_window: od.slot(object::FOLLOWING_ERROR_WINDOW, 0)?,
            following_timeout: od.slot(object::FOLLOWING_ERROR_TIME_OUT, 0)?,
            position_window: od.slot(object::POSITION_WINDOW, 0)?,
            velocity_actual: od.slot(object::VELOCITY_ACTUAL_VALUE, 0)?,
            max_torque: od.slot(object::MAX_TORQUE, 0)?,
            torque_actual: od.slot(object::TORQUE_ACTUAL_VALUE, 0)?,
            target: od.slot(object::TARGET_POSITION, 0)?,
            limit_min: od.slot(object::SOFTWARE_POSITION_LIMIT, 1)?,
            limit_max: od.slot(object::SOFTWARE_POSITION_LIMIT, 2)?,
            max_speed: od.slot(object::MAX_MOTOR_SPEED, 0)?,
            quick_stop_decel: od.slot(object::QUICK_STOP_DECELERATION, 0)?,
            interp_value: od.slot(object::INTERPOLATION_TIME_PERIOD, 1)?,
            interp_index: od.slot(object::INTERPOLATION_TIME_PERIOD, 2)?,
            following_actual: od.slot(object::FOLLOWING_ERROR_ACTUAL_VALUE, 0)?,
        })
    }
}
