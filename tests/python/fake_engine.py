"""A test double of the native engine behind :class:`iaac.engine.EngineHandle`.

It is not a stub: its cycle thread runs a real closed loop — the core's
:class:`iaac.IntegralAdmittance` on the configured force axis against a unilateral spring surface
(level, with the configured ridge along x), the one-sample measurement delay, the configured
filter, the task's phases (approach with the law off until contact, hold and move with their fd
profiles), a controlled stop (fd ramped to 0, then retract), a force-limit check and the
supervisor watchdog — and it hands out telemetry samples with the engine's
``TelemetrySample::LAYOUT`` dtype through the same ``drain()``, ``status()``, ``send()`` and
``stop_reason()`` the native engine will offer. It lives in the tests only.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

import iaac
from iaac import _core
from iaac.run import engine as eng
from iaac.run.config import Config

#: The engine's TelemetrySample::LAYOUT (crates/iaac-engine/src/ring.rs), as the binding exports
#: it: the fake's samples have exactly the engine's fields.
SAMPLE_DTYPE: np.dtype[np.void] = np.dtype(_core.TELEMETRY_DTYPE)

#: force_age_ns of a sample without an external force source (the EtherCAT sensor).
NO_FORCE_AGE = 2**64 - 1
FORCE_LIMIT_BIT = 1 << 7
WATCHDOG_BIT = 1 << 12
FRAME_LOST_BIT = 1 << 0
STOPPED_BIT = 1 << 31


@dataclass
class Inject:
    """Faults the fake injects, in bus time (s)."""

    #: Add this force (N) to the reading from this time on.
    force_spike_at: float | None = None
    force_spike: float = 0.0
    #: Report lost frames at these cycles.
    lost_frames: tuple[int, ...] = ()
    #: Make every cycle this late (ns) from this time on (an overrun when > the period) ...
    late_at: float | None = None
    late_ns: int = 0
    #: ... for this many cycles (None: to the end).
    late_cycles: int | None = None


class FakeEngine:
    """A closed loop on a thread behind the EngineHandle protocol (see the module docs).

    ``pace``: run cycles in real time (sleeping to each block of deadlines) instead of lock-step;
    a virtual-clock run is as fast as it goes. ``autostart``: start the task without a Start.
    ``watchdog``: stop when no heartbeat came for the watchdog time (wall clock) on the real-time
    clock, as the engine does (a virtual clock has none); off for tests that drive the fake
    without a supervisor.
    """

    def __init__(
        self,
        config: Config,
        *,
        inject: Inject | None = None,
        pace: bool | None = None,
        autostart: bool = True,
        block: int = 10,
        start_error: str | None = None,
        watchdog: bool = True,
    ) -> None:
        self.config = config
        self.inject = inject or Inject()
        self.pace = config.cycle.clock == "realtime" if pace is None else pace
        self.autostart = autostart
        self.block = block
        self.start_error = start_error
        self.watchdog = watchdog and config.cycle.clock == "realtime"
        self.dt = config.dt
        c = config.controller
        self.axis = config.force_axis
        self.law = iaac.IntegralAdmittance(
            list(c.m),
            list(c.b),
            list(c.k),
            list(c.ki),
            self.dt,
            u_max=None if all(math.isinf(u) for u in c.u_max) else list(c.u_max),
        )
        self.filter = _filter(c.filter, config.rate_hz)
        self._lock = threading.Lock()
        self._queue: list[NDArray[np.void]] = []
        self._commands: list[eng.Command] = []
        self._status: dict[str, Any] = {k: None for k in eng.STATUS_KEYS}
        self._status.update(
            mode="enabling",
            cycles=0,
            overruns=0,
            missed_deadlines=0,
            lost_frames=0,
            late_replies=0,
            wkc_errors=0,
            faults=0,
            telemetry_dropped=0,
            finished=False,
            time_ns=0,
            paused=False,
            ramp_remaining=0.0,
        )
        self._stop: dict[str, Any] | None = None
        self._thread: threading.Thread | None = None
        self._done = threading.Event()
        self.commands_seen: list[eng.Command] = []
        self.ring_capacity = 64

    # ---- EngineHandle -------------------------------------------------------------------------

    def start(self) -> None:
        if self.start_error is not None:
            raise eng.EngineError(self.start_error)
        self._thread = threading.Thread(target=self._run, name="fake-cycle", daemon=True)
        self._thread.start()

    def send(self, command: eng.Command) -> None:
        with self._lock:
            if self._done.is_set():
                raise eng.EngineError("the cycle has ended")
            if len(self._commands) >= self.ring_capacity:
                raise eng.EngineError("the command ring is full (capacity 64)")
            self._commands.append(command)

    def drain(self) -> NDArray[np.void]:
        with self._lock:
            blocks, self._queue = self._queue, []
        if not blocks:
            return np.zeros(0, dtype=SAMPLE_DTYPE)
        return np.concatenate(blocks)

    def status(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._status)

    def stop_reason(self) -> dict[str, Any] | None:
        with self._lock:
            return None if self._stop is None else dict(self._stop)

    def join(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    # ---- the cycle ----------------------------------------------------------------------------

    def _surface(self, x: float) -> float:
        w = self.config.bus.emulator.world.surface
        if w.kind == "plane":
            return float(w.height)
        return float(w.height + w.amplitude * math.sin(2.0 * math.pi * x / w.wavelength))

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as exc:  # noqa: BLE001  # pragma: no cover - a bug in the fake shows in the test
            with self._lock:
                self._stop = {
                    "kind": "error",
                    "message": repr(exc),
                    "reaction": None,
                    "at_ns": self._status["time_ns"],
                    "phase": None,
                }
        finally:
            with self._lock:
                self._status["finished"] = True
                self._status["mode"] = "finished"
            self._done.set()

    def _loop(self) -> None:
        cfg = self.config
        a = self.axis
        period_ns = cfg.period_ns
        ke = cfg.bus.emulator.world.ke
        sensor = cfg.bus.emulator.sensor
        rng = np.random.default_rng(sensor.seed)
        noise = sensor.force_noise
        phases = cfg.task.phases
        profiles = [_profile(p.fd) if p.kind != "approach" else None for p in phases]
        limit = cfg.safety.force_limit
        watchdog_ns = int(cfg.safety.watchdog_timeout * 1e9)
        wall0 = time.monotonic()
        last_beat_wall = wall0
        # State along the task axes (x, y, z): xd, xr; the tool follows xr one cycle late.
        xd = np.zeros(6)
        ex = np.zeros(6)
        x_prev_cmd = np.zeros(6)
        fd = np.zeros(6)
        fd_override: NDArray[np.float64] | None = None
        # A profile on one axis (SetForceProfile): (axis, profile, the time it began).
        fd_profile: tuple[int, Any, float] | None = None
        mode = "enabling"
        phase = -1
        completed = False  # the sample's phase is then len(phases), as the engine's
        phase_t0 = 0.0
        phase_x0 = np.zeros(6)
        paused = False
        stop_ramp_from = np.zeros(6)
        stop_t0 = 0.0
        retract_from = 0.0
        pending_stop: dict[str, Any] | None = None
        block: list[tuple[Any, ...]] = []
        starts: list[int] = []
        n = 0
        overruns = 0
        missed_total = 0
        late_left = self.inject.late_cycles
        lost = 0
        while True:
            t_ns = n * period_ns
            t = t_ns * 1e-9
            late = (
                self.inject.late_ns
                if (
                    self.inject.late_at is not None
                    and t >= self.inject.late_at
                    and (late_left is None or late_left > 0)
                )
                else 0
            )
            if late and late_left is not None:
                late_left -= 1
            missed = int(late // period_ns)
            overruns += missed > 0
            missed_total += missed
            with self._lock:
                cmds, self._commands = self._commands, []
            faults = 0
            for c in cmds:
                self.commands_seen.append(c)
                if isinstance(c, eng.Heartbeat):
                    last_beat_wall = time.monotonic()
                elif isinstance(c, eng.SetForce):
                    fd_override = np.array(c.fd)
                    fd_profile = None
                elif isinstance(c, eng.SetForceProfile):
                    if fd_override is None:
                        fd_override = fd.copy()
                    fd_profile = (c.axis, c.profile, t)
                elif isinstance(c, eng.SetGains):
                    for name in ("m", "b", "k", "ki"):
                        v = getattr(self.law, name).copy()
                        v[c.axis] = getattr(c, name)
                        setattr(self.law, name, v.tolist())
                elif isinstance(c, eng.Start):
                    paused = False
                    if mode == "ready":
                        mode = "running"
                elif isinstance(c, eng.Pause):
                    paused = True
                elif isinstance(c, (eng.Stop, eng.Shutdown)) and pending_stop is None:
                    kind = "commanded" if isinstance(c, eng.Stop) else "shutdown"
                    pending_stop = {
                        "kind": kind,
                        "message": f"{kind} by the supervisor",
                        "reaction": "controlled",
                    }
            # The tool is where the last command put it (the one-sample delay).
            height = self._surface(x_prev_cmd[0])
            f_true = max(ke * (height - x_prev_cmd[a]), 0.0)
            raw = np.zeros(6)
            raw[a] = f_true + (rng.uniform(-noise, noise) if noise else 0.0)
            if self.inject.force_spike_at is not None and t >= self.inject.force_spike_at:
                raw[a] += self.inject.force_spike
            if n in self.inject.lost_frames:
                faults |= FRAME_LOST_BIT
                lost += 1
            f = raw if self.filter is None else self.filter.step(raw)
            # Safety: force limit → retract; watchdog (wall time, as the supervisor beats).
            if pending_stop is None and mode not in ("enabling", "finished"):
                if abs(raw[a]) > limit[a]:
                    faults |= FORCE_LIMIT_BIT
                    pending_stop = {
                        "kind": "safety",
                        "reaction": "retract",
                        "message": f"force {('fx', 'fy', 'fz')[a]} = {raw[a]:.1f} N "
                        f"over its limit {limit[a]:g} N",
                    }
                elif self.watchdog and (time.monotonic() - last_beat_wall) * 1e9 > watchdog_ns:
                    faults |= WATCHDOG_BIT
                    pending_stop = {
                        "kind": "safety",
                        "reaction": "controlled",
                        "message": "safety: supervisor heartbeat too old",
                    }
            if pending_stop is not None and mode in ("enabling", "ready", "running"):
                with self._lock:
                    self._stop = {
                        **pending_stop,
                        "at_ns": t_ns,
                        "phase": phase if phase >= 0 else None,
                    }
                stop_t0 = t
                stop_ramp_from = fd.copy()
                mode = "retracting" if pending_stop["reaction"] == "retract" else "controlled_stop"
                retract_from = xd[a] + ex[a]
            # Modes.
            use_law = False
            if mode == "enabling":
                if t >= 0.01:
                    mode = "running" if self.autostart else "ready"
            elif mode == "running":
                if phase < 0:
                    phase, phase_t0, phase_x0 = 0, t, xd.copy()
                p = phases[phase]
                tp = t - phase_t0
                if paused:
                    pass
                elif p.kind == "approach":
                    xd[:3] = phase_x0[:3] + np.array(p.direction) * p.speed * tp
                    fd[:] = 0.0
                    if f[a] >= p.contact_force:
                        self.law.reset()
                        ex[:] = 0.0
                        phase, phase_t0, phase_x0 = phase + 1, t, xd.copy()
                    elif tp > p.timeout:
                        pending_stop = {
                            "kind": "task",
                            "reaction": "controlled",
                            "message": f"no contact in phase {phase}",
                        }
                else:
                    use_law = True
                    fd[a] = profiles[phase].eval(tp)
                    if p.kind == "move":
                        line = np.array(p.line.to) - np.array(p.line["from"])
                        duration = float(np.linalg.norm(line)) / p.speed
                        s = min(tp / duration, 1.0)
                        s5 = s * s * s * (10 - 15 * s + 6 * s * s)
                        xd[:3] = phase_x0[:3] + line * s5
                    else:
                        duration = p.duration
                    if tp >= duration and phase + 1 < len(phases):
                        phase, phase_t0, phase_x0 = phase + 1, t, xd.copy()
                    elif tp >= duration and pending_stop is None:
                        pending_stop = {
                            "kind": "completed",
                            "message": "task completed",
                            "reaction": "controlled",
                        }
                        completed = True
                if fd_override is not None and use_law:
                    fd = fd_override.copy()
                    if fd_profile is not None:
                        fd[fd_profile[0]] = fd_profile[1].eval(t - fd_profile[2])
            elif mode == "controlled_stop":
                use_law = True
                r = min((t - stop_t0) / cfg.safety.force_ramp_time, 1.0)
                fd = stop_ramp_from * (1.0 - r)
                if r >= 1.0:
                    mode, retract_from, stop_t0 = "retracting", xd[a] + ex[a], t
            elif mode == "retracting":
                d = min(cfg.safety.retract_speed * (t - stop_t0), cfg.safety.retract_distance)
                xd[a] = retract_from + d
                ex[:] = 0.0
                fd[:] = 0.0
                if d >= cfg.safety.retract_distance:
                    mode = "finished"
            if phase >= len(starts):
                starts.append(round(phase_t0 * 1e9))
            if use_law:
                ef = np.zeros(6)
                ef[a] = f[a] - fd[a]
                ex = self.law.step(ef)
            xr = xd + ex
            if mode == "finished":
                faults |= STOPPED_BIT
            wake = t_ns + late
            q = np.deg2rad(np.array(cfg.bus.emulator.world.initial_deg))
            block.append(
                (
                    n,
                    t_ns,
                    wake,
                    20_000,
                    missed,
                    faults,
                    q,
                    q,
                    raw,
                    f,
                    fd.copy(),
                    ex.copy(),
                    xd.copy(),
                    xr.copy(),
                    [0x1237] * 7 + [0],
                    NO_FORCE_AGE,
                    len(phases) if completed else phase,
                    # No estimate and no guard in the double: the gains in force.
                    [math.nan] * 6,
                    [math.nan] * 6,
                    list(self.law.b),
                    list(self.law.ki),
                    [0.0] * 6,
                    0,
                    0,
                    0,  # dc_offset_ns: the double's drives run free
                )
            )
            x_prev_cmd = xr.copy()
            n += 1
            done = mode == "finished"
            if len(block) >= self.block or done:
                arr = np.array(block, dtype=SAMPLE_DTYPE)
                block = []
                with self._lock:
                    self._queue.append(arr)
                    in_task = 0 <= phase < len(phases) and not completed
                    elapsed = t - phase_t0 if in_task else None
                    length = None
                    if in_task and phases[phase].kind == "hold":
                        length = phases[phase].duration
                    elif in_task and phases[phase].kind == "move":
                        p = phases[phase]
                        length = (
                            float(np.linalg.norm(np.array(p.line.to) - np.array(p.line["from"])))
                            / p.speed
                        )
                    self._status.update(
                        mode="paused" if mode == "running" and paused else mode,
                        paused=paused,
                        phase_elapsed=elapsed,
                        phase_duration=length,
                        phase_progress=(
                            eng.phase_progress(elapsed, length) if elapsed is not None else None
                        ),
                        phase=phase if phase >= 0 else None,
                        phase_starts_ns=list(starts),
                        time_ns=t_ns,
                        cycles=n,
                        overruns=overruns,
                        missed_deadlines=missed_total,
                        lost_frames=lost,
                        faults=faults,
                    )
                if self.pace:
                    ahead = wall0 + n * self.dt - time.monotonic()
                    if ahead > 0:
                        time.sleep(ahead)  # the fake's cycle pacing (real time), not a test sync
            if done:
                return


def _profile(spec: Any) -> Any:
    """The core profile of a phase's fd (a number or a profile table)."""
    import json

    return iaac.Profile.from_spec(json.dumps(spec.to_dict() if hasattr(spec, "to_dict") else spec))


def _filter(f: Any, rate_hz: float) -> Any:
    """The core filter of ``controller.filter`` (None without one)."""
    if f.kind == "fir":
        return iaac.FirFilter(f.cutoff_hz, rate_hz, f.taps, f.window)
    if f.kind == "first_order":
        return iaac.FirstOrderLowPass(f.cutoff_hz, rate_hz)
    return None
