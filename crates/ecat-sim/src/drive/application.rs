//! A joint drive as the application behind its ESC: the [`Cia402Drive`] model on one side, the
//! CoE endpoint (dictionary, SDO server, mailbox, PDO images) on the other, the values copied
//! between them, safe outputs on the SM watchdog, the synchronisation (free run, or DC with
//! the target applied at SYNC0 and the inputs sampled at SYNC0 plus the input shift:
//! crates/ecat-sim/src/coe/sync), the fault hooks, and an emergency whenever 0x603F changes
//! (crates/ecat-sim/src/coe/emergency.rs).

use iaac_proto::cia402::error_code;
use iaac_proto::cia402::object;
use iaac_proto::emergency::error_register;

use super::dictionary::{DriveSlots, dictionary};
use super::{Cia402Drive, DriveSettings, JointParams};
use crate::app::{AlState, AppFault, Application, SyncSetup};
use crate::coe::emergency::EmergencyState;
use crate::coe::endpoint::CoeEndpoint;
use crate::coe::od::{MAX_PDO_BYTES, ObjectDictionary};
use crate::coe::sync::{Action, Sync};
use crate::error::AppError;
use crate::layout::MAILBOX_SIZE;
use crate::world::World;

/// One CiA 402 joint drive.
#[derive(Debug, Clone)]
pub struct Drive {
    joint: usize,
    model: Cia402Drive,
    ep: CoeEndpoint,
    slots: DriveSlots,
    sync: Sync,
    /// Outputs received in DC mode, waiting for SYNC0.
    pending: Box<[u8; MAX_PDO_BYTES]>,
    /// Inputs sampled at the last SYNC0 plus the input shift (DC mode).
    latched: Box<[u8; MAX_PDO_BYTES]>,
    latched_valid: bool,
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
        let od = dictionary(joint, &params, &settings)?;
        let slots = DriveSlots::find(&od)?;
        let sync = Sync::new(&od)?;
        let ep = CoeEndpoint::new(od, Some(0x1C12), 0x1C13, MAILBOX_SIZE)?;
        let mut d = Drive {
            joint,
            model,
            ep,
            slots,
            sync,
            pending: Box::new([0; MAX_PDO_BYTES]),
            latched: Box::new([0; MAX_PDO_BYTES]),
            latched_valid: false,
        };
        d.ep.od
            .set_value(d.slots.target, i64::from(d.model.position_actual()));
        d.model.set_target(d.model.position_actual());
        d.push_live();
        Ok(d)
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

    /// What the device has reported by emergency (the last code, sent, dropped).
    pub fn emergencies(&self) -> EmergencyState {
        self.ep.emergency
    }

    /// The synchronisation in force (sync type, sync error counter).
    pub fn sync(&self) -> &Sync {
        &self.sync
    }

    /// The model and the joint it moves, advanced to bus time `now_ns`.
    fn step_to(&mut self, now_ns: u64, world: &mut World) {
        self.model
            .set_external_torque(world.joint_torque(self.joint));
        self.model.advance(now_ns);
        world.set_joint(self.joint, self.model.joint_position());
    }

    /// The outputs that waited for SYNC0 take effect.
    fn apply_pending(&mut self) {
        if self.ep.state != AlState::Op {
            return;
        }
        let n = self.ep.outputs.len().min(MAX_PDO_BYTES);
        self.ep.outputs.unpack(&mut self.ep.od, &self.pending[..n]);
        self.pull_commands();
    }

    /// The inputs are sampled (DC mode).
    fn latch_inputs(&mut self) {
        self.push_live();
        let n = self.ep.inputs.len().min(MAX_PDO_BYTES);
        self.ep.inputs.pack(&self.ep.od, &mut self.latched[..n]);
        self.latched_valid = true;
    }

    /// Leaving the process-data states, or falling out of them: nothing waits for SYNC0.
    fn leave_cycle(&mut self) {
        self.sync.leave();
        self.latched_valid = false;
    }

    /// Fault hook: the drive faults with `code` in 0x603F (0 → generic 0x1000).
    pub fn inject_fault(&mut self, code: u16) {
        self.model.inject_fault(code);
        self.push_live();
        self.report_fault();
    }

    /// An emergency when 0x603F differs from what was last reported: the code, and as the
    /// manufacturer bytes the position actual value 0x6064 (i32, counts, little-endian) and the
    /// joint number.
    fn report_fault(&mut self) {
        let m = &self.model;
        let p = m.position_actual().to_le_bytes();
        let data = [p[0], p[1], p[2], p[3], self.joint as u8];
        self.ep.report_fault(m.error_code(), data);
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
        od.set_value(s.error_register, i64::from(error_register(m.error_code())));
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
        self.report_fault();
    }
}

impl Application for Drive {
    fn process_data_len(&self) -> (usize, usize) {
        (self.ep.outputs.len(), self.ep.inputs.len())
    }

    fn mailbox_write(&mut self, message: &[u8], _world: &mut World) {
        self.push_live();
        if let Some((index, sub)) = self.ep.serve(message) {
            self.sync.written(index, sub);
            match index {
                object::CONTROLWORD | object::MODES_OF_OPERATION | object::TARGET_POSITION => {
                    self.pull_commands()
                }
                object::FOLLOWING_ERROR_WINDOW
                | object::FOLLOWING_ERROR_TIME_OUT
                | object::POSITION_WINDOW
                | object::QUICK_STOP_OPTION_CODE
                | object::MAX_TORQUE
                | object::SOFTWARE_POSITION_LIMIT
                | object::MAX_MOTOR_SPEED
                | object::QUICK_STOP_DECELERATION
                | object::INTERPOLATION_TIME_PERIOD => self.pull_settings(),
                _ => {}
            }
            self.push_live();
        }
        // After the reply: an emergency its request caused comes behind it.
        self.report_fault();
    }

    fn next_mailbox_reply(&self) -> Option<&[u8]> {
        self.ep.mailbox.front()
    }

    fn mailbox_reply_taken(&mut self) {
        self.ep.reply_taken();
    }

    fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        self.ep.request_state(from, to)?;
        if matches!(to, AlState::Init | AlState::PreOp)
            && matches!(from, AlState::SafeOp | AlState::Op)
        {
            // Leaving the process-data states: the outputs are no longer valid.
            self.leave_cycle();
            self.safe_outputs();
        }
        Ok(())
    }

    fn write_outputs(&mut self, outputs: &[u8], state: AlState, _world: &mut World) {
        if self.sync.is_dc() {
            // They take effect at the next SYNC0 (in OP); in SAFE-OP they count as the
            // MainDevice keeping up.
            let n = outputs.len().min(MAX_PDO_BYTES);
            self.pending[..n].copy_from_slice(&outputs[..n]);
            self.sync.outputs_written();
            return;
        }
        // In SAFE-OP the outputs are not valid yet (ETG.1000.6: outputs in a safe state).
        if state != AlState::Op {
            return;
        }
        self.ep.outputs.unpack(&mut self.ep.od, outputs);
        self.pull_commands();
        self.report_fault();
    }

    fn read_inputs(&mut self, inputs: &mut [u8], _world: &World) {
        if self.sync.is_dc() && self.latched_valid {
            let n = inputs.len().min(MAX_PDO_BYTES);
            inputs[..n].copy_from_slice(&self.latched[..n]);
            return;
        }
        self.push_live();
        self.ep.inputs.pack(&self.ep.od, inputs);
    }

    fn watchdog_expired(&mut self, _world: &mut World) {
        self.safe_outputs();
    }

    fn advance(&mut self, now_ns: u64, world: &mut World) {
        while let Some((t, action)) = self.sync.next_due(now_ns) {
            self.step_to(t, world);
            match action {
                Action::ApplyOutputs => self.apply_pending(),
                Action::LatchInputs => self.latch_inputs(),
            }
        }
        self.step_to(now_ns, world);
        self.report_fault();
    }

    fn check_sync(&mut self, setup: &SyncSetup) -> Result<(), u16> {
        self.sync.check(&mut self.ep.od, setup)
    }

    fn sync0(
        &mut self,
        bus_ns: u64,
        count: u64,
        _cycle_ns: u64,
        world: &mut World,
    ) -> Result<(), u16> {
        let r = self.sync.edges(&mut self.ep.od, bus_ns, count);
        if r.is_err() {
            // A fatal sync error: out of OP, the outputs to their safe values.
            self.leave_cycle();
            self.ep.state = AlState::SafeOp;
            self.safe_outputs();
        }
        // An output shift of 0 or an input shift of 0 takes effect at the edge itself.
        self.advance(bus_ns, world);
        r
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
