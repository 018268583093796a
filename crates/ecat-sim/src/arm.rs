//! The applications behind the emulated ESCs: [`Drive`] (one per joint, 0..6) and
//! [`ForceTorqueSensor`]. Each has its SII image, its object dictionary served over CoE, its PDO
//! images built from the mapping, safe outputs on the SM watchdog, and fault hooks the ESC side's
//! fault scheduler calls.
//!
//! # Identities
//! | device | vendor | product | revision | serial | name |
//! |---|---|---|---|---|---|
//! | drive (×7) | 0x000A1AAC | 0x00000402 | 1 | 0 | IAAC-JD7 joint drive |
//! | F/T sensor | 0x000A1AAC | 0x00000006 | 1 | 0 | IAAC-FT6 force/torque sensor |
//!
//! The seven drives carry the same SII (SOEM caches SII by identity); a drive's joint index is in
//! object 0x2100. Mailboxes: SM0 0x1000 and SM1 0x1080, 128 bytes each, so every object a master
//! reads by expedited or normal upload fits one reply.
//!
//! # Process data
//! Drive RxPDO 0x1600 (SM2 at 0x1100, 7 bytes): 0x6040 controlword u16, 0x607A target position
//! i32, 0x6060 modes of operation i8. Drive TxPDO 0x1A00 (SM3 at 0x1180, 15 bytes): 0x6041
//! statusword u16, 0x6064 position actual i32, 0x606C velocity actual i32, 0x6077 torque actual
//! i16, 0x6061 modes display i8, 0x603F error code u16.
//!
//! F/T TxPDO 0x1A00 (SM2 at 0x1100, inputs, 28 bytes; the sensor has no outputs SM, so its
//! assignment object is 0x1C12): 0x6000:01..06 Fx Fy Fz Tx Ty Tz i32 counts, 0x6010 status u16,
//! 0x6020 sample counter u16.

use iaac_proto::cia402::object as obj;
use iaac_proto::cia402::{SUPPORTED_MODES_CSP, error_code};
use iaac_proto::ft::object as ft_obj;
use nalgebra::Matrix6;

use crate::app::{AlState, Application};
use crate::coe::mailbox::{Accepted, Mailbox, MailboxType, error_detail};
use crate::coe::od::{
    Access, DataType, Entry, ObjectDictionary, PdoImage, PdoMapping, Slot, mapping_entry,
};
use crate::coe::sdo::{Outcome, SdoServer};
use crate::coe::{CoeHeader, CoeService};
use crate::drive::{COUNTS_PER_REV, Cia402Drive, DriveSettings, JointParams};
use crate::error::AppError;
use crate::esc::al::code as al_code;
use crate::esc::sii::{
    COE_ENABLE_PDO_ASSIGN, COE_ENABLE_PDO_CONFIG, COE_ENABLE_SDO, FmmuUsage, MBX_PROTO_COE,
    SiiImage, SiiPdo, SiiPdoEntry, SiiSyncManager, SmKind,
};
use crate::ft::{FtFault, FtParams, FtSensorModel};
use crate::world::World;

pub use iaac_proto::identity::{DRIVE_PRODUCT, FT_PRODUCT, REVISION, VENDOR_ID};
/// Name of the joint drive.
pub const DRIVE_NAME: &str = "IAAC-JD7 joint drive";
/// Name of the F/T sensor.
pub const FT_NAME: &str = "IAAC-FT6 force/torque sensor";
/// Mailbox size, both directions, bytes.
pub const MAILBOX_SIZE: u16 = 128;
/// SM0 (mailbox out) start.
pub const MBX_OUT_START: u16 = 0x1000;
/// SM1 (mailbox in) start.
pub const MBX_IN_START: u16 = 0x1080;
/// First process-data SM start.
pub const PD_FIRST_START: u16 = 0x1100;
/// Second process-data SM start.
pub const PD_SECOND_START: u16 = 0x1180;

const DRIVE_RX: [(u16, u8, DataType); 3] = [
    (obj::CONTROLWORD, 0, DataType::U16),
    (obj::TARGET_POSITION, 0, DataType::I32),
    (obj::MODES_OF_OPERATION, 0, DataType::I8),
];
const DRIVE_TX: [(u16, u8, DataType); 6] = [
    (obj::STATUSWORD, 0, DataType::U16),
    (obj::POSITION_ACTUAL_VALUE, 0, DataType::I32),
    (obj::VELOCITY_ACTUAL_VALUE, 0, DataType::I32),
    (obj::TORQUE_ACTUAL_VALUE, 0, DataType::I16),
    (obj::MODES_OF_OPERATION_DISPLAY, 0, DataType::I8),
    (obj::ERROR_CODE, 0, DataType::U16),
];
const FT_TX: [(u16, u8, DataType); 8] = [
    (ft_obj::WRENCH, 1, DataType::I32),
    (ft_obj::WRENCH, 2, DataType::I32),
    (ft_obj::WRENCH, 3, DataType::I32),
    (ft_obj::WRENCH, 4, DataType::I32),
    (ft_obj::WRENCH, 5, DataType::I32),
    (ft_obj::WRENCH, 6, DataType::I32),
    (ft_obj::STATUS, 0, DataType::U16),
    (ft_obj::SAMPLE_COUNTER, 0, DataType::U16),
];

fn bytes_of(map: &[(u16, u8, DataType)]) -> u16 {
    map.iter().map(|(_, _, t)| t.size() as u16).sum()
}

fn sii_entries(map: &[(u16, u8, DataType)]) -> Vec<SiiPdoEntry> {
    map.iter()
        .map(|&(index, sub, t)| SiiPdoEntry {
            index,
            sub,
            data_type: t.code() as u8,
            bits: (8 * t.size()) as u8,
        })
        .collect()
}

fn mbx_sms() -> Vec<SiiSyncManager> {
    vec![
        SiiSyncManager {
            start: MBX_OUT_START,
            len: MAILBOX_SIZE,
            kind: SmKind::MailboxOut,
        },
        SiiSyncManager {
            start: MBX_IN_START,
            len: MAILBOX_SIZE,
            kind: SmKind::MailboxIn,
        },
    ]
}

fn base_image(product: u32, name: &str) -> SiiImage {
    SiiImage {
        vendor_id: VENDOR_ID,
        product_code: product,
        revision: REVISION,
        serial: 0,
        rx_mailbox: (MBX_OUT_START, MAILBOX_SIZE),
        tx_mailbox: (MBX_IN_START, MAILBOX_SIZE),
        mailbox_protocols: MBX_PROTO_COE,
        eeprom_kbit: 16,
        name: name.into(),
        group: "IAAC".into(),
        coe_details: COE_ENABLE_SDO | COE_ENABLE_PDO_ASSIGN | COE_ENABLE_PDO_CONFIG,
        sync_managers: mbx_sms(),
        fmmus: Vec::new(),
        tx_pdos: Vec::new(),
        rx_pdos: Vec::new(),
    }
}

/// The SII image every drive carries.
pub fn drive_sii() -> Vec<u16> {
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
    i.rx_pdos = vec![SiiPdo {
        index: 0x1600,
        sm: 2,
        entries: sii_entries(&DRIVE_RX),
    }];
    i.tx_pdos = vec![SiiPdo {
        index: 0x1A00,
        sm: 3,
        entries: sii_entries(&DRIVE_TX),
    }];
    // The image is a constant of the build: a failure is a programming error caught by tests.
    i.build().expect("the drive SII image is valid")
}

/// The SII image of the F/T sensor.
pub fn ft_sii() -> Vec<u16> {
    let mut i = base_image(FT_PRODUCT, FT_NAME);
    i.sync_managers.push(SiiSyncManager {
        start: PD_FIRST_START,
        len: bytes_of(&FT_TX),
        kind: SmKind::Inputs,
    });
    i.fmmus = vec![FmmuUsage::Inputs, FmmuUsage::SyncManagerStatus];
    i.tx_pdos = vec![SiiPdo {
        index: 0x1A00,
        sm: 2,
        entries: sii_entries(&FT_TX),
    }];
    i.build().expect("the F/T SII image is valid")
}

/// The objects every device has: 0x1000, 0x1001, 0x1008, 0x1009, 0x100A, 0x1018, 0x1C00.
fn communication_objects(
    od: &mut ObjectDictionary,
    device_type: u32,
    name: &'static str,
    product: u32,
    sm_types: &[u8],
) -> Result<(), AppError> {
    let ro = Access::ReadOnly;
    od.insert(Entry::new(
        0x1000,
        0,
        "device type",
        DataType::U32,
        ro,
        i64::from(device_type),
    ))?;
    od.insert(
        Entry::new(0x1001, 0, "error register", DataType::U8, ro, 0).mappable(PdoMapping::Tx),
    )?;
    od.insert(Entry::string(0x1008, 0, "manufacturer device name", name))?;
    od.insert(Entry::string(
        0x1009,
        0,
        "manufacturer hardware version",
        "1.0",
    ))?;
    od.insert(Entry::string(
        0x100A,
        0,
        "manufacturer software version",
        env!("CARGO_PKG_VERSION"),
    ))?;
    od.insert_record(
        0x1018,
        "identity",
        ro,
        vec![
            Entry::new(0, 0, "vendor id", DataType::U32, ro, i64::from(VENDOR_ID)),
            Entry::new(0, 0, "product code", DataType::U32, ro, i64::from(product)),
            Entry::new(0, 0, "revision", DataType::U32, ro, i64::from(REVISION)),
            Entry::new(0, 0, "serial number", DataType::U32, ro, 0),
        ],
    )?;
    // SM communication types; subindex 0 > 2 (SOEM reads the process-data SMs from it).
    od.insert_record(
        0x1C00,
        "sync manager communication type",
        ro,
        sm_types
            .iter()
            .map(|&t| Entry::new(0, 0, "sm type", DataType::U8, ro, i64::from(t)))
            .collect(),
    )?;
    Ok(())
}

/// A PDO mapping object with room for 8 entries, `map` active.
fn mapping_object(
    od: &mut ObjectDictionary,
    index: u16,
    name: &'static str,
    map: &[(u16, u8, DataType)],
) -> Result<(), AppError> {
    let rw = Access::ReadWritePreOp;
    let mut subs: Vec<Entry> = map
        .iter()
        .map(|&(i, s, t)| {
            Entry::new(
                0,
                0,
                "mapping entry",
                DataType::U32,
                rw,
                mapping_entry(i, s, (8 * t.size()) as u8),
            )
        })
        .collect();
    while subs.len() < 8 {
        subs.push(Entry::new(0, 0, "mapping entry", DataType::U32, rw, 0));
    }
    od.insert_record(index, name, rw, subs)?;
    let s0 = od.slot(index, 0)?;
    od.set_value(s0, map.len() as i64);
    Ok(())
}

fn assignment_object(od: &mut ObjectDictionary, index: u16, pdo: u16) -> Result<(), AppError> {
    let rw = Access::ReadWritePreOp;
    od.insert_record(
        index,
        "sync manager PDO assignment",
        rw,
        vec![Entry::new(
            0,
            0,
            "assigned PDO",
            DataType::U16,
            rw,
            i64::from(pdo),
        )],
    )
}

/// The CoE side shared by both devices: OD, SDO server, mailbox, AL state and PDO images.
#[derive(Debug, Clone)]
struct CoeEndpoint {
    od: ObjectDictionary,
    sdo: SdoServer,
    mailbox: Mailbox,
    scratch: Vec<u8>,
    state: AlState,
    outputs: PdoImage,
    inputs: PdoImage,
    /// Assignment objects of the outputs SM (if any) and the inputs SM.
    out_assign: Option<u16>,
    in_assign: u16,
}

impl CoeEndpoint {
    fn new(
        od: ObjectDictionary,
        out_assign: Option<u16>,
        in_assign: u16,
    ) -> Result<Self, AppError> {
        let largest = od
            .entries()
            .iter()
            .map(|e| e.data_type.size())
            .max()
            .unwrap_or(4);
        let mut ep = CoeEndpoint {
            od,
            sdo: SdoServer::new(largest.max(64)),
            mailbox: Mailbox::new(usize::from(MAILBOX_SIZE)),
            scratch: vec![0; usize::from(MAILBOX_SIZE)],
            state: AlState::Init,
            outputs: PdoImage::default(),
            inputs: PdoImage::default(),
            out_assign,
            in_assign,
        };
        ep.compile().map_err(|code| AppError::OutOfRange {
            parameter: "pdo mapping",
            value: f64::from(code),
            allowed: "a mapping of existing, mappable objects",
        })?;
        Ok(ep)
    }

    /// Rebuilds the PDO images from the OD; the AL status code of a bad configuration.
    fn compile(&mut self) -> Result<(), u16> {
        let outputs = match self.out_assign {
            Some(a) => self
                .od
                .compile_pdo(a)
                .map_err(|_| al_code::INVALID_OUTPUT_CONFIG)?,
            None => PdoImage::default(),
        };
        let inputs = self
            .od
            .compile_pdo(self.in_assign)
            .map_err(|_| al_code::INVALID_INPUT_CONFIG)?;
        self.outputs = outputs;
        self.inputs = inputs;
        Ok(())
    }

    /// Serves one mailbox message; returns the object a completed download wrote.
    fn serve(&mut self, message: &[u8]) -> Option<(u16, u8)> {
        let (header, body) = match self.mailbox.accept(message) {
            Accepted::Request(h, b) => (h, b),
            Accepted::Repeat | Accepted::Refused(_) => return None,
        };
        if header.kind != MailboxType::CoE {
            self.mailbox.push_error(error_detail::UNSUPPORTED_PROTOCOL);
            return None;
        }
        match CoeHeader::parse(body) {
            None => {
                self.mailbox.push_error(error_detail::SIZE_TOO_SHORT);
                return None;
            }
            Some(h) if h.service != CoeService::SdoRequest => {
                self.mailbox.push_error(error_detail::SERVICE_NOT_SUPPORTED);
                return None;
            }
            Some(_) => {}
        }
        let room = self.mailbox.max_body();
        let outcome = self
            .sdo
            .handle(&mut self.od, self.state, body, &mut self.scratch[..room]);
        let (len, written) = match outcome {
            Outcome::Reply(n) => (n, None),
            Outcome::Written { index, sub, len } => (len, Some((index, sub))),
            Outcome::Silent => return None,
        };
        let scratch = &self.scratch;
        self.mailbox.push_with(MailboxType::CoE, |b| {
            b[..len].copy_from_slice(&scratch[..len]);
            len
        });
        if let Some((index, _)) = written
            && (matches!(index, 0x1600..=0x17FF | 0x1A00..=0x1BFF)
                || self.od.assignment_direction(index).is_some())
        {
            // Keep the images in step with the mapping, so process_data_len already answers
            // for the new mapping when the ESC checks the SM lengths before SAFE-OP. A mapping
            // caught half-edited maps nothing until it is complete again.
            if self.compile().is_err() {
                self.outputs = PdoImage::default();
                self.inputs = PdoImage::default();
            }
        }
        written
    }

    /// The AL state machine as the application sees it.
    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        use AlState::*;
        match (from, to) {
            (_, Bootstrap) => return Err(al_code::BOOTSTRAP_NOT_SUPPORTED),
            (_, Init) => {
                self.mailbox.reset();
                self.sdo.reset();
            }
            (Init, PreOp) => {
                self.mailbox.reset();
                self.sdo.reset();
            }
            (PreOp, SafeOp) => self.compile()?,
            (Init, SafeOp | Op) | (PreOp, Op) => return Err(al_code::INVALID_STATE_CHANGE),
            _ => {}
        }
        self.state = to;
        Ok(())
    }
}

/// The OD handles a drive touches every cycle.
#[derive(Debug, Clone, Copy)]
struct DriveSlots {
    error_register: Slot,
    error_code: Slot,
    controlword: Slot,
    statusword: Slot,
    quick_stop_option: Slot,
    mode: Slot,
    mode_display: Slot,
    position_demand: Slot,
    position_actual: Slot,
    following_window: Slot,
    following_timeout: Slot,
    position_window: Slot,
    velocity_actual: Slot,
    max_torque: Slot,
    torque_actual: Slot,
    target: Slot,
    limit_min: Slot,
    limit_max: Slot,
    max_speed: Slot,
    quick_stop_decel: Slot,
    interp_value: Slot,
    interp_index: Slot,
    following_actual: Slot,
}

/// One CiA 402 joint drive.
#[derive(Debug, Clone)]
pub struct Drive {
    joint: usize,
    model: Cia402Drive,
    ep: CoeEndpoint,
    slots: DriveSlots,
}

impl Drive {
    /// The drive of joint `joint` (0..7) with the documented joint parameters, the joint at
    /// `q0` rad.
    pub fn new(joint: usize, q0: f64) -> Result<Self, AppError> {
        Self::with_params(
            joint,
            JointParams::of_joint(joint)?,
            DriveSettings::default(),
            q0,
        )
    }

    /// A drive with explicit parameters.
    pub fn with_params(
        joint: usize,
        params: JointParams,
        settings: DriveSettings,
        q0: f64,
    ) -> Result<Self, AppError> {
        if joint > 6 {
            return Err(AppError::OutOfRange {
                parameter: "joint",
                value: joint as f64,
                allowed: "0 to 6",
            });
        }
        let model = Cia402Drive::new(params, settings, q0)?;
        let od = Self::dictionary(joint, &params, &settings)?;
        let slots = DriveSlots {
            error_register: od.slot(0x1001, 0)?,
            error_code: od.slot(obj::ERROR_CODE, 0)?,
            controlword: od.slot(obj::CONTROLWORD, 0)?,
            statusword: od.slot(obj::STATUSWORD, 0)?,
            quick_stop_option: od.slot(obj::QUICK_STOP_OPTION_CODE, 0)?,
            mode: od.slot(obj::MODES_OF_OPERATION, 0)?,
            mode_display: od.slot(obj::MODES_OF_OPERATION_DISPLAY, 0)?,
            position_demand: od.slot(obj::POSITION_DEMAND_VALUE, 0)?,
            position_actual: od.slot(obj::POSITION_ACTUAL_VALUE, 0)?,
            following_window: od.slot(obj::FOLLOWING_ERROR_WINDOW, 0)?,
            following_timeout: od.slot(obj::FOLLOWING_ERROR_TIME_OUT, 0)?,
            position_window: od.slot(obj::POSITION_WINDOW, 0)?,
            velocity_actual: od.slot(obj::VELOCITY_ACTUAL_VALUE, 0)?,
            max_torque: od.slot(obj::MAX_TORQUE, 0)?,
            torque_actual: od.slot(obj::TORQUE_ACTUAL_VALUE, 0)?,
            target: od.slot(obj::TARGET_POSITION, 0)?,
            limit_min: od.slot(obj::SOFTWARE_POSITION_LIMIT, 1)?,
            limit_max: od.slot(obj::SOFTWARE_POSITION_LIMIT, 2)?,
            max_speed: od.slot(obj::MAX_MOTOR_SPEED, 0)?,
            quick_stop_decel: od.slot(obj::QUICK_STOP_DECELERATION, 0)?,
            interp_value: od.slot(obj::INTERPOLATION_TIME_PERIOD, 1)?,
            interp_index: od.slot(obj::INTERPOLATION_TIME_PERIOD, 2)?,
            following_actual: od.slot(obj::FOLLOWING_ERROR_ACTUAL_VALUE, 0)?,
        };
        let ep = CoeEndpoint::new(od, Some(0x1C12), 0x1C13)?;
        let mut d = Drive {
            joint,
            model,
            ep,
            slots,
        };
        d.ep.od
            .set_value(d.slots.target, i64::from(d.model.position_actual()));
        d.model.set_target(d.model.position_actual());
        d.push_live();
        Ok(d)
    }

    fn dictionary(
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
        let (ro, rw) = (Access::ReadOnly, Access::ReadWrite);
        use DataType::*;
        od.insert(Entry::new(0x2100, 0, "joint index", U8, ro, joint as i64))?;
        od.insert(
            Entry::new(obj::ERROR_CODE, 0, "error code", U16, ro, 0).mappable(PdoMapping::Tx),
        )?;
        od.insert(
            Entry::new(obj::CONTROLWORD, 0, "controlword", U16, rw, 0).mappable(PdoMapping::Rx),
        )?;
        od.insert(
            Entry::new(obj::STATUSWORD, 0, "statusword", U16, ro, 0).mappable(PdoMapping::Tx),
        )?;
        od.insert(
            Entry::new(
                obj::QUICK_STOP_OPTION_CODE,
                0,
                "quick stop option code",
                I16,
                rw,
                i64::from(s.quick_stop_option),
            )
            .with_values(&[1, 2, 5, 6]),
        )?;
        od.insert(
            Entry::new(obj::MODES_OF_OPERATION, 0, "modes of operation", I8, rw, 0)
                .mappable(PdoMapping::Rx)
                .with_values(&[0, 8]),
        )?;
        od.insert(
            Entry::new(
                obj::MODES_OF_OPERATION_DISPLAY,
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
                obj::POSITION_DEMAND_VALUE,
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
                obj::POSITION_ACTUAL_VALUE,
                0,
                "position actual value",
                I32,
                ro,
                0,
            )
            .mappable(PdoMapping::Tx),
        )?;
        od.insert(Entry::new(
            obj::FOLLOWING_ERROR_WINDOW,
            0,
            "following error window",
            U32,
            rw,
            i64::from(s.following_error_window),
        ))?;
        od.insert(Entry::new(
            obj::FOLLOWING_ERROR_TIME_OUT,
            0,
            "following error time out",
            U16,
            rw,
            i64::from(s.following_error_timeout_ms),
        ))?;
        od.insert(Entry::new(
            obj::POSITION_WINDOW,
            0,
            "position window",
            U32,
            rw,
            i64::from(s.position_window),
        ))?;
        od.insert(
            Entry::new(
                obj::VELOCITY_ACTUAL_VALUE,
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
                obj::MAX_TORQUE,
                0,
                "max torque",
                U16,
                rw,
                i64::from(s.max_torque_permille),
            )
            .with_range(0, 3000),
        )?;
        od.insert(Entry::new(
            obj::MOTOR_RATED_TORQUE,
            0,
            "motor rated torque",
            U32,
            ro,
            (p.rated_torque * 1000.0).round() as i64,
        ))?;
        od.insert(
            Entry::new(
                obj::TORQUE_ACTUAL_VALUE,
                0,
                "torque actual value",
                I16,
                ro,
                0,
            )
            .mappable(PdoMapping::Tx),
        )?;
        od.insert(
            Entry::new(obj::TARGET_POSITION, 0, "target position", I32, rw, 0)
                .mappable(PdoMapping::Rx),
        )?;
        od.insert_record(
            obj::SOFTWARE_POSITION_LIMIT,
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
                obj::MAX_MOTOR_SPEED,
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
                obj::QUICK_STOP_DECELERATION,
                0,
                "quick stop deceleration",
                U32,
                rw,
                i64::from(s.quick_stop_deceleration),
            )
            .with_range(1, i64::from(u32::MAX)),
        )?;
        // Encoder increments per motor revolutions: counts per output turn = N motor turns.
        od.insert_record(
            obj::POSITION_ENCODER_RESOLUTION,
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
        od.insert_record(
            obj::GEAR_RATIO,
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
            obj::INTERPOLATION_TIME_PERIOD,
            "interpolation time period",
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
                obj::FOLLOWING_ERROR_ACTUAL_VALUE,
                0,
                "following error actual value",
                I32,
                ro,
                0,
            )
            .mappable(PdoMapping::Tx),
        )?;
        od.insert(Entry::new(
            obj::SUPPORTED_DRIVE_MODES,
            0,
            "supported drive modes",
            U32,
            ro,
            i64::from(SUPPORTED_MODES_CSP),
        ))?;
        Ok(od)
    }

    /// The joint index.
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// The drive model (state, positions).
    pub fn model(&self) -> &Cia402Drive {
        &self.model
    }

    /// The object dictionary.
    pub fn od(&self) -> &ObjectDictionary {
        &self.ep.od
    }

    /// The AL state the application is in.
    pub fn al_state(&self) -> AlState {
        self.ep.state
    }

    /// Fault hook: the drive faults with `code` in 0x603F (0 → generic 0x1000).
    pub fn inject_fault(&mut self, code: u16) {
        self.model.inject_fault(code);
        self.push_live();
    }

    /// Fault hook: the encoder reads `offset` counts off for `duration_ns`.
    pub fn inject_encoder_glitch(&mut self, offset: i32, duration_ns: u64) {
        self.model.inject_encoder_glitch(offset, duration_ns);
        self.push_live();
    }

    /// Model → OD: the values the drive reports.
    fn push_live(&mut self) {
        let (od, s, m) = (&mut self.ep.od, &self.slots, &self.model);
        od.set_value(s.statusword, i64::from(m.statusword()));
        od.set_value(s.error_code, i64::from(m.error_code()));
        od.set_value(s.error_register, i64::from(m.error_code() != 0));
        od.set_value(s.mode_display, i64::from(m.mode_display()));
        od.set_value(s.position_actual, i64::from(m.position_actual()));
        od.set_value(s.position_demand, i64::from(m.position_demand()));
        od.set_value(s.velocity_actual, i64::from(m.velocity_actual()));
        od.set_value(s.torque_actual, i64::from(m.torque_actual()));
        od.set_value(
            s.following_actual,
            i64::from(m.position_demand()) - i64::from(m.position_actual()),
        );
    }

    /// OD → model: the commands (controlword, target, mode).
    fn pull_commands(&mut self) {
        let od = &self.ep.od;
        let mode = od.value(self.slots.mode) as i8;
        let target = od.value(self.slots.target) as i32;
        let word = od.value(self.slots.controlword) as u16;
        if mode != self.model.mode_display() {
            self.model.set_mode(mode);
        }
        self.model.set_target(target);
        if word != self.model.controlword() {
            self.model.set_controlword(word);
        }
    }

    /// OD → model: the settings.
    fn pull_settings(&mut self) {
        let (od, s) = (&self.ep.od, &self.slots);
        self.model.set_settings(DriveSettings {
            following_error_window: od.value(s.following_window) as u32,
            following_error_timeout_ms: od.value(s.following_timeout) as u16,
            position_limits: (od.value(s.limit_min) as i32, od.value(s.limit_max) as i32),
            max_motor_speed_rpm: od.value(s.max_speed) as u32,
            max_torque_permille: od.value(s.max_torque) as u16,
            interpolation_period: (
                od.value(s.interp_value) as u8,
                od.value(s.interp_index) as i8,
            ),
            quick_stop_option: od.value(s.quick_stop_option) as i16,
            quick_stop_deceleration: od.value(s.quick_stop_decel) as u32,
            position_window: od.value(s.position_window) as u32,
        });
    }

    /// The outputs fall to their safe values: no torque is demanded any more.
    fn safe_outputs(&mut self) {
        if self.model.state().is_torque_on() {
            self.model.inject_fault(error_code::COMMUNICATION);
        }
        self.ep.od.set_value(self.slots.controlword, 0);
        self.model.set_controlword(0);
        self.push_live();
    }
}

impl Application for Drive {
    fn process_data_len(&self) -> (usize, usize) {
        (self.ep.outputs.len(), self.ep.inputs.len())
    }

    fn mailbox_write(&mut self, message: &[u8], _world: &mut World) {
        self.push_live();
        if let Some((index, _)) = self.ep.serve(message) {
            match index {
                obj::CONTROLWORD | obj::MODES_OF_OPERATION | obj::TARGET_POSITION => {
                    self.pull_commands()
                }
                obj::FOLLOWING_ERROR_WINDOW
                | obj::FOLLOWING_ERROR_TIME_OUT
                | obj::POSITION_WINDOW
                | obj::QUICK_STOP_OPTION_CODE
                | obj::MAX_TORQUE
                | obj::SOFTWARE_POSITION_LIMIT
                | obj::MAX_MOTOR_SPEED
                | obj::QUICK_STOP_DECELERATION
                | obj::INTERPOLATION_TIME_PERIOD => self.pull_settings(),
                _ => {}
            }
            self.push_live();
        }
    }

    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.ep.mailbox.front()
    }

    fn mailbox_reply_taken(&mut self) {
        self.ep.mailbox.pop();
    }

    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        self.ep.request_state(from, to)?;
        if matches!(to, AlState::Init | AlState::PreOp)
            && matches!(from, AlState::SafeOp | AlState::Op)
        {
            // Leaving the process-data states: the outputs are no longer valid.
            self.safe_outputs();
        }
        Ok(())
    }

    fn write_outputs(&mut self, outputs: &[u8], state: AlState, _world: &mut World) {
        // In SAFE-OP the outputs are not valid yet (ETG.1000.6: outputs in a safe state).
        if state != AlState::Op {
            return;
        }
        self.ep.outputs.unpack(&mut self.ep.od, outputs);
        self.pull_commands();
    }

    fn read_inputs(&mut self, inputs: &mut [u8], _world: &World) {
        self.push_live();
        self.ep.inputs.pack(&self.ep.od, inputs);
    }

    fn watchdog_expired(&mut self, _world: &mut World) {
        self.safe_outputs();
    }

    fn advance(&mut self, now_ns: u64, world: &mut World) {
        self.model
            .set_external_torque(world.joint_torque(self.joint));
        self.model.advance(now_ns);
        world.set_joint(self.joint, self.model.joint_position());
    }

    fn power_on(&mut self) {
        // A reboot: settings written by SDO, the mapping, the power state and any fault are
        // volatile; the joint stays where the brake held it (the encoder is absolute).
        let q = self.model.joint_position();
        let params = *self.model.params();
        if let Ok(fresh) = Drive::with_params(
            self.joint,
            params,
            DriveSettings::for_encoder(params.counts_per_rev),
            q,
        ) {
            *self = fresh;
        }
    }

    fn inject_fault(&mut self, fault: AppFault) -> bool {
        match fault {
            AppFault::DriveFault { code } => Drive::inject_fault(self, code),
            AppFault::EncoderGlitch {
                offset,
                duration_ns,
            } => self.inject_encoder_glitch(offset, duration_ns),
            AppFault::Sensor(_) => return false,
        }
        true
    }
}

/// The OD handles the sensor touches every cycle.
#[derive(Debug, Clone, Copy)]
struct FtSlots {
    counts: [Slot; 6],
    status: Slot,
    counter: Slot,
    calibration: [Slot; 36],
    counts_per_newton: Slot,
    counts_per_newton_metre: Slot,
    bias_command: Slot,
    tare: [Slot; 6],
    tare_active: Slot,
    error_register: Slot,
}

/// The six-axis force/torque sensor at the flange.
#[derive(Debug, Clone)]
pub struct ForceTorqueSensor {
    model: FtSensorModel,
    ep: CoeEndpoint,
    slots: FtSlots,
}

impl ForceTorqueSensor {
    /// A sensor with `params`.
    pub fn new(params: FtParams) -> Result<Self, AppError> {
        let model = FtSensorModel::new(params)?;
        let od = Self::dictionary(&params)?;
        let mut slots = FtSlots {
            counts: [od.slot(ft_obj::WRENCH, 1)?; 6],
            status: od.slot(ft_obj::STATUS, 0)?,
            counter: od.slot(ft_obj::SAMPLE_COUNTER, 0)?,
            calibration: [od.slot(ft_obj::CALIBRATION, 1)?; 36],
            counts_per_newton: od.slot(ft_obj::COUNTS_PER_NEWTON, 0)?,
            counts_per_newton_metre: od.slot(ft_obj::COUNTS_PER_NEWTON_METRE, 0)?,
            bias_command: od.slot(ft_obj::BIAS_COMMAND, 0)?,
            tare: [od.slot(ft_obj::TARE_VALUE, 1)?; 6],
            tare_active: od.slot(ft_obj::TARE_ACTIVE, 0)?,
            error_register: od.slot(0x1001, 0)?,
        };
        for i in 0..6 {
            slots.counts[i] = od.slot(ft_obj::WRENCH, i as u8 + 1)?;
            slots.tare[i] = od.slot(ft_obj::TARE_VALUE, i as u8 + 1)?;
        }
        for i in 0..36 {
            slots.calibration[i] = od.slot(ft_obj::CALIBRATION, i as u8 + 1)?;
        }
        let ep = CoeEndpoint::new(od, None, 0x1C12)?;
        let mut s = ForceTorqueSensor { model, ep, slots };
        s.push_live();
        Ok(s)
    }

    fn dictionary(p: &FtParams) -> Result<ObjectDictionary, AppError> {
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
        od.insert_record(
            ft_obj::CALIBRATION,
            "calibration matrix (row-major)",
            ro,
            cal,
        )?;
        od.insert(
            Entry::new(
                ft_obj::COUNTS_PER_NEWTON,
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
                ft_obj::COUNTS_PER_NEWTON_METRE,
                0,
                "counts per N·m",
                U32,
                rw,
                i64::from(p.counts_per_newton_metre),
            )
            .with_range(1, 1_000_000),
        )?;
        od.insert(
            Entry::new(
                ft_obj::BIAS_COMMAND,
                0,
                "bias command (1 tare, 0 clear)",
                U8,
                Access::WriteOnly,
                0,
            )
            .with_range(0, 1),
        )?;
        od.insert(Entry::new(ft_obj::TARE_ACTIVE, 0, "tare active", U8, ro, 0))?;
        od.insert_record(
            ft_obj::TARE_VALUE,
            "tare value",
            ro,
            (0..6)
                .map(|_| Entry::real32(0, 0, "tare", ro, 0.0))
                .collect(),
        )?;
        od.insert(Entry::real32(
            ft_obj::FORCE_RANGE,
            0,
            "rated force range, N",
            ro,
            p.force_range as f32,
        ))?;
        od.insert(Entry::real32(
            ft_obj::TORQUE_RANGE,
            0,
            "rated torque range, N·m",
            ro,
            p.torque_range as f32,
        ))?;
        od.insert_record(
            ft_obj::WRENCH,
            "wrench (Fx Fy Fz Tx Ty Tz), counts",
            ro,
            (0..6)
                .map(|_| Entry::new(0, 0, "channel", I32, ro, 0).mappable(PdoMapping::Tx))
                .collect(),
        )?;
        od.insert(Entry::new(ft_obj::STATUS, 0, "status", U16, ro, 0).mappable(PdoMapping::Tx))?;
        od.insert(
            Entry::new(ft_obj::SAMPLE_COUNTER, 0, "sample counter", U16, ro, 0)
                .mappable(PdoMapping::Tx),
        )?;
        Ok(od)
    }

    /// The sensor model.
    pub fn model(&self) -> &FtSensorModel {
        &self.model
    }

    /// The object dictionary.
    pub fn od(&self) -> &ObjectDictionary {
        &self.ep.od
    }

    /// The AL state the application is in.
    pub fn al_state(&self) -> AlState {
        self.ep.state
    }

    /// Fault hook: stuck, NaN-like, saturated, over range, or healed with [`FtFault::None`].
    pub fn inject(&mut self, fault: FtFault) {
        self.model.inject(fault);
    }

    fn push_live(&mut self) {
        let (od, s, m) = (&mut self.ep.od, &self.slots, &self.model);
        for (i, c) in m.counts().into_iter().enumerate() {
            od.set_value(s.counts[i], i64::from(c));
            od.set_real32(s.tare[i], m.tare_value()[i] as f32);
        }
        od.set_value(s.status, i64::from(m.status()));
        od.set_value(s.counter, i64::from(m.counter()));
        od.set_value(s.tare_active, i64::from(m.tared()));
        od.set_value(
            s.error_register,
            i64::from(m.status() & crate::ft::status::ERROR != 0),
        );
    }

    fn apply_write(&mut self, index: u16) {
        match index {
            ft_obj::CALIBRATION => {
                let mut c = Matrix6::zeros();
                for i in 0..36 {
                    c[(i / 6, i % 6)] = f64::from(self.ep.od.real32(self.slots.calibration[i]));
                }
                if self.model.set_calibration(c).is_err() {
                    // A non-finite coefficient: keep the old matrix and show it back.
                    let old = *self.model.calibration();
                    for i in 0..36 {
                        self.ep
                            .od
                            .set_real32(self.slots.calibration[i], old[(i / 6, i % 6)] as f32);
                    }
                }
            }
            ft_obj::COUNTS_PER_NEWTON | ft_obj::COUNTS_PER_NEWTON_METRE => {
                let n = self.ep.od.value(self.slots.counts_per_newton) as u32;
                let nm = self.ep.od.value(self.slots.counts_per_newton_metre) as u32;
                if self.model.set_scale(n, nm).is_err() {
                    let p = *self.model.params();
                    self.ep
                        .od
                        .set_value(self.slots.counts_per_newton, i64::from(p.counts_per_newton));
                    self.ep.od.set_value(
                        self.slots.counts_per_newton_metre,
                        i64::from(p.counts_per_newton_metre),
                    );
                }
            }
            ft_obj::BIAS_COMMAND => {
                if self.ep.od.value(self.slots.bias_command) == 1 {
                    self.model.tare();
                } else {
                    self.model.clear_tare();
                }
            }
            _ => {}
        }
        self.push_live();
    }
}

impl Application for ForceTorqueSensor {
    fn process_data_len(&self) -> (usize, usize) {
        (0, self.ep.inputs.len())
    }

    fn mailbox_write(&mut self, message: &[u8], _world: &mut World) {
        self.push_live();
        if let Some((index, _)) = self.ep.serve(message) {
            self.apply_write(index);
        }
    }

    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.ep.mailbox.front()
    }

    fn mailbox_reply_taken(&mut self) {
        self.ep.mailbox.pop();
    }

    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        self.ep.request_state(from, to)
    }

    fn write_outputs(&mut self, _outputs: &[u8], _state: AlState, _world: &mut World) {
        // The sensor has no outputs.
    }

    fn read_inputs(&mut self, inputs: &mut [u8], _world: &World) {
        self.push_live();
        self.ep.inputs.pack(&self.ep.od, inputs);
    }

    fn watchdog_expired(&mut self, _world: &mut World) {
        // No outputs, nothing to make safe.
    }

    fn advance(&mut self, now_ns: u64, world: &mut World) {
        // The contact is computed only when a sample is due.
        if self.model.due(now_ns) {
            let w = world.sensor_wrench();
            self.model.advance(now_ns, &w);
        }
    }

    fn power_on(&mut self) {
        // A reboot: tare, calibration and scale written by SDO are volatile; the noise stream
        // restarts from the seed, so a power cycle is reproducible too.
        if let Ok(fresh) = ForceTorqueSensor::new(*self.model.params()) {
            *self = fresh;
        }
    }

    fn inject_fault(&mut self, fault: AppFault) -> bool {
        match fault {
            AppFault::Sensor(f) => self.inject(f),
            _ => return false,
        }
        true
    }
}

/// An application-level fault the ESC side's fault scheduler can inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AppFault {
    /// A drive faults with this error code (0x603F; 0 → generic 0x1000).
    DriveFault {
        /// The CiA 402 error code.
        code: u16,
    },
    /// A drive's encoder reads `offset` counts off for `duration_ns`.
    EncoderGlitch {
        /// Counts added to the reading.
        offset: i32,
        /// How long, ns.
        duration_ns: u64,
    },
    /// The F/T sensor shows this fault ([`FtFault::None`] heals it).
    Sensor(FtFault),
}

/// One SubDevice of the arm's bus: a drive or the sensor.
#[derive(Debug, Clone)]
pub enum ArmDevice {
    /// A joint drive (boxed, like the sensor: both carry their OD handles inline).
    Drive(Box<Drive>),
    /// The F/T sensor.
    Sensor(Box<ForceTorqueSensor>),
}

impl ArmDevice {
    /// The SII EEPROM words of this device.
    pub fn sii(&self) -> Vec<u16> {
        match self {
            ArmDevice::Drive(_) => drive_sii(),
            ArmDevice::Sensor(_) => ft_sii(),
        }
    }

    /// Injects `fault`; false when it does not apply to this device (a sensor fault on a drive,
    /// a drive fault on the sensor).
    pub fn inject(&mut self, fault: AppFault) -> bool {
        self.app_mut().inject_fault(fault)
    }

    fn app(&self) -> &dyn Application {
        match self {
            ArmDevice::Drive(d) => d.as_ref(),
            ArmDevice::Sensor(s) => s.as_ref(),
        }
    }

    fn app_mut(&mut self) -> &mut dyn Application {
        match self {
            ArmDevice::Drive(d) => d.as_mut(),
            ArmDevice::Sensor(s) => s.as_mut(),
        }
    }
}

impl Application for ArmDevice {
    fn process_data_len(&self) -> (usize, usize) {
        self.app().process_data_len()
    }
    fn mailbox_write(&mut self, message: &[u8], world: &mut World) {
        self.app_mut().mailbox_write(message, world)
    }
    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.app().next_mailbox_reply()
    }
    fn mailbox_reply_taken(&mut self) {
        self.app_mut().mailbox_reply_taken()
    }
    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        self.app_mut().request_state(from, to)
    }
    fn write_outputs(&mut self, outputs: &[u8], state: AlState, world: &mut World) {
        self.app_mut().write_outputs(outputs, state, world)
    }
    fn read_inputs(&mut self, inputs: &mut [u8], world: &World) {
        self.app_mut().read_inputs(inputs, world)
    }
    fn watchdog_expired(&mut self, world: &mut World) {
        self.app_mut().watchdog_expired(world)
    }
    fn advance(&mut self, now_ns: u64, world: &mut World) {
        self.app_mut().advance(now_ns, world)
    }
    fn power_on(&mut self) {
        self.app_mut().power_on()
    }
    fn inject_fault(&mut self, fault: AppFault) -> bool {
        self.app_mut().inject_fault(fault)
    }
}

/// The arm's bus in line order: the seven drives (joints 0..6, at `q0`), then the F/T sensor at
/// the end of the line.
pub fn arm_devices(q0: [f64; 7], ft: FtParams) -> Result<Vec<ArmDevice>, AppError> {
    arm_devices_with_encoder(q0, ft, COUNTS_PER_REV)
}

/// [`arm_devices`] with encoders of `counts_per_rev` counts per output revolution on every
/// drive (in [`crate::drive::COUNTS_PER_REV_RANGE`]; the drives report it in 0x608F).
pub fn arm_devices_with_encoder(
    q0: [f64; 7],
    ft: FtParams,
    counts_per_rev: u32,
) -> Result<Vec<ArmDevice>, AppError> {
    let mut v = Vec::with_capacity(8);
    for (j, q) in q0.iter().enumerate() {
        let params = JointParams {
            counts_per_rev,
            ..JointParams::of_joint(j)?
        };
        let settings = DriveSettings::for_encoder(counts_per_rev);
        v.push(ArmDevice::Drive(Box::new(Drive::with_params(
            j, params, settings, *q,
        )?)));
    }
    v.push(ArmDevice::Sensor(Box::new(ForceTorqueSensor::new(ft)?)));
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coe::abort;
    use crate::coe::mailbox::MailboxHeader;
    use crate::coe::sdo::client;
    use iaac_proto::PowerState;
    use crate::esc::sii::reader;
    use iaac_proto::cia402::controlword::command;
    use iaac_proto::cia402::error_code;

    fn drive_enabled(d: &Drive) -> bool {
        d.model().state() == PowerState::OperationEnabled
    }

    /// Wraps a CoE body in a mailbox header with `counter`.
    fn mbx(counter: u8, coe: &[u8]) -> Vec<u8> {
        let mut v = MailboxHeader {
            length: coe.len() as u16,
            address: 0,
            channel: 0,
            priority: 0,
            kind: MailboxType::CoE,
            counter,
        }
        .to_bytes()
        .to_vec();
        v.extend_from_slice(coe);
        // The rest of SM0 is padding.
        v.resize(usize::from(MAILBOX_SIZE), 0);
        v
    }

    struct Client {
        counter: u8,
    }

    impl Client {
        fn next(&mut self) -> u8 {
            self.counter = if self.counter >= 7 {
                1
            } else {
                self.counter + 1
            };
            self.counter
        }

        /// One SDO exchange through the Application interface; the CoE part of the reply.
        fn exchange(
            &mut self,
            app: &mut dyn Application,
            world: &mut World,
            req: &[u8],
        ) -> Vec<u8> {
            let c = self.next();
            app.mailbox_write(&mbx(c, req), world);
            let r = app.next_mailbox_reply().expect("a reply").to_vec();
            app.mailbox_reply_taken();
            let h = MailboxHeader::parse(&r).unwrap();
            assert_eq!(h.kind, MailboxType::CoE);
            assert!(r.len() <= usize::from(MAILBOX_SIZE));
            r[6..6 + usize::from(h.length)].to_vec()
        }

        fn read(
            &mut self,
            app: &mut dyn Application,
            world: &mut World,
            index: u16,
            sub: u8,
        ) -> Result<Vec<u8>, u32> {
            let r = self.exchange(app, world, &client::upload(index, sub));
            if let Some(code) = client::abort_code(&r) {
                return Err(code);
            }
            if r[2] & 0x02 != 0 {
                return Ok(r[6..10 - usize::from((r[2] >> 2) & 3)].to_vec());
            }
            let n = u32::from_le_bytes([r[6], r[7], r[8], r[9]]) as usize;
            assert_eq!(
                r.len(),
                10 + n,
                "no upload a master makes here needs segments"
            );
            Ok(r[10..].to_vec())
        }

        fn write(
            &mut self,
            app: &mut dyn Application,
            world: &mut World,
            index: u16,
            sub: u8,
            data: &[u8],
        ) -> Result<(), u32> {
            let r = self.exchange(app, world, &client::download_expedited(index, sub, data));
            client::abort_code(&r).map_or(Ok(()), Err)
        }
    }

    fn to_op(app: &mut dyn Application) {
        app.request_state(AlState::Init, AlState::PreOp).unwrap();
        app.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
        app.request_state(AlState::SafeOp, AlState::Op).unwrap();
    }

    #[test]
    fn drive_sii_is_identical_for_all_joints_and_parses_back() {
        let w = drive_sii();
        let p = reader::parse(&w);
        assert!(p.checksum_ok);
        assert_eq!(
            (p.vendor, p.product, p.revision, p.serial),
            (VENDOR_ID, DRIVE_PRODUCT, REVISION, 0)
        );
        assert_eq!(p.strings[0], DRIVE_NAME);
        assert_eq!(p.protocols, MBX_PROTO_COE);
        assert_eq!(
            p.sms.iter().map(|s| s.4).collect::<Vec<_>>(),
            vec![1, 2, 3, 4]
        );
        assert_eq!(p.sms[2].1, 7);
        assert_eq!(p.sms[3].1, 15);
        assert_eq!(p.rx[0].2.iter().map(|e| e.2 as u32).sum::<u32>(), 56);
        assert_eq!(p.tx[0].2.iter().map(|e| e.2 as u32).sum::<u32>(), 120);
        // The SII describes the same mapping the OD serves.
        let d = Drive::new(3, 0.0).unwrap();
        assert_eq!(d.process_data_len(), (7, 15));
        for (pdo, assign) in [(&p.rx[0], 0x1600u16), (&p.tx[0], 0x1A00u16)] {
            for (i, e) in pdo.2.iter().enumerate() {
                let raw = d.od().value(d.od().slot(assign, i as u8 + 1).unwrap());
                assert_eq!(raw, mapping_entry(e.0, e.1, e.2));
            }
        }
        assert_eq!(drive_sii(), w);
    }

    #[test]
    fn ft_sii_has_no_outputs_sm_and_parses_back() {
        let p = reader::parse(&ft_sii());
        assert!(p.checksum_ok);
        assert_eq!((p.vendor, p.product), (VENDOR_ID, FT_PRODUCT));
        assert_eq!(p.strings[0], FT_NAME);
        assert_eq!(p.sms.iter().map(|s| s.4).collect::<Vec<_>>(), vec![1, 2, 4]);
        assert!(p.rx.is_empty());
        assert_eq!(p.tx[0].1, 2, "TxPDO on SM2");
        assert_eq!(p.fmmu[..2], [2, 3]);
        let s = ForceTorqueSensor::new(FtParams::default()).unwrap();
        assert_eq!(s.process_data_len(), (0, 28));
    }

    #[test]
    fn images_keep_to_the_bits_strict_decoders_accept() {
        // ethercrab aborts init on undefined bits (DESIGN §4); SOEM would use complete access
        // if CoE details bit 0x20 were set.
        for w in [drive_sii(), ft_sii()] {
            let p = reader::parse(&w);
            let g = &p.general;
            assert_eq!(g[11] & !0x1F, 0, "General flags");
            assert_eq!(g[5] & !0x1F, 0, "CoE details, complete access clear");
            assert_ne!(g[5] & COE_ENABLE_SDO, 0);
            assert!(g[6] <= 1 && g[7] <= 1, "FoE/EoE are booleans");
            assert_eq!(p.protocols & !0x3F, 0);
            for sm in &p.sms {
                assert_eq!(sm.3 & !0x0F, 0, "SM enable");
                assert!((1..=4).contains(&sm.4), "SM type");
            }
            assert!(p.fmmu.iter().all(|&f| f <= 3 || f == 0xFF));
            let name = &p.strings[usize::from(g[2]) - 1];
            assert!(
                name.len() <= 64 && name.starts_with("IAAC-"),
                "the order index names the device"
            );
            assert_eq!(g[2], g[3]);
            // Mailboxes as the SMs say, and big enough that no upload needs segments.
            assert_eq!(p.rx_mbx, (p.sms[0].0, p.sms[0].1));
            assert_eq!(p.tx_mbx, (p.sms[1].0, p.sms[1].1));
            assert_eq!(p.tx_mbx.1, 128);
        }
    }

    #[test]
    fn every_readable_object_uploads_in_one_reply() {
        let mut world = World::default();
        let mut c = Client { counter: 0 };
        let mut d = Drive::new(2, 0.0).unwrap();
        let mut s = ForceTorqueSensor::new(FtParams::default()).unwrap();
        let keys = |od: &ObjectDictionary| {
            od.entries()
                .iter()
                .filter(|e| e.access != Access::WriteOnly)
                .map(|e| (e.index, e.sub))
                .collect::<Vec<_>>()
        };
        let (kd, ks) = (keys(d.od()), keys(s.od()));
        assert!(kd.len() > 60 && ks.len() > 50);
        for (index, sub) in kd {
            // `read` asserts the reply is expedited or a complete normal upload.
            c.read(&mut d, &mut world, index, sub).unwrap();
        }
        for (index, sub) in ks {
            c.read(&mut s, &mut world, index, sub).unwrap();
        }
    }

    #[test]
    fn masters_read_identity_sm_types_and_mapping_by_expedited_sdo() {
        let mut world = World::default();
        let mut d = Drive::new(0, 0.0).unwrap();
        d.request_state(AlState::Init, AlState::PreOp).unwrap();
        let mut c = Client { counter: 0 };
        let u32v = |b: Vec<u8>| u32::from_le_bytes(b.try_into().unwrap());
        assert_eq!(
            u32v(c.read(&mut d, &mut world, 0x1018, 1).unwrap()),
            VENDOR_ID
        );
        assert_eq!(
            u32v(c.read(&mut d, &mut world, 0x1018, 2).unwrap()),
            DRIVE_PRODUCT
        );
        assert_eq!(
            u32v(c.read(&mut d, &mut world, 0x1000, 0).unwrap()),
            0x0002_0192
        );
        assert_eq!(
            c.read(&mut d, &mut world, 0x1008, 0).unwrap(),
            DRIVE_NAME.as_bytes()
        );
        // SOEM: 0x1C00 first, subindex 0 > 2.
        let n = c.read(&mut d, &mut world, 0x1C00, 0).unwrap()[0];
        assert!(n > 2);
        let types: Vec<u8> = (1..=n)
            .map(|s| c.read(&mut d, &mut world, 0x1C00, s).unwrap()[0])
            .collect();
        assert_eq!(types, vec![1, 2, 3, 4]);
        // ethercrab: 0x1C12/0x1C13 then the mapping entries, all expedited.
        let mut bits = 0;
        for assign in [0x1C12u16, 0x1C13] {
            let k = c.read(&mut d, &mut world, assign, 0).unwrap();
            assert_eq!(k.len(), 1);
            for s in 1..=k[0] {
                let pdo = u16::from_le_bytes(
                    c.read(&mut d, &mut world, assign, s)
                        .unwrap()
                        .try_into()
                        .unwrap(),
                );
                let m = c.read(&mut d, &mut world, pdo, 0).unwrap()[0];
                for e in 1..=m {
                    bits += u32v(c.read(&mut d, &mut world, pdo, e).unwrap()) & 0xFF;
                }
            }
        }
        assert_eq!(bits, 8 * (7 + 15));
        assert_eq!(
            c.read(&mut d, &mut world, 0x6091, 1).unwrap(),
            100u32.to_le_bytes(),
            "gear ratio 100:1"
        );
        assert_eq!(
            c.read(&mut d, &mut world, 0x608F, 1).unwrap(),
            (1u32 << 19).to_le_bytes()
        );
        assert_eq!(
            c.read(&mut d, &mut world, 0x6502, 0).unwrap(),
            0x80u32.to_le_bytes()
        );
        assert_eq!(
            c.read(&mut d, &mut world, 0x60C2, 2).unwrap(),
            [0xFD],
            "1 ms = 1·10^-3 s"
        );
        assert_eq!(c.read(&mut d, &mut world, 0x1234, 0), Err(abort::NO_OBJECT));
        assert_eq!(
            c.read(&mut d, &mut world, 0x6041, 1),
            Err(abort::NO_SUBINDEX)
        );
        assert_eq!(
            c.write(&mut d, &mut world, 0x6041, 0, &[0, 0]),
            Err(abort::READ_ONLY)
        );
        assert_eq!(
            c.write(&mut d, &mut world, 0x6060, 0, &[1]),
            Err(abort::VALUE_RANGE),
            "only CSP"
        );
        let wrist = Drive::new(5, 0.0).unwrap();
        assert_eq!(
            wrist.od().value(wrist.od().slot(0x6091, 1).unwrap()),
            50,
            "wrist 50:1"
        );
    }

    #[test]
    fn non_coe_and_non_sdo_messages_get_mailbox_errors() {
        let mut world = World::default();
        let mut d = Drive::new(0, 0.0).unwrap();
        let mut m = mbx(1, &[0, 0x80, 0, 0]); // CoE SDO information
        d.mailbox_write(&m, &mut world);
        let r = d.next_mailbox_reply().unwrap();
        assert_eq!(MailboxHeader::parse(r).unwrap().kind, MailboxType::Error);
        assert_eq!(
            u16::from_le_bytes([r[8], r[9]]),
            error_detail::SERVICE_NOT_SUPPORTED
        );
        d.mailbox_reply_taken();
        m[5] = 0x24; // FoE, counter 2
        d.mailbox_write(&m, &mut world);
        let r = d.next_mailbox_reply().unwrap();
        assert_eq!(
            u16::from_le_bytes([r[8], r[9]]),
            error_detail::UNSUPPORTED_PROTOCOL
        );
    }

    #[test]
    fn pdo_mapping_can_be_changed_in_preop_and_the_image_follows() {
        let mut world = World::default();
        let mut d = Drive::new(1, 0.0).unwrap();
        d.request_state(AlState::Init, AlState::PreOp).unwrap();
        let mut c = Client { counter: 0 };
        // Map only statusword and position actual.
        c.write(&mut d, &mut world, 0x1A00, 0, &[0]).unwrap();
        c.write(
            &mut d,
            &mut world,
            0x1A00,
            1,
            &(mapping_entry(0x6064, 0, 32) as u32).to_le_bytes(),
        )
        .unwrap();
        c.write(
            &mut d,
            &mut world,
            0x1A00,
            2,
            &(mapping_entry(0x6041, 0, 16) as u32).to_le_bytes(),
        )
        .unwrap();
        assert_eq!(
            c.write(
                &mut d,
                &mut world,
                0x1A00,
                3,
                &(mapping_entry(0x6040, 0, 16) as u32).to_le_bytes()
            ),
            Ok(())
        );
        assert_eq!(
            c.write(&mut d, &mut world, 0x1A00, 0, &[3]),
            Err(abort::CANNOT_MAP),
            "controlword is not a TxPDO object"
        );
        assert_eq!(
            d.process_data_len(),
            (7, 0),
            "nothing mapped while sub 0 is 0"
        );
        c.write(&mut d, &mut world, 0x1A00, 0, &[2]).unwrap();
        // The new length shows before SAFE-OP is asked for (the ESC checks the SMs against it).
        assert_eq!(d.process_data_len(), (7, 6));
        d.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
        assert_eq!(d.process_data_len(), (7, 6));
        let mut img = [0u8; 6];
        d.read_inputs(&mut img, &world);
        assert_eq!(i32::from_le_bytes(img[..4].try_into().unwrap()), 0);
        assert_eq!(u16::from_le_bytes([img[4], img[5]]) & 0x004F, 0x0040);
        // Writes to the mapping are refused outside PRE-OP.
        assert_eq!(
            c.write(&mut d, &mut world, 0x1A00, 0, &[0]),
            Err(abort::DEVICE_STATE)
        );
        assert_eq!(
            d.request_state(AlState::SafeOp, AlState::Bootstrap),
            Err(al_code::BOOTSTRAP_NOT_SUPPORTED)
        );
        assert_eq!(
            d.request_state(AlState::Init, AlState::Op),
            Err(al_code::INVALID_STATE_CHANGE)
        );
    }

    fn outputs(word: u16, target: i32, mode: i8) -> [u8; 7] {
        let mut o = [0u8; 7];
        o[..2].copy_from_slice(&word.to_le_bytes());
        o[2..6].copy_from_slice(&target.to_le_bytes());
        o[6] = mode as u8;
        o
    }

    struct Inputs {
        status: u16,
        position: i32,
        velocity: i32,
        mode: i8,
        error: u16,
    }

    fn inputs(d: &mut Drive, world: &World) -> Inputs {
        let mut i = [0u8; 15];
        d.read_inputs(&mut i, world);
        Inputs {
            status: u16::from_le_bytes([i[0], i[1]]),
            position: i32::from_le_bytes(i[2..6].try_into().unwrap()),
            velocity: i32::from_le_bytes(i[6..10].try_into().unwrap()),
            mode: i[12] as i8,
            error: u16::from_le_bytes([i[13], i[14]]),
        }
    }

    #[test]
    fn drive_enables_by_pdo_and_moves_in_csp_moving_the_world() {
        let mut world = World::default();
        let mut d = Drive::new(3, 0.1).unwrap();
        to_op(&mut d);
        let mut t = 0u64;
        d.advance(t, &mut world);
        let p0 = inputs(&mut d, &world).position;
        assert_eq!(
            p0,
            (0.1 * f64::from(COUNTS_PER_REV) / std::f64::consts::TAU).round() as i32
        );
        // Outputs in SAFE-OP are not obeyed.
        d.write_outputs(
            &outputs(command::SHUTDOWN, p0, 8),
            AlState::SafeOp,
            &mut world,
        );
        assert_eq!(inputs(&mut d, &world).status & 0x004F, 0x0040);
        for word in [
            command::SHUTDOWN,
            command::SWITCH_ON,
            command::ENABLE_OPERATION,
        ] {
            d.write_outputs(&outputs(word, p0, 8), AlState::Op, &mut world);
            t += 1_000_000;
            d.advance(t, &mut world);
        }
        let i = inputs(&mut d, &world);
        assert_eq!(i.status & 0x006F, 0x0027);
        assert_eq!(i.mode, 8);
        // Ramp 10 000 counts over 500 ms.
        for k in 0..1000 {
            let target = p0 + (k.min(500) * 20);
            d.write_outputs(
                &outputs(command::ENABLE_OPERATION, target, 8),
                AlState::Op,
                &mut world,
            );
            t += 1_000_000;
            d.advance(t, &mut world);
        }
        let i = inputs(&mut d, &world);
        assert!((i.position - (p0 + 10_000)).abs() <= 2, "{}", i.position);
        assert!(i.velocity.abs() < 100);
        assert_eq!(i.error, 0);
        let q = world.joint(3);
        assert!(
            (q - (0.1 + 10_000.0 * std::f64::consts::TAU / f64::from(COUNTS_PER_REV))).abs() < 1e-4
        );
        assert!(drive_enabled(&d));
    }

    #[test]
    fn watchdog_and_fault_hooks_stop_the_drive_with_codes() {
        let mut world = World::default();
        let mut d = Drive::new(0, 0.0).unwrap();
        to_op(&mut d);
        d.advance(0, &mut world);
        for word in [command::SHUTDOWN, command::ENABLE_OPERATION] {
            d.write_outputs(&outputs(word, 0, 8), AlState::Op, &mut world);
        }
        assert!(drive_enabled(&d));
        d.watchdog_expired(&mut world);
        d.advance(5_000_000, &mut world);
        let i = inputs(&mut d, &world);
        assert_eq!(i.status & 0x004F, 0x0008, "fault after the watchdog");
        assert_eq!(i.error, error_code::COMMUNICATION);
        // Fault reset through the PDO: rising edge of bit 7.
        d.write_outputs(&outputs(0, 0, 8), AlState::Op, &mut world);
        d.write_outputs(
            &outputs(command::FAULT_RESET, 0, 8),
            AlState::Op,
            &mut world,
        );
        assert_eq!(inputs(&mut d, &world).status & 0x004F, 0x0040);
        d.inject_fault(0x2310);
        let i = inputs(&mut d, &world);
        assert_eq!(i.error, 0x2310);
        assert_ne!(i.status & 0x0008, 0);
        // The reset bit is still high from before: no rising edge, no reset.
        d.write_outputs(
            &outputs(command::FAULT_RESET, 0, 8),
            AlState::Op,
            &mut world,
        );
        assert_eq!(d.model().state(), PowerState::Fault);
        // An encoder glitch shows in position actual.
        d.inject_encoder_glitch(1000, 1_000_000);
        assert_eq!(inputs(&mut d, &world).position, 1000);
        d.advance(7_000_000, &mut world);
        assert_eq!(inputs(&mut d, &world).position, 0);
        // Leaving OP makes the outputs safe.
        d.request_state(AlState::Op, AlState::PreOp).unwrap();
        assert_eq!(d.model().controlword(), 0);
    }

    #[test]
    fn ft_sensor_reads_by_pdo_and_tares_and_scales_by_sdo() {
        let mut world = World::default();
        let params = FtParams {
            bias: Vector6Ext::z(2.5),
            force_noise: 0.0,
            torque_noise: 0.0,
            ..FtParams::default()
        };
        let mut s = ForceTorqueSensor::new(params).unwrap();
        to_op(&mut s);
        s.request_state(AlState::Op, AlState::PreOp).unwrap();
        let mut c = Client { counter: 0 };
        s.advance(0, &mut world);
        let read = |s: &mut ForceTorqueSensor, world: &World| {
            let mut i = [0u8; 28];
            s.read_inputs(&mut i, world);
            let ch: Vec<i32> = (0..6)
                .map(|k| i32::from_le_bytes(i[4 * k..4 * k + 4].try_into().unwrap()))
                .collect();
            (
                ch,
                u16::from_le_bytes([i[24], i[25]]),
                u16::from_le_bytes([i[26], i[27]]),
            )
        };
        let (ch, status, counter) = read(&mut s, &world);
        assert_eq!(ch[2], 2500, "bias shows");
        assert_eq!((status, counter), (0, 1));
        c.write(&mut s, &mut world, 0x2010, 0, &[1]).unwrap();
        s.advance(1_000_000, &mut world);
        let (ch, status, counter) = read(&mut s, &world);
        assert_eq!(ch[2], 0);
        assert_eq!(status, 0, "a tared sensor is healthy");
        assert_eq!(
            c.read(&mut s, &mut world, 0x2012, 0).unwrap(),
            [1],
            "tare active"
        );
        assert_eq!(counter, 2);
        assert_eq!(
            c.read(&mut s, &mut world, 0x2010, 0),
            Err(abort::WRITE_ONLY)
        );
        assert_eq!(
            c.read(&mut s, &mut world, 0x2011, 3).unwrap(),
            2.5f32.to_bits().to_le_bytes()
        );
        c.write(&mut s, &mut world, 0x2010, 0, &[0]).unwrap();
        c.write(&mut s, &mut world, 0x2001, 0, &10_000u32.to_le_bytes())
            .unwrap();
        s.advance(2_000_000, &mut world);
        assert_eq!(read(&mut s, &world).0[2], 25_000);
        // The calibration matrix: invert z.
        c.write(
            &mut s,
            &mut world,
            0x2000,
            15,
            &(-1.0f32).to_bits().to_le_bytes(),
        )
        .unwrap();
        s.advance(3_000_000, &mut world);
        assert_eq!(read(&mut s, &world).0[2], -25_000);
        // 0x1C00 lists three SMs, the third inputs; 0x1C12 assigns the TxPDO.
        assert_eq!(c.read(&mut s, &mut world, 0x1C00, 0).unwrap(), [3]);
        assert_eq!(c.read(&mut s, &mut world, 0x1C00, 3).unwrap(), [4]);
        assert_eq!(
            c.read(&mut s, &mut world, 0x1C12, 1).unwrap(),
            0x1A00u16.to_le_bytes()
        );
        assert_eq!(
            c.read(&mut s, &mut world, 0x1008, 0).unwrap(),
            FT_NAME.as_bytes()
        );
        // Fault hooks.
        s.inject(FtFault::NanLike);
        s.advance(4_000_000, &mut world);
        let (ch, status, _) = read(&mut s, &world);
        assert_eq!(ch, vec![i32::MIN; 6]);
        assert_ne!(status & crate::ft::status::INVALID, 0);
    }

    /// The whole bus behind the ESCs: seven drives and the sensor, joints 0..3 of a gantry test
    /// arm with its tool tip at 0.3 m over a level surface at 0.299 m; joint 2 (z) is driven 3 mm
    /// down in CSP.
    /// Returns the sensor's input images, one per 1 ms cycle.
    fn press(seed: u64) -> Vec<[u8; 28]> {
        use crate::world::tests::Gantry;
        use crate::world::{Plane, Scene};
        let q0 = [0.2, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0];
        let scene = Scene::new(
            Box::new(Gantry { tool: 0.1 }),
            Box::new(Plane::level(0.299).unwrap()),
            27_000.0,
        )
        .unwrap();
        let mut world = World::new(scene, q0);
        let mut drives: Vec<Drive> = (0..7).map(|j| Drive::new(j, q0[j]).unwrap()).collect();
        let mut ft = ForceTorqueSensor::new(FtParams {
            seed,
            ..FtParams::default()
        })
        .unwrap();
        for d in drives.iter_mut() {
            to_op(d);
        }
        to_op(&mut ft);
        let k = f64::from(COUNTS_PER_REV) / std::f64::consts::TAU;
        let start = drives[2].model().position_actual();
        let mut images = Vec::new();
        for cycle in 0..1500u64 {
            let t = cycle * 1_000_000;
            for d in drives.iter_mut() {
                let p = if d.joint() == 2 {
                    // 3 mm over 300 ms, starting at 100 ms.
                    start - ((cycle.saturating_sub(100).min(300) as f64) * 1e-5 * k).round() as i32
                } else {
                    d.model().target()
                };
                let word = match cycle {
                    0 => command::SHUTDOWN,
                    1 => command::SWITCH_ON,
                    _ => command::ENABLE_OPERATION,
                };
                d.write_outputs(&outputs(word, p, 8), AlState::Op, &mut world);
                d.advance(t, &mut world);
            }
            ft.advance(t, &mut world);
            let mut img = [0u8; 28];
            ft.read_inputs(&mut img, &world);
            images.push(img);
        }
        images
    }

    fn fz(img: &[u8; 28]) -> f64 {
        f64::from(i32::from_le_bytes(img[8..12].try_into().unwrap())) / 1000.0
    }

    #[test]
    fn driving_the_arm_into_the_surface_changes_the_reading_with_the_right_sign() {
        let images = press(3);
        // Free space before the move: noise only.
        assert!(fz(&images[50]).abs() <= 0.2 + 1e-3);
        // 2 mm in (3 mm down from 1 mm above), pressing reads negative. The position servo (P
        // velocity loop, no integrator) yields under the load like a spring of stiffness
        // J·Kv·Kp in series with the surface, so the force is ke·ks/(ke + ks) · 2 mm.
        let p = JointParams::of_joint(2).unwrap();
        let ks = p.output_inertia() * p.velocity_gain * p.position_gain;
        let want = -27_000.0 * ks / (27_000.0 + ks) * 0.002;
        let end = fz(&images[1499]);
        assert!((end - want).abs() < 0.3, "{end} vs {want}");
        // The sample counter runs.
        let c = |i: &[u8; 28]| u16::from_le_bytes([i[26], i[27]]);
        assert_eq!(c(&images[1499]).wrapping_sub(c(&images[499])), 1000);
    }

    #[test]
    fn the_bus_is_deterministic_under_a_seed() {
        let a = press(11);
        assert_eq!(a, press(11));
        assert_ne!(a, press(12), "the noise follows the seed");
    }

    proptest::proptest! {
        /// Whatever a MainDevice writes into SM0, the devices never panic and every reply fits SM1.
        #[test]
        fn arbitrary_mailbox_messages_never_panic(msgs in proptest::collection::vec(proptest::collection::vec(proptest::prelude::any::<u8>(), 0..140), 1..8)) {
            let mut world = World::default();
            let mut d = Drive::new(0, 0.0).unwrap();
            let mut s = ForceTorqueSensor::new(FtParams::default()).unwrap();
            d.request_state(AlState::Init, AlState::PreOp).unwrap();
            for m in &msgs {
                for app in [&mut d as &mut dyn Application, &mut s] {
                    app.mailbox_write(m, &mut world);
                    while let Some(r) = app.next_mailbox_reply() {
                        proptest::prop_assert!(r.len() <= usize::from(MAILBOX_SIZE));
                        app.mailbox_reply_taken();
                    }
                }
            }
        }
    }

    #[test]
    fn the_arm_bus_has_eight_devices_and_routes_faults() {
        let mut bus = arm_devices([0.0; 7], FtParams::default()).unwrap();
        assert_eq!(bus.len(), 8);
        assert!(bus[..7].iter().all(|d| d.sii() == drive_sii()));
        assert_eq!(bus[7].sii(), ft_sii());
        assert_eq!(bus[0].process_data_len(), (7, 15));
        assert_eq!(bus[7].process_data_len(), (0, 28));
        assert!(bus[4].inject(AppFault::DriveFault { code: 0x7500 }));
        assert!(!bus[4].inject(AppFault::Sensor(FtFault::NanLike)));
        assert!(bus[7].inject(AppFault::Sensor(FtFault::Saturated)));
        assert!(!bus[7].inject(AppFault::EncoderGlitch {
            offset: 1,
            duration_ns: 1
        }));
        let ArmDevice::Drive(d) = &bus[4] else {
            panic!()
        };
        assert_eq!(d.model().error_code(), 0x7500);
        let ArmDevice::Sensor(s) = &bus[7] else {
            panic!()
        };
        assert_eq!(s.model().fault(), FtFault::Saturated);
        // The same hook through the trait object the ESC holds.
        let app: &mut dyn Application = &mut bus[2];
        assert!(app.inject_fault(AppFault::EncoderGlitch {
            offset: 77,
            duration_ns: 1_000_000
        }));
        let ArmDevice::Drive(d) = &bus[2] else {
            panic!()
        };
        assert_eq!(d.model().position_actual(), 77);
        // Power loss: the drive reboots clean (no fault, switch on disabled), joint unmoved.
        bus[4].power_on();
        let ArmDevice::Drive(d) = &bus[4] else {
            panic!()
        };
        assert_eq!((d.model().error_code(), d.al_state()), (0, AlState::Init));
        assert_eq!(d.model().state(), PowerState::SwitchOnDisabled);
        bus[7].power_on();
        let ArmDevice::Sensor(s) = &bus[7] else {
            panic!()
        };
        assert_eq!(s.model().fault(), FtFault::None);
        fn is_send<T: Send>() {}
        is_send::<ArmDevice>();
        is_send::<World>();
    }

    #[test]
    fn the_paper_arm_driven_into_the_surface_by_its_elbow_reads_the_contact() {
        use crate::world::{ArmModel, Jacobian, Plane, Scene, paper_arm};
        let arm = paper_arm(0.05).unwrap();
        let mut q0 = [0.0; 7];
        for (i, d) in iaac_core::kinematics::PAPER_POSE_DEG.iter().enumerate() {
            q0[i] = d.to_radians();
        }
        let tip = arm.tcp(&q0).translation.vector;
        let mut jac = Jacobian::zeros();
        ArmModel::jacobian_mut(&arm, &q0, &mut jac);
        // The elbow move that lowers the tip by 3 mm (to first order).
        let dq = -0.003 / jac[(2, 3)];
        let scene = Scene::new(
            Box::new(arm),
            Box::new(Plane::level(tip.z - 0.001).unwrap()),
            27_000.0,
        )
        .unwrap();
        let mut world = World::new(scene, q0);
        let mut bus = arm_devices(
            q0,
            FtParams {
                seed: 5,
                ..FtParams::default()
            },
        )
        .unwrap();
        for d in bus.iter_mut() {
            to_op(d);
        }
        let k = f64::from(COUNTS_PER_REV) / std::f64::consts::TAU;
        let mut fz_counts = 0;
        for cycle in 0..1500u64 {
            let t = cycle * 1_000_000;
            for dev in bus.iter_mut() {
                if let ArmDevice::Drive(d) = dev {
                    let j = d.joint();
                    let ramp = (cycle.saturating_sub(100).min(400) as f64) / 400.0;
                    let q = q0[j] + if j == 3 { dq * ramp } else { 0.0 };
                    let word = match cycle {
                        0 => command::SHUTDOWN,
                        1 => command::SWITCH_ON,
                        _ => command::ENABLE_OPERATION,
                    };
                    d.write_outputs(
                        &outputs(word, (q * k).round() as i32, 8),
                        AlState::Op,
                        &mut world,
                    );
                }
                dev.advance(t, &mut world);
            }
            let mut img = [0u8; 28];
            bus[7].read_inputs(&mut img, &world);
            fz_counts = i32::from_le_bytes(img[8..12].try_into().unwrap());
            if cycle == 90 {
                assert!(fz_counts.abs() <= 200, "free space: {fz_counts}");
            }
        }
        let fz = f64::from(fz_counts) / 1000.0;
        let felt = 27_000.0 * world.penetration();
        // Pressing reads negative; the reading is the contact the world computes (± noise); the
        // joints are stiff enough that most of the 2 mm commanded goes into the surface.
        assert!(fz < -40.0, "{fz}");
        assert!((fz + felt).abs() < 0.3, "{fz} vs {felt}");
        assert!(felt < 54.5);
        for dev in &bus[..7] {
            let ArmDevice::Drive(d) = dev else {
                unreachable!()
            };
            assert_eq!(
                d.model().state(),
                PowerState::OperationEnabled,
                "no following error"
            );
        }
    }

    mod alloc_count {
        //! A counting global allocator for this test binary: counts the allocations of the
        //! thread that switched counting on, so parallel tests do not disturb it.
        use std::alloc::{GlobalAlloc, Layout, System};
        use std::cell::Cell;

        pub struct Counting;

        thread_local! {
            static ON: Cell<bool> = const { Cell::new(false) };
            static COUNT: Cell<u64> = const { Cell::new(0) };
        }

        // SAFETY: defers to the system allocator; the counters are thread-local Cells with const
        // initialisers, which never allocate.
        unsafe impl GlobalAlloc for Counting {
            unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
                if ON.with(Cell::get) {
                    COUNT.with(|c| c.set(c.get() + 1));
                }
                // SAFETY: same contract as ours.
                unsafe { System.alloc(layout) }
            }
            unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
                // SAFETY: same contract as ours.
                unsafe { System.dealloc(ptr, layout) }
            }
        }

        #[global_allocator]
        static GLOBAL: Counting = Counting;

        /// Allocations made by `f` on this thread.
        pub fn count(f: impl FnOnce()) -> u64 {
            COUNT.with(|c| c.set(0));
            ON.with(|o| o.set(true));
            f();
            ON.with(|o| o.set(false));
            COUNT.with(Cell::get)
        }
    }

    #[test]
    fn the_cyclic_path_and_the_sdo_server_do_not_allocate() {
        use crate::world::{Plane, Scene, paper_arm};
        let q0 = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let scene = Scene::new(
            Box::new(paper_arm(0.05).unwrap()),
            Box::new(Plane::level(0.0).unwrap()),
            27_000.0,
        )
        .unwrap();
        let mut world = World::new(scene, q0);
        let mut bus = arm_devices(q0, FtParams::default()).unwrap();
        for d in bus.iter_mut() {
            to_op(d);
        }
        let mut out = outputs(command::SHUTDOWN, 0, 8);
        let mut inp = [0u8; 28];
        let req = mbx(1, &client::upload(0x6064, 0));
        let req2 = mbx(
            2,
            &client::download_expedited(0x6065, 0, &5000u32.to_le_bytes()),
        );
        let n = alloc_count::count(|| {
            for cycle in 0..200u64 {
                for (i, dev) in bus.iter_mut().enumerate() {
                    if i < 7 {
                        out[..2].copy_from_slice(&command::ENABLE_OPERATION.to_le_bytes());
                        dev.write_outputs(&out, AlState::Op, &mut world);
                    }
                    dev.advance(cycle * 1_000_000, &mut world);
                    let len = dev.process_data_len().1;
                    dev.read_inputs(&mut inp[..len], &world);
                }
                let m = if cycle % 2 == 0 { &req } else { &req2 };
                bus[3].mailbox_write(m, &mut world);
                bus[3].mailbox_reply_taken();
            }
        });
        assert_eq!(n, 0, "allocations in 200 cycles of the whole bus");
        // The counter does count.
        assert_eq!(
            alloc_count::count(|| drop(std::hint::black_box(vec![1u8; 10]))),
            1
        );
    }

    /// A small helper for wrenches in tests.
    struct Vector6Ext;
    impl Vector6Ext {
        fn z(fz: f64) -> iaac_core::Vector6 {
            iaac_core::Vector6::new(0.0, 0.0, fz, 0.0, 0.0, 0.0)
        }
    }
}
