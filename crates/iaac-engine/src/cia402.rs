//! CiA 402 drive enabling, MainDevice side: drive the controlword through shutdown (0x06) →
//! switch on (0x07) → enable operation (0x0F), with fault reset (a rising edge of bit 7) when the
//! drive is in fault, quick stop (0x02) and disable (0x00), each with a per-drive timeout counted
//! in cycles.
//!
//! The states, the statusword decoding and the command words are iaac-proto's
//! ([`iaac_proto::cia402`], re-exported here), the same words the emulated drive uses.

use iaac_proto::cia402::controlword::command;

use crate::error::Error;

pub use iaac_proto::cia402::{PowerState, statusword};

/// What the enabler is asked to bring the drive to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// Operation enabled, resetting a fault on the way if there is one.
    Enable,
    /// Switch on disabled (disable voltage): no torque. A drive in fault counts as reached.
    Disable,
    /// Quick stop: the drive decelerates on its quick-stop ramp and ends without torque.
    QuickStop,
}

/// Where the enabler stands with its goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// On the way.
    Pending,
    /// The goal state is reached (and held).
    Done,
    /// The goal was not reached within the timeout; the sequence keeps going, the caller
    /// decides (typically a disable or a quick stop of every drive).
    TimedOut,
    /// The goal was reached, then the drive left it by itself (a fault, a drive-side disable).
    /// There is no automatic recovery — a drive that faults in operation is not reset behind the
    /// safety monitor's back: the enabler holds disable voltage until a new goal is set.
    Dropped,
}

impl Progress {
    /// The progress of a group of drives (the arm's seven): the worst of theirs, in the order
    /// dropped > timed out > pending > done; done only when every drive is (and for an empty
    /// group).
    pub fn combine(steps: &[EnableStep]) -> Self {
        let rank = |p: Self| match p {
            Self::Done => 0,
            Self::Pending => 1,
            Self::TimedOut => 2,
            Self::Dropped => 3,
        };
        steps
            .iter()
            .map(|s| s.progress)
            .max_by_key(|&p| rank(p))
            .unwrap_or(Self::Done)
    }
}

/// One cycle's output of a [`DriveEnabler`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnableStep {
    /// The controlword to send this cycle.
    pub controlword: u16,
    /// The drive's power state as decoded from its statusword.
    pub state: PowerState,
    /// Progress with the goal.
    pub progress: Progress,
}

/// Cycles the fault-reset bit is held high before it is dropped for one cycle to make a new
/// rising edge (drives need a few milliseconds to act on a reset).
pub const FAULT_RESET_HOLD_CYCLES: u32 = 16;

/// Drives one CiA 402 drive toward a [`Goal`], one controlword per cycle. Allocation-free and
/// branch-only: meant to run in the cycle for each drive.
///
/// In cyclic synchronous position mode the caller must send the drive's actual position as its
/// target (0x607A ← 0x6064) on every cycle until the step reports [`Progress::Done`] for
/// [`Goal::Enable`]: a drive enabled onto a stale target jumps to it.
#[derive(Debug, Clone)]
pub struct DriveEnabler {
    goal: Goal,
    timeout_cycles: u32,
    elapsed: u32,
    reached: bool,
    last_controlword: u16,
    reset_high: u32,
    fault_resets: u32,
}

impl DriveEnabler {
    /// An enabler whose goals time out after `timeout_cycles` cycles (e.g. 2000 at 1 kHz for
    /// 2 s). It starts with the goal [`Goal::Disable`].
    ///
    /// # Errors
    /// [`Error::Core`] (`OutOfRange`) naming `timeout_cycles` if it is 0.
    pub fn new(timeout_cycles: u32) -> crate::Result<Self> {
        if timeout_cycles == 0 {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "timeout_cycles",
                value: 0.0,
                allowed: "at least 1 cycle",
            }));
        }
        Ok(Self {
            goal: Goal::Disable,
            timeout_cycles,
            elapsed: 0,
            reached: false,
            last_controlword: command::DISABLE_VOLTAGE,
            reset_high: 0,
            fault_resets: 0,
        })
    }

    /// Sets a new goal and restarts its timeout (also after a [`Progress::Dropped`]).
    pub fn set_goal(&mut self, goal: Goal) {
        self.goal = goal;
        self.elapsed = 0;
        self.reached = false;
        self.reset_high = 0;
    }

    /// The current goal.
    pub const fn goal(&self) -> Goal {
        self.goal
    }

    /// Cycles spent on the current goal so far (stops counting once it is reached).
    pub const fn elapsed_cycles(&self) -> u32 {
        self.elapsed
    }

    /// Fault resets issued (rising edges of bit 7) since construction.
    pub const fn fault_resets(&self) -> u32 {
        self.fault_resets
    }

    /// The controlword sent last.
    pub const fn last_controlword(&self) -> u16 {
        self.last_controlword
    }

    /// Whether `state` is where `goal` wants the drive.
    const fn is_reached(goal: Goal, state: PowerState) -> bool {
        use PowerState as S;
        match goal {
            Goal::Enable => matches!(state, S::OperationEnabled),
            Goal::Disable => matches!(
                state,
                S::SwitchOnDisabled | S::NotReadyToSwitchOn | S::Fault
            ),
            Goal::QuickStop => matches!(
                state,
                S::QuickStopActive | S::SwitchOnDisabled | S::NotReadyToSwitchOn | S::Fault
            ),
        }
    }

    /// The fault-reset pattern: a rising edge of bit 7, held, then dropped for a cycle so a
    /// drive that did not react gets a fresh edge.
    fn fault_reset(&mut self) -> u16 {
        if self.last_controlword & command::FAULT_RESET == 0 {
            self.reset_high = 1;
            self.fault_resets += 1;
            command::FAULT_RESET
        } else if self.reset_high < FAULT_RESET_HOLD_CYCLES {
            self.reset_high += 1;
            command::FAULT_RESET
        } else {
            self.reset_high = 0;
            command::DISABLE_VOLTAGE
        }
    }

    /// The controlword toward `goal` from `state`.
    fn command(&mut self, state: PowerState) -> u16 {
        use PowerState as S;
        use command as C;
        match self.goal {
            Goal::Enable => match state {
                S::SwitchOnDisabled => C::SHUTDOWN,
                S::ReadyToSwitchOn => C::SWITCH_ON,
                S::SwitchedOn | S::OperationEnabled => C::ENABLE_OPERATION,
                S::Fault => self.fault_reset(),
                // Leave quick stop through switch on disabled (transition 12), then start over.
                // Not ready and fault reaction move on by themselves; an unknown pattern gets
                // the safe command.
                S::QuickStopActive
                | S::NotReadyToSwitchOn
                | S::FaultReactionActive
                | S::Unknown(_) => C::DISABLE_VOLTAGE,
            },
            Goal::Disable => C::DISABLE_VOLTAGE,
            Goal::QuickStop => match state {
                S::OperationEnabled
                | S::QuickStopActive
                | S::ReadyToSwitchOn
                | S::SwitchedOn
                | S::SwitchOnDisabled => C::QUICK_STOP,
                S::NotReadyToSwitchOn | S::FaultReactionActive | S::Fault | S::Unknown(_) => {
                    C::DISABLE_VOLTAGE
                }
            },
        }
    }

    /// One cycle: decodes `statusword` and returns the controlword to send with the progress.
    pub fn step(&mut self, statusword: u16) -> EnableStep {
        let state = PowerState::from_statusword(statusword);
        let at_goal = Self::is_reached(self.goal, state);
        let (controlword, progress) = if self.reached && !at_goal {
            (command::DISABLE_VOLTAGE, Progress::Dropped)
        } else {
            let cw = self.command(state);
            if at_goal {
                self.reached = true;
                (cw, Progress::Done)
            } else {
                self.elapsed = self.elapsed.saturating_add(1);
                let p = if self.elapsed > self.timeout_cycles {
                    Progress::TimedOut
                } else {
                    Progress::Pending
                };
                (cw, p)
            }
        };
        self.last_controlword = controlword;
        EnableStep {
            controlword,
            state,
            progress,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PowerState as S;
    use proptest::prelude::*;

    /// Canonical statuswords of each state.
    const STATES: [(S, u16); 8] = [
        (S::NotReadyToSwitchOn, 0x0000),
        (S::SwitchOnDisabled, 0x0040),
        (S::ReadyToSwitchOn, 0x0021),
        (S::SwitchedOn, 0x0023),
        (S::OperationEnabled, 0x0027),
        (S::QuickStopActive, 0x0007),
        (S::FaultReactionActive, 0x000F),
        (S::Fault, 0x0008),
    ];

    // The decoding itself (every statusword against the standard's patterns) is tested in
    // iaac-proto; here the states are the enabler's inputs.

    #[test]
    fn controlword_table_for_every_state_and_goal() {
        use command as C;
        let expect = |goal, state| match (goal, state) {
            (Goal::Enable, S::SwitchOnDisabled) => C::SHUTDOWN,
            (Goal::Enable, S::ReadyToSwitchOn) => C::SWITCH_ON,
            (Goal::Enable, S::SwitchedOn | S::OperationEnabled) => C::ENABLE_OPERATION,
            (Goal::Enable, S::Fault) => C::FAULT_RESET,
            (Goal::Enable, _) => C::DISABLE_VOLTAGE,
            (Goal::Disable, _) => C::DISABLE_VOLTAGE,
            (Goal::QuickStop, S::NotReadyToSwitchOn | S::FaultReactionActive | S::Fault) => {
                C::DISABLE_VOLTAGE
            }
            (Goal::QuickStop, _) => C::QUICK_STOP,
        };
        for goal in [Goal::Enable, Goal::Disable, Goal::QuickStop] {
            for (state, sw) in STATES {
                let mut e = DriveEnabler::new(100).unwrap();
                e.set_goal(goal);
                let step = e.step(sw);
                assert_eq!(step.state, state);
                assert_eq!(
                    step.controlword,
                    expect(goal, state),
                    "{goal:?} from {state}"
                );
                let done = DriveEnabler::is_reached(goal, state);
                assert_eq!(
                    step.progress == Progress::Done,
                    done,
                    "{goal:?} from {state}"
                );
            }
        }
        let mut e = DriveEnabler::new(10).unwrap();
        e.set_goal(Goal::Enable);
        assert_eq!(
            e.step(0x0001).controlword,
            C::DISABLE_VOLTAGE,
            "unknown pattern: safe command"
        );
    }

    #[test]
    fn a_group_is_as_far_as_its_slowest_drive() {
        let step = |progress| EnableStep {
            controlword: 0,
            state: S::SwitchedOn,
            progress,
        };
        use Progress as P;
        assert_eq!(Progress::combine(&[]), P::Done);
        assert_eq!(Progress::combine(&[step(P::Done); 7]), P::Done);
        assert_eq!(
            Progress::combine(&[step(P::Done), step(P::Pending)]),
            P::Pending
        );
        assert_eq!(
            Progress::combine(&[step(P::TimedOut), step(P::Pending), step(P::Done)]),
            P::TimedOut
        );
        assert_eq!(
            Progress::combine(&[step(P::TimedOut), step(P::Dropped)]),
            P::Dropped
        );
    }

    #[test]
    fn zero_timeout_is_refused() {
        let e = DriveEnabler::new(0).unwrap_err();
        assert!(matches!(
            e,
            Error::Core(iaac_core::Error::OutOfRange {
                parameter: "timeout_cycles",
                ..
            })
        ));
    }

    #[test]
    fn a_stuck_drive_times_out_after_exactly_the_configured_cycles() {
        let mut e = DriveEnabler::new(5).unwrap();
        e.set_goal(Goal::Enable);
        for _ in 0..5 {
            assert_eq!(e.step(0x0000).progress, Progress::Pending);
        }
        assert_eq!(e.step(0x0000).progress, Progress::TimedOut);
        assert_eq!(
            e.step(0x0040).progress,
            Progress::TimedOut,
            "sticky until a new goal"
        );
        e.set_goal(Goal::Enable);
        assert_eq!(e.step(0x0040).progress, Progress::Pending);
        assert_eq!(e.elapsed_cycles(), 1);
    }

    #[test]
    fn fault_reset_is_a_rising_edge_held_then_renewed() {
        let mut e = DriveEnabler::new(1000).unwrap();
        e.set_goal(Goal::Enable);
        // Previous controlword had bit 7 clear, so the first cycle in fault is the edge.
        let mut cws = Vec::new();
        for _ in 0..(2 * FAULT_RESET_HOLD_CYCLES + 2) {
            cws.push(e.step(0x0008).controlword);
        }
        let hold = FAULT_RESET_HOLD_CYCLES as usize;
        assert!(cws[..hold].iter().all(|&c| c == command::FAULT_RESET));
        assert_eq!(
            cws[hold],
            command::DISABLE_VOLTAGE,
            "dropped to make a new edge"
        );
        assert_eq!(cws[hold + 1], command::FAULT_RESET);
        assert_eq!(e.fault_resets(), 2);
    }

    #[test]
    fn a_fault_after_enabling_is_not_reset_behind_the_monitors_back() {
        let mut e = DriveEnabler::new(100).unwrap();
        e.set_goal(Goal::Enable);
        assert_eq!(e.step(0x0027).progress, Progress::Done);
        for sw in [0x000F, 0x0008, 0x0008, 0x0040] {
            let s = e.step(sw);
            assert_eq!(
                (s.controlword, s.progress),
                (command::DISABLE_VOLTAGE, Progress::Dropped)
            );
        }
        assert_eq!(e.fault_resets(), 0);
        e.set_goal(Goal::Enable);
        assert_eq!(e.step(0x0040).controlword, command::SHUTDOWN);
    }

    /// A CiA 402 drive as the standard describes its device side, with a response delay.
    #[derive(Debug, Clone)]
    struct ModelDrive {
        state: S,
        last_cw: u16,
        delay: u32,
        pending: u32,
        /// Quick stop active goes on to switch on disabled by itself (quick stop option 1/2).
        qs_auto_disable: bool,
        /// A rising edge of bit 7 was seen in fault; the reset completes after the delay.
        reset_latched: bool,
    }

    impl ModelDrive {
        fn statusword(&self) -> u16 {
            // Voltage enabled and remote set, as on a real powered drive.
            STATES.iter().find(|(s, _)| *s == self.state).unwrap().1 | 0x0210
        }
        /// The state the drive would go to under `cw` (None: stays).
        fn target(&self, cw: u16) -> Option<S> {
            match self.state {
                S::NotReadyToSwitchOn => Some(S::SwitchOnDisabled),
                S::FaultReactionActive => Some(S::Fault),
                S::Fault => self.reset_latched.then_some(S::SwitchOnDisabled),
                _ if cw & 0x80 != 0 => None,
                S::SwitchOnDisabled => (cw & 0x07 == 0x06).then_some(S::ReadyToSwitchOn),
                S::ReadyToSwitchOn => match cw & 0x0F {
                    c if c & 0x02 == 0 || c & 0x06 == 0x02 => Some(S::SwitchOnDisabled),
                    0x07 => Some(S::SwitchedOn),
                    _ => None,
                },
                S::SwitchedOn => match cw & 0x0F {
                    c if c & 0x02 == 0 || c & 0x06 == 0x02 => Some(S::SwitchOnDisabled),
                    0x06 | 0x0E => Some(S::ReadyToSwitchOn),
                    0x0F => Some(S::OperationEnabled),
                    _ => None,
                },
                S::OperationEnabled => match cw & 0x0F {
                    c if c & 0x02 == 0 => Some(S::SwitchOnDisabled),
                    c if c & 0x06 == 0x02 => Some(S::QuickStopActive),
                    0x06 | 0x0E => Some(S::ReadyToSwitchOn),
                    0x07 => Some(S::SwitchedOn),
                    _ => None,
                },
                S::QuickStopActive => match cw & 0x0F {
                    c if c & 0x02 == 0 => Some(S::SwitchOnDisabled),
                    _ if self.qs_auto_disable => Some(S::SwitchOnDisabled),
                    _ => None,
                },
                S::Unknown(_) => None,
            }
        }
        fn apply(&mut self, cw: u16) {
            if self.state == S::Fault && cw & 0x80 != 0 && self.last_cw & 0x80 == 0 {
                self.reset_latched = true;
            }
            match self.target(cw) {
                Some(next) if self.pending >= self.delay => {
                    self.state = next;
                    self.reset_latched = false;
                    self.pending = 0;
                }
                Some(_) => self.pending += 1,
                None => self.pending = 0,
            }
            self.last_cw = cw;
        }
    }

    fn run(goal: Goal, drive: &mut ModelDrive, cycles: u32) -> (Progress, u32) {
        let mut e = DriveEnabler::new(cycles).unwrap();
        e.set_goal(goal);
        for n in 1..=cycles + 1 {
            let step = e.step(drive.statusword());
            if step.progress != Progress::Pending {
                return (step.progress, n);
            }
            drive.apply(step.controlword);
        }
        (Progress::Pending, cycles)
    }

    proptest! {
        /// From every state, with any response delay, each goal is reached through legal
        /// transitions well within the timeout — fault resets included (the model only resets
        /// on a rising edge of bit 7).
        #[test]
        fn every_goal_is_reached_from_every_state(
            start in 0usize..8, delay in 0u32..6, qs_auto in any::<bool>(), goal in 0usize..3,
        ) {
            let goal = [Goal::Enable, Goal::Disable, Goal::QuickStop][goal];
            let mut drive = ModelDrive {
                state: STATES[start].0, last_cw: 0, delay, pending: 0, qs_auto_disable: qs_auto, reset_latched: false,
            };
            let (progress, cycles) = run(goal, &mut drive, 200);
            prop_assert_eq!(progress, Progress::Done);
            prop_assert!(DriveEnabler::is_reached(goal, drive.state));
            // At most six transitions (fault reaction → fault → … → operation enabled).
            prop_assert!(cycles <= 6 * (delay + 1) + 2, "{} cycles", cycles);
        }
    }

    #[test]
    fn enabling_from_switch_on_disabled_sends_the_standard_sequence() {
        let mut drive = ModelDrive {
            state: S::SwitchOnDisabled,
            last_cw: 0,
            delay: 0,
            pending: 0,
            qs_auto_disable: false,
            reset_latched: false,
        };
        let mut e = DriveEnabler::new(10).unwrap();
        e.set_goal(Goal::Enable);
        let mut sent = Vec::new();
        loop {
            let s = e.step(drive.statusword());
            if s.progress == Progress::Done {
                break;
            }
            sent.push(s.controlword);
            drive.apply(s.controlword);
        }
        assert_eq!(sent, vec![0x06, 0x07, 0x0F]);
        assert_eq!(
            e.last_controlword(),
            0x0F,
            "enable operation is held once done"
        );
    }
}
