//! # iaac-daemon
//!
//! The Rust side of `iaac run`: the run configuration and the engine (crates/iaac-engine)
//! composed with the emulated arm (crates/ecat-sim) or a network card.
//!
//! - [`config`]: [`RunConfig`] — the one description of a run, read from TOML
//!   ([`RunConfig::from_toml`]: merged over the embedded, commented default
//!   [`config::DEFAULT_TOML`], unknown keys refused with "did you mean", every range and
//!   cross-section check made, each refusal a [`config::ConfigError`] naming the key, the value
//!   and what is allowed); [`RunConfig::engine_parts`] gives the engine's configuration and
//!   transport. The Python front reads the same type through the bindings (`iaac.RunConfig`).
//! - [`emulated`]: the emulated arm behind the engine's `FrameLink`, built from ecat-sim's own
//!   configuration (the run's `[bus.emulator]`), on a virtual clock or on real time.
//! - [`run`]: [`run::start`] — the engine started on the configured transport.
//!
//! The engine never depends on the emulator (docs/design.md); this crate is where they meet, and
//! the bindings (crates/iaac-py, `iaac._core`) sit on it. The configuration depends on the
//! emulator's configuration type, the emulated link on nothing of the configuration's.
//!
//! ## Why these dependencies
//!
//! - **toml** (0.9) reads the file and writes it back: the format users write, parsed where the
//!   schema is, so one parser judges every key.
//! - **serde_path_to_error** (0.1) records where in the document deserialization failed, so an
//!   unknown key or a wrong type is refused with its key path, not a line and column.
//! - **serde_json** writes a validated run for the Python side (plain data it reads with its
//!   standard library).

pub mod config;
pub mod emulated;
pub mod error;
pub mod run;

pub use config::RunConfig;
pub use error::{Error, Result};
