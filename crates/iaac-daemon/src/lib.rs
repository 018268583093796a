//! # iaac-daemon
//!
//! placeholder
pub mod config;
pub mod emulated;
pub mod error;
pub mod run;

pub use config::RunConfig;
pub use error::{Error, Result};
