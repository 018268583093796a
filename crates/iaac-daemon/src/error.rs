//! The daemon's error: a refused configuration (naming its key) or the engine's own refusal.

use crate::config::ConfigError;

/// Why a run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The configuration was refused (the error names the key).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The engine refused to start or failed before its cycle ran.
    #[error("engine: {0}")]
    Engine(#[from] iaac_engine::Error),
}

/// Result with the daemon's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;
