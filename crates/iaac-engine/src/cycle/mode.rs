//! Where the cycle stands: the modes and the state each carries (types only; the transitions
//! of the start-up modes are in [`super::startup`], the stop modes' in [`super::stopping`], the
//! running task's in [`super::setpoint`]).

use iaac_core::Vector6;

/// Where the cycle stands (the kind of its mode, without the mode's state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Enabling the drives.
    #[default]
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

impl Mode {
    /// The mode's name, snake case (`controlled_stop`): how the status names it.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Enabling => "enabling",
            Self::Taring => "taring",
            Self::Ready => "ready",
            Self::Running => "running",
            Self::ControlledStop => "controlled_stop",
            Self::Retracting => "retracting",
            Self::QuickStopping => "quick_stopping",
            Self::Disabling => "disabling",
            Self::Finished => "finished",
        }
    }

    /// The drives are expected in operation enabled.
    pub(super) const fn drives_enabled(self) -> bool {
        matches!(
            self,
            Self::Taring | Self::Ready | Self::Running | Self::ControlledStop | Self::Retracting
        )
    }

    /// The law may run (when the setpoint asks for force control).
    pub(super) const fn force_controlled(self) -> bool {
        matches!(self, Self::Running | Self::ControlledStop)
    }

    /// The reference is limited and tracked (otherwise the last joint command is held).
    pub(super) const fn tracking(self) -> bool {
        matches!(
            self,
            Self::Running | Self::ControlledStop | Self::Retracting | Self::Ready | Self::Taring
        )
    }
}

/// A mode and the state it carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum State {
    /// Enabling the drives; targets follow the actual positions.
    Enabling,
    /// Averaging the raw readings: their sum and count so far.
    Taring { sum: Vector6, n: u32 },
    /// Holding; waiting for `Start`.
    Ready,
    /// Running the task.
    Running,
    /// fd ramps from `fd_at_stop` to 0 over the ramp time; `t` into it so far, s. Then retract
    /// if `retract_after`, else disable.
    ControlledStop {
        t: f64,
        fd_at_stop: Vector6,
        retract_after: bool,
    },
    /// Moving away from the surface; `done` of the retract distance so far, m.
    Retracting { done: f64 },
    /// Quick stop of all drives.
    QuickStopping,
    /// Disabling the drives.
    Disabling,
    /// Done.
    Finished,
}

impl State {
    /// The mode's kind.
    pub(super) const fn kind(&self) -> Mode {
        match self {
            Self::Enabling => Mode::Enabling,
            Self::Taring { .. } => Mode::Taring,
            Self::Ready => Mode::Ready,
            Self::Running => Mode::Running,
            Self::ControlledStop { .. } => Mode::ControlledStop,
            Self::Retracting { .. } => Mode::Retracting,
            Self::QuickStopping => Mode::QuickStopping,
            Self::Disabling => Mode::Disabling,
            Self::Finished => Mode::Finished,
        }
    }
}
