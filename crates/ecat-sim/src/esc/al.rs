//! The AL (application layer) state machine of a SubDevice (ETG.1000.6 §6.4): which state
//! changes the MainDevice may request through AL control (0x0120), and how the result shows in AL
//! status (0x0130, bit 4 = error indication) and the AL status code (0x0134).

use crate::app::AlState;

/// AL status codes (ETG.1000.6 Table 11), defined once in crates/iaac-proto.
pub use iaac_proto::ethercat::al_status as code;

/// AL status bit 4: the state shown is the result of an error (acknowledge through 0x0120 bit 4).
pub const AL_ERROR_FLAG: u8 = 0x10;

impl AlState {
    /// The state's code in AL control/status bits 0–3.
    pub fn code(self) -> u8 {
        match self {
            AlState::Init => 1,
            AlState::PreOp => 2,
            AlState::Bootstrap => 3,
            AlState::SafeOp => 4,
            AlState::Op => 8,
        }
    }

    /// The state for an AL code, `None` for undefined codes.
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            1 => AlState::Init,
            2 => AlState::PreOp,
            3 => AlState::Bootstrap,
            4 => AlState::SafeOp,
            8 => AlState::Op,
            _ => return None,
        })
    }

    /// Ordering of the states along INIT < PRE-OP < SAFE-OP < OP (BOOT sits beside PRE-OP).
    fn rank(self) -> u8 {
        match self {
            AlState::Init => 0,
            AlState::PreOp | AlState::Bootstrap => 1,
            AlState::SafeOp => 2,
            AlState::Op => 3,
        }
    }
}

/// The outcome of an AL control write, before the SyncManager and application checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Nothing to do (same state requested, or a higher state while an error is unacknowledged).
    Stay,
    /// Perform this transition, subject to the configuration checks of the target state.
    Go(AlState),
    /// Refuse with this AL status code.
    Refuse(u16),
}

/// AL state, error flag and status code of one SubDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AlMachine {
    /// The current state.
    pub state: AlState,
    /// The error indication flag (AL status bit 4).
    pub error: bool,
    /// The AL status code (0x0134).
    pub status_code: u16,
    /// Whether the device supports BOOTSTRAP.
    pub bootstrap_supported: bool,
}

impl Default for AlMachine {
    fn default() -> Self {
        Self {
            state: AlState::Init,
            error: false,
            status_code: 0,
            bootstrap_supported: false,
        }
    }
}

impl AlMachine {
    /// Decide what an AL control write (0x0120 low byte) asks for. An acknowledge (bit 4)
    /// clears the error flag and code; while an error is not acknowledged, only requests to the
    /// same or a lower state are obeyed.
    pub fn decide(&mut self, control: u8) -> Decision {
        let ack = control & AL_ERROR_FLAG != 0;
        if ack {
            self.error = false;
            self.status_code = code::NO_ERROR;
        }
        let Some(to) = AlState::from_code(control & 0x0F) else {
            return Decision::Refuse(code::UNKNOWN_STATE);
        };
        if self.error && to.rank() > self.state.rank() {
            return Decision::Stay;
        }
        if to == self.state {
            return Decision::Stay;
        }
        let from = self.state;
        let allowed = match (from, to) {
            (_, AlState::Init) => true,
            (AlState::Init, AlState::PreOp) => true,
            (AlState::Init, AlState::Bootstrap) => {
                if !self.bootstrap_supported {
                    return Decision::Refuse(code::BOOTSTRAP_NOT_SUPPORTED);
                }
                true
            }
            (AlState::PreOp, AlState::SafeOp) => true,
            (AlState::SafeOp, AlState::Op) => true,
            (AlState::SafeOp | AlState::Op, AlState::PreOp) => true,
            (AlState::Op, AlState::SafeOp) => true,
            _ => false,
        };
        if allowed {
            Decision::Go(to)
        } else {
            Decision::Refuse(code::INVALID_STATE_CHANGE)
        }
    }

    /// Record a refused transition: the state stays, error flag and code are set.
    pub fn refuse(&mut self, status_code: u16) {
        self.error = true;
        self.status_code = status_code;
    }

    /// Fall to `state` because of an error (watchdog, power loss of the application, …).
    pub fn fall(&mut self, state: AlState, status_code: u16) {
        self.state = state;
        self.error = true;
        self.status_code = status_code;
    }

    /// The AL status byte (0x0130).
    pub fn status_byte(&self) -> u8 {
        self.state.code() | if self.error { AL_ERROR_FLAG } else { 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(state: AlState) -> AlMachine {
        AlMachine {
            state,
            ..AlMachine::default()
        }
    }

    #[test]
    fn standard_transitions_are_allowed() {
        assert_eq!(at(AlState::Init).decide(2), Decision::Go(AlState::PreOp));
        assert_eq!(at(AlState::PreOp).decide(4), Decision::Go(AlState::SafeOp));
        assert_eq!(at(AlState::SafeOp).decide(8), Decision::Go(AlState::Op));
        assert_eq!(at(AlState::Op).decide(4), Decision::Go(AlState::SafeOp));
        assert_eq!(at(AlState::Op).decide(2), Decision::Go(AlState::PreOp));
        assert_eq!(at(AlState::Op).decide(1), Decision::Go(AlState::Init));
        assert_eq!(at(AlState::Init).decide(1), Decision::Stay);
    }

    #[test]
    fn skipping_states_and_unknown_states_are_refused() {
        assert_eq!(
            at(AlState::Init).decide(4),
            Decision::Refuse(code::INVALID_STATE_CHANGE)
        );
        assert_eq!(
            at(AlState::Init).decide(8),
            Decision::Refuse(code::INVALID_STATE_CHANGE)
        );
        assert_eq!(
            at(AlState::PreOp).decide(8),
            Decision::Refuse(code::INVALID_STATE_CHANGE)
        );
        assert_eq!(
            at(AlState::Init).decide(5),
            Decision::Refuse(code::UNKNOWN_STATE)
        );
        assert_eq!(
            at(AlState::Init).decide(3),
            Decision::Refuse(code::BOOTSTRAP_NOT_SUPPORTED)
        );
        assert_eq!(
            at(AlState::PreOp).decide(3),
            Decision::Refuse(code::INVALID_STATE_CHANGE)
        );
    }

    #[test]
    fn error_needs_acknowledge_before_going_up() {
        let mut m = at(AlState::SafeOp);
        m.fall(AlState::SafeOp, code::SM_WATCHDOG);
        assert_eq!(m.status_byte(), 0x14);
        assert_eq!(m.decide(8), Decision::Stay);
        assert!(m.error);
        assert_eq!(m.decide(8 | AL_ERROR_FLAG), Decision::Go(AlState::Op));
        assert!(!m.error);
        assert_eq!(m.status_code, 0);
        let mut d = at(AlState::SafeOp);
        d.refuse(code::INVALID_OUTPUT_CONFIG);
        assert_eq!(d.decide(1), Decision::Go(AlState::Init));
    }

    #[test]
    fn codes_round_trip() {
        for s in [
            AlState::Init,
            AlState::PreOp,
            AlState::Bootstrap,
            AlState::SafeOp,
            AlState::Op,
        ] {
            assert_eq!(AlState::from_code(s.code()), Some(s));
        }
    }
}
