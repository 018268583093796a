"""The supervisor's view of the real-time engine: the :class:`EngineHandle` protocol, the commands
it takes, and :func:`open_engine`, the one place where the native engine is plugged in.

The engine (crates/iaac-engine) runs the control cycle on its own thread; the supervisor talks to
it only through this protocol, so every supervisor piece (telemetry, API, summary, status,
lifecycle) works the same against the native engine and against a test double that produces
real samples through the same path.

Contract of an :class:`EngineHandle`:

- ``start()`` starts the cycle thread (bring-up, then the cycle). Raises :class:`EngineError`
  when the engine refuses to start.
- ``send(command)`` queues one of the commands below (validated on the sending side, as the
  engine's ``Command::check``). Raises ``ValueError`` naming the field for a bad value and
  :class:`EngineError` when the command ring is full or the cycle is gone; nothing is queued then.
- ``drain()`` moves every queued telemetry sample out, oldest first, as a NumPy structured array
  whose dtype is the engine's ``TelemetrySample::LAYOUT`` (fields ``cycle``, ``time_ns``,
  ``wake_ns``, ``busy_ns``, ``missed``, ``faults``, ``q``, ``q_cmd``, ``wrench_raw``,
  ``wrench_filtered``, ``fd``, ``ex``, ``xd``, ``xr``, ``statuswords``, ``phase``; more are
  carried along).
  An empty array when nothing is queued; never blocks.
- ``status()`` a snapshot dict (keys in :data:`STATUS_KEYS`: ``mode`` (the engine's:
  ``enabling``, ``taring``, ``ready``, ``running``, ``paused`` — running with the task paused —,
  ``controlled_stop``, ``retracting``, ``quick_stopping``, ``disabling``, ``finished``),
  ``paused``, ``phase`` (index or None), ``phase_elapsed`` (s into it, the task's time, which
  stands still while paused), ``phase_duration`` (s; None for an approach, which ends at
  contact), ``phase_progress`` (elapsed / duration, or None), ``phase_starts_ns`` (the bus time
  each phase so far began, in order: a phase shorter than the supervisor's polling period is
  still recorded exactly), ``ramp_remaining`` (s until a live command's transition ends),
  ``time_ns``, ``cycles``, ``overruns``, ``missed_deadlines``, ``lost_frames`` (no reply ever
  came), ``late_replies`` (a reply came after its cycle's deadline), ``wkc_errors``, ``faults``
  (bits), ``telemetry_dropped``, ``finished``).
- ``stop_reason()`` None while running, then a dict: ``kind`` (one of :data:`STOP_KINDS`),
  ``message``, ``reaction`` (``"controlled"``, ``"retract"``, ``"quick_stop"`` or None),
  ``at_ns``, ``phase``, and from the native engine ``stall_ns`` (how long the cycle thread
  stood still just before a fault stop, else None).
- ``join(timeout)`` waits for the cycle thread to end (True) or the timeout (False).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from iaac import _core
from iaac.errors import EngineError, EngineUnavailable

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from iaac.run.config import Config

__all__ = [
    "FAULT_BITS",
    "STATUS_KEYS",
    "STOP_KINDS",
    "WARNING_BITS",
    "Command",
    "EngineError",
    "EngineHandle",
    "EngineUnavailable",
    "Heartbeat",
    "NativeEngine",
    "Pause",
    "SetForce",
    "SetForceProfile",
    "SetGains",
    "Shutdown",
    "Start",
    "Stop",
    "fault_names",
    "is_fault",
    "open_engine",
]

#: Keys of an :meth:`EngineHandle.status` snapshot.
STATUS_KEYS: tuple[str, ...] = (
    "mode",
    "paused",
    "phase",
    "phase_elapsed",
    "phase_duration",
    "phase_progress",
    "phase_starts_ns",
    "ramp_remaining",
    "time_ns",
    "cycles",
    "overruns",
    "missed_deadlines",
    "lost_frames",
    "late_replies",
    "wkc_errors",
    "faults",
    "telemetry_dropped",
    "finished",
)


def phase_progress(elapsed: float, duration: float | None) -> float | None:
    """How far into its phase the task is, 0 to 1 (None for a phase without a length)."""
    if duration is None or duration <= 0:
        return None
    return min(max(elapsed / duration, 0.0), 1.0)


#: Kinds of stop; the first three are not faults. The engine's own table (crates/iaac-proto),
#: not a copy.
STOP_KINDS: tuple[str, ...] = _core.STOP_KINDS

#: Fault and warning bits of a telemetry sample (the engine's ``FaultFlags``), bit → name, from
#: the engine's table (crates/iaac-proto).
FAULT_BITS: dict[int, str] = _core.FAULT_BITS
#: The bits of :data:`FAULT_BITS` that are warnings, not faults: the cycle held the reference to
#: its speed or acceleration bound, or clamped fd to the force limit, and went on.
WARNING_BITS: frozenset[int] = _core.WARNING_BITS


def fault_names(bits: int) -> list[str]:
    """The names of the bits set in a ``faults`` word."""
    return [name for bit, name in FAULT_BITS.items() if bits >> bit & 1]


def is_fault(stop: dict[str, Any] | None) -> bool:
    """Whether a stop record means the run was stopped by a fault (exit status 3). A run with no
    stop record (the engine vanished) counts as one."""
    return stop is None or stop.get("kind") not in _core.CLEAN_STOP_KINDS


#: The engine's commands: iaac-proto's ``Command`` as native classes (each checks its values
#: when it is built, with the engine's own rule), re-exported, not re-typed.
Command = _core.Command
SetForce = _core.SetForce
SetForceProfile = _core.SetForceProfile
SetGains = _core.SetGains
Start = _core.Start
Pause = _core.Pause
Stop = _core.Stop
Heartbeat = _core.Heartbeat
Shutdown = _core.Shutdown


@runtime_checkable
class EngineHandle(Protocol):
    """What the supervisor needs of a running engine (see the module docs for the contract)."""

    def start(self) -> None:
        """Start the cycle thread."""

    def send(self, command: Command) -> None:
        """Queue a command."""

    def drain(self) -> NDArray[np.void]:
        """Every queued telemetry sample, oldest first."""

    def status(self) -> dict[str, Any]:
        """A status snapshot."""

    def stop_reason(self) -> dict[str, Any] | None:
        """Why the cycle stopped, once it has."""

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the cycle thread to end."""


class _PhaseTracker:
    """The task's phase and each phase's start, from the samples' ``phase`` field (the engine
    writes the phase of every cycle: −1 before the task, the number of phases once it
    completed; a stop keeps the phase it interrupted)."""

    def __init__(self, phases: int) -> None:
        self._count = phases
        self.phase: int | None = None
        self.starts: list[int] = []

    def feed(self, samples: NDArray[np.void]) -> None:
        import numpy as np

        if not samples.size:
            return
        phase = samples["phase"].astype(np.int64)
        # A phase starts at its first sample; phases only move forward.
        for p in range(len(self.starts), self._count):
            first = np.flatnonzero(phase >= p)
            if not first.size:
                break
            self.starts.append(int(samples["time_ns"][first[0]]))
        last = int(phase[-1])
        self.phase = None if last < 0 else last


class NativeEngine:
    """:class:`EngineHandle` on ``iaac._core.Engine`` (the real engine, crates/iaac-engine).

    Built from a validated configuration (its native ``iaac._core.RunConfig``). Commands become
    the binding's dicts; ``status()`` is made of the binding's ``stats()`` and what the
    drained telemetry showed (time, faults, the phase boundaries — see :class:`_PhaseTracker`);
    ``stop_reason()`` is the stop record of the run report (``join()`` of the binding), its kind
    one of :data:`STOP_KINDS` (anything else is ``"error"``); ``join(timeout)`` polls
    ``finished`` with a bounded wait (each wait releases the GIL), then collects the report.

    Raises:
        ConfigError: (from the constructor) a value the engine cannot run, by key.
    """

    #: Seconds between two looks at ``finished`` while joining.
    POLL_S = 0.002

    def __init__(self, config: Config) -> None:
        import threading

        engine: type[_core.Engine] | None = getattr(_core, "Engine", None)
        if engine is None:
            raise EngineUnavailable(
                "the engine binding is missing: this build's native module iaac._core has no "
                "Engine, so `iaac run` cannot drive a bus; nothing was started"
            )
        self.config = config
        self._phases = len(config.task.phases)
        self._engine = engine(config.native)
        self._tracker = _PhaseTracker(self._phases)
        self._time_ns = 0
        self._faults = 0
        self._report: dict[str, Any] | None = None
        self._failure: EngineError | None = None
        self._lock = threading.Lock()
        self._idle = threading.Event()

    @property
    def report(self) -> dict[str, Any] | None:
        """The binding's run report once joined (per-phase stats, bus_final, …), else None."""
        return self._report

    def start(self) -> None:
        """Start the cycle thread; :class:`EngineError` when bring-up fails."""
        self._engine.start()

    def send(self, command: Command) -> None:
        """Queue a command (its values were checked when it was built); :class:`EngineError`
        when the ring is full or the cycle is gone."""
        self._engine.send(command)

    def publish_force(self, wrench: Any, stamp: float, seq: int, status: int = 0) -> None:
        """Hand one sample of the external force source to the cycle (see
        ``iaac._core.Engine.publish_force``); ``ValueError`` naming the argument."""
        self._engine.publish_force(wrench, stamp, seq, status)

    def world_wrench(self) -> tuple[float, NDArray[np.float64]] | None:
        """The emulated world's newest contact wrench (sensor frame) with its CLOCK_MONOTONIC
        stamp, s; None on a network interface."""
        return self._engine.world_wrench()

    def drain(self) -> NDArray[np.void]:
        """Every queued telemetry sample, oldest first."""
        samples = self._engine.drain()
        if samples.size:
            with self._lock:
                self._tracker.feed(samples)
                self._time_ns = int(samples["time_ns"][-1])
                self._faults = int(samples["faults"][-1])
        return samples

    def status(self) -> dict[str, Any]:
        """A snapshot (keys :data:`STATUS_KEYS`): the mode, the pause and the phase's progress
        from the engine's own state (published every cycle), the rest from its statistics and
        the drained telemetry."""
        stats = self._engine.stats()
        state = self._engine.state()
        finished = bool(self._engine.finished)
        with self._lock:
            starts = list(self._tracker.starts)
            time_ns, faults = self._time_ns, self._faults
        paused = bool(state["paused"])
        mode = "finished" if finished else str(state["mode"])
        if mode == "running" and paused:
            mode = "paused"
        n = self._phases
        phase = int(state["phase"])
        in_task = 0 <= phase < n
        elapsed = float(state["phase_elapsed_s"]) if in_task else None
        duration = state["phase_duration_s"] if in_task else None
        report = self._report
        return {
            "mode": mode,
            "paused": paused,
            "phase": phase if in_task else None,
            "phase_elapsed": elapsed,
            "phase_duration": duration,
            "phase_progress": (phase_progress(elapsed, duration) if elapsed is not None else None),
            "phase_starts_ns": starts,
            "ramp_remaining": float(state["ramp_remaining_s"]),
            "time_ns": time_ns,
            "cycles": int(stats["cycles"]),
            "overruns": int(stats["overrun_events"]),
            "missed_deadlines": int(stats["missed_deadlines"]),
            "lost_frames": int(stats["lost_frames"]),
            "late_replies": int(stats["late_replies"]),
            "wkc_errors": int(stats["wkc_errors"]),
            "faults": faults,
            "telemetry_dropped": int(report["telemetry_dropped"]) if report else 0,
            "finished": finished,
        }

    def _collect(self) -> None:
        """The report, once; :class:`EngineError` (every time) when the engine ended without a
        run — bring-up failed (no interface, no reply, wrong devices), nothing moved."""
        if self._failure is not None:
            raise self._failure
        if self._report is None:
            try:
                self._report = dict(self._engine.join())
            except RuntimeError as exc:
                self._failure = EngineError(str(exc))
                raise self._failure from exc

    def stop_reason(self) -> dict[str, Any] | None:
        """None while running, then the report's stop record."""
        if not self._engine.finished:
            return None
        self._collect()
        assert self._report is not None
        stop = self._report.get("stop")
        if stop is None:
            return {
                "kind": "error",
                "message": "the engine ended without a stop record",
                "reaction": None,
                "at_ns": None,
                "phase": None,
            }
        out = dict(stop)
        # The devices left in an error state (AL status code read after the cycle).
        out["al_errors"] = [dict(e) for e in self._report.get("al_errors") or []]
        if out.get("kind") not in STOP_KINDS:
            out["kind"] = "error"
        n = self._phases
        if isinstance(out.get("phase"), int) and out["phase"] >= n:
            out["phase"] = None
        return out

    def join(self, timeout: float | None = None) -> bool:
        """Wait at most ``timeout`` s (None: without bound) for the cycle thread; True once it
        has ended (the report is collected then). :class:`EngineError` when it ended without a
        run (bring-up failed)."""
        import time

        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._engine.finished:
            if deadline is not None and time.monotonic() >= deadline:
                return False
            self._idle.wait(self.POLL_S)
        self._collect()
        return True


def open_engine(config: Config) -> EngineHandle:
    """The native engine for ``config``: a :class:`NativeEngine` on ``iaac._core.Engine``.

    This is the single place the binding is plugged in.

    Raises:
        EngineUnavailable: the native module has no ``Engine``.
        ValueError: the configuration asks for what the engine cannot do (a ConfigError naming
            the TOML key, or the engine's refusal naming its RunConfig key).
    """
    return NativeEngine(config)
