//! The refusals of the real-time setup: a value out of its range (before any system call), or the
//! kernel refusing a call, with the call's name and `errno`.

use std::fmt;

/// Why a real-time setting was not applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A value outside its range (priority, CPU list, timer slack), refused before any call.
    #[error("{0}")]
    Core(#[from] iaac_core::Error),
    /// The operating system refused a call because the process lacks the privilege for it.
    #[error("{call} not permitted: {} (errno {errno}); {hint}", OsText(*errno))]
    NotPermitted {
        /// The system call, as named in its man page.
        call: &'static str,
        /// The `errno` it returned.
        errno: i32,
        /// What grants the privilege.
        hint: &'static str,
    },
    /// The operating system refused a call for another reason.
    #[error("{call} failed: {} (errno {errno})", OsText(*errno))]
    Os {
        /// The system call, as named in its man page.
        call: &'static str,
        /// The `errno` it returned.
        errno: i32,
    },
}

/// Result with the real-time setup's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Renders an errno as the system's message in lower case ("operation not permitted"), without
/// allocating a `String` in the error value.
#[derive(Debug, Clone, Copy)]
pub struct OsText(pub i32);

impl fmt::Display for OsText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // std's message ends with " (os error N)"; the callers print the errno themselves.
        let text = std::io::Error::from_raw_os_error(self.0).to_string();
        let text = text.split(" (os error").next().unwrap_or(&text);
        let mut chars = text.chars();
        // Lowercase the first letter so the message reads as one sentence with a prefix.
        if let Some(first) = chars.next() {
            for c in first.to_lowercase() {
                fmt::Write::write_char(f, c)?;
            }
        }
        f.write_str(chars.as_str())
    }
}

/// The `errno` of the last failed call on this thread.
pub fn last_errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}
