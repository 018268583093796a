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
  ``wrench_filtered``, ``fd``, ``ex``, ``xd``, ``xr``, ``statuswords``; more are carried along).
  An empty array when nothing is queued; never blocks.
- ``status()`` a snapshot dict (keys in :data:`STATUS_KEYS`: ``mode``, ``phase`` (index or
  None), ``phase_starts_ns`` (the bus time each phase so far began, in order: a phase shorter
  than the supervisor's polling period is still recorded exactly), ``time_ns``, ``cycles``,
  ``overruns``, ``lost_frames``, ``wkc_errors``, ``faults`` (bits), ``telemetry_dropped``,
  ``finished``).
- ``stop_reason()`` None while running, then a dict: ``kind`` (one of :data:`STOP_KINDS`),
  ``message``, ``reaction`` (``"controlled"``, ``"retract"``, ``"quick_stop"`` or None),
  ``at_ns``, ``phase``.
- ``join(timeout)`` waits for the cycle thread to end (True) or the timeout (False).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from iaac.config import Config

__all__ = [
    "FAULT_BITS",
    "STATUS_KEYS",
    "STOP_KINDS",
    "Command",
    "EngineError",
    "EngineHandle",
    "EngineUnavailable",
    "Heartbeat",
    "Pause",
    "SetForce",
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
    "mode", "phase", "phase_starts_ns", "time_ns", "cycles", "overruns", "lost_frames",
    "wkc_errors", "faults", "telemetry_dropped", "finished")

#: Kinds of stop; the first three are not faults.
STOP_KINDS: tuple[str, ...] = (
    "completed", "commanded", "shutdown", "safety", "enable_timeout", "ik_failed", "task", "error")

#: Fault and warning bits of a telemetry sample (the engine's ``FaultFlags``).
FAULT_BITS: dict[int, str] = {
    0: "frame_lost", 1: "wkc_error", 2: "drive_fault", 3: "drive_disabled", 4: "sensor_status",
    5: "sensor_not_finite", 6: "sensor_range", 7: "force_limit", 8: "sensor_stuck",
    9: "source_stale", 10: "following_error", 11: "joint_limit", 12: "watchdog", 31: "stopped"}


def fault_names(bits: int) -> list[str]:
    """The names of the bits set in a ``faults`` word."""
    return [name for bit, name in FAULT_BITS.items() if bits >> bit & 1]


def is_fault(stop: dict[str, Any] | None) -> bool:
    """Whether a stop record means the run was stopped by a fault (exit status 3). A run with no
    stop record (the engine vanished) counts as one."""
    return stop is None or stop.get("kind") not in ("completed", "commanded", "shutdown")


class EngineError(RuntimeError):
    """The engine refused or failed (start, a full command ring, a cycle that is gone)."""


class EngineUnavailable(EngineError):
    """This build of iaac has no native engine binding."""


def _finite6(name: str, values: Sequence[float]) -> tuple[float, ...]:
    if len(values) != 6:
        raise ValueError(f"{name} must have 6 components (fx, fy, fz, tx, ty, tz), "
                         f"got {len(values)}")
    out = []
    for i, v in enumerate(values):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"{name}[{i}] = {x!r} is out of range; allowed: a finite number")
        out.append(x)
    return tuple(out)


@dataclass(frozen=True)
class SetForce:
    """Set the desired wrench fd (task frame, N and N·m)."""

    fd: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "fd", _finite6("fd", self.fd))


@dataclass(frozen=True)
class SetGains:
    """Set one force axis' gains (0 = x … 5 = rz); the engine applies them bumplessly."""

    axis: int
    m: float
    b: float
    k: float
    ki: float
    u_max: float = math.inf

    def __post_init__(self) -> None:
        if not (isinstance(self.axis, int) and 0 <= self.axis <= 5):
            raise ValueError(f"axis = {self.axis!r} is out of range; allowed: 0 to 5")
        for name, lo_open in (("m", True), ("b", True), ("k", False), ("ki", False)):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0 or (lo_open and v == 0.0):
                allowed = "a value > 0" if lo_open else "a value >= 0"
                raise ValueError(f"{name} = {v!r} is out of range; allowed: {allowed}")
        if math.isnan(self.u_max) or self.u_max <= 0.0:
            raise ValueError(f"u_max = {self.u_max!r} is out of range; allowed: a value > 0 "
                             f"(inf for none)")


@dataclass(frozen=True)
class Start:
    """Start (or resume) the task."""


@dataclass(frozen=True)
class Pause:
    """Pause the task: hold the current reference."""


@dataclass(frozen=True)
class Stop:
    """Stop the task: ramp the force down and retract."""


@dataclass(frozen=True)
class Heartbeat:
    """The supervisor is alive (feeds the engine's watchdog)."""

    seq: int


@dataclass(frozen=True)
class Shutdown:
    """Stop and leave the cycle: drives disabled, bus down."""


Command = SetForce | SetGains | Start | Pause | Stop | Heartbeat | Shutdown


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


def open_engine(config: Config) -> EngineHandle:
    """The native engine for ``config``: ``iaac._core.Engine`` built from ``config.to_dict()``.

    This is the single place the binding is plugged in.

    Raises:
        EngineUnavailable: the native module has no ``Engine`` (the binding is not built yet).
    """
    from iaac import _core

    if getattr(_core, "Engine", None) is None:
        raise EngineUnavailable(
            "the engine binding is missing: this build's native module iaac._core has no "
            "Engine, so `iaac run` cannot drive a bus; the configuration was validated and "
            "nothing was started")
    # iaac._core.Engine takes the daemon's RunConfig JSON (crates/iaac-daemon) and offers
    # start/send/drain/stats/join; the mapping of this configuration onto RunConfig and the
    # EngineHandle adapter around it are not written yet, so nothing is started.
    raise EngineUnavailable(
        "the engine adapter is missing: iaac._core.Engine exists, but the mapping of this "
        "configuration onto its RunConfig is not written yet, so `iaac run` cannot drive a bus; "
        "the configuration was validated and nothing was started")
