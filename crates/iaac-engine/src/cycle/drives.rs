//! The seven drives' CiA 402 enablers, stepped together.

use crate::JOINTS;
use crate::cia402::{DriveEnabler, Goal, Progress};

/// One enabler per joint, all on the same goal.
pub(super) struct Drives([DriveEnabler; JOINTS]);

/// What the drives' enablers gave this cycle.
#[derive(Debug, Clone, Copy)]
pub(super) struct DriveStep {
    /// The controlwords to send.
    pub(super) controlword: [u16; JOINTS],
    /// Each drive's progress with the goal.
    pub(super) progress: [Progress; JOINTS],
    /// The worst of them (dropped > timed out > pending > done).
    pub(super) worst: Progress,
}

impl Drives {
    /// Enablers that give a goal `timeout_cycles` cycles, on their way to enable.
    pub(super) fn enabling(timeout_cycles: u32) -> crate::Result<Self> {
        let enabler = DriveEnabler::new(timeout_cycles)?;
        let mut drives = Self(core::array::from_fn(|_| enabler.clone()));
        drives.set_goal(Goal::Enable);
        Ok(drives)
    }

    /// A new goal for every drive.
    pub(super) fn set_goal(&mut self, goal: Goal) {
        self.0.iter_mut().for_each(|d| d.set_goal(goal));
    }

    /// One cycle of every enabler on its drive's statusword.
    pub(super) fn step(&mut self, statuswords: &[u16; JOINTS]) -> DriveStep {
        let mut progress = [Progress::Done; JOINTS];
        let mut controlword = [0u16; JOINTS];
        for j in 0..JOINTS {
            let s = self.0[j].step(statuswords[j]);
            controlword[j] = s.controlword;
            progress[j] = s.progress;
        }
        DriveStep {
            controlword,
            progress,
            worst: worst(&progress),
        }
    }

    /// Whether some drive has spent `cycles` or more on the current goal.
    pub(super) fn any_waited(&self, cycles: u32) -> bool {
        self.0.iter().any(|d| d.elapsed_cycles() >= cycles)
    }
}

impl DriveStep {
    /// The index of the first drive not done (0 if all are).
    pub(super) fn first_not_done(&self) -> u8 {
        self.progress
            .iter()
            .position(|p| *p != Progress::Done)
            .unwrap_or(0) as u8
    }
}

/// The worst progress of the drives (dropped > timed out > pending > done).
fn worst(p: &[Progress; JOINTS]) -> Progress {
    let rank = |p: &Progress| match p {
        Progress::Done => 0,
        Progress::Pending => 1,
        Progress::TimedOut => 2,
        Progress::Dropped => 3,
    };
    *p.iter().max_by_key(|p| rank(p)).unwrap_or(&Progress::Done)
}
