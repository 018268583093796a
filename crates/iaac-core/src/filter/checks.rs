//! The argument checks the designs and the slice paths share.

use crate::error::{Error, finite, positive};

/// Refuses a cutoff outside (0, Nyquist) and a non-positive sample rate.
pub(super) fn check_cutoff(cutoff_hz: f64, sample_rate_hz: f64) -> crate::Result<()> {
    positive("sample_rate_hz", sample_rate_hz)?;
    let fc = finite("cutoff_hz", cutoff_hz)?;
    if fc > 0.0 && fc < 0.5 * sample_rate_hz {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            parameter: "cutoff_hz",
            value: fc,
            allowed: "0 < cutoff_hz < sample_rate_hz / 2 (the Nyquist frequency)",
        })
    }
}

/// Refuses input and output slices of different lengths.
pub(super) fn check_lengths(input: usize, output: usize) -> crate::Result<()> {
    if input == output {
        Ok(())
    } else {
        Err(Error::Conflict {
            parameter: "output",
            other: "input",
            reason: "the output slice must have the input's length",
        })
    }
}
