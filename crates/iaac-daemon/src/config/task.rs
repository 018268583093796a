//! `[task]`: the phases the cycle runs — approach until contact, hold a force, move along a line
//! while holding one — and whether it starts by itself.

use iaac_core::profile::ProfileSpec;

use super::profile::build;
use iaac_engine::task::{Phase as EnginePhase, Task};
use serde::{Deserialize, Serialize};

use super::error::{ConfigError, ConfigResult, num, ranged};

/// Fastest approach or move accepted, m/s.
pub const MAX_TASK_SPEED: f64 = 0.25;

/// A move's straight line in the task frame: it gives the displacement `to − from` from where
/// the previous phase ended (the contact is where the surface is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    /// Start, m.
    pub from: [f64; 3],
    /// End, m.
    pub to: [f64; 3],
}

impl Line {
    /// `to − from`, m.
    pub fn displacement(&self) -> [f64; 3] {
        core::array::from_fn(|i| self.to[i] - self.from[i])
    }

    /// Its length, m.
    pub fn length(&self) -> f64 {
        self.displacement()
            .iter()
            .map(|d| d * d)
            .sum::<f64>()
            .sqrt()
    }
}

/// One `[[task.phases]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Phase {
    /// Move along `direction` at `speed` with the force law off until the force reaches
    /// `contact_force`; a fault after `timeout` s without contact.
    Approach {
        /// Direction in the task frame (normalised).
        direction: [f64; 3],
        /// Speed, m/s.
        speed: f64,
        /// Force on the force axis that means contact, N.
        contact_force: f64,
        /// Longest approach, s.
        timeout: f64,
    },
    /// Hold the pose and track `fd` (N, phase time) for `duration` s.
    Hold {
        /// How long, s.
        duration: f64,
        /// The desired force (a number is a constant).
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        fd: ProfileSpec,
    },
    /// Move xd by `line` at the average `speed` (quintic time law) while tracking `fd`.
    Move {
        /// The line.
        line: Line,
        /// Average speed, m/s.
        speed: f64,
        /// The desired force (a number is a constant).
        #[serde(deserialize_with = "iaac_core::profile::spec::number_or_spec")]
        fd: ProfileSpec,
    },
}

impl Phase {
    /// The phase's kind, as the file writes it.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Approach { .. } => "approach",
            Self::Hold { .. } => "hold",
            Self::Move { .. } => "move",
        }
    }

    /// The longest the phase can take, s (an approach: its time-out).
    pub fn longest(&self) -> f64 {
        match self {
            Self::Approach { timeout, .. } => *timeout,
            Self::Hold { duration, .. } => *duration,
            Self::Move { line, speed, .. } => line.length() / speed,
        }
    }

    /// Its desired-force profile and how long it applies (none for an approach).
    pub fn force(&self) -> Option<(&ProfileSpec, f64)> {
        match self {
            Self::Approach { .. } => None,
            Self::Hold { fd, duration } => Some((fd, *duration)),
            Self::Move { fd, .. } => Some((fd, self.longest())),
        }
    }
}

/// `[task]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Start as soon as the tare is done (false: wait for a `start` command).
    pub autostart: bool,
    /// The phases, in order.
    pub phases: Vec<Phase>,
}

fn speed(key: &str, v: f64) -> ConfigResult<f64> {
    ranged(key, v, 0.0, MAX_TASK_SPEED, (true, false), "m/s")
}

impl TaskSpec {
    pub(super) fn check(&self) -> ConfigResult<()> {
        if self.phases.is_empty() {
            return Err(ConfigError::new(
                "task.phases",
                "[]",
                "a non-empty array of tables ([[task.phases]])",
            ));
        }
        for (i, p) in self.phases.iter().enumerate() {
            let key = |k: &str| format!("task.phases[{i}].{k}");
            match p {
                Phase::Approach {
                    direction,
                    speed: v,
                    contact_force,
                    timeout,
                } => {
                    // Its length as the engine normalises it: neither 0 nor infinite.
                    let norm = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
                    if !(norm.is_finite() && norm > 0.0) {
                        return Err(ConfigError::new(
                            key("direction"),
                            format!("{direction:?}"),
                            "a finite, non-zero vector whose length is finite and non-zero too",
                        ));
                    }
                    speed(&key("speed"), *v)?;
                    ranged(
                        &key("contact_force"),
                        *contact_force,
                        0.0,
                        f64::INFINITY,
                        (true, true),
                        "N",
                    )?;
                    ranged(&key("timeout"), *timeout, 0.0, 3600.0, (true, false), "s")?;
                    // The engine bounds the approach by the distance speed × timeout.
                    if !(v * timeout > 0.0) {
                        return Err(ConfigError::new(
                            key("timeout"),
                            num(*timeout),
                            format!(
                                "(0, 3600] s and long enough that speed × timeout, the approach's \
                                 longest distance, is not 0 m (speed = {} m/s)",
                                num(*v)
                            ),
                        ));
                    }
                }
                Phase::Hold { duration, fd } => {
                    ranged(&key("duration"), *duration, 0.0, 1e6, (true, false), "s")?;
                    build(fd, &key("fd"))?;
                }
                Phase::Move { line, speed: v, fd } => {
                    let ends = [("from", &line.from), ("to", &line.to)];
                    for (end, point) in ends {
                        if let Some(j) = point.iter().position(|x| !x.is_finite()) {
                            return Err(ConfigError::new(
                                key(&format!("line.{end}[{j}]")),
                                num(point[j]),
                                "a finite coordinate, m",
                            ));
                        }
                    }
                    if line.length() == 0.0 {
                        return Err(ConfigError::new(
                            format!("task.phases[{i}].line.to"),
                            format!("{:?}", line.to),
                            "a point other than `from`",
                        ));
                    }
                    speed(&key("speed"), *v)?;
                    // The engine moves by to − from over length / speed: both finite.
                    if !(line.displacement().iter().all(|d| d.is_finite())
                        && p.longest().is_finite())
                    {
                        return Err(ConfigError::new(
                            format!("task.phases[{i}].line.to"),
                            format!("{:?}", line.to),
                            "a point whose distance from `from` (and that / speed, the move's \
                             duration) is finite",
                        ));
                    }
                    build(fd, &key("fd"))?;
                }
            }
        }
        Ok(())
    }

    /// How long the task takes to load its force, s: the first force phase's fd when it is a
    /// quintic (its `t1 − t0`; the default task's 0 → 5 N over 1 s), or the first piece of a
    /// piecewise one that is; `None` when the task loads no other way it says.
    pub fn loading_time(&self) -> Option<f64> {
        fn quintic(fd: &ProfileSpec) -> Option<f64> {
            match fd {
                ProfileSpec::Quintic { t0, t1, .. } => Some(t1 - t0),
                ProfileSpec::Piecewise { pieces } => {
                    pieces.first().and_then(|p| quintic(&p.profile))
                }
                _ => None,
            }
        }
        let (fd, _) = self.phases.iter().find_map(Phase::force)?;
        quintic(fd).filter(|t| t.is_finite() && *t > 0.0)
    }

    /// The engine's task with force axis `force_axis` (0, 1 or 2).
    ///
    /// # Errors
    /// What the engine's task refuses, by key.
    pub fn engine(&self, force_axis: usize) -> ConfigResult<Task> {
        let mut phases = Vec::with_capacity(self.phases.len());
        for (i, p) in self.phases.iter().enumerate() {
            let key = |k: &str| format!("task.phases[{i}].{k}");
            phases.push(match p {
                Phase::Approach {
                    direction,
                    speed,
                    contact_force,
                    timeout,
                } => EnginePhase::Approach {
                    direction: *direction,
                    speed: *speed,
                    contact_force: *contact_force,
                    // The engine bounds the approach by distance: speed × timeout.
                    max_distance: speed * timeout,
                },
                Phase::Hold { duration, fd } => EnginePhase::Hold {
                    fd: build(fd, &key("fd"))?,
                    duration: *duration,
                },
                Phase::Move { line, fd, .. } => EnginePhase::Move {
                    displacement: line.displacement(),
                    fd: build(fd, &key("fd"))?,
                    duration: p.longest(),
                },
            });
        }
        Task::new(phases, force_axis)
            .map_err(|e| ConfigError::new("task.phases", e, "a task the engine runs"))
    }
}
