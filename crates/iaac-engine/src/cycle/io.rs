//! What a cycle takes (the decoded bus inputs, the external source's newest sample) and gives
//! (the drives' outputs and the telemetry sample).

use super::controller::Controller;
use super::force::Reading;
use super::mode::Mode;
use crate::JOINTS;
use crate::bus::LateReplies;
use crate::pdi::{DriveInputs, SensorInputs};
use crate::ring::{ForceSample, TelemetrySample};
use crate::safety::{BusStatus, FaultFlags};

/// The newest sample of an external force source as the engine hands it to the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalInput {
    /// Publications so far (the slot's sequence number; 0: nothing yet).
    pub publications: u64,
    /// When the sample was measured, ns on `CLOCK_MONOTONIC`.
    pub stamp_ns: u64,
    /// When this cycle woke, ns on `CLOCK_MONOTONIC` (the sample's age is measured to it).
    pub wake_ns: u64,
    /// The sample.
    pub sample: ForceSample,
}

/// One cycle's bus inputs, decoded.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleInputs {
    /// What the exchange gave (on a lost frame the rest is last cycle's data).
    pub bus: BusStatus,
    /// The drives, joint order.
    pub drives: [DriveInputs; JOINTS],
    /// The F/T sensor.
    pub sensor: SensorInputs,
    /// The external force source's newest sample (read only with [`super::ForceSource::External`]).
    pub external: ExternalInput,
    /// Replies to earlier cycles' frames the link saw late during this exchange.
    pub late_replies: LateReplies,
}

/// One cycle's outputs to the drives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleOutputs {
    /// Controlwords.
    pub controlword: [u16; JOINTS],
    /// CSP target positions, counts.
    pub target: [i32; JOINTS],
}

/// What one controller step gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// The outputs to encode.
    pub outputs: CycleOutputs,
    /// The telemetry sample (the engine adds wake and busy times).
    pub sample: TelemetrySample,
}

impl Controller {
    /// What this cycle gives: the drives' `controlword`s and targets, and the telemetry sample
    /// (its fault bits: the monitor's, this cycle's `warnings`, and the latched stop).
    pub(super) fn outputs(
        &self,
        cycle: u64,
        inputs: &CycleInputs,
        controlword: [u16; JOINTS],
        warnings: FaultFlags,
        reading: &Reading,
    ) -> StepResult {
        let mut faults = self.monitor.flags();
        faults.insert(warnings);
        if self.stop.is_some() {
            faults.insert(FaultFlags::STOPPED);
        }
        // The guard's state as of its last check, held between checks.
        let shown = *self.guard.shown();
        let estimates = shown.estimates;
        let mut statuswords = [0u16; 8];
        for (j, d) in inputs.drives.iter().enumerate() {
            statuswords[j] = d.statusword;
        }
        statuswords[JOINTS] = inputs.sensor.status;
        let sample = TelemetrySample {
            cycle,
            time_ns: self.now_ns,
            faults: faults.bits(),
            q: self.q.into(),
            q_cmd: self.q_cmd.into(),
            wrench_raw: (*self.force.raw()).into(),
            wrench_filtered: (*self.force.filtered()).into(),
            fd: self.fd.into(),
            ex: self.ex.into(),
            xd: self.xd.into(),
            xr: self.xr.into(),
            statuswords,
            force_age_ns: reading.age_ns.unwrap_or(u64::MAX),
            phase: self.sample_phase,
            ke_estimate: estimates.map(|e| e.map_or(f64::NAN, |e| e.ke)),
            ke_sigma: estimates.map(|e| e.map_or(f64::NAN, |e| e.sigma)),
            gains_b: core::array::from_fn(|i| self.law.params(i).map_or(f64::NAN, |p| p.b)),
            gains_ki: core::array::from_fn(|i| self.law.params(i).map_or(f64::NAN, |p| p.ki)),
            oscillation_rms: shown.rms,
            guard_events: self.guard.count(),
            ke_confident: estimates
                .iter()
                .enumerate()
                .filter(|(_, e)| e.is_some_and(|e| e.confident))
                .fold(0, |bits, (i, _)| bits | 1 << i),
            ..Default::default()
        };
        StepResult {
            outputs: CycleOutputs {
                controlword,
                target: self.targets(inputs),
            },
            sample,
        }
    }

    /// CSP targets: the actual positions while enabling (and when disabling drives that never
    /// enabled), else the joint command.
    fn targets(&self, inputs: &CycleInputs) -> [i32; JOINTS] {
        let mode = self.mode();
        let follow_actual =
            mode == Mode::Enabling || (mode == Mode::Disabling && !self.enabled_once);
        core::array::from_fn(|j| {
            if follow_actual {
                inputs.drives[j].position
            } else {
                self.scales.joint_counts(j, self.q_cmd[j])
            }
        })
    }
}

/// Where the cycle stands, for the supervisor's status: published by the engine every cycle
/// (a latest-value slot, [`crate::engine::Engine::state`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleState {
    /// The cycle's bus time, ns (as the telemetry's `time_ns`).
    pub time_ns: u64,
    /// The mode.
    pub mode: Mode,
    /// The task is paused (`Pause` given and no `Start` since): its time stands still.
    pub paused: bool,
    /// The task's phase as the telemetry's `phase` (−1 before the task, the number of phases
    /// once it completed).
    pub phase: i64,
    /// Time into the running phase, s (the task's time: it stands still while paused).
    pub phase_elapsed_s: f64,
    /// The running phase's length, s; `None` for an approach (it ends at contact) and
    /// outside the task.
    pub phase_duration_s: Option<f64>,
    /// Seconds until the live commands' transitions in progress end (0: none).
    pub ramp_remaining_s: f64,
}
