//! One control cycle (docs/design.md §3), as a [`Controller`] that maps this cycle's decoded bus inputs
//! to the drives' outputs and a telemetry sample. The engine thread does the exchange around it.
//!
//! Per cycle: decode → safety ([`crate::safety::SafetyMonitor`]) → forward kinematics → wrench to
//! the task frame (`f = sign · R_flange · R_sensor · (raw − bias)`, bias from the tare) → filter
//! → IAAC on the selected axes (ef = f − fd, eq. (9)–(11)) → xr = xd(t) + ex → the bound on the
//! reference's speed and acceleration ([`crate::limiter`]; when it clips, the law continues from
//! the clipped reference) → inverse kinematics from the current joint command, then joint limits
//! and a per-joint rate limit → CSP targets. fd is clamped to the force limit whatever set it
//! (the task, a command, a profile).
//!
//! # The force source ([`ForceSource`])
//! The raw wrench comes from the EtherCAT F/T sensor's PDO, or from an external source (a CAN
//! sensor read on its own thread) whose newest sample the engine reads from the latest-value
//! slot every cycle ([`CycleInputs::external`]). An external sample is new when its counter
//! moved; only new samples are tared and counted toward a stuck sensor, and the filter runs
//! every cycle on the held value (a zero-order hold at the cycle rate). Its age — the cycle's
//! wake minus the stamp of the last *new* sample, so a source repeating its counter ages too —
//! goes to the safety monitor's stale-source rule; its status and NaN/range readings to the
//! sensor rules. The calibration (rotation, sign, bias, tare) applies to both sources alike.
//!
//! The inverse kinematics is seeded with the last joint *command*, not the measured joints: the
//! measurement lags the command by the drives' interpolation and carries encoder noise (and,
//! under fault injection, glitches), while the command is the continuous path the drives follow;
//! the measured joints feed the forward kinematics (the flange rotation for the wrench) and
//! safety.
//!
//! # Lifecycle ([`Mode`])
//! enabling (CiA 402, targets = actual positions) → taring (hold, average N raw samples) →
//! ready (hold; waits for `Start` unless autostart) → running (the [`crate::task::TaskRunner`])
//! → stopping → disabling → finished. Stops:
//! - **controlled stop**: hold xd, ramp fd to 0 over `force_ramp_s` with the law running (the
//!   tool lifts off by itself: with fd = 0 a pressing force gives a retracting ex), then disable;
//! - **retract and stop**: the law is frozen (the reading is not trusted), xr moves away from the
//!   surface along the force axis by `retract_distance` at `retract_speed`, then disable;
//! - **quick stop**: controlword quick stop to every drive, then disable.
//!
//! A finished task and a commanded stop take the controlled stop, then retract. A more severe
//! stop overrides a milder one in progress. Every stop ends with the drives disabled (or their
//! disable timed out, which the record says) and its [`StopRecord`] kept.
//!
//! Nothing in [`Controller::step`] allocates, locks, logs or panics. [`Controller::step_timed`]
//! is the same step with each of its stages timed ([`crate::stage`]: decode, kinematics, filter,
//! safety, setpoint, law, encode), as the engine runs it.
//!
//! # Layout
//! - `config`: [`CycleConfig`] and its checks;
//! - `io`: what a cycle takes ([`CycleInputs`]) and gives ([`StepResult`]);
//! - `controller`: the [`Controller`]'s state, construction, reports and [`Controller::step`];
//! - `force`: the reading, the wrench in the task frame, its filter and the tare's bias;
//! - `mode`: the modes and the state each carries (types);
//! - `startup`: the start-up modes' transitions (enabling → taring → ready → running);
//! - `setpoint`: the running task's setpoint and the fd clamp;
//! - `reference`: the law, the limited reference and the inverse kinematics;
//! - `stop`: why a run stopped, its reason and record (types);
//! - `stopping`: the stop's decision and the stop modes' transitions;
//! - `drives`: the seven CiA 402 enablers stepped together;
//! - `command`: the supervisor's commands;
//! - `ramp`: how a live command comes into force — fd and the gains along a smooth transition
//!   over `command_ramp_s`, never a step (the transitions' state); `ramping`: the cycle
//!   stepping them;
//! - `counts`: per-phase force-error statistics and what the limits did;
//! - `guard`: the stiffness estimate and the gain guard (docs/design.md §2.10).
//!
//! The facets of the controller (`startup`, `stopping`, `ramping`, `setpoint`, `reference`,
//! `guard`) are `impl Controller` blocks that take the types they step from the type-only
//! modules, so no module imports one that imports it back.

mod command;
mod config;
mod controller;
mod counts;
mod drives;
mod force;
mod guard;
mod guard_search;
mod guarding;
mod io;
mod mode;
mod ramp;
mod ramping;
mod reference;
mod setpoint;
mod startup;
mod stop;
mod stopping;

pub use config::{CycleConfig, FilterConfig, ForceSource, MAX_RETRACT_S, SensorConfig, StopConfig};
pub use controller::Controller;
pub use counts::{LimitCounts, MAX_PHASES, PhaseStats};
pub use guard::{GuardAction, GuardConfig, GuardEvent, MAX_GUARD_EVENTS};
pub use guard_search::{SIGN_TESTS_PER_50_US, sign_tests_per_cycle};
pub use io::{CycleInputs, CycleOutputs, CycleState, ExternalInput, StepResult};
pub use mode::Mode;
pub use ramp::S_MAX;
pub use stop::{STALL_MIN_PERIODS, STALL_WINDOW_NS, StopReason, StopRecord};

#[cfg(test)]
mod external_tests;
#[cfg(test)]
mod tests;
