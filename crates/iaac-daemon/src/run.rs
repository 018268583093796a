//! Starting the engine on the configured transport.

use std::sync::mpsc;

use iaac_engine::engine::{Engine, RunReport};
use iaac_engine::ring::{ForceSample, LatestReader, Stamped, TelemetryConsumer};

use crate::config::RunConfig;
use crate::emulated::{EmulatedEnd, WorldReader};
use crate::error::Result;

/// A running engine, with the emulator's end-state channel and world wrench when the bus is
/// emulated.
pub struct Run {
    /// The engine's handle: commands in, telemetry and statistics out.
    pub engine: Engine,
    emulator_end: Option<mpsc::Receiver<EmulatedEnd>>,
    world: Option<WorldReader>,
}

/// What a finished run left.
pub struct Finished {
    /// The engine's report.
    pub report: RunReport,
    /// The telemetry not yet drained.
    pub telemetry: TelemetryConsumer,
    /// The emulator's state when the engine let go of it (`None` on a network interface).
    pub emulator: Option<EmulatedEnd>,
}

/// Validates `config` and starts the engine on its transport.
///
/// # Errors
/// A refused configuration (by key), or the engine's refusal to start.
pub fn start(config: &RunConfig) -> Result<Run> {
    start_inner(config, None)
}

/// As [`start`], for `force_source = external`: the cycle reads its force from `source` (the
/// reading end of the slot whose writer the supervisor publishes into).
///
/// # Errors
/// As [`start`]; the engine refuses a configuration that is not `external`.
pub fn start_with_source(config: &RunConfig, source: LatestReader<ForceSample>) -> Result<Run> {
    start_inner(config, Some(source))
}

fn start_inner(config: &RunConfig, source: Option<LatestReader<ForceSample>>) -> Result<Run> {
    let parts = config.engine_parts()?;
    let engine = match source {
        None => Engine::start(parts.config, parts.transport)?,
        Some(s) => Engine::start_with_source(parts.config, parts.transport, s)?,
    };
    Ok(Run {
        engine,
        emulator_end: parts.emulator_end,
        world: parts.world,
    })
}

impl Run {
    /// The emulated world's newest contact wrench (sensor frame, N and N·m, noise-free) with
    /// its `CLOCK_MONOTONIC` stamp; `None` on a network interface or before the emulator first
    /// stepped.
    pub fn world_wrench(&mut self) -> Option<Stamped<[f64; 6]>> {
        let s = self.world.as_mut()?.latest();
        (s.seq > 0).then_some(s)
    }

    /// Waits for the engine to finish.
    ///
    /// # Errors
    /// What stopped the engine before its cycle ran (bring-up), or a panicked thread.
    pub fn join(self) -> Result<Finished> {
        let (report, telemetry) = self.engine.join()?;
        // The link is dropped with the engine thread's session, before join returns.
        let emulator = self.emulator_end.and_then(|rx| rx.try_recv().ok());
        Ok(Finished {
            report,
            telemetry,
            emulator,
        })
    }
}
