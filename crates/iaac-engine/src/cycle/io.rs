//! What a cycle takes (the decoded bus inputs, the external source's newest sample) and gives
//! (the drives' outputs and the telemetry sample).

use crate::JOINTS;
use crate::pdi::{DriveInputs, SensorInputs};
use crate::ring::{ForceSample, TelemetrySample};
use crate::safety::BusStatus;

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
