//! Where the cycle stands.

/// Where the cycle stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Enabling the drives.
    Enabling,
    /// Averaging the tare.
    Taring,
    /// Holding; waiting for `Start`.
    Ready,
    /// Running the task.
    Running,
    /// A controlled stop: fd ramping to 0.
    ControlledStop,
    /// Moving away from the surface.
    Retracting,
    /// Quick stop of all drives.
    QuickStopping,
    /// Disabling the drives.
    Disabling,
    /// Done: drives disabled (or their disable timed out).
    Finished,
}
