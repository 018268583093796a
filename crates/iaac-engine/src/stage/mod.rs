//! Per-stage cycle timing: how long each stage of the real-time cycle takes, so a user sees what
//! fits at a rate (docs/design.md §3.1).
//!
//! The cycle's work, from its wake-up to the encoded outputs, is cut into the [`Stage`]s; the
//! cycle marks each boundary on `CLOCK_MONOTONIC` ([`StageLaps`], one clock read per boundary,
//! a vDSO call) and at its end records every stage's time — and the whole work's — into a
//! fixed-bin histogram ([`StageStats`], the jitter's [`crate::histogram::Histogram`]). Every
//! stage is recorded once per cycle however little it had to do (the law in the approach is a
//! check that returns at once, the decode after a lost frame reads nothing), so each stage's
//! count is the cycles' count and the stages of a cycle sum to no more than its work: what lies
//! before the exchange (the engine's bookkeeping — the clock's statistics, the commands) belongs
//! to no stage.
//!
//! Nothing here allocates, locks or logs: a cycle's laps are an array on the stack, its record
//! an integer division and four updates per stage.
//!
//! # Layout
//! - [`Stage`] (here): the stages, in the order a cycle runs them, with their names;
//! - `laps`: one cycle's time per stage;
//! - `stats`: the statistics over the run and their `Copy` snapshot.

mod laps;
mod stats;

pub use laps::StageLaps;
pub use stats::{StageSnapshot, StageStats, TimingSnapshot};

/// A stage of the real-time cycle, in the order a cycle first enters it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// The bus exchange: the frame out and its reply back (ethercrab's `tx_rx`), with the
    /// working-counter check, the DC lock's update and the late replies' count.
    Exchange,
    /// Reading the inputs: the process data decoded (ETG.1000.6 §5.4, the PDO mapping's
    /// offsets), the joints' counts to radians and the sensor's to N and N·m.
    Decode,
    /// Forward kinematics of the measured joints (the flange's rotation for the wrench); the
    /// reference's bound in speed and acceleration, its inverse kinematics and the joint and
    /// rate limits.
    Kinematics,
    /// The wrench to the task frame and its FIR filter.
    Filter,
    /// The safety monitor's checks, and the gain guard's estimators, detectors and (at its
    /// check rate) its judgement of the gains.
    Safety,
    /// The CiA 402 enablers, the mode's transitions, the task's setpoint and fd (its ramp to a
    /// live command, its clamp).
    Setpoint,
    /// The law: the gains' ramps to a live command and one IAAC step on the force-controlled
    /// axes (eq. (9)–(11)).
    Law,
    /// Writing the outputs: the joint command to counts, the telemetry sample, and the process
    /// data encoded.
    Encode,
}

/// Number of stages.
pub const STAGES: usize = 8;

impl Stage {
    /// Every stage, in order (the index of each is `stage as usize`).
    pub const ALL: [Self; STAGES] = [
        Self::Exchange,
        Self::Decode,
        Self::Kinematics,
        Self::Filter,
        Self::Safety,
        Self::Setpoint,
        Self::Law,
        Self::Encode,
    ];

    /// The stage's name as the run's statistics and summary spell it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Exchange => "exchange",
            Self::Decode => "decode",
            Self::Kinematics => "kinematics",
            Self::Filter => "filter",
            Self::Safety => "safety",
            Self::Setpoint => "setpoint",
            Self::Law => "law",
            Self::Encode => "encode",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_is_listed_once_at_its_index_with_its_own_name() {
        for (i, s) in Stage::ALL.iter().enumerate() {
            assert_eq!(*s as usize, i, "{s:?}");
        }
        let mut names: Vec<_> = Stage::ALL.iter().map(|s| s.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), STAGES);
    }
}
