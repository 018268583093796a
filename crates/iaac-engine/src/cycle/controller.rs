//! The per-cycle controller: its state, construction, what it reports, and [`Controller::step`]
//! — the cycle as a sequence of the steps the sibling modules implement.

use iaac_core::Vector6;
use iaac_core::admittance::{AxisParams, IntegralAdmittance};
use iaac_core::kinematics::Joints;
use iaac_core::profile::InlineProfile;
use nalgebra::UnitQuaternion;

use super::drives::Drives;
use super::force::{Force, Reading, feedback};
use super::guard::Guard;
use super::mode::{Mode, State};
use super::ramp::{FdRamp, GainRamp};
use super::{
    CycleConfig, CycleInputs, CycleState, LimitCounts, MAX_PHASES, PhaseStats, StepResult,
    StopReason, StopRecord,
};
use crate::JOINTS;
use crate::cia402::Progress;
use crate::limiter::ReferenceLimiter;
use crate::pdi::Scales;
use crate::safety::{BusStatus, Reason, SafetyInputs, SafetyMonitor, Verdict};
use crate::stage::{Stage, StageLaps};
use crate::task::{Phase, Task, TaskRunner};

/// The per-cycle controller. Build it after bring-up (it needs the scales read by SDO).
pub struct Controller {
    pub(super) config: CycleConfig,
    pub(super) scales: Scales,
    /// The period, s.
    pub(super) dt: f64,
    pub(super) task: TaskRunner,
    pub(super) law: IntegralAdmittance,
    pub(super) force: Force,
    pub(super) monitor: SafetyMonitor,
    pub(super) drives: Drives,
    pub(super) state: State,
    /// The drives were enabled (the targets follow the command from then on).
    pub(super) enabled_once: bool,
    /// `Start` was given (or autostart).
    pub(super) started: bool,
    pub(super) paused: bool,
    /// The telemetry's phase index (see [`crate::ring::TelemetrySample::phase`]).
    pub(super) sample_phase: i64,
    // Joints and the reference.
    /// Measured joints.
    pub(super) q: Joints,
    /// Joint command.
    pub(super) q_cmd: Joints,
    /// The tool's orientation at enabling (the reference's rotations apply to it).
    pub(super) r0: UnitQuaternion<f64>,
    pub(super) xd: Vector6,
    pub(super) xr: Vector6,
    pub(super) ex: Vector6,
    pub(super) fd: Vector6,
    /// The supervisor's fd on the law's axes, in place of the task's.
    pub(super) fd_override: Option<[f64; 6]>,
    /// A profile fd(t) on one axis: (axis, profile, its time so far).
    pub(super) fd_profile: Option<(usize, InlineProfile, f64)>,
    /// fd's transition to the supervisor's value or profile, while one runs.
    pub(super) fd_ramp: Option<FdRamp>,
    /// Each axis' transition to new gains, while one runs.
    pub(super) gain_ramps: [Option<GainRamp>; 6],
    /// The setpoint asks for force control.
    pub(super) law_on: bool,
    /// The bound on the reference.
    pub(super) limiter: ReferenceLimiter,
    /// Inverse-kinematics failures in a row, and in all.
    pub(super) ik_failures: u32,
    pub(super) ik_failures_total: u64,
    // What happened.
    pub(super) stop: Option<StopRecord>,
    /// How the final disable went.
    pub(super) disable: Option<Progress>,
    pub(super) last_heartbeat_ns: u64,
    /// The last stall of the cycle thread: (bus time it ended, its length beyond one period), ns.
    pub(super) last_stall: Option<(u64, u64)>,
    /// This cycle's bus time.
    pub(super) now_ns: u64,
    pub(super) phase_stats: [PhaseStats; MAX_PHASES],
    pub(super) contact_ns: Option<u64>,
    /// What the reference limit, the fd clamp and the gain check did.
    pub(super) limits: LimitCounts,
    /// The stiffness estimate and the gain guard.
    pub(super) guard: Guard,
}

impl Controller {
    /// A controller for `task` with the devices' `scales`.
    ///
    /// # Errors
    /// As [`CycleConfig::validate`].
    pub fn new(config: CycleConfig, scales: Scales, task: Task) -> crate::Result<Self> {
        config.validate()?;
        let dt = config.period_ns as f64 * 1e-9;
        Ok(Self {
            dt,
            scales,
            task: TaskRunner::new(task, [0.0; 3]),
            law: law(&config, dt)?,
            guard: Guard::new(config.guard, &config.axes, feedback(&config)?, dt)?,
            force: Force::new(&config)?,
            monitor: SafetyMonitor::new(config.safety.clone())?,
            drives: Drives::enabling(config.enable_timeout_cycles)?,
            state: State::Enabling,
            enabled_once: false,
            started: config.autostart,
            paused: false,
            sample_phase: -1,
            q: Joints::zeros(),
            q_cmd: Joints::zeros(),
            r0: UnitQuaternion::identity(),
            xd: Vector6::zeros(),
            xr: Vector6::zeros(),
            ex: Vector6::zeros(),
            fd: Vector6::zeros(),
            fd_override: None,
            fd_profile: None,
            fd_ramp: None,
            gain_ramps: [None; 6],
            law_on: false,
            limiter: ReferenceLimiter::new(config.reference, dt)?,
            ik_failures: 0,
            ik_failures_total: 0,
            stop: None,
            disable: None,
            last_heartbeat_ns: 0,
            last_stall: None,
            now_ns: 0,
            phase_stats: [PhaseStats::default(); MAX_PHASES],
            contact_ns: None,
            limits: LimitCounts::default(),
            config,
        })
    }

    /// The mode.
    pub const fn mode(&self) -> Mode {
        self.state.kind()
    }

    /// The stop, once decided.
    pub const fn stop_record(&self) -> Option<StopRecord> {
        self.stop
    }

    /// How the final disable went (`Done` or `TimedOut`), once finished.
    pub const fn disable_result(&self) -> Option<Progress> {
        self.disable
    }

    /// Force-error statistics per task phase (the first `MAX_PHASES`).
    pub fn phase_stats(&self) -> &[PhaseStats] {
        let n = self.task.task().phases().len().min(MAX_PHASES);
        &self.phase_stats[..n]
    }

    /// Bus time of the detected contact, ns.
    pub const fn contact_ns(&self) -> Option<u64> {
        self.contact_ns
    }

    /// The tare (sensor-frame bias) in use.
    pub fn bias(&self) -> [f64; 6] {
        (*self.force.bias()).into()
    }

    /// The law (its gains, state and saturation flags).
    pub const fn law(&self) -> &IntegralAdmittance {
        &self.law
    }

    /// What the reference limit and the fd clamp did so far.
    pub const fn limit_counts(&self) -> LimitCounts {
        self.limits
    }

    /// The guard's changes so far (the first [`super::MAX_GUARD_EVENTS`]), in order.
    pub fn guard_events(&self) -> impl Iterator<Item = super::GuardEvent> + '_ {
        self.guard.events()
    }

    /// How many changes the guard made (kept or not).
    pub const fn guard_event_count(&self) -> u32 {
        self.guard.count()
    }

    /// Inverse-kinematics failures so far.
    pub const fn ik_failures(&self) -> u64 {
        self.ik_failures_total
    }

    /// Whether the controller has finished (drives disabled).
    pub fn finished(&self) -> bool {
        self.mode() == Mode::Finished
    }

    /// Where the cycle stands: mode, pause, the phase and how far into it (the status).
    pub fn state(&self) -> CycleState {
        let phases = self.task.task().phases();
        let phase = usize::try_from(self.sample_phase)
            .ok()
            .filter(|p| *p < phases.len());
        let duration = phase.and_then(|p| match phases[p] {
            Phase::Approach { .. } => None,
            Phase::Hold { duration, .. } | Phase::Move { duration, .. } => Some(duration),
        });
        CycleState {
            time_ns: self.now_ns,
            mode: self.mode(),
            paused: self.paused,
            phase: self.sample_phase,
            phase_elapsed_s: if phase.is_some() {
                self.task.phase_time()
            } else {
                0.0
            },
            phase_duration_s: duration,
            ramp_remaining_s: self.ramp_remaining_s(),
        }
    }

    /// One cycle at bus time `now_ns`, from `inputs` to the outputs and a telemetry sample.
    pub fn step(&mut self, now_ns: u64, cycle: u64, inputs: &CycleInputs) -> StepResult {
        self.step_timed(now_ns, cycle, inputs, &mut StageLaps::new())
    }

    /// [`Controller::step`], with each stage's time added to `laps` ([`crate::stage`]): from the
    /// caller's last boundary (the decode of the process data) on. The encode stage is left
    /// open: the caller's [`StageLaps::lap`] after encoding the outputs into the process data
    /// closes it.
    pub fn step_timed(
        &mut self,
        now_ns: u64,
        cycle: u64,
        inputs: &CycleInputs,
        laps: &mut StageLaps,
    ) -> StepResult {
        self.now_ns = now_ns;
        let fresh = inputs.bus == BusStatus::Ok;
        if fresh {
            for (j, d) in inputs.drives.iter().enumerate() {
                self.q[j] = self.scales.joint_rad(j, d.position);
            }
        }
        let reading = self.force.read(fresh, inputs, &self.scales);
        laps.lap(Stage::Decode);
        // Forward kinematics of the measured joints: the flange rotation for the wrench.
        let flange = self
            .config
            .arm
            .flange(&self.q)
            .rotation
            .to_rotation_matrix();
        laps.lap(Stage::Kinematics);
        let wrench_ok = self.force.calibrate(&reading, &flange);
        laps.lap(Stage::Filter);
        let statuswords = core::array::from_fn(|j| inputs.drives[j].statusword);
        self.check_safety(inputs, statuswords, &reading);
        laps.lap(Stage::Safety);
        let drives = self.drives.step(&statuswords);
        let before = self.mode();
        self.advance_mode(&drives, &reading, &flange);
        let mut warnings = self.clamp_fd();
        laps.lap(Stage::Setpoint);
        self.step_guard();
        laps.lap(Stage::Safety);
        self.step_gain_ramps();
        let law_ran = self.step_law(wrench_ok);
        laps.lap(Stage::Law);
        warnings.insert(self.update_reference(before, law_ran));
        laps.lap(Stage::Kinematics);
        self.outputs(cycle, inputs, drives.controlword, warnings, &reading)
    }

    /// The safety monitor's verdict on this cycle; a stop when it says so.
    fn check_safety(
        &mut self,
        inputs: &CycleInputs,
        statuswords: [u16; JOINTS],
        reading: &Reading,
    ) {
        let mode = self.mode();
        let late_replies = inputs.late_replies;
        let verdict = self.monitor.check(&SafetyInputs {
            bus: inputs.bus,
            statuswords,
            expect_enabled: mode.drives_enabled(),
            resetting_faults: mode == Mode::Enabling,
            q: self.q.into(),
            wrench_raw: (*self.force.raw()).into(),
            wrench_fresh: reading.new,
            sensor_counter: reading.counter,
            wrench: (*self.force.task()).into(),
            sensor_status: reading.status,
            heartbeat_age_ns: self.now_ns.saturating_sub(self.last_heartbeat_ns),
            source_age_ns: reading.age_ns,
            late_replies,
        });
        if let Verdict::Stop(s) = verdict {
            self.begin_stop(StopReason::Safety(s.reason), s.reaction, false);
        }
        // The monitor amends a frames-lost reason with the late replies that came after it.
        if let (Some(first), Some(record)) = (self.monitor.first_stop(), &mut self.stop)
            && let (Reason::FramesLost { .. }, StopReason::Safety(r @ Reason::FramesLost { .. })) =
                (first.reason, &mut record.reason)
        {
            *r = first.reason;
        }
    }

    /// The task-frame wrench of a sensor-frame reading at the flange rotation `r_flange`.
    #[cfg(test)]
    pub(super) fn to_task(&self, raw: &Vector6, r_flange: &nalgebra::Rotation3<f64>) -> Vector6 {
        self.force.to_task(raw, r_flange)
    }
}

/// The law on the configured axes (the others disabled, with placeholder gains).
fn law(config: &CycleConfig, dt: f64) -> crate::Result<IntegralAdmittance> {
    let params = config.axes.map(|a| {
        a.unwrap_or(AxisParams {
            m: 1.0,
            b: 1.0,
            k: 0.0,
            ki: 0.0,
            u_max: None,
        })
    });
    let mut law = IntegralAdmittance::new(params, dt, config.realization)?;
    for (i, a) in config.axes.iter().enumerate() {
        law.set_enabled(i, a.is_some())?;
    }
    Ok(law)
}
