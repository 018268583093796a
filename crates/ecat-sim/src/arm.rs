//! The arm's bus behind the ESCs: the seven joint drives (joints 0..6) and the F/T sensor at the
//! end of the line, all sharing one [`World`] — the drives move its joints, the sensor reads the
//! contact wrench they cause.

use crate::app::{AlState, AppFault, Application, SyncSetup};
use crate::drive::{COUNTS_PER_REV, Drive, DriveSettings, JointParams, drive_sii};
use crate::error::AppError;
use crate::esc::EscConfig;
use crate::ft::{ForceTorqueSensor, FtParams, ft_sii};
use crate::world::World;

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
    fn check_sync(&mut self, setup: &SyncSetup) -> Result<(), u16> {
        self.app_mut().check_sync(setup)
    }
    fn sync0(
        &mut self,
        bus_ns: u64,
        count: u64,
        cycle_ns: u64,
        world: &mut World,
    ) -> Result<(), u16> {
        self.app_mut().sync0(bus_ns, count, cycle_ns, world)
    }
}

/// The ESC of the arm's device at line position `pos` with SII `sii`: distributed clocks
/// advertised, its local clock started at its own offset and running at its own small
/// oscillator error (−3 to +3 ppm, by position), so offset, delay and drift compensation all
/// have work to do.
pub fn arm_esc_config(sii: Vec<u16>, pos: u64) -> EscConfig {
    EscConfig {
        dc: true,
        dc_local_base_ns: 1_000_003 * pos + 17,
        dc_drift_ppb: ((pos * 5) % 7) as i64 * 1_000 - 3_000,
        ..EscConfig::new(sii)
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
mod emergency_tests;
#[cfg(test)]
mod tests;
