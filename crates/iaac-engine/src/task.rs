//! A force-control task as a sequence of phases, each with its desired pose xd(t) and desired
//! force fd(t) (iaac-core [`Profile`]s in the phase's own time) and a duration.
//!
//! - [`Phase::Approach`]: move along a direction at a limited speed, admittance off, until the
//!   force along the force axis exceeds a threshold (contact), or fail after a distance.
//! - [`Phase::Hold`]: hold the pose where the previous phase ended and track fd(t).
//! - [`Phase::Move`]: move along a straight line (quintic time law, no velocity step at either
//!   end) while tracking fd(t).
//!
//! # No impact spike (docs/design.md §2.3)
//! With k = 0 in free space the force error is −fd, constant, and the integral of (9) winds up
//! until contact. The approach therefore runs with the admittance *off* and fd = 0: the law is
//! reset when contact is detected, so the first force-controlled phase starts with a zero
//! integral and ex = 0 from the pose at contact (bumpless). The approach speed bounds the force
//! rise at contact (ke · v per second), and u_max bounds what the integral can do after.
//!
//! Frames: the task frame is the arm's base frame. The force axis is one of its translation
//! axes (z by default); a force is positive when the tool presses (f = ke (xe − x) ≥ 0,
//! docs/design.md §2.6), and a positive ex retracts along it.

use iaac_core::profile::Profile;

use crate::Error;

/// One phase of a task.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Approach the surface until contact.
    Approach {
        /// Direction of motion in the task frame (normalized on validation), toward the surface.
        direction: [f64; 3],
        /// Speed, m/s (> 0).
        speed: f64,
        /// Contact is detected when the filtered force on the force axis exceeds this, N (> 0).
        contact_force: f64,
        /// Give up (a stop with [`TaskFailure::NoContact`]) after this distance, m (> 0).
        max_distance: f64,
    },
    /// Hold the pose and track a force.
    Hold {
        /// fd(t) on the force axis, N, t in the phase's time.
        fd: Profile,
        /// Duration, s (> 0).
        duration: f64,
    },
    /// Move along a line while tracking a force.
    Move {
        /// Displacement over the phase in the task frame, m.
        displacement: [f64; 3],
        /// fd(t) on the force axis, N.
        fd: Profile,
        /// Duration, s (> 0).
        duration: f64,
    },
}

/// Why a task could not go on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskFailure {
    /// The approach went its whole distance without contact.
    NoContact {
        /// Phase index.
        phase: usize,
        /// Distance travelled, m.
        distance: f64,
    },
}

/// A validated task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    phases: Vec<Phase>,
    force_axis: usize,
}

/// Refuses a value that is not finite or not > 0; `allowed` names the unit.
fn check_positive(parameter: &'static str, v: f64, allowed: &'static str) -> crate::Result<f64> {
    crate::error::positive_in(parameter, v, allowed)
}

impl Task {
    /// A task of `phases` with force control along task axis `force_axis` (0 = x, 1 = y, 2 = z).
    ///
    /// # Errors
    /// An empty task, a force axis not 0–2, a non-positive speed, threshold, distance or
    /// duration, a zero or non-finite direction or displacement component — each naming the
    /// parameter (`phases[1].duration`, …).
    pub fn new(phases: Vec<Phase>, force_axis: usize) -> crate::Result<Self> {
        if phases.is_empty() {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "phases",
                value: 0.0,
                allowed: "at least one phase",
            }));
        }
        if force_axis > 2 {
            return Err(Error::Core(iaac_core::Error::OutOfRange {
                parameter: "force_axis",
                value: force_axis as f64,
                allowed: "0, 1 or 2 (x, y, z of the task frame)",
            }));
        }
        let mut phases = phases;
        for p in &mut phases {
            match p {
                Phase::Approach {
                    direction,
                    speed,
                    contact_force,
                    max_distance,
                } => {
                    check_positive("approach.speed", *speed, "a value > 0 m/s")?;
                    check_positive("approach.contact_force", *contact_force, "a value > 0 N")?;
                    check_positive("approach.max_distance", *max_distance, "a value > 0 m")?;
                    let n = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
                    check_positive("approach.direction (norm)", n, "a non-zero vector")?;
                    direction.iter_mut().for_each(|d| *d /= n);
                }
                Phase::Hold { duration, .. } => {
                    check_positive("hold.duration", *duration, "a value > 0 s")?;
                }
                Phase::Move {
                    displacement,
                    duration,
                    ..
                } => {
                    check_positive("move.duration", *duration, "a value > 0 s")?;
                    for d in displacement.iter() {
                        if !d.is_finite() {
                            return Err(Error::Core(iaac_core::Error::NotFinite {
                                parameter: "move.displacement",
                                value: *d,
                            }));
                        }
                    }
                }
            }
        }
        Ok(Self { phases, force_axis })
    }

    /// The paper's unknown-surface task (section 5): approach down (−z) at `approach_speed`
    /// until 1 N, ramp to `force` N over 1 s and hold it for 1 s, then move `distance` m along x
    /// in `move_duration` s holding it.
    ///
    /// # Errors
    /// As [`Task::new`].
    pub fn paper_surface(
        force: f64,
        approach_speed: f64,
        distance: f64,
        move_duration: f64,
    ) -> crate::Result<Self> {
        let contact = 1.0;
        let ramp = Profile::piecewise([
            (0.0, Profile::quintic(0.0, 1.0, contact, force)?),
            (1.0, Profile::constant(force)?),
        ])?;
        Self::new(
            vec![
                Phase::Approach {
                    direction: [0.0, 0.0, -1.0],
                    speed: approach_speed,
                    contact_force: contact,
                    max_distance: 0.05,
                },
                Phase::Hold {
                    fd: ramp,
                    duration: 2.0,
                },
                Phase::Move {
                    displacement: [distance, 0.0, 0.0],
                    fd: Profile::constant(force)?,
                    duration: move_duration,
                },
            ],
            2,
        )
    }

    /// The phases.
    pub fn phases(&self) -> &[Phase] {
        &self.phases
    }

    /// The force axis (0–2).
    pub const fn force_axis(&self) -> usize {
        self.force_axis
    }
}

/// What the running task asks of the cycle this sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Desired position xd, task frame, m.
    pub xd: [f64; 3],
    /// Desired force on the force axis, N (0 during an approach).
    pub fd: f64,
    /// Whether the admittance acts (off during an approach).
    pub admittance: bool,
    /// Index of the active phase.
    pub phase: usize,
}

/// What one step of the task gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskStep {
    /// Go on with this setpoint.
    Run(Setpoint),
    /// A phase boundary was crossed and the law must restart from zero state (contact made).
    Contact(Setpoint),
    /// Every phase is done.
    Done,
    /// The task cannot go on.
    Failed(TaskFailure),
}

/// The task's progress, stepped once per cycle. Allocation-free.
#[derive(Debug, Clone)]
pub struct TaskRunner {
    task: Task,
    phase: usize,
    t: f64,
    origin: [f64; 3],
}

/// s(τ) = 10τ³ − 15τ⁴ + 6τ⁵, the quintic time law with zero velocity and acceleration at both ends.
fn quintic(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

impl TaskRunner {
    /// A runner at the start of `task`, from position `start` (task frame).
    pub fn new(task: Task, start: [f64; 3]) -> Self {
        Self {
            task,
            phase: 0,
            t: 0.0,
            origin: start,
        }
    }

    /// Back to the start of the first phase, from position `start`.
    pub fn restart(&mut self, start: [f64; 3]) {
        self.phase = 0;
        self.t = 0.0;
        self.origin = start;
    }

    /// The task.
    pub const fn task(&self) -> &Task {
        &self.task
    }

    /// The active phase index (= the number of phases when done).
    pub const fn phase(&self) -> usize {
        self.phase
    }

    /// Time in the active phase, s.
    pub const fn phase_time(&self) -> f64 {
        self.t
    }

    fn setpoint(&self) -> Setpoint {
        let (xd, fd, admittance) = match &self.task.phases[self.phase] {
            Phase::Approach {
                direction, speed, ..
            } => {
                let s = speed * self.t;
                (
                    core::array::from_fn(|i| self.origin[i] + direction[i] * s),
                    0.0,
                    false,
                )
            }
            Phase::Hold { fd, .. } => (self.origin, fd.eval(self.t), true),
            Phase::Move {
                displacement,
                fd,
                duration,
            } => {
                let s = quintic(self.t / duration);
                (
                    core::array::from_fn(|i| self.origin[i] + displacement[i] * s),
                    fd.eval(self.t),
                    true,
                )
            }
        };
        Setpoint {
            xd,
            fd,
            admittance,
            phase: self.phase,
        }
    }

    /// Advances by `dt` s with this cycle's filtered force on the force axis `force` and the
    /// current reference position `xr` (where a phase ends, the next begins).
    pub fn step(&mut self, dt: f64, force: f64, xr: [f64; 3]) -> TaskStep {
        if self.phase >= self.task.phases.len() {
            return TaskStep::Done;
        }
        self.t += dt;
        match &self.task.phases[self.phase] {
            Phase::Approach {
                contact_force,
                max_distance,
                speed,
                ..
            } => {
                if force > *contact_force {
                    // Contact: the next phase starts where the reference is now.
                    self.origin = xr;
                    self.next();
                    if self.phase >= self.task.phases.len() {
                        return TaskStep::Done;
                    }
                    return TaskStep::Contact(self.setpoint());
                }
                let distance = speed * self.t;
                if distance > *max_distance {
                    return TaskStep::Failed(TaskFailure::NoContact {
                        phase: self.phase,
                        distance,
                    });
                }
            }
            Phase::Hold { duration, .. } | Phase::Move { duration, .. } => {
                if self.t >= *duration {
                    // The next phase starts from the desired pose at the end of this one.
                    let end = self.setpoint().xd;
                    self.origin = end;
                    self.next();
                    if self.phase >= self.task.phases.len() {
                        return TaskStep::Done;
                    }
                }
            }
        }
        TaskStep::Run(self.setpoint())
    }

    fn next(&mut self) {
        self.phase += 1;
        self.t = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runner() -> TaskRunner {
        TaskRunner::new(
            Task::paper_surface(5.0, 0.01, 0.1, 2.0).unwrap(),
            [0.5, 0.0, 0.3],
        )
    }

    #[test]
    fn the_approach_moves_at_its_speed_with_the_law_off_until_contact() {
        let mut r = runner();
        let dt = 1e-3;
        let mut last = None;
        for _ in 0..100 {
            match r.step(dt, 0.2, [0.0; 3]) {
                TaskStep::Run(s) => last = Some(s),
                other => panic!("{other:?}"),
            }
        }
        let s = last.unwrap();
        assert!(!s.admittance && s.fd == 0.0 && s.phase == 0);
        assert!((s.xd[2] - (0.3 - 0.01 * 0.1)).abs() < 1e-12, "{:?}", s.xd);
        // Contact: the next phase starts at the reference given, law on, fd from the threshold.
        let xr = [0.5, 0.0, 0.299];
        match r.step(dt, 1.2, xr) {
            TaskStep::Contact(s) => {
                assert_eq!((s.phase, s.admittance, s.xd), (1, true, xr));
                assert!((s.fd - 1.0).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn hold_then_move_follow_their_profiles_and_end() {
        let mut r = runner();
        let xr = [0.5, 0.0, 0.29];
        r.step(1e-3, 2.0, xr);
        let mut fds = vec![];
        let mut xs = vec![];
        let mut done = false;
        for _ in 0..5000 {
            match r.step(1e-3, 5.0, xr) {
                TaskStep::Run(s) => {
                    fds.push(s.fd);
                    xs.push(s.xd[0]);
                }
                TaskStep::Done => {
                    done = true;
                    break;
                }
                other => panic!("{other:?}"),
            }
        }
        assert!(done, "2 s hold + 2 s move end within 5 s");
        assert!((fds[999] - 5.0).abs() < 1e-9 && (fds[1999] - 5.0).abs() < 1e-9);
        // The line: from 0.5 to 0.6 m, monotone, no step in either position or velocity.
        assert!((xs.last().unwrap() - 0.6).abs() < 1e-6);
        assert!(xs.windows(2).all(|w| w[1] >= w[0]));
        let v_first = (xs[2001] - xs[2000]) / 1e-3;
        assert!(v_first.abs() < 1e-3, "starts at rest: {v_first}");
    }

    #[test]
    fn no_contact_within_the_distance_fails() {
        let mut r = runner();
        let mut failed = None;
        for _ in 0..10_000 {
            if let TaskStep::Failed(f) = r.step(1e-3, 0.0, [0.0; 3]) {
                failed = Some(f);
                break;
            }
        }
        match failed {
            Some(TaskFailure::NoContact { phase: 0, distance }) => {
                assert!((distance - 0.05).abs() < 2e-5)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_tasks_are_refused_by_name() {
        let e = Task::new(vec![], 2).unwrap_err();
        assert!(e.to_string().contains("phases"));
        let e = Task::new(
            vec![Phase::Hold {
                fd: Profile::constant(1.0).unwrap(),
                duration: 0.0,
            }],
            2,
        )
        .unwrap_err();
        assert!(e.to_string().contains("hold.duration"), "{e}");
        let e = Task::new(
            vec![Phase::Approach {
                direction: [0.0; 3],
                speed: 0.01,
                contact_force: 1.0,
                max_distance: 0.1,
            }],
            2,
        )
        .unwrap_err();
        assert!(e.to_string().contains("direction"), "{e}");
        assert!(
            Task::new(
                vec![Phase::Hold {
                    fd: Profile::constant(1.0).unwrap(),
                    duration: 1.0
                }],
                3
            )
            .is_err()
        );
    }
}
