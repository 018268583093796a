//! Starting the engine on the configured transport.

use std::sync::mpsc;

use iaac_engine::engine::{Engine, RunReport};
use iaac_engine::ring::TelemetryConsumer;

use crate::config::RunConfig;
use crate::emulated::EmulatedEnd;
use crate::error::Result;

/// A running engine, with the emulator's end-state channel when the bus is emulated.
pub struct Run {
    /// The engine's handle: commands in, telemetry and statistics out.
    pub engine: Engine,
    emulator_end: Option<mpsc::Receiver<EmulatedEnd>>,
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
    let parts = config.engine_parts()?;
    let engine = Engine::start(parts.config, parts.transport)?;
    Ok(Run {
        engine,
        emulator_end: parts.emulator_end,
    })
}

impl Run {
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
