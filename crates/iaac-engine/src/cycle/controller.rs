//! The per-cycle controller.

use iaac_core::Vector6;
use iaac_core::admittance::{AxisParams, IntegralAdmittance};
use iaac_core::kinematics::Joints;
use iaac_core::law::SixAxisLaw;
use iaac_core::profile::InlineProfile;
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::force::{Filter, Reading};
use super::{
    CycleConfig, CycleInputs, CycleOutputs, ForceSource, LimitCounts, MAX_PHASES, Mode, PhaseStats,
    StepResult, StopReason, StopRecord,
};
use crate::JOINTS;
use crate::cia402::{DriveEnabler, Goal, Progress};
use crate::limiter::ReferenceLimiter;
use crate::pdi::Scales;
use crate::ring::{Command, TelemetrySample};
use crate::safety::{BusStatus, FaultFlags, Reaction, SafetyInputs, SafetyMonitor, Verdict};
use crate::task::{Task, TaskRunner, TaskStep};

/// The per-cycle controller. Build it after bring-up (it needs the scales read by SDO).
pub struct Controller {
    config: CycleConfig,
    scales: Scales,
    dt: f64,
    task: TaskRunner,
    law: IntegralAdmittance,
    filter: Filter,
    monitor: SafetyMonitor,
    drives: [DriveEnabler; JOINTS],
    mode: Mode,
    enabled_once: bool,
    started: bool,
    /// The telemetry's phase index (see [`TelemetrySample::phase`]).
    sample_phase: i64,
    paused: bool,
    // Pose state.
    q: Joints,
    q_cmd: Joints,
    r0: UnitQuaternion<f64>,
    xd: Vector6,
    xr: Vector6,
    ex: Vector6,
    fd: Vector6,
    fd_override: Option<[f64; 6]>,
    law_on: bool,
    // Force state.
    bias: Vector6,
    tare_sum: Vector6,
    tare_n: u32,
    wrench_raw: Vector6,
    wrench: Vector6,
    wrench_f: Vector6,
    // External source: the counter of the last sample taken and when it was measured.
    ext_counter: Option<u64>,
    ext_stamp_ns: u64,
    // Stops.
    stop: Option<StopRecord>,
    stop_t: f64,
    fd_at_stop: Vector6,
    retract_after: bool,
    retracted: f64,
    disable_result: Option<Progress>,
    ik_failures: u32,
    ik_failures_total: u64,
    last_heartbeat_ns: u64,
    now_ns: u64,
    phase_stats: [PhaseStats; MAX_PHASES],
    contact_ns: Option<u64>,
    // The bound on the reference, and what it and the fd clamp did.
    limiter: ReferenceLimiter,
    limits: LimitCounts,
    /// A profile fd(t) on one axis: (axis, profile, its time so far).
    fd_profile: Option<(usize, InlineProfile, f64)>,
    /// The EtherCAT sensor's counter of the last new sample.
    sensor_counter: Option<u16>,
}

impl Controller {
    /// A controller for `task` with the devices' `scales`.
    ///
    /// # Errors
    /// As [`CycleConfig::validate`].
    pub fn new(config: CycleConfig, scales: Scales, task: Task) -> crate::Result<Self> {
        config.validate()?;
        let dt = config.period_ns as f64 * 1e-9;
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
        let filter = config.build_filter()?;
        let monitor = SafetyMonitor::new(config.safety.clone())?;
        let enabler = DriveEnabler::new(config.enable_timeout_cycles)?;
        let mut drives: [DriveEnabler; JOINTS] = core::array::from_fn(|_| enabler.clone());
        drives.iter_mut().for_each(|d| d.set_goal(Goal::Enable));
        let bias = Vector6::from_column_slice(&config.sensor.bias);
        let limiter = ReferenceLimiter::new(config.reference, dt)?;
        Ok(Self {
            dt,
            scales,
            task: TaskRunner::new(task, [0.0; 3]),
            law,
            filter,
            monitor,
            drives,
            mode: Mode::Enabling,
            enabled_once: false,
            started: config.autostart,
            sample_phase: -1,
            paused: false,
            q: Joints::zeros(),
            q_cmd: Joints::zeros(),
            r0: UnitQuaternion::identity(),
            xd: Vector6::zeros(),
            xr: Vector6::zeros(),
            ex: Vector6::zeros(),
            fd: Vector6::zeros(),
            fd_override: None,
            law_on: false,
            bias,
            tare_sum: Vector6::zeros(),
            tare_n: 0,
            wrench_raw: Vector6::zeros(),
            wrench: Vector6::zeros(),
            wrench_f: Vector6::zeros(),
            ext_counter: None,
            ext_stamp_ns: 0,
            stop: None,
            stop_t: 0.0,
            fd_at_stop: Vector6::zeros(),
            retract_after: false,
            retracted: 0.0,
            disable_result: None,
            ik_failures: 0,
            ik_failures_total: 0,
            last_heartbeat_ns: 0,
            now_ns: 0,
            phase_stats: [PhaseStats::default(); MAX_PHASES],
            contact_ns: None,
            limiter,
            limits: LimitCounts::default(),
            fd_profile: None,
            sensor_counter: None,
            config,
        })
    }

    /// The mode.
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// The stop, once decided.
    pub const fn stop_record(&self) -> Option<StopRecord> {
        self.stop
    }

    /// How the final disable went (`Done` or `TimedOut`), once finished.
    pub const fn disable_result(&self) -> Option<Progress> {
        self.disable_result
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
        self.bias.into()
    }

    /// The law (its gains, state and saturation flags).
    pub const fn law(&self) -> &IntegralAdmittance {
        &self.law
    }

    /// What the reference limit and the fd clamp did so far.
    pub const fn limit_counts(&self) -> LimitCounts {
        self.limits
    }

    /// Inverse-kinematics failures so far.
    pub const fn ik_failures(&self) -> u64 {
        self.ik_failures_total
    }

    /// Whether the controller has finished (drives disabled).
    pub fn finished(&self) -> bool {
        self.mode == Mode::Finished
    }

    /// Applies a supervisor command (already validated by its sender).
    pub fn command(&mut self, command: Command) {
        match command {
            Command::Heartbeat { .. } => self.last_heartbeat_ns = self.now_ns,
            Command::Start => {
                self.started = true;
                self.paused = false;
            }
            Command::Pause => self.paused = true,
            Command::Stop => self.begin_stop(StopReason::Commanded, Reaction::ControlledStop, true),
            Command::Shutdown => {
                self.begin_stop(StopReason::Shutdown, Reaction::ControlledStop, true)
            }
            Command::SetForce { fd } => {
                self.fd_override = Some(fd);
                self.fd_profile = None;
            }
            Command::SetForceProfile { axis, profile } => {
                self.fd_override.get_or_insert(self.fd.into());
                self.fd_profile = Some((usize::from(axis), profile, 0.0));
            }
            Command::SetGains { axis, gains } => {
                let params = AxisParams {
                    m: gains.m,
                    b: gains.b,
                    k: gains.k,
                    ki: gains.ki,
                    u_max: gains.u_max.is_finite().then_some(gains.u_max),
                };
                // Validated by the sender; the cycle checks again, against the range of the
                // sampled analysis, and a refusal leaves the old gains (bumpless either way).
                let axis = usize::from(axis);
                let applied = self.law.check_sampled(axis, &params).is_ok()
                    && self.law.set_params(axis, params).is_ok();
                if !applied {
                    self.limits.gains_refused += 1;
                }
            }
        }
    }

    /// Decides a stop unless a stop at least as severe is already under way.
    pub(super) fn begin_stop(
        &mut self,
        reason: StopReason,
        reaction: Reaction,
        retract_after: bool,
    ) {
        if self.stop.is_some_and(|s| reaction <= s.reaction) {
            return;
        }
        if matches!(self.mode, Mode::Disabling | Mode::Finished) && reaction != Reaction::QuickStop
        {
            return;
        }
        // Keep the first reason; escalate the reaction.
        let reason = self.stop.map_or(reason, |s| s.reason);
        self.stop = Some(StopRecord {
            reason,
            reaction,
            at_ns: self.now_ns,
            phase: self.task.phase(),
        });
        self.stop_t = 0.0;
        self.fd_at_stop = self.fd;
        self.retract_after = retract_after;
        self.retracted = 0.0;
        // Before the drives are enabled there is nothing to move: disable at once.
        if matches!(self.mode, Mode::Enabling) {
            self.enter_disabling();
            return;
        }
        match reaction {
            Reaction::ControlledStop => self.mode = Mode::ControlledStop,
            Reaction::RetractAndStop => self.mode = Mode::Retracting,
            Reaction::QuickStop => {
                self.mode = Mode::QuickStopping;
                self.drives
                    .iter_mut()
                    .for_each(|d| d.set_goal(Goal::QuickStop));
            }
        }
    }

    fn enter_disabling(&mut self) {
        self.mode = Mode::Disabling;
        self.drives
            .iter_mut()
            .for_each(|d| d.set_goal(Goal::Disable));
    }

    /// The task-frame wrench of a sensor-frame reading at the flange rotation `r_flange`.
    pub(super) fn to_task(&self, raw: &Vector6, r_flange: &Rotation3<f64>) -> Vector6 {
        let r = r_flange.matrix() * self.config.sensor.rotation * self.config.sensor.sign;
        let d = raw - self.bias;
        let f = r * Vector3::new(d[0], d[1], d[2]);
        let t = r * Vector3::new(d[3], d[4], d[5]);
        Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }

    fn pose_of(&self, x: &Vector6) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * self.r0;
        Isometry3::from_parts(Translation3::new(x[0], x[1], x[2]), rot)
    }

    /// One cycle at bus time `now_ns`, from `inputs` to the outputs and a telemetry sample.
    pub fn step(&mut self, now_ns: u64, cycle: u64, inputs: &CycleInputs) -> StepResult {
        self.now_ns = now_ns;
        let fresh = inputs.bus == BusStatus::Ok;
        let axis = self.task.task().force_axis();
        let statuswords: [u16; JOINTS] = core::array::from_fn(|j| inputs.drives[j].statusword);
        if fresh {
            for (j, d) in inputs.drives.iter().enumerate() {
                self.q[j] = self.scales.joint_rad(j, d.position);
            }
        }
        let reading = self.read_force(fresh, inputs);
        // Forward kinematics of the measured joints: the flange rotation for the wrench.
        let flange = self.config.arm.flange(&self.q);
        self.wrench = self.to_task(&self.wrench_raw, &flange.rotation.to_rotation_matrix());
        let wrench_ok = self.wrench.iter().all(|v| v.is_finite());
        if wrench_ok && reading.available {
            self.wrench_f = self.filter.step(&self.wrench);
        }

        // Safety.
        let enabled = matches!(
            self.mode,
            Mode::Taring | Mode::Ready | Mode::Running | Mode::ControlledStop | Mode::Retracting
        );
        let verdict = self.monitor.check(&SafetyInputs {
            bus: inputs.bus,
            statuswords,
            expect_enabled: enabled,
            resetting_faults: matches!(self.mode, Mode::Enabling),
            q: self.q.into(),
            wrench_raw: self.wrench_raw.into(),
            wrench_fresh: reading.new,
            sensor_counter: reading.counter,
            wrench: self.wrench.into(),
            sensor_status: reading.status,
            heartbeat_age_ns: now_ns.saturating_sub(self.last_heartbeat_ns),
            source_age_ns: reading.age_ns,
        });
        if let Verdict::Stop(s) = verdict {
            self.begin_stop(StopReason::Safety(s.reason), s.reaction, false);
        }

        // Drives.
        let mut progress = [Progress::Done; JOINTS];
        let mut controlword = [0u16; JOINTS];
        for j in 0..JOINTS {
            let s = self.drives[j].step(statuswords[j]);
            controlword[j] = s.controlword;
            progress[j] = s.progress;
        }
        let worst = worst(&progress);

        // A mode left in this cycle still gets this cycle's reference (the last retract step).
        let mode_before = self.mode;
        match self.mode {
            Mode::Enabling => {
                // Targets follow the actual positions until every drive is enabled.
                self.q_cmd = self.q;
                match worst {
                    Progress::Done => {
                        let tcp = self.config.arm.forward(&self.q);
                        self.r0 = tcp.rotation;
                        let p = tcp.translation.vector;
                        self.xd = Vector6::new(p.x, p.y, p.z, 0.0, 0.0, 0.0);
                        self.xr = self.xd;
                        self.limiter.reset(&self.xr);
                        self.mode = Mode::Taring;
                        self.enabled_once = true;
                        self.last_heartbeat_ns = now_ns;
                    }
                    Progress::TimedOut | Progress::Dropped => {
                        let joint = progress
                            .iter()
                            .position(|p| *p != Progress::Done)
                            .unwrap_or(0) as u8;
                        self.begin_stop(
                            StopReason::EnableTimeout { joint },
                            Reaction::ControlledStop,
                            false,
                        );
                        self.enter_disabling();
                    }
                    Progress::Pending => {}
                }
            }
            Mode::Taring => {
                if self.config.sensor.tare_samples == 0 {
                    self.finish_tare();
                } else if reading.new && self.wrench_raw.iter().all(|v| v.is_finite()) {
                    self.tare_sum += self.wrench_raw;
                    self.tare_n += 1;
                    if self.tare_n >= self.config.sensor.tare_samples {
                        self.bias = self.tare_sum / f64::from(self.tare_n);
                        self.finish_tare();
                    }
                }
            }
            Mode::Ready => {
                if self.started {
                    self.task.restart([self.xr[0], self.xr[1], self.xr[2]]);
                    self.mode = Mode::Running;
                }
            }
            Mode::Running => self.run_task(axis),
            Mode::ControlledStop => {
                self.stop_t += self.dt;
                let s = (1.0 - self.stop_t / self.config.stop.force_ramp_s).max(0.0);
                self.fd = self.fd_at_stop * s;
                if self.stop_t >= self.config.stop.force_ramp_s {
                    if self.retract_after && self.config.stop.retract_distance > 0.0 {
                        self.mode = Mode::Retracting;
                    } else {
                        self.enter_disabling();
                    }
                }
            }
            Mode::Retracting => {
                self.law_on = false;
                let step = (self.config.stop.retract_speed * self.dt)
                    .min(self.config.stop.retract_distance - self.retracted);
                self.retracted += step;
                // Away from the surface: positive along the force axis (a positive ex retracts).
                self.xd[axis] += step;
                if self.retracted >= self.config.stop.retract_distance - 1e-12 {
                    self.enter_disabling();
                }
            }
            Mode::QuickStopping => {
                self.law_on = false;
                if matches!(worst, Progress::Done | Progress::TimedOut)
                    || self
                        .drives
                        .iter()
                        .any(|d| d.elapsed_cycles() >= self.config.stop.drive_timeout_cycles)
                {
                    self.enter_disabling();
                }
            }
            Mode::Disabling => {
                self.law_on = false;
                let timed_out = self
                    .drives
                    .iter()
                    .any(|d| d.elapsed_cycles() >= self.config.stop.drive_timeout_cycles);
                if worst == Progress::Done || timed_out {
                    self.disable_result = Some(if worst == Progress::Done {
                        Progress::Done
                    } else {
                        Progress::TimedOut
                    });
                    self.mode = Mode::Finished;
                }
            }
            Mode::Finished => {}
        }

        // The law, on the selected axes, while force control is on and the reading is trusted.
        let mut warnings = self.clamp_fd();
        let law_active =
            self.law_on && wrench_ok && matches!(self.mode, Mode::Running | Mode::ControlledStop);
        let ex_before = self.ex;
        if law_active {
            let ef = self.wrench_f - self.fd;
            self.law.step_mut(&ef, &mut self.ex);
        }
        let tracking = |m: Mode| {
            matches!(
                m,
                Mode::Running
                    | Mode::ControlledStop
                    | Mode::Retracting
                    | Mode::Ready
                    | Mode::Taring
            )
        };
        if tracking(self.mode) || (tracking(mode_before) && self.mode == Mode::Disabling) {
            let (xr, clipped) = self.limiter.step(&(self.xd + self.ex));
            if clipped {
                warnings.insert(FaultFlags::REFERENCE_LIMITED);
                self.limits.reference_limited += 1;
                if law_active {
                    self.continue_law_from(&xr, &ex_before);
                }
            }
            self.xr = xr;
            self.track();
        }
        // Otherwise (quick stop, disabling, finished) the last command is held.

        let follow_actual =
            self.mode == Mode::Enabling || (self.mode == Mode::Disabling && !self.enabled_once);
        let target: [i32; JOINTS] = core::array::from_fn(|j| {
            if follow_actual {
                inputs.drives[j].position
            } else {
                self.scales.joint_counts(j, self.q_cmd[j])
            }
        });

        let mut faults = self.monitor.flags();
        faults.insert(warnings);
        if self.stop.is_some() {
            faults.insert(FaultFlags::STOPPED);
        }
        let mut sw8 = [0u16; 8];
        sw8[..JOINTS].copy_from_slice(&statuswords);
        sw8[JOINTS] = inputs.sensor.status;
        let sample = TelemetrySample {
            cycle,
            time_ns: now_ns,
            faults: faults.bits(),
            q: self.q.into(),
            q_cmd: self.q_cmd.into(),
            wrench_raw: self.wrench_raw.into(),
            wrench_filtered: self.wrench_f.into(),
            fd: self.fd.into(),
            ex: self.ex.into(),
            xd: self.xd.into(),
            xr: self.xr.into(),
            statuswords: sw8,
            force_age_ns: reading.age_ns.unwrap_or(u64::MAX),
            phase: self.sample_phase,
            ..Default::default()
        };
        StepResult {
            outputs: CycleOutputs {
                controlword,
                target,
            },
            sample,
        }
    }

    /// Takes this cycle's raw reading into `wrench_raw`: the EtherCAT sensor's PDO when the
    /// frame came back (`bus_fresh`), or the external source's sample when its counter moved
    /// (a repeated counter is old data: the wrench is kept and the age keeps growing from the
    /// last new sample's stamp, so a source that repeats itself goes stale).
    fn read_force(&mut self, bus_fresh: bool, inputs: &CycleInputs) -> Reading {
        match self.config.force_source {
            ForceSource::EtherCat => {
                // A sample is new when its counter moved (every good frame for a sensor that
                // maps none): a sensor slower than the cycle repeats its sample, which is
                // neither a new reading for the tare nor a stuck sensor.
                let counter = inputs.sensor.counter;
                let new = bus_fresh && (counter.is_none() || counter != self.sensor_counter);
                if bus_fresh {
                    let w = self.scales.wrench(&inputs.sensor.counts);
                    self.wrench_raw = Vector6::from_column_slice(&w);
                    self.sensor_counter = counter;
                }
                Reading {
                    available: bus_fresh,
                    new,
                    status: u32::from(inputs.sensor.status),
                    age_ns: None,
                    counter,
                }
            }
            ForceSource::External => {
                let e = &inputs.external;
                let new = e.publications > 0 && self.ext_counter != Some(e.sample.counter);
                if new {
                    self.ext_counter = Some(e.sample.counter);
                    self.ext_stamp_ns = e.stamp_ns;
                    self.wrench_raw = Vector6::from_column_slice(&e.sample.wrench);
                }
                let available = self.ext_counter.is_some();
                Reading {
                    // Held between samples: the filter runs at the cycle rate on a
                    // zero-order hold of the source.
                    available,
                    new,
                    // An error report is never old news: the newest sample's status counts.
                    status: if e.publications > 0 {
                        e.sample.status
                    } else {
                        0
                    },
                    age_ns: Some(if available {
                        e.wake_ns.saturating_sub(self.ext_stamp_ns)
                    } else {
                        u64::MAX
                    }),
                    counter: None,
                }
            }
        }
    }

    fn finish_tare(&mut self) {
        self.filter.reset_to(
            &self.to_task(
                &self.wrench_raw,
                &self
                    .config
                    .arm
                    .flange(&self.q)
                    .rotation
                    .to_rotation_matrix(),
            ),
        );
        self.mode = Mode::Ready;
    }

    fn run_task(&mut self, axis: usize) {
        let force = self.wrench_f[axis];
        let dt = if self.paused { 0.0 } else { self.dt };
        let step = self
            .task
            .step(dt, force, [self.xr[0], self.xr[1], self.xr[2]]);
        let setpoint = match step {
            TaskStep::Run(s) => s,
            TaskStep::Contact(s) => {
                // Contact: the law starts from rest at the pose of contact (bumpless, no windup).
                self.law.reset();
                self.ex = Vector6::zeros();
                self.contact_ns = Some(self.now_ns);
                s
            }
            TaskStep::Done => {
                self.sample_phase = self.task.task().phases().len() as i64;
                self.begin_stop(StopReason::Completed, Reaction::ControlledStop, true);
                return;
            }
            TaskStep::Failed(f) => {
                self.begin_stop(StopReason::Task(f), Reaction::ControlledStop, true);
                return;
            }
        };
        self.sample_phase = setpoint.phase as i64;
        self.xd[0] = setpoint.xd[0];
        self.xd[1] = setpoint.xd[1];
        self.xd[2] = setpoint.xd[2];
        self.fd = Vector6::zeros();
        self.fd[axis] = setpoint.fd;
        if let (Some(o), true) = (self.fd_override, setpoint.admittance) {
            for (i, a) in self.config.axes.iter().enumerate() {
                if a.is_some() {
                    self.fd[i] = o[i];
                }
            }
            if let Some((i, profile, t)) = &mut self.fd_profile {
                self.fd[*i] = profile.eval(*t);
                *t += dt;
            }
        }
        self.law_on = setpoint.admittance;
        if !setpoint.admittance {
            self.ex = Vector6::zeros();
        }
        if setpoint.phase < MAX_PHASES {
            let e = self.wrench_f[axis] - self.fd[axis];
            self.phase_stats[setpoint.phase].add(e, self.wrench_f[axis], self.wrench[axis]);
        }
    }

    /// Clamps fd to the force limit, whatever set it; the warning bit when it did.
    fn clamp_fd(&mut self) -> FaultFlags {
        let limit = &self.config.safety.force_limit;
        let mut clamped = false;
        for (i, fd) in self.fd.iter_mut().enumerate() {
            let c = fd.clamp(-limit[i], limit[i]);
            clamped |= c != *fd;
            *fd = c;
        }
        if clamped {
            self.limits.fd_clamped += 1;
            FaultFlags::FD_CLAMPED
        } else {
            FaultFlags::NONE
        }
    }

    /// Hands the limited reference back to the law on its force axes (back-calculation): ex
    /// becomes what the reference did, xr − xd, moving at what it moved this cycle.
    fn continue_law_from(&mut self, xr: &Vector6, ex_before: &Vector6) {
        for (i, a) in self.config.axes.iter().enumerate() {
            if a.is_some() {
                let ex = xr[i] - self.xd[i];
                let v = (ex - ex_before[i]) / self.dt;
                // The axis exists (0..6) and is enabled: nothing to refuse.
                let _ = self.law.continue_from(i, ex, v);
                self.ex[i] = ex;
            }
        }
    }

    /// Inverse kinematics of xr from the current command, joint limits and rate limit.
    fn track(&mut self) {
        if !self.xr.iter().all(|v| v.is_finite()) {
            return;
        }
        let target = self.pose_of(&self.xr);
        match self.config.arm.inverse(&target, &self.q_cmd) {
            Ok(q) => {
                self.ik_failures = 0;
                let limits = self.config.arm.limits();
                for j in 0..JOINTS {
                    let max_step = self.config.joint_speed_limit[j] * self.dt;
                    let lim = q[j].clamp(limits.lower()[j], limits.upper()[j]);
                    self.q_cmd[j] += (lim - self.q_cmd[j]).clamp(-max_step, max_step);
                }
            }
            Err(_) => {
                self.ik_failures += 1;
                self.ik_failures_total += 1;
                if self.ik_failures > self.config.ik_failures_tolerated {
                    let cycles = self.ik_failures;
                    self.begin_stop(
                        StopReason::IkFailed { cycles },
                        Reaction::ControlledStop,
                        false,
                    );
                }
            }
        }
    }
}

/// The worst progress of the drives (dropped > timed out > pending > done).
fn worst(p: &[Progress; JOINTS]) -> Progress {
    let rank = |p: &Progress| match p {
        Progress::Done => 0,
        Progress::Pending => 1,
        Progress::TimedOut => 2,
        Progress::Dropped => 3,
    };
    *p.iter().max_by_key(|p| rank(p)).unwrap_or(&Progress::Done)
}
