//! The power state of a CiA 402 drive, as the drive shows it in its statusword.

use core::fmt;

use super::statusword as sw;

/// The power state of a CiA 402 drive (CiA 402-2 §"device control", ETG.6010 §5.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PowerState {
    /// Initializing (self test); moves to switch on disabled by itself.
    NotReadyToSwitchOn,
    /// Powered down, waiting for shutdown.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on: power stage on, no torque.
    SwitchedOn,
    /// Enabled: follows the setpoints.
    OperationEnabled,
    /// Decelerating (or holding) after a quick stop.
    QuickStopActive,
    /// Reacting to a fault (decelerating to a stop); moves to fault by itself.
    FaultReactionActive,
    /// Fault: power stage off; needs a fault reset.
    Fault,
    /// A bit pattern that is no state of the machine (the statusword is kept). Only a
    /// MainDevice decoding what it read meets this; a drive is never in it.
    Unknown(u16),
}

/// Bits 0–3 and 6 of the statusword.
const MASK_WITHOUT_QUICK_STOP: u16 = sw::READY_TO_SWITCH_ON
    | sw::SWITCHED_ON
    | sw::OPERATION_ENABLED
    | sw::FAULT
    | sw::SWITCH_ON_DISABLED;
/// Bits 0–3, 5 and 6 of the statusword.
const MASK_WITH_QUICK_STOP: u16 = MASK_WITHOUT_QUICK_STOP | sw::QUICK_STOP;

impl PowerState {
    /// Decodes a statusword by the standard masks: `x0xx 0000` not ready to switch on,
    /// `x1xx 0000` switch on disabled, `x01x 0001` ready to switch on, `x01x 0011` switched on,
    /// `x01x 0111` operation enabled, `x00x 0111` quick stop active, `x0xx 1111` fault reaction
    /// active, `x0xx 1000` fault (bits 6 … 0). Bits outside the masks (voltage enabled, warning,
    /// remote, target reached, …) never change the state.
    pub const fn from_statusword(statusword: u16) -> Self {
        match (
            statusword & MASK_WITHOUT_QUICK_STOP,
            statusword & MASK_WITH_QUICK_STOP,
        ) {
            (0x00, _) => Self::NotReadyToSwitchOn,
            (0x40, _) => Self::SwitchOnDisabled,
            (_, 0x21) => Self::ReadyToSwitchOn,
            (_, 0x23) => Self::SwitchedOn,
            (_, 0x27) => Self::OperationEnabled,
            (_, 0x07) => Self::QuickStopActive,
            (0x0F, _) => Self::FaultReactionActive,
            (0x08, _) => Self::Fault,
            _ => Self::Unknown(statusword),
        }
    }

    /// The bits a drive in this state shows in 0x6041 bits 0–3, 5 and 6 (every other bit
    /// clear; a drive adds voltage enabled, remote and the rest itself). For
    /// [`PowerState::Unknown`], the statusword it was decoded from.
    pub const fn state_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0,
            Self::SwitchOnDisabled => sw::SWITCH_ON_DISABLED,
            Self::ReadyToSwitchOn => sw::READY_TO_SWITCH_ON | sw::QUICK_STOP,
            Self::SwitchedOn => sw::READY_TO_SWITCH_ON | sw::SWITCHED_ON | sw::QUICK_STOP,
            Self::OperationEnabled => {
                sw::READY_TO_SWITCH_ON | sw::SWITCHED_ON | sw::OPERATION_ENABLED | sw::QUICK_STOP
            }
            Self::QuickStopActive => {
                sw::READY_TO_SWITCH_ON | sw::SWITCHED_ON | sw::OPERATION_ENABLED
            }
            Self::FaultReactionActive => {
                sw::READY_TO_SWITCH_ON | sw::SWITCHED_ON | sw::OPERATION_ENABLED | sw::FAULT
            }
            Self::Fault => sw::FAULT,
            Self::Unknown(statusword) => statusword,
        }
    }

    /// Fault or fault reaction active.
    pub const fn is_fault(self) -> bool {
        matches!(self, Self::Fault | Self::FaultReactionActive)
    }

    /// The motor produces torque in this state: operation enabled, quick stop active, fault
    /// reaction active.
    pub const fn is_torque_on(self) -> bool {
        matches!(
            self,
            Self::OperationEnabled | Self::QuickStopActive | Self::FaultReactionActive
        )
    }

    /// The drive produces no torque in this state (nothing it could be commanded to do moves
    /// the axis): not ready, switch on disabled, ready to switch on, switched on, fault. An
    /// unknown pattern is neither this nor [`is_torque_on`](Self::is_torque_on): nothing is
    /// known of it.
    pub const fn is_torque_off(self) -> bool {
        matches!(
            self,
            Self::NotReadyToSwitchOn
                | Self::SwitchOnDisabled
                | Self::ReadyToSwitchOn
                | Self::SwitchedOn
                | Self::Fault
        )
    }
}

impl fmt::Display for PowerState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotReadyToSwitchOn => f.write_str("not ready to switch on"),
            Self::SwitchOnDisabled => f.write_str("switch on disabled"),
            Self::ReadyToSwitchOn => f.write_str("ready to switch on"),
            Self::SwitchedOn => f.write_str("switched on"),
            Self::OperationEnabled => f.write_str("operation enabled"),
            Self::QuickStopActive => f.write_str("quick stop active"),
            Self::FaultReactionActive => f.write_str("fault reaction active"),
            Self::Fault => f.write_str("fault"),
            Self::Unknown(sw) => write!(f, "unknown state (statusword 0x{sw:04x})"),
        }
    }
}
