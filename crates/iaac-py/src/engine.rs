//! `iaac._core.Engine`: the real-time engine (crates/iaac-engine) on the transport a
//! `RunConfig` (crates/iaac-daemon, JSON) names, and `default_run_config()`.
//!
//! The GIL is released around every call that can block or take time: start and join. The
//! state's lock is never held while the GIL is released (a thread holding the GIL may be
//! waiting for the lock), so `join` waits for the cycle thread by polling with the lock and the
//! GIL both released, and another Python thread can keep draining telemetry meanwhile. The telemetry dtype is built from `TelemetrySample::LAYOUT`, so the
//! struct stays the one description of a sample.

use std::sync::Mutex;

use iaac_daemon::RunConfig;
use iaac_daemon::run::{Finished, Run, start, start_with_source};
use iaac_engine::cycle::{CycleState, ForceSource, Mode, PhaseStats, StopReason, StopRecord};
use iaac_engine::engine::BusFinal;
use iaac_engine::ring::{
    ForceSample, LatestReader, LatestWriter, TelemetryConsumer, TelemetrySample, latest_slot,
};
use iaac_engine::safety::Reaction;
use iaac_engine::stage::{Stage, TimingSnapshot};
use iaac_engine::stats::StatsSnapshot;
use iaac_proto::{FAULT_BITS, STOP_KINDS, StopKind};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyFrozenSet, PyList, PyTuple};

use crate::command::PyCommand;
use crate::config::{PyRunConfig, config_error};
use crate::convert::{numbers, six, stamped_wrench_to_py};
use crate::errors::{engine_error, value_error};

enum State {
    /// Validated, not started; with the reading end of the external force slot
    /// (`force_source = external` only).
    Configured(Box<RunConfig>, Option<LatestReader<ForceSample>>),
    /// The cycle thread runs (or ran and was not joined).
    Running(Box<Run>),
    /// Joined: the report (as built for Python) and what was left in the ring.
    Joined {
        report: Py<PyDict>,
        telemetry: TelemetryConsumer,
    },
    /// Between states, while a start or join runs without the lock.
    Busy,
    /// A start or join failed; nothing left to do.
    Failed,
}

/// The engine of one run.
#[pyclass(name = "Engine", module = "iaac._core")]
pub struct PyEngine {
    state: Mutex<State>,
    /// The writing end of the external force slot (`force_source = external` only). Its lock
    /// is taken only by Python threads calling `publish_force`, with the GIL held and never
    /// released inside, so it is never contended; the cycle reads the slot's other end
    /// wait-free and never sees this lock.
    force: Option<Mutex<LatestWriter<ForceSample>>>,
}

fn locked<'a>(m: &'a Mutex<State>) -> std::sync::MutexGuard<'a, State> {
    // A panic while holding the lock leaves a state that is still whole.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The NumPy dtype of a telemetry sample, from the layout.
fn telemetry_dtype(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let np = py.import("numpy")?;
    let names = PyList::empty(py);
    let formats = PyList::empty(py);
    let offsets = PyList::empty(py);
    for f in TelemetrySample::LAYOUT {
        names.append(f.name)?;
        if f.count == 1 {
            formats.append(f.dtype)?;
        } else {
            formats.append((f.dtype, (f.count,)))?;
        }
        offsets.append(f.offset)?;
    }
    let spec = PyDict::new(py);
    spec.set_item("names", names)?;
    spec.set_item("formats", formats)?;
    spec.set_item("offsets", offsets)?;
    spec.set_item("itemsize", TelemetrySample::SIZE)?;
    np.getattr("dtype")?.call1((spec,))
}

fn samples_to_array<'py>(
    py: Python<'py>,
    samples: &[TelemetrySample],
) -> PyResult<Bound<'py, PyAny>> {
    let mut bytes = Vec::with_capacity(samples.len() * TelemetrySample::SIZE);
    for s in samples {
        bytes.extend_from_slice(s.as_bytes());
    }
    // A bytearray owns the memory and is writable, so the array is an ordinary writable one.
    let buf = PyByteArray::new(py, &bytes);
    let np = py.import("numpy")?;
    np.getattr("frombuffer")?.call1((buf, telemetry_dtype(py)?))
}

fn drain_all(telemetry: &mut TelemetryConsumer, max: usize) -> Vec<TelemetrySample> {
    let mut out = Vec::with_capacity(telemetry.len().min(max));
    telemetry.drain_into(&mut out, max);
    out
}

fn stats_dict<'py>(py: Python<'py>, s: &StatsSnapshot) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("nominal_period_ns", s.nominal_period_ns)?;
    d.set_item("cycles", s.cycles)?;
    d.set_item("period_min_ns", s.period_min_ns)?;
    d.set_item("period_mean_ns", s.period_mean_ns)?;
    d.set_item("period_max_ns", s.period_max_ns)?;
    d.set_item("jitter_p50_ns", s.jitter_p50_ns)?;
    d.set_item("jitter_p99_ns", s.jitter_p99_ns)?;
    d.set_item("jitter_p999_ns", s.jitter_p999_ns)?;
    d.set_item("jitter_max_ns", s.jitter_max_ns)?;
    d.set_item("jitter_overflow", s.jitter_overflow)?;
    d.set_item("missed_deadlines", s.missed_deadlines)?;
    d.set_item("overrun_events", s.overrun_events)?;
    d.set_item("stall_max_ns", s.stall_max_ns)?;
    d.set_item("lost_frames", s.lost_frames)?;
    d.set_item("late_replies", s.late_replies)?;
    d.set_item("late_max_ns", s.late_max_ns)?;
    d.set_item("wkc_errors", s.wkc_errors)?;
    d.set_item("dc_offset_max_ns", s.dc_offset_max_ns)?;
    d.set_item("frames_after_sync0", s.frames_after_sync0)?;
    d.set_item("stage_bin_ns", s.stages.bin_ns)?;
    let stages = PyDict::new(py);
    for stage in Stage::ALL {
        stages.set_item(stage.name(), timing_dict(py, s.stages.stage(stage))?)?;
    }
    d.set_item("stages", stages)?;
    d.set_item("work", timing_dict(py, &s.stages.work)?)?;
    d.set_item("compute", timing_dict(py, &s.stages.compute)?)?;
    Ok(d)
}

/// One stage's (or the whole work's) times, ns.
fn timing_dict<'py>(py: Python<'py>, t: &TimingSnapshot) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("count", t.count)?;
    d.set_item("min_ns", t.min_ns)?;
    d.set_item("mean_ns", t.mean_ns)?;
    d.set_item("p50_ns", t.p50_ns)?;
    d.set_item("p99_ns", t.p99_ns)?;
    d.set_item("p999_ns", t.p999_ns)?;
    d.set_item("max_ns", t.max_ns)?;
    Ok(d)
}

/// The kind of a stop, whose name (iaac-proto's table) the Python side reads.
const fn stop_kind(r: &StopReason) -> StopKind {
    match r {
        StopReason::Completed => StopKind::Completed,
        StopReason::Commanded => StopKind::Commanded,
        StopReason::Shutdown => StopKind::Shutdown,
        StopReason::Duration => StopKind::Duration,
        StopReason::Safety(_) => StopKind::Safety,
        StopReason::EnableTimeout { .. } => StopKind::EnableTimeout,
        StopReason::IkFailed { .. } => StopKind::IkFailed,
        StopReason::Task(_) => StopKind::Task,
        // The guard's stops protect the arm from the surface: safety stops, named by their message.
        StopReason::NoStableGains { .. } | StopReason::Oscillation { .. } => StopKind::Safety,
    }
}

const fn reaction_name(r: Reaction) -> &'static str {
    match r {
        Reaction::ControlledStop => "controlled",
        Reaction::RetractAndStop => "retract",
        Reaction::QuickStop => "quick_stop",
    }
}

fn stop_dict<'py>(py: Python<'py>, s: &StopRecord) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", stop_kind(&s.reason).name())?;
    d.set_item("message", s.to_string())?;
    d.set_item("reaction", reaction_name(s.reaction))?;
    d.set_item("at_ns", s.at_ns)?;
    d.set_item("phase", s.phase)?;
    d.set_item("stall_ns", s.stall_ns)?;
    Ok(d)
}

fn phase_dict<'py>(py: Python<'py>, p: &PhaseStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("cycles", p.cycles)?;
    d.set_item("mean", p.mean())?;
    d.set_item("rms", p.rms())?;
    d.set_item("max_abs", p.max_abs)?;
    d.set_item("max_force", p.max_force)?;
    d.set_item("max_force_raw", p.max_force_raw)?;
    Ok(d)
}

/// One CoE emergency of the report: where, when, what, and the CiA 301 meaning of its code.
fn emergency_dict<'py>(
    py: Python<'py>,
    e: &iaac_engine::emergency::EmergencyEvent,
) -> PyResult<Bound<'py, PyDict>> {
    let x = PyDict::new(py);
    x.set_item("position", e.position)?;
    x.set_item("device", e.device.to_string())?;
    x.set_item("at_ns", e.at_ns)?;
    x.set_item("code", e.emergency.code)?;
    x.set_item("register", e.emergency.register)?;
    // As numbers (a list), not bytes: the summary is JSON.
    x.set_item("data", e.emergency.data.map(u32::from).to_vec())?;
    x.set_item("meaning", e.emergency.meaning())?;
    Ok(x)
}

fn report_dict<'py>(py: Python<'py>, f: &Finished) -> PyResult<Bound<'py, PyDict>> {
    let r = &f.report;
    let d = PyDict::new(py);
    match &r.stop {
        Some(s) => d.set_item("stop", stop_dict(py, s)?)?,
        None => d.set_item("stop", py.None())?,
    }
    d.set_item(
        "disable",
        r.disable.map(|p| format!("{p:?}").to_lowercase()),
    )?;
    d.set_item("stats", stats_dict(py, &r.stats)?)?;
    let phases = PyList::empty(py);
    for p in &r.phases {
        phases.append(phase_dict(py, p)?)?;
    }
    d.set_item("phases", phases)?;
    d.set_item("contact_ns", r.contact_ns)?;
    d.set_item("bias", r.bias.to_vec())?;
    d.set_item("telemetry_dropped", r.telemetry_dropped)?;
    d.set_item("ik_failures", r.ik_failures)?;
    let limits = PyDict::new(py);
    limits.set_item("reference_limited_cycles", r.limits.reference_limited)?;
    limits.set_item("fd_clamped_cycles", r.limits.fd_clamped)?;
    limits.set_item("gains_refused", r.limits.gains_refused)?;
    d.set_item("limits", limits)?;
    let guard = PyList::empty(py);
    for e in &r.guard_events {
        let g = PyDict::new(py);
        g.set_item("time_s", e.at_ns as f64 * 1e-9)?;
        g.set_item("axis", e.axis)?;
        g.set_item("action", e.action.name())?;
        g.set_item("ke", e.ke)?;
        g.set_item("b", e.b)?;
        g.set_item("ki", e.ki)?;
        g.set_item("oscillation_rms", e.oscillation_rms)?;
        guard.append(g)?;
    }
    d.set_item("guard_events", guard)?;
    d.set_item("guard_event_count", r.guard_event_count)?;
    d.set_item("expected_wkc", r.expected_wkc)?;
    d.set_item("interpolation", (r.interpolation.0, r.interpolation.1))?;
    d.set_item("sync", r.sync.name())?;
    let al = PyList::empty(py);
    for e in &r.al_errors {
        let x = PyDict::new(py);
        x.set_item("position", e.position)?;
        x.set_item("state", e.state)?;
        x.set_item("code", e.code)?;
        x.set_item("text", iaac_proto::ethercat::al_status::describe(e.code))?;
        al.append(x)?;
    }
    d.set_item("al_errors", al)?;
    let emergencies = PyList::empty(py);
    for e in &r.emergencies {
        emergencies.append(emergency_dict(py, e)?)?;
    }
    d.set_item("emergencies", emergencies)?;
    d.set_item("emergency_count", r.emergency_count)?;
    match &r.dc {
        Some(dc) => {
            let x = PyDict::new(py);
            x.set_item("shift_ns", dc.shift_ns)?;
            x.set_item("difference_max_ns", dc.difference_max_ns)?;
            d.set_item("dc", x)?;
        }
        None => d.set_item("dc", py.None())?,
    }
    let bus = PyDict::new(py);
    match &r.bus_final {
        BusFinal::Init => {
            bus.set_item("state", "init")?;
            bus.set_item("failed", py.None())?;
            bus.set_item("detail", py.None())?;
        }
        BusFinal::Failed { state, detail } => {
            bus.set_item("state", "failed")?;
            bus.set_item("failed", *state)?;
            bus.set_item("detail", detail.as_str())?;
        }
    }
    match &f.emulator {
        Some(e) => {
            let emu = PyDict::new(py);
            emu.set_item(
                "al",
                e.al.iter()
                    .map(|s| format!("{s:?}").to_lowercase())
                    .collect::<Vec<_>>(),
            )?;
            emu.set_item("frames", e.frames)?;
            emu.set_item("q", e.q.to_vec())?;
            emu.set_item("time_ns", e.time_ns)?;
            bus.set_item("emulator", emu)?;
        }
        None => bus.set_item("emulator", py.None())?,
    }
    d.set_item("bus_final", bus)?;
    Ok(d)
}

/// A time in seconds (a finite number >= 0, not a bool) as ns.
fn seconds_ns(parameter: &str, v: &Bound<'_, PyAny>) -> PyResult<u64> {
    let t: f64 = if v.is_instance_of::<pyo3::types::PyBool>() {
        f64::NAN
    } else {
        v.extract()
            .map_err(|_| value_error(parameter, "must be a number of seconds (time.monotonic())"))?
    };
    // Up to ≈ 570 years of uptime: the stamp fits u64 ns.
    if !(0.0..1.8e10).contains(&t) {
        return Err(value_error(
            parameter,
            format!("= {t}: allowed a finite time >= 0 s on CLOCK_MONOTONIC (time.monotonic())"),
        ));
    }
    Ok((t * 1e9).round() as u64)
}

/// An integer 0 to `max` (a Python or NumPy integer, anything with `__index__`; not a bool, not
/// a float), or an error naming `parameter`.
fn integer(parameter: &str, v: &Bound<'_, PyAny>, max: u64, allowed: &str) -> PyResult<u64> {
    let bad = || value_error(parameter, format!("= {v}: allowed {allowed}"));
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad());
    }
    match v.extract::<u64>() {
        Ok(n) if n <= max => Ok(n),
        _ => Err(bad()),
    }
}

#[pymethods]
impl PyEngine {
    /// The engine of a validated run configuration; nothing starts yet (no thread, no bus).
    /// Construction makes every check the engine makes before it starts — `EngineConfig::
    /// validate`: the cycle's, the task's, the period's 0x60C2 encoding, the rings, the
    /// real-time options as far as they can be judged without the kernel — so it refuses what
    /// `start` would refuse for the configuration's sake (the schema refused all of it first,
    /// by key).
    #[new]
    fn new(py: Python<'_>, config: &PyRunConfig) -> PyResult<Self> {
        let config = config.inner.clone();
        // Everything the engine would refuse was refused by the configuration, by key.
        let parts = config.engine_parts().map_err(|e| config_error(py, e))?;
        // The slot exists from now on, so a sensor thread may publish before `start` (the
        // cycle judges the newest sample's age from its first cycle).
        let (force, source) = if parts.config.cycle.force_source == ForceSource::External {
            let (w, r) = latest_slot::<ForceSample>();
            (Some(Mutex::new(w)), Some(r))
        } else {
            (None, None)
        };
        Ok(Self {
            state: Mutex::new(State::Configured(Box::new(config), source)),
            force,
        })
    }

    /// Publishes one sample of the external force source: `wrench` (6 numbers, N and N·m,
    /// sensor frame; NaN and inf are passed on, so the cycle's rule trips), `stamp` (seconds on
    /// CLOCK_MONOTONIC, `time.monotonic()`, when it was measured or received), `seq` (the
    /// source's counter; the cycle takes a sample as new only when it moved) and `status`
    /// (0 valid). Wait-free for the cycle; any Python thread may call it, before or during the
    /// run.
    #[pyo3(signature = (wrench, stamp, seq, status = None))]
    fn publish_force(
        &self,
        wrench: &Bound<'_, PyAny>,
        stamp: &Bound<'_, PyAny>,
        seq: &Bound<'_, PyAny>,
        status: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let Some(writer) = &self.force else {
            return Err(value_error(
                "force_source",
                "publish_force needs force_source = {\"kind\": \"external\", ...}; this engine \
                 reads the EtherCAT sensor",
            ));
        };
        let wrench = six("wrench", &numbers("wrench", wrench)?)?;
        let stamp = seconds_ns("stamp", stamp)?;
        let counter = integer("seq", seq, u64::MAX, "an integer 0 to 2**64 - 1")?;
        let status = match status {
            None => 0,
            Some(v) => integer(
                "status",
                v,
                u64::from(u32::MAX),
                "an integer 0 to 2**32 - 1",
            )?,
        } as u32;
        writer
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .publish(
                stamp,
                ForceSample {
                    wrench,
                    counter,
                    status,
                },
            );
        Ok(())
    }

    /// The emulated world's newest contact wrench (F/T sensor frame, N and N·m, noise-free)
    /// as `(stamp, wrench)`, stamp in seconds on CLOCK_MONOTONIC; None on a network
    /// interface, before the emulator first stepped and after the join.
    fn world_wrench<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<(f64, Bound<'py, numpy::PyArray1<f64>>)>> {
        let mut st = locked(&self.state);
        let State::Running(run) = &mut *st else {
            return Ok(None);
        };
        Ok(run.world_wrench().map(|s| stamped_wrench_to_py(py, &s)))
    }

    /// Starts the cycle thread (bring-up, then the cycle).
    fn start(&self, py: Python<'_>) -> PyResult<()> {
        let (config, source) = {
            let mut st = locked(&self.state);
            match std::mem::replace(&mut *st, State::Busy) {
                State::Configured(c, s) => (c, s),
                other => {
                    *st = other;
                    return Err(engine_error("engine: already started"));
                }
            }
        };
        let result = py.detach(move || match source {
            None => start(&config),
            Some(s) => start_with_source(&config, s),
        });
        let mut st = locked(&self.state);
        match result {
            Ok(run) => {
                *st = State::Running(Box::new(run));
                Ok(())
            }
            Err(e) => {
                *st = State::Failed;
                Err(engine_error(e))
            }
        }
    }

    /// Sends a command (an `iaac._core.Command`: `SetForce`, `SetGains`, …; each was checked
    /// when it was built).
    fn send(&self, command: PyRef<'_, PyCommand>) -> PyResult<()> {
        let c = command.inner;
        let mut st = locked(&self.state);
        match &mut *st {
            State::Running(run) => run
                .engine
                .send(c)
                .map_err(|e| engine_error(format!("engine: {e}"))),
            _ => Err(engine_error("engine: not running")),
        }
    }

    /// Moves up to `max` queued telemetry samples (all if None) out, oldest first, as a NumPy
    /// structured array (dtype from `TelemetrySample::LAYOUT`). Never blocks.
    #[pyo3(signature = (max=None))]
    fn drain<'py>(&self, py: Python<'py>, max: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        let max = max.unwrap_or(usize::MAX);
        let mut st = locked(&self.state);
        let samples = match &mut *st {
            // A copy out of the ring: short, so it runs with the GIL (see the module docs).
            State::Running(run) => drain_all(run.engine.telemetry(), max),
            State::Joined { telemetry, .. } => drain_all(telemetry, max),
            _ => Vec::new(),
        };
        drop(st);
        samples_to_array(py, &samples)
    }

    /// Where the cycle stands as of its newest cycle: `time_ns` (its bus time), `mode` (the
    /// engine's mode, snake case),
    /// `paused`, `phase` (as the telemetry's), `phase_elapsed_s` (the task's time in it),
    /// `phase_duration_s` (None for an approach or outside the task) and `ramp_remaining_s`
    /// (until the live commands' transitions end). Once the cycle ended, `mode` is
    /// `finished`.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut st = locked(&self.state);
        let s = match &mut *st {
            State::Running(run) => run.engine.state(),
            State::Joined { .. } | State::Failed => CycleState {
                mode: Mode::Finished,
                phase: -1,
                ..CycleState::default()
            },
            _ => CycleState {
                phase: -1,
                ..CycleState::default()
            },
        };
        drop(st);
        let d = PyDict::new(py);
        d.set_item("time_ns", s.time_ns)?;
        d.set_item("mode", s.mode.name())?;
        d.set_item("paused", s.paused)?;
        d.set_item("phase", s.phase)?;
        d.set_item("phase_elapsed_s", s.phase_elapsed_s)?;
        d.set_item("phase_duration_s", s.phase_duration_s)?;
        d.set_item("ramp_remaining_s", s.ramp_remaining_s)?;
        Ok(d)
    }

    /// The newest cycle statistics.
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut st = locked(&self.state);
        match &mut *st {
            State::Running(run) => stats_dict(py, &run.engine.stats()),
            State::Joined { report, .. } => report
                .bind(py)
                .get_item("stats")?
                .ok_or_else(|| engine_error("engine: report without stats"))?
                .cast_into::<PyDict>()
                .map_err(engine_error),
            _ => stats_dict(py, &StatsSnapshot::default()),
        }
    }

    /// Whether the cycle thread has ended.
    #[getter]
    fn finished(&self) -> bool {
        match &*locked(&self.state) {
            State::Running(run) => run.engine.is_finished(),
            State::Configured(..) | State::Busy => false,
            State::Joined { .. } | State::Failed => true,
        }
    }

    /// Waits for the cycle thread (GIL released) and returns the run report as a dict. The
    /// telemetry not yet drained stays available to `drain()`, and other threads may drain
    /// while this waits. A signal (Ctrl-C) interrupts the wait, not the engine.
    fn join<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let run = loop {
            {
                let mut st = locked(&self.state);
                match &*st {
                    State::Running(run) if run.engine.is_finished() => {
                        if let State::Running(run) = std::mem::replace(&mut *st, State::Busy) {
                            break run;
                        }
                    }
                    State::Running(_) | State::Busy => {}
                    State::Joined { report, .. } => return Ok(report.bind(py).clone()),
                    State::Configured(..) | State::Failed => {
                        return Err(engine_error("engine: not started"));
                    }
                }
            }
            py.check_signals()?;
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(2)));
        };
        let result = py.detach(move || run.join());
        let mut st = locked(&self.state);
        match result {
            Ok(finished) => {
                let d = report_dict(py, &finished)?;
                *st = State::Joined {
                    report: d.clone().unbind(),
                    telemetry: finished.telemetry,
                };
                Ok(d)
            }
            Err(e) => {
                *st = State::Failed;
                Err(engine_error(e))
            }
        }
    }
}

/// Registers the engine's class and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEngine>()?;
    m.add("TELEMETRY_DTYPE", telemetry_dtype(m.py())?)?;
    m.add(
        "CYCLE_STAGES",
        PyTuple::new(m.py(), Stage::ALL.map(Stage::name))?,
    )?;
    add_vocabulary(m)
}

/// The tables the supervisor would otherwise retype, from iaac-proto: `FAULT_BITS` (bit → name
/// of every named fault and warning bit), `WARNING_BITS` (the bits that are warnings),
/// `STOP_KINDS` (every stop kind's name, in order), `CLEAN_STOP_KINDS` (the kinds that are
/// not faults) and `REQUESTED_STOP_KINDS` (the stops on request before the task's end).
fn add_vocabulary(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let bits = PyDict::new(py);
    for b in &FAULT_BITS {
        bits.set_item(b.bit(), b.name)?;
    }
    m.add("FAULT_BITS", bits)?;
    let warnings: Vec<u32> = FAULT_BITS
        .iter()
        .filter(|b| b.is_warning)
        .map(|b| b.bit())
        .collect();
    m.add("WARNING_BITS", PyFrozenSet::new(py, &warnings)?)?;
    m.add("STOP_KINDS", PyTuple::new(py, STOP_KINDS)?)?;
    let clean: Vec<&str> = StopKind::ALL
        .iter()
        .filter(|k| !k.is_fault())
        .map(|k| k.name())
        .collect();
    m.add("CLEAN_STOP_KINDS", PyFrozenSet::new(py, &clean)?)?;
    let requested: Vec<&str> = StopKind::ALL
        .iter()
        .filter(|k| k.is_requested())
        .map(|k| k.name())
        .collect();
    m.add("REQUESTED_STOP_KINDS", PyFrozenSet::new(py, &requested)?)?;
    Ok(())
}
