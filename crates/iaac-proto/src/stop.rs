//! The kinds of stop a run ends with, as the supervisor (Python) names them.

use core::fmt;

/// Why a run ended, in kind (the engine's stop reason carries the details).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopKind {
    /// Every phase of the task completed.
    Completed,
    /// The supervisor sent a stop.
    Commanded,
    /// The supervisor sent a shutdown.
    Shutdown,
    /// The safety monitor tripped.
    Safety,
    /// The drives did not enable in time.
    EnableTimeout,
    /// Inverse kinematics failed too many cycles in a row.
    IkFailed,
    /// The task could not go on (no contact found).
    Task,
    /// The engine ended without a stop record (it failed, or vanished); the supervisor's kind
    /// for a stop it could not read.
    Error,
    /// The supervisor's kind for a shutdown it sent because the process got SIGINT or SIGTERM
    /// (the engine itself reports [`StopKind::Shutdown`]).
    Signal,
    /// The run reached its configured duration: the engine's cycle bound, or the stop the
    /// supervisor sent at that time in real time (the engine reports that one as
    /// [`StopKind::Commanded`], the supervisor renames it).
    Duration,
}

impl StopKind {
    /// Every kind, in the order of [`STOP_KINDS`].
    pub const ALL: [Self; 10] = [
        Self::Completed,
        Self::Commanded,
        Self::Shutdown,
        Self::Safety,
        Self::EnableTimeout,
        Self::IkFailed,
        Self::Task,
        Self::Error,
        Self::Signal,
        Self::Duration,
    ];

    /// The kind's name, in snake case.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Commanded => "commanded",
            Self::Shutdown => "shutdown",
            Self::Safety => "safety",
            Self::EnableTimeout => "enable_timeout",
            Self::IkFailed => "ik_failed",
            Self::Task => "task",
            Self::Error => "error",
            Self::Signal => "signal",
            Self::Duration => "duration",
        }
    }

    /// The kind of `name`, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether a run that ended this way was stopped by a fault: every kind but completed and
    /// the stops on request.
    pub const fn is_fault(self) -> bool {
        !matches!(self, Self::Completed) && !self.is_requested()
    }

    /// Whether the run was stopped on request before its task ended: a stop or shutdown
    /// command, a signal, the configured duration.
    pub const fn is_requested(self) -> bool {
        matches!(
            self,
            Self::Commanded | Self::Shutdown | Self::Signal | Self::Duration
        )
    }
}

impl fmt::Display for StopKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The names of [`StopKind::ALL`], in order: the table handed to Python.
pub const STOP_KINDS: [&str; StopKind::ALL.len()] = {
    let mut names = [""; StopKind::ALL.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = StopKind::ALL[i].name();
        i += 1;
    }
    names
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kinds_are_the_names_the_supervisor_uses() {
        assert_eq!(
            STOP_KINDS,
            [
                "completed",
                "commanded",
                "shutdown",
                "safety",
                "enable_timeout",
                "ik_failed",
                "task",
                "error",
                "signal",
                "duration"
            ]
        );
        for k in StopKind::ALL {
            assert_eq!(StopKind::from_name(k.name()), Some(k));
            assert_eq!(k.to_string(), k.name());
        }
        assert_eq!(StopKind::from_name("crashed"), None);
        let clean: Vec<_> = StopKind::ALL.iter().filter(|k| !k.is_fault()).collect();
        assert_eq!(
            clean,
            [
                &StopKind::Completed,
                &StopKind::Commanded,
                &StopKind::Shutdown,
                &StopKind::Signal,
                &StopKind::Duration
            ]
        );
        let requested = StopKind::ALL.iter().filter(|k| k.is_requested()).count();
        assert_eq!(requested, 4, "all but completed of the clean kinds");
    }
}
