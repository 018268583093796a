//! Bring-up of the arm's bus to OP with ethercrab as the MainDevice.
//!
//! 1. Discovery ([`MainDevice::init_single_group`]): every SubDevice to PRE-OP.
//! 2. Identity ([`check_identities`]): the line must hold the configured number of drives
//!    (vendor/product from [`BusConfig`]) and one F/T sensor; anything else is refused by
//!    position, name and identity.
//! 3. PRE-OP configuration by SDO ([`configure_pre_op`]): each drive gets CSP (0x6060 = 8) and
//!    the interpolation period (0x60C2:01 value, :02 power of ten, equal to the cycle period); the
//!    PDO mapping is read back from every device (0x1C12/0x1C13, then 0x16xx/0x1Axx — the same
//!    objects ethercrab reads to lay the image out), and so are the scales: position counts per
//!    output turn from 0x608F and 0x6091, the sensor's counts per N and per N·m from 0x2001/0x2002.
//! 4. Distributed clocks ([`SyncMode::Dc`], the default): every drive must support DC (else a
//!    refusal naming it); SYNC0 on every drive (`set_dc_sync`), then with the process image mapped
//!    `configure_dc_sync` (SYNC0 every period, starting [`DC_START_DELAY_PERIODS`] periods on,
//!    the exchange the configured shift after each edge). The drives select DC mode from their
//!    sync unit; 0x1C32:01 read back must say so (the classic "CSP does not move" of a drive left
//!    in free run).
//! 5. SAFE-OP (ethercrab maps the process image), checked against the mapping read in 3.
//! 6. OP with `request_into_op` and a `tx_rx` loop sending valid outputs (controlword 0, target
//!    = actual position, CSP) until every device reports OP (drives refuse OP on invalid outputs).
//!
//! Every failure is a typed [`Error`] naming the device and the value.

use std::time::Duration;

use ethercrab::subdevice_group::{CycleInfo, DcConfiguration, HasDc, NoDc, Op, PreOp, SafeOp};
use ethercrab::{
    DcSync, DefaultLock, MainDevice, RegisterAddress, SubDeviceGroup, SubDevicePdi, SubDeviceRef,
    SubDeviceState,
};
use iaac_proto::ethercat::{
    ERROR_SETTINGS, SM_OUTPUT_PARAMETER, error_settings, sm_parameter, sync_type,
};

use crate::Error;
use crate::bus::{CycleOutcome, LinkDriver, Stalled};
pub use crate::dc::SyncMode;
use crate::pdi::{DriveLayout, Mapping, PdoEntry, Scales, SensorLayout};
use crate::refusal::Roster;

/// Largest number of SubDevices the engine's group holds.
pub const MAX_SUBDEVICES: usize = 16;
/// Size of the group's process image, bytes.
pub const PDI_LEN: usize = 512;

/// The group in PRE-OP, as discovery leaves it.
pub type PreOpGroup = SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, PreOp>;
/// The group in OP, free-running.
pub type FreeRunGroup = SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, Op, NoDc>;
/// The group in OP, DC-synchronous.
pub type DcGroup = SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, Op, HasDc>;
/// One SubDevice of the group in OP, with its process image.
pub type OpSubDevice<'md, 'g> = SubDeviceRef<'md, SubDevicePdi<'g, PDI_LEN, DefaultLock>>;

/// SYNC0 starts this many periods after `configure_dc_sync` read the system time (time for
/// the remaining configuration frames), at least [`DC_START_DELAY_MIN_NS`].
pub const DC_START_DELAY_PERIODS: u64 = 20;
/// The shortest delay before the first SYNC0, ns.
pub const DC_START_DELAY_MIN_NS: u64 = 10_000_000;
/// FRMWs of ethercrab's static drift compensation at discovery when DC is used.
pub const DC_STATIC_SYNC_ITERATIONS: u32 = 2_000;

/// The group in OP, in either sync mode.
pub enum OpGroup {
    /// Free run.
    FreeRun(FreeRunGroup),
    /// DC-synchronous.
    Dc(DcGroup),
}

/// One exchange's result: the working counter, whether every device is in OP, and in DC mode
/// the reference clock's system time as the frame passed it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exchanged {
    /// The LRW's working counter.
    pub working_counter: u16,
    /// Every device reported OP.
    pub all_op: bool,
    /// DC system time of the reference clock (DC mode only).
    pub dc_system_time: Option<u64>,
}

impl OpGroup {
    /// The sync mode.
    pub fn sync(&self) -> SyncMode {
        match self {
            OpGroup::FreeRun(_) => SyncMode::FreeRun,
            OpGroup::Dc(_) => SyncMode::Dc,
        }
    }

    /// The SubDevice at group index `index`.
    pub fn subdevice<'md, 'g>(
        &'g self,
        md: &'md MainDevice<'md>,
        index: usize,
    ) -> Result<OpSubDevice<'md, 'g>, ethercrab::error::Error> {
        match self {
            OpGroup::FreeRun(g) => g.subdevice(md, index),
            OpGroup::Dc(g) => g.subdevice(md, index),
        }
    }

    /// One process-data exchange (`tx_rx`, or `tx_rx_dc` with the system time in DC mode).
    pub async fn exchange(
        &self,
        md: &MainDevice<'_>,
    ) -> Result<Exchanged, ethercrab::error::Error> {
        match self {
            OpGroup::FreeRun(g) => g.tx_rx(md).await.map(|r| Exchanged {
                working_counter: r.working_counter,
                all_op: r.all_op(),
                dc_system_time: None,
            }),
            OpGroup::Dc(g) => g.tx_rx_dc(md).await.map(|r| {
                let CycleInfo { dc_system_time, .. } = r.extra;
                Exchanged {
                    working_counter: r.working_counter,
                    all_op: r.all_op(),
                    dc_system_time: Some(dc_system_time),
                }
            }),
        }
    }
}

/// The identities of the iaac arm's devices (the ones the emulator's devices carry):
/// vendor id, the joint drive's and the F/T sensor's product codes.
pub use iaac_proto::identity::{
    DRIVE_PRODUCT as IAAC_DRIVE_PRODUCT, FT_PRODUCT as IAAC_FT_PRODUCT, VENDOR_ID as IAAC_VENDOR,
};

/// What the bus must hold.
#[derive(Debug, Clone, Copy)]
pub struct BusConfig {
    /// Vendor id of the drives.
    pub drive_vendor: u32,
    /// Product code of the drives.
    pub drive_product: u32,
    /// Vendor id of the F/T sensor.
    pub sensor_vendor: u32,
    /// Product code of the F/T sensor.
    pub sensor_product: u32,
    /// Real-time budget for each of discovery, PRE-OP configuration and SAFE-OP, ms.
    pub step_timeout_ms: u64,
    /// Cycles of valid outputs allowed for every device to reach OP.
    pub op_timeout_cycles: u32,
    /// ethercrab's time-outs; `None` picks them by transport: [`BusConfig::raw_socket_timeouts`]
    /// on a network card; on an in-process link, seconds for everything that waits on a reply (a reply there is
    /// immediate, so a time-out only ever measures the host's scheduling, and a 10 ms EEPROM
    /// time-out flakes on a loaded 2-core machine).
    pub timeouts: Option<ethercrab::Timeouts>,
    /// How the drives are synchronised.
    pub sync: SyncMode,
    /// DC mode: where the exchange reaches the drives, as a fraction of the period after a
    /// SYNC0 edge (so `1 − dc_shift` of a period before the edge that applies it), 0.05 to 0.95.
    pub dc_shift: f64,
    /// DC mode: the sync error counter limit written to every drive (0x10F1:02).
    pub sync_error_limit: u16,
    /// Whether the DC system time starts from the host's `CLOCK_MONOTONIC` (a network card),
    /// or from 0 with the link's own time (an in-process link, whose time the engine advances:
    /// a run on it stays deterministic).
    pub host_epoch: bool,
}

/// The default [`BusConfig::dc_shift`]: the exchange a quarter period after SYNC0, so a
/// wake-up may come up to three quarters of a period late before the drives miss its data.
pub const DEFAULT_DC_SHIFT: f64 = 0.25;

/// How long bring-up waits for a SubDevice's EEPROM to finish a read on a network card (ethercrab's
/// default is 10 ms, SOEM's 20 ms). An ESC reads its I2C EEPROM in well under a millisecond, but
/// each busy poll is a frame round trip, and a host that stalls either end of the line for
/// longer than ethercrab's 10 ms (a loaded VM: 9.6 ms wake-up latency measured with cyclictest)
/// failed discovery with `timeout: EEPROM`. Bring-up is not time-critical.
pub const EEPROM_TIMEOUT: Duration = Duration::from_millis(100);

impl BusConfig {
    /// How long a state transition may take: the step budget, at most 5 s.
    pub fn state_transition(&self) -> Duration {
        Duration::from_millis(self.step_timeout_ms.min(5_000))
    }

    /// ethercrab's time-outs on a network card: its defaults, with state transitions within
    /// [`BusConfig::state_transition`] and the EEPROM given [`EEPROM_TIMEOUT`]. A configured PDU
    /// time-out replaces only the `pdu` of these.
    pub fn raw_socket_timeouts(&self) -> ethercrab::Timeouts {
        ethercrab::Timeouts {
            state_transition: self.state_transition(),
            eeprom: EEPROM_TIMEOUT,
            ..ethercrab::Timeouts::default()
        }
    }
}

impl Default for BusConfig {
    /// The iaac arm (seven drives then the sensor, identities as ecat-sim defines them), 10 s per
    /// step, 5000 cycles to OP.
    fn default() -> Self {
        Self {
            drive_vendor: IAAC_VENDOR,
            drive_product: IAAC_DRIVE_PRODUCT,
            sensor_vendor: IAAC_VENDOR,
            sensor_product: IAAC_FT_PRODUCT,
            step_timeout_ms: 10_000,
            op_timeout_cycles: 5_000,
            timeouts: None,
            sync: SyncMode::Dc,
            dc_shift: DEFAULT_DC_SHIFT,
            sync_error_limit: DEFAULT_SYNC_ERROR_LIMIT,
            host_epoch: true,
        }
    }
}

/// The bus after bring-up: where each device sits and how to read it.
#[derive(Debug, Clone)]
pub struct BusLayout {
    /// Group index of each joint's drive, joint 0 first.
    pub drive_index: [usize; crate::JOINTS],
    /// Group index of the F/T sensor.
    pub sensor_index: usize,
    /// Each joint's image layout.
    pub drives: [DriveLayout; crate::JOINTS],
    /// The sensor's image layout.
    pub sensor: SensorLayout,
    /// Unit scales read by SDO.
    pub scales: Scales,
    /// The working counter of a healthy cycle: 3 per device with inputs and outputs, 1 per
    /// device with inputs only (ethercrab's `tx_rx` does not check it; the cycle does).
    pub expected_wkc: u16,
    /// The interpolation period written to 0x60C2 (value, power of ten).
    pub interpolation: (u8, i8),
    /// DC mode: the exchange's shift after SYNC0, ns, and the largest |system time difference|
    /// (0x092C) of the drives once in OP, ns.
    pub dc: Option<DcBringUp>,
}

/// What bring-up left the distributed clocks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DcBringUp {
    /// The exchange's place after SYNC0, ns.
    pub shift_ns: u64,
    /// Largest |0x092C| of the drives after reaching OP, ns.
    pub difference_max_ns: u64,
}

/// The value of a system time difference register (0x092C: bit 31 set when the local copy is
/// ahead, the magnitude in bits 0–30), ns.
pub fn system_time_difference_ns(raw: u32) -> i64 {
    let mag = i64::from(raw & 0x7FFF_FFFF);
    if raw & 0x8000_0000 != 0 { -mag } else { mag }
}

fn bus_error(during: &'static str, e: ethercrab::error::Error) -> Error {
    Error::Bus {
        during,
        detail: e.to_string(),
    }
}

fn stalled(why: Stalled, state: &'static str, ms: u64) -> Error {
    match why {
        Stalled::Budget => Error::StateTimeout {
            state,
            waited_ms: ms,
            detail: why.to_string(),
        },
        Stalled::FrameLost => Error::Bus {
            during: state,
            detail: why.to_string(),
        },
    }
}

/// The powers of ten 0x60C2 writes a period in (its index), coarsest first: 1 ms to 1 µs.
const INTERPOLATION_INDICES: [i8; 4] = [-3, -4, -5, -6];

/// Longest period 0x60C2 expresses, ns: 255 × 1 ms.
pub const MAX_INTERPOLATION_PERIOD_NS: u64 = 255 * 1_000_000;

fn interpolation_unit_ns(index: i8) -> u64 {
    10u64.pow((9 + i32::from(index)) as u32)
}

/// The 0x60C2 encoding (value × 10^index s) of `period_ns`, the coarsest exact one.
///
/// # Errors
/// [`Error::OutOfRange`] naming `period_ns` when no value 1–255 with index −3 to −6 is exact.
pub fn interpolation_period(period_ns: u64) -> crate::Result<(u8, i8)> {
    for index in INTERPOLATION_INDICES {
        let unit = interpolation_unit_ns(index);
        if period_ns.is_multiple_of(unit) && (1..=255).contains(&(period_ns / unit)) {
            return Ok(((period_ns / unit) as u8, index));
        }
    }
    Err(Error::Core(iaac_core::Error::OutOfRange {
        parameter: "period_ns",
        value: period_ns as f64,
        allowed: "a period that 0x60C2 can express exactly (1-255 × 10^-3..10^-6 s)",
    }))
}

/// The periods nearest `period_ns` that 0x60C2 expresses exactly: the longest one shorter than
/// it and the shortest one longer (`None` beyond 1 µs or 255 ms).
pub fn nearest_interpolation_periods(period_ns: u64) -> (Option<u64>, Option<u64>) {
    let periods = INTERPOLATION_INDICES
        .into_iter()
        .flat_map(|index| (1..=255u64).map(move |v| v * interpolation_unit_ns(index)));
    let (mut shorter, mut longer) = (None, None::<u64>);
    for p in periods {
        if p < period_ns {
            shorter = shorter.max(Some(p));
        } else if p > period_ns {
            longer = Some(longer.map_or(p, |l| l.min(p)));
        }
    }
    (shorter, longer)
}

/// Discovery: every SubDevice to PRE-OP.
///
/// # Errors
/// [`Error::Bus`] (discovery failed) or [`Error::StateTimeout`].
pub fn discover(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    config: &BusConfig,
) -> crate::Result<PreOpGroup> {
    let now = if config.host_epoch {
        crate::clock::monotonic_ns
    } else {
        link_epoch
    };
    driver
        .block_on(
            md.init_single_group::<MAX_SUBDEVICES, PDI_LEN>(now),
            Duration::from_millis(config.step_timeout_ms),
        )
        .map_err(|why| match why {
            // A frame without a reply during discovery: nothing answers on this interface.
            Stalled::FrameLost => Error::Bus {
                during: "discovery",
                detail: why.to_string(),
            },
            Stalled::Budget => stalled(why, "PRE-OP", config.step_timeout_ms),
        })?
        .map_err(|e| bus_error("discovery", e))
}

/// The DC epoch of an in-process link: its time starts at 0 with the emulator's.
fn link_epoch() -> u64 {
    0
}

/// The role a device must have, for messages.
fn role_name(joint: Option<usize>) -> String {
    joint.map_or_else(
        || "force/torque sensor".into(),
        |j| format!("drive of joint {}", j + 1),
    )
}

/// Checks the identities: `JOINTS` drives then the sensor, in line order. Returns the group
/// index of each drive and of the sensor.
///
/// # Errors
/// [`Error::DeviceCount`] or [`Error::WrongIdentity`] naming the position and what was found.
pub fn check_identities(
    group: &PreOpGroup,
    md: &MainDevice<'_>,
    config: &BusConfig,
) -> crate::Result<([usize; crate::JOINTS], usize)> {
    let expected = crate::JOINTS + 1;
    if group.len() != expected {
        return Err(Error::DeviceCount {
            found: group.len(),
            expected,
        });
    }
    let mut drives = [0; crate::JOINTS];
    for (i, sd) in group.iter(md).enumerate() {
        let id = sd.identity();
        let joint = (i < crate::JOINTS).then_some(i);
        let (v, p) = if joint.is_some() {
            (config.drive_vendor, config.drive_product)
        } else {
            (config.sensor_vendor, config.sensor_product)
        };
        if id.vendor_id != v || id.product_id != p {
            return Err(Error::WrongIdentity {
                position: i,
                name: sd.name().to_string(),
                role: role_name(joint),
                vendor: id.vendor_id,
                product: id.product_id,
                expected_vendor: v,
                expected_product: p,
            });
        }
        if let Some(j) = joint {
            drives[j] = i;
        }
    }
    Ok((drives, crate::JOINTS))
}

/// Reads `index:sub` as `T`, naming the device on failure.
async fn read<T>(
    sd: &ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    device: &str,
    index: u16,
    sub: u8,
) -> crate::Result<T>
where
    T: ethercrab::EtherCrabWireReadSized,
{
    sd.sdo_read::<T>(index, sub).await.map_err(|e| Error::Sdo {
        device: device.to_string(),
        access: "read",
        index,
        sub,
        detail: e.to_string(),
    })
}

/// Writes `value` to `index:sub`, naming the device on failure.
async fn write<T>(
    sd: &ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    device: &str,
    index: u16,
    sub: u8,
    value: T,
) -> crate::Result<()>
where
    T: ethercrab::EtherCrabWireWrite,
{
    sd.sdo_write(index, sub, value)
        .await
        .map_err(|e| Error::Sdo {
            device: device.to_string(),
            access: "write",
            index,
            sub,
            detail: e.to_string(),
        })
}

/// Reads a device's PDO mapping: for SM2 and SM3 the assignment (0x1C12/0x1C13; an object the
/// device does not have is skipped), then each assigned PDO's entries. 0x16xx are outputs,
/// 0x1Axx inputs.
async fn read_mapping(
    sd: &ethercrab::SubDeviceRef<'_, &ethercrab::SubDevice>,
    device: &str,
) -> crate::Result<Mapping> {
    let mut mapping = Mapping::default();
    for assign in [0x1C12u16, 0x1C13] {
        let Ok(count) = sd.sdo_read::<u8>(assign, 0).await else {
            continue;
        };
        for k in 1..=count {
            let pdo: u16 = read(sd, device, assign, k).await?;
            let n: u8 = read(sd, device, pdo, 0).await?;
            let list = match pdo {
                0x1600..=0x17FF => &mut mapping.outputs,
                0x1A00..=0x1BFF => &mut mapping.inputs,
                other => {
                    return Err(Error::BadDeviceValue {
                        device: device.to_string(),
                        what: format!("PDO assigned in {assign:#06x}:{k}"),
                        value: i64::from(other),
                        allowed: "0x1600-0x17ff or 0x1a00-0x1bff",
                    });
                }
            };
            for j in 1..=n {
                let raw: u32 = read(sd, device, pdo, j).await?;
                list.push(PdoEntry::from_raw(raw));
            }
        }
    }
    Ok(mapping)
}

/// What PRE-OP configuration learned.
#[derive(Debug, Clone)]
pub struct PreOpInfo {
    /// Each joint's layout.
    pub drives: [DriveLayout; crate::JOINTS],
    /// The sensor's layout.
    pub sensor: SensorLayout,
    /// The scales.
    pub scales: Scales,
    /// The interpolation period written.
    pub interpolation: (u8, i8),
}

fn positive_u32(device: &str, what: &str, v: u32) -> crate::Result<f64> {
    if v == 0 {
        return Err(Error::BadDeviceValue {
            device: device.to_string(),
            what: what.to_string(),
            value: 0,
            allowed: "a value > 0",
        });
    }
    Ok(f64::from(v))
}

/// PRE-OP configuration of every device by SDO (step 3 of the module docs).
///
/// # Errors
/// [`Error::Sdo`] (an abort or mailbox failure, naming the device, object and abort),
/// [`Error::BadDeviceValue`] (a mapping without a required object, a zero scale).
pub async fn configure_pre_op(
    group: &PreOpGroup,
    md: &MainDevice<'_>,
    drive_index: &[usize; crate::JOINTS],
    sensor_index: usize,
    period_ns: u64,
) -> crate::Result<PreOpInfo> {
    let interpolation = interpolation_period(period_ns)?;
    let mut drives = Vec::with_capacity(crate::JOINTS);
    let mut counts_per_rad = [0.0; crate::JOINTS];
    for (j, &i) in drive_index.iter().enumerate() {
        let name = role_name(Some(j));
        let sd = group
            .subdevice(md, i)
            .map_err(|e| bus_error("pre-op configuration", e))?;
        write(&sd, &name, 0x6060, 0, crate::pdi::MODE_CSP).await?;
        let mode: i8 = read(&sd, &name, 0x6060, 0).await?;
        if mode != crate::pdi::MODE_CSP {
            return Err(Error::BadDeviceValue {
                device: name,
                what: "modes of operation 0x6060 after writing CSP".into(),
                value: i64::from(mode),
                allowed: "8 (cyclic synchronous position)",
            });
        }
        write(&sd, &name, 0x60C2, 1, interpolation.0).await?;
        write(&sd, &name, 0x60C2, 2, interpolation.1).await?;
        let increments: u32 = read(&sd, &name, 0x608F, 1).await?;
        let enc_revs: u32 = read(&sd, &name, 0x608F, 2).await?;
        let motor_revs: u32 = read(&sd, &name, 0x6091, 1).await?;
        let shaft_revs: u32 = read(&sd, &name, 0x6091, 2).await?;
        // Increments per motor turn × motor turns per shaft turn = counts per output turn.
        let per_turn = positive_u32(&name, "0x608f:01 encoder increments", increments)?
            / positive_u32(&name, "0x608f:02 motor revolutions", enc_revs)?
            * positive_u32(&name, "0x6091:01 motor revolutions", motor_revs)?
            / positive_u32(&name, "0x6091:02 shaft revolutions", shaft_revs)?;
        counts_per_rad[j] = per_turn / std::f64::consts::TAU;
        let mapping = read_mapping(&sd, &name).await?;
        drives.push(DriveLayout::from_mapping(&name, &mapping)?);
    }
    let name = role_name(None);
    let sd = group
        .subdevice(md, sensor_index)
        .map_err(|e| bus_error("pre-op configuration", e))?;
    let per_n: u32 = read(&sd, &name, 0x2001, 0).await?;
    let per_nm: u32 = read(&sd, &name, 0x2002, 0).await?;
    let mapping = read_mapping(&sd, &name).await?;
    let sensor = SensorLayout::from_mapping(&name, &mapping)?;
    let drives: [DriveLayout; crate::JOINTS] = drives.try_into().map_err(|_| Error::Thread {
        detail: "internal: drive layouts".into(),
    })?;
    Ok(PreOpInfo {
        drives,
        sensor,
        scales: Scales {
            counts_per_rad,
            counts_per_newton: positive_u32(&name, "0x2001 counts per N", per_n)?,
            counts_per_newton_metre: positive_u32(&name, "0x2002 counts per N·m", per_nm)?,
        },
        interpolation,
    })
}

/// Brings the bus from discovery to OP (steps 1–6 of the module docs). `period_ns` is the
/// cycle period (written as the interpolation period, SYNC0's period in DC mode; each OP-wait
/// cycle advances the link's time by it).
///
/// # Errors
/// Any of the typed bring-up errors; the bus is left where it stopped (the caller drops it).
pub fn bring_up(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    config: &BusConfig,
    period_ns: u64,
) -> crate::Result<(OpGroup, BusLayout)> {
    let budget = Duration::from_millis(config.step_timeout_ms);
    let mut group = discover(driver, md, config)?;
    let (drive_index, sensor_index) = check_identities(&group, md, config)?;
    let info = driver
        .block_on(
            configure_pre_op(&group, md, &drive_index, sensor_index, period_ns),
            budget,
        )
        .map_err(|why| stalled(why, "PRE-OP", config.step_timeout_ms))??;
    let roster = Roster::new(&group, md, |i| {
        role_name(drive_index.iter().position(|&d| d == i))
    });
    // A state not reached: the devices that refused it, by their AL status codes, else
    // ethercrab's error.
    let safe_op = |driver: &mut LinkDriver<'_>, e: ethercrab::error::Error| Error::StateTimeout {
        state: "SAFE-OP",
        waited_ms: config.step_timeout_ms,
        detail: driver
            .block_on(roster.refusals(md), budget)
            .ok()
            .flatten()
            .unwrap_or_else(|| e.to_string()),
    };
    let at = Placement {
        drive_index,
        sensor_index,
        period_ns,
    };
    match config.sync {
        SyncMode::FreeRun => {
            let group = driver
                .block_on(group.into_safe_op(md), budget)
                .map_err(|why| stalled(why, "SAFE-OP", config.step_timeout_ms))?
                .map_err(|e| safe_op(driver, e))?;
            let (group, layout) = into_op(driver, md, config, group, &at, info)?;
            Ok((OpGroup::FreeRun(group), layout))
        }
        SyncMode::Dc => {
            for (i, mut sd) in group.iter_mut(md).enumerate() {
                let Some(j) = drive_index.iter().position(|&d| d == i) else {
                    continue;
                };
                if !sd.dc_support().any() {
                    return Err(Error::BadDeviceValue {
                        device: format!("{} (`{}`)", role_name(Some(j)), sd.name()),
                        what: "distributed clocks support (ESC register 0x0008)".into(),
                        value: 0,
                        allowed: "a drive with DC for bus.sync = \"dc\"; set bus.sync = \"free_run\" to run without",
                    });
                }
                sd.set_dc_sync(DcSync::Sync0);
            }
            driver
                .block_on(
                    set_sync_error_limit(&group, md, &drive_index, config.sync_error_limit),
                    budget,
                )
                .map_err(|why| stalled(why, "PRE-OP", config.step_timeout_ms))??;
            let group = driver
                .block_on(group.into_pre_op_pdi(md), budget)
                .map_err(|why| stalled(why, "SAFE-OP", config.step_timeout_ms))?
                .map_err(|e| safe_op(driver, e))?;
            let shift_ns = dc_shift_ns(config.dc_shift, period_ns);
            let dc = DcConfiguration {
                start_delay: Duration::from_nanos(
                    (period_ns * DC_START_DELAY_PERIODS).max(DC_START_DELAY_MIN_NS),
                ),
                sync0_period: Duration::from_nanos(period_ns),
                sync0_shift: Duration::from_nanos(shift_ns),
            };
            let group = driver
                .block_on(group.configure_dc_sync(md, dc), budget)
                .map_err(|why| stalled(why, "SAFE-OP", config.step_timeout_ms))?
                .map_err(|e| bus_error("configuring distributed clocks", e))?;
            let group = driver
                .block_on(group.into_safe_op(md), budget)
                .map_err(|why| stalled(why, "SAFE-OP", config.step_timeout_ms))?
                .map_err(|e| safe_op(driver, e))?;
            driver
                .block_on(check_dc_mode(&group, md, &drive_index), budget)
                .map_err(|why| stalled(why, "SAFE-OP", config.step_timeout_ms))??;
            let (group, mut layout) = into_op(driver, md, config, group, &at, info)?;
            let difference_max_ns = driver
                .block_on(drive_differences(&group, md, &drive_index), budget)
                .map_err(|why| stalled(why, "OP", config.step_timeout_ms))??;
            layout.dc = Some(DcBringUp {
                shift_ns,
                difference_max_ns,
            });
            Ok((OpGroup::Dc(group), layout))
        }
    }
}

/// The sync error counter limit the engine writes to the drives (0x10F1:02) unless told
/// otherwise: the largest. Their counter (+3 per SYNC0 without new outputs, −1 per good one)
/// then trips only after some 20 000 lost edges net; stalls are judged as in free run, by the
/// SM watchdog (100 ms) and the engine's own safety, and a loaded host that misses a third of
/// its deadlines does not fault the drives. A smaller [`BusConfig::sync_error_limit`] makes
/// them strict.
pub const DEFAULT_SYNC_ERROR_LIMIT: u16 = u16::MAX;

/// Writes `limit` to every drive's 0x10F1:02 (a drive without the object keeps its own).
async fn set_sync_error_limit(
    group: &PreOpGroup,
    md: &MainDevice<'_>,
    drive_index: &[usize; crate::JOINTS],
    limit: u16,
) -> crate::Result<()> {
    for (j, &i) in drive_index.iter().enumerate() {
        let sd = group.subdevice(md, i).map_err(|e| bus_error("pre-op", e))?;
        match sd
            .sdo_write(
                ERROR_SETTINGS,
                error_settings::SYNC_ERROR_COUNTER_LIMIT,
                limit,
            )
            .await
        {
            Ok(()) | Err(ethercrab::error::Error::Mailbox(_)) => {}
            Err(e) => {
                return Err(Error::Sdo {
                    device: role_name(Some(j)),
                    access: "write",
                    index: ERROR_SETTINGS,
                    sub: error_settings::SYNC_ERROR_COUNTER_LIMIT,
                    detail: e.to_string(),
                });
            }
        }
    }
    Ok(())
}

/// The exchange's shift after SYNC0 for a shift of `fraction` of the period, ns.
pub fn dc_shift_ns(fraction: f64, period_ns: u64) -> u64 {
    (fraction * period_ns as f64).round() as u64
}

/// Where the devices sit and the period (what the last steps of bring-up need).
struct Placement {
    drive_index: [usize; crate::JOINTS],
    sensor_index: usize,
    period_ns: u64,
}

/// Every drive reports DC mode in 0x1C32:01 (a drive without the object is taken at its sync
/// unit's word).
async fn check_dc_mode(
    group: &SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, SafeOp, HasDc>,
    md: &MainDevice<'_>,
    drive_index: &[usize; crate::JOINTS],
) -> crate::Result<()> {
    for (j, &i) in drive_index.iter().enumerate() {
        let sd = group
            .subdevice(md, i)
            .map_err(|e| bus_error("safe-op", e))?;
        if let Ok(t) = sd
            .sdo_read::<u16>(SM_OUTPUT_PARAMETER, sm_parameter::SYNC_TYPE)
            .await
            && t != sync_type::DC_SYNC0
        {
            return Err(Error::BadDeviceValue {
                device: role_name(Some(j)),
                what: "sync type 0x1C32:01 after DC set-up".into(),
                value: i64::from(t),
                allowed: "2 (DC SYNC0): the drive ignored its sync unit",
            });
        }
    }
    Ok(())
}

/// The largest |system time difference| (0x092C) of the drives, ns.
async fn drive_differences(
    group: &DcGroup,
    md: &MainDevice<'_>,
    drive_index: &[usize; crate::JOINTS],
) -> crate::Result<u64> {
    let mut worst = 0u64;
    for &i in drive_index {
        let sd = group.subdevice(md, i).map_err(|e| bus_error("OP", e))?;
        let raw = sd
            .register_read::<u32>(RegisterAddress::DcSystemTimeDifference)
            .await
            .map_err(|e| bus_error("reading the DC system time difference", e))?;
        worst = worst.max(system_time_difference_ns(raw).unsigned_abs());
    }
    Ok(worst)
}

/// SAFE-OP → OP (steps 5 and 6 of the module docs), in either sync mode.
fn into_op<DC>(
    driver: &mut LinkDriver<'_>,
    md: &MainDevice<'_>,
    config: &BusConfig,
    group: SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, SafeOp, DC>,
    at: &Placement,
    info: PreOpInfo,
) -> crate::Result<(
    SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, DefaultLock, Op, DC>,
    BusLayout,
)> {
    let budget = Duration::from_millis(config.step_timeout_ms);
    let (drive_index, sensor_index, period_ns) = (at.drive_index, at.sensor_index, at.period_ns);
    // The image ethercrab laid out must be the one the mapping describes.
    let mut expected_wkc = 0u16;
    for (j, &i) in drive_index.iter().enumerate() {
        let sd = group
            .subdevice(md, i)
            .map_err(|e| bus_error("safe-op", e))?;
        let (ilen, olen) = (sd.inputs_raw().len(), sd.outputs_raw().len());
        let l = &info.drives[j];
        if ilen != l.inputs_len || olen != l.outputs_len {
            return Err(Error::BadDeviceValue {
                device: role_name(Some(j)),
                what: format!(
                    "process image {ilen} in / {olen} out bytes for a mapping of {} / {}",
                    l.inputs_len, l.outputs_len
                ),
                value: ilen as i64,
                allowed: "the image the PDO mapping describes",
            });
        }
        expected_wkc += 3;
    }
    {
        let sd = group
            .subdevice(md, sensor_index)
            .map_err(|e| bus_error("safe-op", e))?;
        let ilen = sd.inputs_raw().len();
        if ilen != info.sensor.inputs_len {
            return Err(Error::BadDeviceValue {
                device: role_name(None),
                what: format!(
                    "input image of {ilen} bytes for a mapping of {}",
                    info.sensor.inputs_len
                ),
                value: ilen as i64,
                allowed: "the image the PDO mapping describes",
            });
        }
        expected_wkc += if sd.outputs_raw().is_empty() { 1 } else { 3 };
    }
    let group = driver
        .block_on(group.request_into_op(md), budget)
        .map_err(|why| stalled(why, "OP", config.step_timeout_ms))?
        .map_err(|e| bus_error("request OP", e))?;
    let layout = BusLayout {
        drive_index,
        sensor_index,
        drives: info.drives,
        sensor: info.sensor,
        scales: info.scales,
        expected_wkc,
        interpolation: info.interpolation,
        dc: None,
    };
    // Valid outputs until all are in OP: drives disabled, target = actual position.
    let mut last = String::from("no reply");
    for _ in 0..config.op_timeout_cycles {
        for (j, &i) in layout.drive_index.iter().enumerate() {
            let sd = group.subdevice(md, i).map_err(|e| bus_error("OP", e))?;
            let actual = layout.drives[j].decode(&sd.inputs_raw()).position;
            layout.drives[j].encode(&mut sd.outputs_raw_mut(), 0, actual);
        }
        driver.advance(period_ns);
        match driver.cycle(group.tx_rx(md)) {
            CycleOutcome::Done(Ok(r)) if r.all_op() => return Ok((group, layout)),
            CycleOutcome::Done(Ok(r)) => {
                // Name the devices that stay behind, by line position.
                let behind: Vec<String> = r
                    .subdevice_states
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| **s != SubDeviceState::Op)
                    .map(|(i, s)| format!("{i} in {s:?}"))
                    .collect();
                last = format!("devices behind: {}", behind.join(", "));
            }
            CycleOutcome::Done(Err(e)) => last = e.to_string(),
            CycleOutcome::Lost => last = "frame lost".into(),
        }
    }
    Err(Error::StateTimeout {
        state: "OP",
        waited_ms: u64::from(config.op_timeout_cycles) * period_ns / 1_000_000,
        detail: last,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interpolation_period_is_the_coarsest_exact_encoding() {
        assert_eq!(interpolation_period(1_000_000), Ok((1, -3)));
        assert_eq!(interpolation_period(2_000_000), Ok((2, -3)));
        assert_eq!(interpolation_period(500_000), Ok((5, -4)));
        assert_eq!(interpolation_period(250_000), Ok((25, -5)));
        assert_eq!(interpolation_period(125_000), Ok((125, -6)));
        let e = interpolation_period(333_333).unwrap_err();
        assert!(e.to_string().contains("period_ns"), "{e}");
        // A whole number of microseconds is not enough: 1001 µs has no exact encoding.
        assert!(interpolation_period(1_001_000).is_err());
        assert!(interpolation_period(MAX_INTERPOLATION_PERIOD_NS).is_ok());
        assert!(interpolation_period(MAX_INTERPOLATION_PERIOD_NS + 1_000_000).is_err());
    }

    #[test]
    fn the_nearest_expressible_periods_bracket_one_that_is_not() {
        assert_eq!(
            nearest_interpolation_periods(1_001_000),
            (Some(1_000_000), Some(1_010_000))
        );
        assert_eq!(
            nearest_interpolation_periods(312_500),
            (Some(310_000), Some(320_000))
        );
        assert_eq!(
            nearest_interpolation_periods(1_000_000_000),
            (Some(MAX_INTERPOLATION_PERIOD_NS), None)
        );
        assert_eq!(nearest_interpolation_periods(500), (None, Some(1_000)));
        for p in [1_001_000, 312_500, 333_333] {
            let (a, b) = nearest_interpolation_periods(p);
            assert!(
                interpolation_period(a.unwrap()).is_ok()
                    && interpolation_period(b.unwrap()).is_ok()
            );
        }
    }
}
