//! The crate's error type and the parameter checks its constructors share.

/// Everything that can go wrong in iaac-engine. Constructors refuse bad parameters up front;
/// operating-system calls that are refused come back with the call's name and its `errno`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A ring between the cycle and the supervisor is full; nothing was queued.
    #[error("the {ring} ring is full ({capacity} items); nothing was queued")]
    RingFull {
        /// Which ring (`command` or `telemetry`).
        ring: &'static str,
        /// Its capacity.
        capacity: usize,
    },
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
    /// Bring-up found fewer (or more) SubDevices than the configuration expects.
    #[error("bus has {found} subdevices, expected {expected} (seven drives and the F/T sensor)")]
    DeviceCount {
        /// SubDevices found on the line.
        found: usize,
        /// SubDevices expected.
        expected: usize,
    },
    /// A SubDevice at a line position does not carry the expected identity.
    #[error(
        "subdevice {position} (`{name}`) has vendor {vendor:#010x} product {product:#010x}, expected {role} with vendor {expected_vendor:#010x} product {expected_product:#010x}"
    )]
    WrongIdentity {
        /// Position on the line, 0-based.
        position: usize,
        /// Its name from the SII.
        name: String,
        /// What it should have been (`drive of joint 3`, `force/torque sensor`).
        role: String,
        /// Vendor id read.
        vendor: u32,
        /// Product code read.
        product: u32,
        /// Vendor id expected.
        expected_vendor: u32,
        /// Product code expected.
        expected_product: u32,
    },
    /// An SDO transfer to a SubDevice failed (abort or mailbox error).
    #[error("sdo {access} {index:#06x}:{sub} on {device} failed: {detail}")]
    Sdo {
        /// The device (`drive of joint 3`, `force/torque sensor`).
        device: String,
        /// `read` or `write`.
        access: &'static str,
        /// Object index.
        index: u16,
        /// Subindex.
        sub: u8,
        /// What ethercrab reported (the abort code for an abort).
        detail: String,
    },
    /// A SubDevice's value, read by SDO, is unusable.
    #[error("{device}: {what} = {value} is unusable; expected {allowed}")]
    BadDeviceValue {
        /// The device.
        device: String,
        /// The object or mapping entry, in words.
        what: String,
        /// The value read.
        value: i64,
        /// What would have been usable.
        allowed: &'static str,
    },
    /// The bus did not reach a state within its time-out.
    #[error("bus did not reach {state} within {waited_ms} ms: {detail}")]
    StateTimeout {
        /// The state asked for (`PRE-OP`, `SAFE-OP`, `OP`).
        state: &'static str,
        /// How long it was given, ms.
        waited_ms: u64,
        /// Which devices stayed behind, or ethercrab's error.
        detail: String,
    },
    /// The MainDevice failed during bring-up or shutdown (link error, time-out of a frame).
    #[error("ethercat {during} failed: {detail}")]
    Bus {
        /// The step (`discovery`, `safe-op`, …).
        during: &'static str,
        /// What ethercrab reported.
        detail: String,
    },
    /// The engine thread could not be started or ended abnormally.
    #[error("engine thread: {detail}")]
    Thread {
        /// What happened.
        detail: String,
    },
    /// A parameter was refused: non-finite, out of its range, or in conflict with another (the
    /// control core's parameter errors, shared by the engine's own constructors).
    #[error("{0}")]
    Core(#[from] iaac_core::Error),
    /// The operating system refused a call for another reason.
    #[error("{call} failed: {} (errno {errno})", OsText(*errno))]
    Os {
        /// The system call, as named in its man page.
        call: &'static str,
        /// The `errno` it returned.
        errno: i32,
    },
}

// The errno's text and the last errno are the real-time setup's, which owns the same two
// variants ([`iaac_proto::rt::Error`]); a refusal there becomes the same refusal here.
use iaac_proto::rt::OsText;
pub(crate) use iaac_proto::rt::last_errno;

impl From<iaac_proto::rt::Error> for Error {
    fn from(e: iaac_proto::rt::Error) -> Self {
        use iaac_proto::rt::Error as Rt;
        match e {
            Rt::Core(c) => Error::Core(c),
            Rt::NotPermitted { call, errno, hint } => Error::NotPermitted { call, errno, hint },
            Rt::Os { call, errno } => Error::Os { call, errno },
            // rt::Error is non-exhaustive; a new refusal still reads as the OS's.
            _ => Error::Thread {
                detail: e.to_string(),
            },
        }
    }
}

// The value checks are iaac-core's: the same refusal, the same words, with `?` lifting the core
// error into `Error::Core` where a function returns this crate's `Result`.
pub(crate) use iaac_core::error::{finite, positive};

/// Refuses a value that is not finite or not > 0; `allowed` says so with the unit
/// (`"a value > 0 m/s"`).
pub(crate) fn positive_in(
    parameter: &'static str,
    value: f64,
    allowed: &'static str,
) -> crate::Result<f64> {
    let value = finite(parameter, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter,
            value,
            allowed,
        }))
    }
}

/// Refuses an integer outside `lo..=hi`; `allowed` spells the range for the message.
pub(crate) fn in_range_u64(
    parameter: &'static str,
    value: u64,
    lo: u64,
    hi: u64,
    allowed: &'static str,
) -> crate::Result<u64> {
    if (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        // Values here are counts and nanoseconds far below 2^53, so f64 shows them exactly.
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter,
            value: value as f64,
            allowed,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_parameter_and_the_range() {
        let e = positive("force_limit", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `force_limit` = -1 is out of range; allowed: a value > 0"
        );
        let lifted = || -> crate::Result<f64> { Ok(finite("x", f64::NAN)?) };
        assert!(matches!(
            lifted(),
            Err(Error::Core(iaac_core::Error::NotFinite {
                parameter: "x",
                ..
            }))
        ));
        let e = in_range_u64("priority", 100, 1, 99, "1 to 99").unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `priority` = 100 is out of range; allowed: 1 to 99"
        );
        assert_eq!(in_range_u64("n", 5, 1, 9, "1 to 9"), Ok(5));
    }

    #[test]
    fn os_errors_name_the_call_and_the_errno() {
        let e = Error::NotPermitted {
            call: "sched_setscheduler",
            errno: libc::EPERM,
            hint: "h",
        };
        assert_eq!(
            e.to_string(),
            "sched_setscheduler not permitted: operation not permitted (errno 1); h"
        );
        let e = Error::Os {
            call: "mlockall",
            errno: libc::ENOMEM,
        };
        assert_eq!(
            e.to_string(),
            "mlockall failed: cannot allocate memory (errno 12)"
        );
    }
}
