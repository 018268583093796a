//! # iaac-daemon
//!
//! The Rust side of `iaac run`: the engine (crates/iaac-engine) composed with the emulated arm
//! (crates/ecat-sim) or a network card, configured by one JSON document.
//!
//! - [`config`]: [`RunConfig`] — serde-deserializable from JSON (the Python supervisor
//!   serializes its validated TOML into it), unknown keys refused, every refusal naming its key
//!   path; [`RunConfig::into_engine`] gives the engine's `EngineConfig` and `Transport`;
//!   [`RunConfig::paper_default`] is the paper's unknown-surface task.
//! - [`emulated`]: the emulated arm behind the engine's `FrameLink` — ecat-sim's seven drives
//!   and F/T sensor built from ecat-sim's own configuration (the world at the configured pose,
//!   tool, surface, ke; sensor noise, bias and seed; scheduled link and application faults),
//!   on a virtual clock (`clock = "virtual"`) or on real time.
//! - [`run`]: [`run::start`] — the engine started on the configured transport.
//!
//! The engine never depends on the emulator (DESIGN §3); this crate is where they meet, and the
//! bindings (crates/iaac-py, `iaac._core.Engine`) sit on it.
//!
//! ## The JSON schema
//!
//! Every key is optional; what is left out keeps the value of [`RunConfig::paper_default`]
//! (shown). Units are SI except where a key says otherwise (`_deg`, `_hz`, `_ms`). Six-vectors
//! are ordered x, y, z, rx, ry, rz (forces fx … tz); seven-vectors are joints 1 to 7.
//!
//! ```json
//! {
//!   "rate_hz": 1000.0,              // 1 to 8000, a whole number of µs per period
//!   "clock": "virtual",             // "virtual" (lock-step, deterministic) | "realtime"
//!   "bus": "emulated",              // "emulated" | {"interface": "eth0"} (raw socket)
//!   "arm": {
//!     "base_to_shoulder": 0.2, "shoulder_to_elbow": 0.33, "elbow_to_wrist": 0.33,
//!     "wrist_to_flange": 0.14,
//!     "tool": 0.05,                 // probe length along the flange z, m
//!     "lower_deg": [-170, -120, -170, -120, -170, -120, -175],
//!     "upper_deg": [170, 120, 170, 120, 170, 120, 175],
//!     "initial_deg": [0, 60, 0, 60, 0, 60, 0],       // the emulated arm's start pose
//!     "joint_speed_limit_deg_s": [57.3, 57.3, 57.3, 57.3, 57.3, 57.3, 57.3]
//!   },
//!   "sensor": {
//!     "rotation": [[1,0,0],[0,1,0],[0,0,1]],          // sensor frame in the flange frame
//!     "sign": 1.0,                  // +1 | -1
//!     "bias": [0,0,0,0,0,0],        // used when tare_samples = 0
//!     "tare_samples": 200
//!   },
//!   "force_source": {"kind": "ethercat"},
//!     // | {"kind": "external", "max_age_s": 0.02}: the force comes from Engine.publish_force
//!     //   (the CAN sensor thread), stamped on CLOCK_MONOTONIC; a sample older than max_age_s
//!     //   (or none) is a stale-source fault (retract and stop); the sensor calibration
//!     //   above applies to it; clock = "realtime" only
//!   "controller": {
//!     "law": "iaac",                // "iaac" | "classical" (every ki must be 0)
//!     "axes": ["z"],                // force-controlled task axes
//!     "m": [1,1,1,1,1,1], "b": [300,300,300,300,300,300],
//!     "k": [0,0,0,0,0,0], "ki": [5,5,5,5,5,5],      // checked on the controlled axes only
//!     "u_max": 20.0,                // N, null for no saturation
//!     "realization": "cascade",     // "cascade" | "direct"
//!     "filter": {"kind": "first_order", "cutoff_hz": 30.0}
//!       // | {"kind": "none"} | {"kind": "fir", "cutoff_hz": 60, "taps": 15, "window": "hamming"}
//!       //   (window: rectangular | hann | hamming | blackman; taps odd, 3 to 1023)
//!   },
//!   "force_axis": 2,                // 0 | 1 | 2, one of controller.axes
//!   "task": [
//!     {"kind": "approach", "direction": [0,0,-1], "speed": 0.01, "contact_force": 1.0,
//!      "timeout": 5.0},             // s without contact → a task fault (speed × timeout of travel)
//!     {"kind": "hold", "duration": 2.0,
//!      "fd": {"kind": "piecewise", "pieces": [
//!        {"start": 0.0, "profile": {"kind": "quintic", "t0": 0, "t1": 1, "v0": 1, "v1": 5}},
//!        {"start": 1.0, "profile": 5.0}]}},
//!     {"kind": "move", "line": [-0.1, 0, 0], "duration": 4.0, "fd": 5.0}
//!   ],
//!   "autostart": true,              // false: wait for a "start" command after the tare
//!   "safety": {
//!     "max_lost_frames": 3, "max_wkc_errors": 3,
//!     "force_limit": [40,40,40,5,5,5], "sensor_range": [500,500,500,50,50,50],
//!     "stuck_samples": 50,          // 0: off
//!     "sensor_counter_timeout": 0.02, // s the F/T sample counter may stand still; null: off
//!     "reference_speed": 0.25, "reference_acceleration": 5.0,        // m/s, m/s² of xr
//!     "reference_angular_speed_deg_s": 60.0, "reference_angular_acceleration_deg_s2": 1200.0,
//!     "joint_limit_margin_deg": 0.0,
//!     "watchdog_timeout": null,     // s of supervisor silence; null: none
//!     "force_ramp_time": 0.5, "retract_distance": 0.01, "retract_speed": 0.02,
//!     "enable_timeout": 2.0, "ik_failures_tolerated": 10
//!   },
//!   "emulator": {                   // only with "bus": "emulated"; mapped onto ecat-sim's config
//!     "surface": {"kind": "curved", "gap": 0.003, "amplitude": 0.002, "wavelength": 0.2,
//!                 "direction": [1, 0]},
//!       // | {"kind": "flat", "gap": 0.003, "slope_x": 0, "slope_y": 0}
//!       // | {"kind": "profile", "profile": <profile>, "direction": [1, 0]}
//!       //   heights relative to the probe tip at the initial pose (negative: below it);
//!       //   s runs along direction from the tip; a profile's time axis is read as distance
//!     "ke": 27000.0, "force_noise": 0.2, "torque_noise": 0.02,
//!     "bias": [0,0,0,0,0,0], "seed": 1,
//!     "faults": {
//!       "seed": 0, "drop_rate": 0.0, "corrupt_rate": 0.0, "wkc_error_rate": 0.0,
//!       "event": []     // ecat-sim's [[faults.event]]: {"kind", "at_s", "duration_s",
//!                       //  "device", "code", "offset_counts", "counter_frozen"}, kind one of
//!                       //  link_down, power_loss, wkc_error, drive_fault, encoder_glitch,
//!                       //  ft_stuck, ft_nan, ft_saturated, ft_over_range, ft_heal
//!     }
//!   },
//!   "telemetry_capacity": 32768,    // samples in the ring (1 to 2^22)
//!   "max_cycles": 20000,            // shut down after this many cycles; null: no bound
//!   "pdu_timeout_ms": null,         // reply time-out, ms; null: ¾ period in the cycle (ethercrab's
//!                                   //  30 ms in bring-up) on a network card
//!   "rt": {                         // the cycle thread; every key off when left out
//!     "fifo_priority": null,        // SCHED_FIFO 1 to 99 (root or CAP_SYS_NICE)
//!     "cpus": null,                 // e.g. [1]: pinned there
//!     "lock_memory": false,         // mlockall + prefaulted stack
//!     "timer_slack_ns": null        // e.g. 1: wake at the deadline, not up to 50 µs after
//!   }
//! }
//! ```
//!
//! A profile (`fd`, the profile surface) is a number (a constant) or an object of kind
//! `constant {value}`, `step {at, before, after}`, `ramp {t0, v0, slope}`,
//! `sinusoid {offset, amplitude, frequency_hz, phase_rad}`, `quintic {t0, t1, v0, v1}` or
//! `piecewise {pieces: [{start, profile}, …]}` (iaac-core's `ProfileSpec`, the same description
//! the emulator's TOML reads; `from` is accepted for `start`).
//!
//! Errors name the key path, e.g.
//! ``config key `controller.ki[2]` = -1: allowed a finite number >= 0``.
//! Inside a tagged object (a phase, a profile, a filter, a surface) an unknown key is named
//! under the nearest path serde can see (`task[0].v2` for a key of `task[0].fd`).
//!
//! ## Why these dependencies
//!
//! - **serde_json** parses the document the supervisor writes (JSON: Python's standard library
//!   writes it, no TOML writer needed on the Python side).
//! - **serde_path_to_error** (0.1) records where in the document deserialization failed, so
//!   an unknown key or a wrong type is refused with its key path, not a line and column.

pub mod config;
pub mod emulated;
pub mod error;
pub mod run;

pub use config::RunConfig;
pub use error::{Error, Result};
