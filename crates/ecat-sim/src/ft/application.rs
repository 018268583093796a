//! The F/T sensor as the application behind its ESC: the [`FtSensorModel`] sampling the world's
//! contact wrench, the CoE endpoint in front of it, SDO writes to calibration, scale and tare
//! applied to the model, the fault hook, and an emergency whenever the status word's fault
//! changes (crates/ecat-sim/src/coe/emergency.rs).

use iaac_proto::ft::{error_code, object};
use nalgebra::Matrix6;

use super::dictionary::{FtSlots, dictionary};
use super::{FtParams, FtSensorModel, status};
use crate::app::{AlState, AppFault, Application, FtFault};
use crate::coe::emergency::EmergencyState;
use crate::coe::endpoint::CoeEndpoint;
use crate::coe::od::ObjectDictionary;
use crate::error::AppError;
use crate::layout::MAILBOX_SIZE;
use crate::world::World;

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
        let od = dictionary(&params)?;
        let slots = FtSlots::find(&od)?;
        let ep = CoeEndpoint::new(od, None, 0x1C12, MAILBOX_SIZE)?;
        let mut s = ForceTorqueSensor { model, ep, slots };
        s.push_live();
        Ok(s)
    }

    /// The sensor model.
    pub fn model(&self) -> &FtSensorModel {
        &self.model
    }

    /// The object dictionary.
    pub fn od(&self) -> &ObjectDictionary {
        &self.ep.od
    }

    /// What the device has reported by emergency (the last code, sent, dropped).
    pub fn emergencies(&self) -> EmergencyState {
        self.ep.emergency
    }

    /// The AL state the application is in.
    pub fn al_state(&self) -> AlState {
        self.ep.state
    }

    /// Fault hook: stuck, NaN-like, saturated, over range, or healed with [`FtFault::None`].
    pub fn inject(&mut self, fault: FtFault) {
        self.model.inject(fault);
        self.report_fault();
    }

    /// An emergency when the status word's fault differs from what was last reported: 0x5530
    /// for a channel over range, 0x1000 for another fault bit, 0x0000 when healthy; as the
    /// manufacturer bytes the status 0x6010 and the sample counter 0x6020 (u16 each,
    /// little-endian) and 0.
    fn report_fault(&mut self) {
        let status = self.model.status();
        let code = if status & status::OVER_RANGE != 0 {
            error_code::OVERLOAD
        } else if status & status::ERROR != 0 {
            error_code::GENERIC
        } else {
            0
        };
        let (s, c) = (status.to_le_bytes(), self.model.counter().to_le_bytes());
        self.ep.report_fault(code, [s[0], s[1], c[0], c[1], 0]);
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
        od.set_value(s.error_register, i64::from(m.status() & status::ERROR != 0));
    }

    fn apply_write(&mut self, index: u16) {
        match index {
            object::CALIBRATION => {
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
            object::COUNTS_PER_NEWTON | object::COUNTS_PER_NEWTON_METRE => {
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
            object::BIAS_COMMAND => {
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
        self.report_fault();
    }

    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.ep.mailbox.front()
    }

    fn mailbox_reply_taken(&mut self) {
        self.ep.reply_taken();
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
        self.report_fault();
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
