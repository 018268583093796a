"""The daemon's configuration: a TOML file read into frozen dataclasses and validated before
anything moves.

:func:`load` (a path), :func:`loads` (TOML text) and :func:`from_dict` (a parsed table) return a
:class:`Config` or raise :class:`ConfigError`, whose message names the key path
(``controller.ki[2]``), the value and the valid range. Unknown keys are refused with a "did you
mean" suggestion. Gains are checked against the sampled loop that the engine really runs (DESIGN
§2.4): for each selected force axis the loop is judged by
:func:`iaac.analysis.discrete_stable` at the configured rate, with the one-sample measurement
delay plus the force filter's group delay (rounded up to whole samples), against the configured
stiffness estimate ``controller.ke``. Unstable gains are refused with the largest stable ``ki``
unless ``controller.allow_unstable = true``.

:data:`DEFAULT_TOML` (the package file ``default.toml``) is the paper's unknown-surface task on
the emulated arm; ``iaac config --default`` prints it.

Units are SI (m, s, N, N·m, rad) except where a key says otherwise (``*_deg``, ``*_hz``).
"""

from __future__ import annotations

import difflib
import functools
import math
import numbers
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_TOML",
    "MAX_FLUSH_PERIOD",
    "MAX_RATE_HZ",
    "MIN_RATE_HZ",
    "ApiConfig",
    "ApproachPhase",
    "ArmConfig",
    "AxisStability",
    "BusConfig",
    "Config",
    "ConfigError",
    "ControllerConfig",
    "CycleConfig",
    "EmulatedWorld",
    "FilterConfig",
    "ForceSensorConfig",
    "HoldPhase",
    "MovePhase",
    "Phase",
    "ProfileSpec",
    "SafetyConfig",
    "SensorConfig",
    "SensorFault",
    "TaskConfig",
    "TelemetryConfig",
    "UnsafeSocketError",
    "check_stability",
    "default",
    "default_socket_path",
    "from_dict",
    "load",
    "loads",
    "parse_gains",
    "parse_profile",
    "trusted_uids",
    "uid_label",
]

#: Task-frame axis names, in the order of the six-vectors (x, y, z, rx, ry, rz).
AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")
#: Slowest cycle rate accepted, Hz.
MIN_RATE_HZ = 1.0
#: Fastest cycle rate accepted, Hz (the engine's tested limit).
MAX_RATE_HZ = 8000.0
#: Controller laws the engine's cycle runs. ``classical`` is the same cycle with ki = 0
#: (H(s) = 1/(m s² + b s + k)); the traditional adaptive laws (1)–(6) exist only offline
#: (:class:`iaac.AdaptiveVelocity`), not in the engine.
LAWS: tuple[str, ...] = ("iaac", "classical")
#: FIR windows the core designs with.
WINDOWS: tuple[str, ...] = ("hamming", "blackman", "hann", "rectangular", "kaiser")
#: Longest telemetry flush period, s. A killed run loses what was not flushed: up to one flush
#: period, plus the supervisor's drain period (20 ms) twice (a flush is checked at each drain, and
#: the samples still in the engine's ring). 0.9 s keeps that under the promised second.
MAX_FLUSH_PERIOD = 0.9
#: Largest FIR length accepted.
MAX_TAPS = 1023
JOINTS = 7

DEFAULT_TOML: str = resources.files("iaac").joinpath("default.toml").read_text(encoding="utf-8")


class ConfigError(ValueError):
    """An invalid configuration. ``key`` is the key path (``controller.ki[2]``), ``value`` the
    offending value (``None`` when the key is missing), ``allowed`` the valid range or choices."""

    def __init__(self, key: str, value: object, allowed: str, detail: str | None = None) -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        if detail is None:
            detail = f"{key} = {_show(value)} is invalid; allowed: {allowed}"
        super().__init__(detail)


def _show(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


# --------------------------------------------------------------------------------------------------
# A table reader that refuses unknown keys
# --------------------------------------------------------------------------------------------------


class _Table:
    """One TOML table being read: every key taken is checked, and :meth:`done` refuses the rest."""

    def __init__(self, data: object, path: str) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(path, data, "a table")
        self.data = dict(data)
        self.path = path
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: object = ...) -> object:
        """The value of ``name`` unconverted; missing → ``default`` (or an error if none)."""
        self.seen.add(name)
        if name in self.data:
            return self.data[name]
        if default is ...:
            raise ConfigError(self.key(name), None, "a value (the key is required)",
                              f"{self.key(name)} is missing (required)")
        return default

    def sub(self, name: str, required: bool = False) -> _Table:
        """The sub-table ``name`` (empty when missing and not required)."""
        value = self.raw(name, ... if required else {})
        return _Table(value, self.key(name))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            name = unknown[0]
            near = difflib.get_close_matches(name, sorted(self.seen), n=1, cutoff=0.6)
            if not near:  # a truncated key: `flush` for `flush_period`
                near = [k for k in sorted(self.seen) if k.startswith(name) or name.startswith(k)]
            hint = f"; did you mean {near[0]!r}?" if near else ""
            known = ", ".join(sorted(self.seen)) or "none"
            raise ConfigError(self.key(name), self.data[name], f"one of the known keys ({known})",
                              f"unknown key {self.key(name)}{hint} (known keys here: {known})")


def _number(key: str, value: object) -> float:
    # bool is an int subclass: `m = true` is a mistake, not 1.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(key, value, "a number")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(key, value, "a finite number")
    return x


def _ranged(key: str, value: object, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, hi_open: bool = False) -> float:
    x = _number(key, value)
    ok = ((lo is None or (x > lo if lo_open else x >= lo))
          and (hi is None or (x < hi if hi_open else x <= hi)))
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ConfigError(key, value, f"{left}{lo_s}, {hi_s}{right}")
    return x


def _positive(key: str, value: object) -> float:
    return _ranged(key, value, 0.0, lo_open=True)


def _non_negative(key: str, value: object) -> float:
    return _ranged(key, value, 0.0)


def _integer(key: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(key, value, f"an integer in [{lo}, {hi}]")
    if not lo <= int(value) <= hi:
        raise ConfigError(key, value, f"an integer in [{lo}, {hi}]")
    return int(value)


def _choice(key: str, value: object, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        near = difflib.get_close_matches(str(value), choices, n=1) if isinstance(value, str) else []
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ConfigError(key, value, "one of " + ", ".join(repr(c) for c in choices) + hint)
    return value


def _bool(key: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, value, "true or false")
    return value


def _string(key: str, value: object) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(key, value, "a non-empty string")
    return value


def _vector(key: str, value: object, n: int,
            check: Callable[[str, object], float] = _number) -> tuple[float, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != n:
        raise ConfigError(key, value, f"a list of {n} numbers")
    return tuple(check(f"{key}[{i}]", v) for i, v in enumerate(value))


def _per_axis(key: str, value: object,
              check: Callable[[str, object], float]) -> tuple[float, ...]:
    """One number for all six axes, or a list of six (x, y, z, rx, ry, rz)."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        return _vector(key, value, 6, check)
    x = check(key, value)
    return (x,) * 6


# --------------------------------------------------------------------------------------------------
# Profiles of xd(t) and fd(t)
# --------------------------------------------------------------------------------------------------

_PROFILE_KEYS: dict[str, tuple[str, ...]] = {
    "constant": ("value",),
    "step": ("at", "before", "after"),
    "ramp": ("t0", "v0", "slope"),
    "sinusoid": ("offset", "amplitude", "frequency_hz", "phase"),
    "quintic": ("t0", "t1", "v0", "v1"),
    "piecewise": ("pieces",),
}


@dataclass(frozen=True)
class ProfileSpec:
    """A profile as the file describes it (``kind`` and its parameters, time in the phase's own
    clock); :meth:`build` makes the :class:`iaac.Profile`, :meth:`eval` evaluates it."""

    kind: str
    params: tuple[tuple[str, float], ...] = ()
    pieces: tuple[tuple[float, ProfileSpec], ...] = ()

    def build(self) -> Any:
        """The core :class:`iaac.Profile` this spec describes."""
        from iaac import Profile

        p = dict(self.params)
        if self.kind == "constant":
            return Profile.constant(p["value"])
        if self.kind == "step":
            return Profile.step(p["at"], p["before"], p["after"])
        if self.kind == "ramp":
            return Profile.ramp(p["t0"], p["v0"], p["slope"])
        if self.kind == "sinusoid":
            return Profile.sinusoid(p["offset"], p["amplitude"], p["frequency_hz"],
                                    p.get("phase", 0.0))
        if self.kind == "quintic":
            return Profile.quintic(p["t0"], p["t1"], p["v0"], p["v1"])
        return Profile.piecewise([(start, spec.build()) for start, spec in self.pieces])

    @functools.cached_property
    def _profile(self) -> Any:
        # Built once per spec (a frozen dataclass keeps cached_property in its __dict__).
        return self.build()

    def eval(self, t: float) -> float:
        """fd(t) or xd(t) at phase time ``t``, s."""
        return float(self._profile.eval(t))

    def to_dict(self) -> dict[str, Any]:
        """The spec as a TOML/JSON table (what :func:`parse_profile` reads back)."""
        if self.kind == "piecewise":
            return {"kind": "piecewise",
                    "pieces": [{"start": s, "profile": spec.to_dict()} for s, spec in self.pieces]}
        return {"kind": self.kind, **dict(self.params)}


def parse_profile(key: str, value: object) -> ProfileSpec:
    """A profile from a number (a constant) or a table ``{kind = "...", ...}``.

    Kinds and keys: constant {value}; step {at, before, after}; ramp {t0, v0, slope};
    sinusoid {offset, amplitude, frequency_hz, phase = 0}; quintic {t0, t1, v0, v1} (t1 > t0);
    piecewise {pieces = [{start, profile}, ...]} (starts increasing, the first at 0).
    """
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return ProfileSpec("constant", (("value", _number(key, value)),))
    t = _Table(value, key)
    kind = _choice(t.key("kind"), t.raw("kind"), tuple(_PROFILE_KEYS))
    if kind == "piecewise":
        pieces_raw = t.raw("pieces")
        if isinstance(pieces_raw, str) or not isinstance(pieces_raw, Sequence) or not pieces_raw:
            raise ConfigError(t.key("pieces"), pieces_raw, "a non-empty list of {start, profile}")
        pieces = []
        last = -math.inf
        for i, raw in enumerate(pieces_raw):
            pt = _Table(raw, f"{t.key('pieces')}[{i}]")
            start = _non_negative(pt.key("start"), pt.raw("start"))
            if i == 0 and start != 0.0:
                raise ConfigError(pt.key("start"), start, "0 for the first piece")
            if start <= last:
                raise ConfigError(pt.key("start"), start, f"a start > {last:g} (increasing)")
            last = start
            pieces.append((start, parse_profile(pt.key("profile"), pt.raw("profile"))))
            pt.done()
        t.done()
        return ProfileSpec("piecewise", pieces=tuple(pieces))
    params = []
    for name in _PROFILE_KEYS[kind]:
        if kind == "sinusoid" and name == "phase" and not t.has(name):
            continue
        check = _positive if name == "frequency_hz" else _number
        params.append((name, check(t.key(name), t.raw(name))))
    spec = ProfileSpec(kind, tuple(params))
    p = dict(params)
    if kind == "quintic" and not p["t1"] > p["t0"]:
        raise ConfigError(t.key("t1"), p["t1"], f"a time > t0 = {p['t0']:g}")
    t.done()
    return spec


# --------------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EmulatedWorld:
    """The emulated arm's surroundings (``bus.world``): a surface under the tool, level with a
    sinusoidal ridge along x, ``h(x) = z_tip − gap + amplitude · sin(2π (x − x_tip) / wavelength)``
    where ``z_tip``, ``x_tip`` are the tool tip at the initial pose; its contact stiffness; sensor
    noise; the drives' encoder resolution, counts per revolution of the joint output (2^10 to
    2^28; the engine reads it from the drives' 0x608F, as on real drives)."""

    gap: float = 0.003
    amplitude: float = 0.0
    wavelength: float = 0.2
    ke: float = 27_000.0
    noise: float = 0.0
    seed: int = 0
    encoder_counts_per_rev: int = 2**19


@dataclass(frozen=True)
class BusConfig:
    """Where the EtherCAT bus is: ``interface = "emulated"`` (the in-process emulated arm) or a
    network interface name (raw socket); ``pdu_timeout``: how long a frame's reply is waited
    for, s (0: the engine's defaults, 30 ms during bring-up and shutdown, ¾ of the cycle period
    in the cycle). In the cycle a reply is never awaited past ¾ of the period after the cycle's
    deadline, whatever the time-out, so a lost frame costs its own cycle and not the next."""

    interface: str = "emulated"
    world: EmulatedWorld = field(default_factory=EmulatedWorld)
    pdu_timeout: float = 0.0

    @property
    def emulated(self) -> bool:
        """Whether the bus is the in-process emulator."""
        return self.interface == "emulated"


@dataclass(frozen=True)
class CycleConfig:
    """The cycle: ``rate_hz`` in [1, 8000] with a whole number of nanoseconds per period, the clock
    (``realtime`` or ``virtual`` lock-step), an optional duration bound (s, 0 for none), and the
    cycle thread's real-time options: ``fifo_priority`` (SCHED_FIFO 1 to 99, 0 for the normal
    scheduler), ``cpus`` (pinned to these CPUs, empty for anywhere), ``lock_memory``
    (``mlockall``), ``timer_slack_ns`` (how late the kernel may wake the thread past its deadline;
    1 by default, which needs no privilege; 0 keeps the kernel's 50 µs)."""

    rate_hz: float = 1000.0
    clock: Literal["realtime", "virtual"] = "realtime"
    duration: float = 0.0
    fifo_priority: int = 0
    cpus: tuple[int, ...] = ()
    lock_memory: bool = False
    timer_slack_ns: int = 1

    @property
    def dt(self) -> float:
        """The period, s."""
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        """The period, ns."""
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True)
class ArmConfig:
    """The 7-DOF SRS arm: link lengths (m), tool length along the flange z (m), joint limits and
    the initial pose (deg), joint speed limit (deg/s)."""

    base_to_shoulder: float = 0.20
    shoulder_to_elbow: float = 0.33
    elbow_to_wrist: float = 0.33
    wrist_to_flange: float = 0.14
    tool: float = 0.05
    lower_deg: tuple[float, ...] = (-170.0, -120.0, -170.0, -120.0, -170.0, -120.0, -175.0)
    upper_deg: tuple[float, ...] = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)
    initial_deg: tuple[float, ...] = (0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0)
    joint_speed_limit_deg_s: tuple[float, ...] = (90.0,) * JOINTS


@dataclass(frozen=True)
class SensorConfig:
    """The F/T sensor: orientation of its frame in the flange frame (3×3, rows), sign (+1 or −1;
    DESIGN §2.6), calibration ``f = sign · R · scale ⊙ (raw − bias)``, tare samples at start."""

    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    sign: float = 1.0
    bias: tuple[float, ...] = (0.0,) * 6
    scale: tuple[float, ...] = (1.0,) * 6
    tare_samples: int = 200


#: Kinds of fault the CAN sensor emulator injects (iaac.can.emulator.FAULT_KINDS is this).
CAN_FAULT_KINDS: tuple[str, ...] = ("drop", "stale", "garble", "bus_off")
#: Log formats of the CAN traffic (python-can's writers, by the file's suffix).
CAN_LOG_SUFFIXES: tuple[str, ...] = (".asc", ".blf")
#: Bits of one classic CAN data frame of 8 bytes with an 11-bit identifier, worst-case bit
#: stuffing included (98 stuffable bits: at most 24 stuff bits; 13 fixed bits after the CRC).
CAN_FRAME_BITS = 135
#: Bus load the emulated sensor may take (two frames per sample).
CAN_MAX_LOAD = 0.8


@dataclass(frozen=True)
class SensorFault:
    """A fault the embedded CAN sensor emulator injects ``at`` s after it started, for ``count``
    frames (``drop``, ``garble``) or samples (``stale``); ``bus_off`` for good."""

    kind: str
    at: float
    count: int = 1


@dataclass(frozen=True)
class ForceSensorConfig:
    """Where the F/T reading comes from (``force_sensor``; docs/can.md): the F/T SubDevice on
    the EtherCAT bus (``source = "ethercat"``) or a CAN sensor read by the supervisor with
    python-can (``"can"``: ``interface``, ``channel``, ``bitrate``, the frames at ``base_id``
    and ``base_id + 1``). A sample older than ``max_age`` s in the cycle is a sensor fault, and so
    are more than ``max_bad_frames`` bad frames in a row. ``log``: the traffic in ASC or BLF
    (``"auto"``: beside the telemetry file, same name, ``.asc``; ``""``: none). With the emulated
    arm an emulated CAN sensor runs in-process: ``rate_hz``, ``noise`` (uniform, ± N on the
    forces), ``seed``, scripted ``faults``. ``shared_bus``: other nodes share the bus, so the
    bus is opened with acceptance filters for the sensor's two identifiers (in the adapter where
    it has them, else in python-can) and their frames are neither read nor counted as bad."""

    source: Literal["ethercat", "can"] = "ethercat"
    interface: str = "virtual"
    channel: str | int = "iaac-ft"
    bitrate: int = 1_000_000
    base_id: int = 0x1A0
    max_age: float = 0.05
    max_bad_frames: int = 3
    log: str = "auto"
    shared_bus: bool = False
    rate_hz: float = 1000.0
    noise: float = 0.0
    seed: int = 0
    faults: tuple[SensorFault, ...] = ()

    @property
    def can(self) -> bool:
        """Whether the force comes over CAN."""
        return self.source == "can"

    def log_path(self, telemetry: str | None) -> str | None:
        """The CAN log file for a run whose telemetry file is ``telemetry`` (None: no log)."""
        if self.log != "auto":
            return self.log or None
        return str(Path(telemetry).with_suffix(".asc")) if telemetry else None


@dataclass(frozen=True)
class FilterConfig:
    """The force filter: ``none``, ``fir`` (windowed-sinc, cutoff_hz, taps, window) or
    ``first_order`` (cutoff_hz)."""

    kind: Literal["none", "fir", "first_order"] = "none"
    cutoff_hz: float = 0.0
    taps: int = 0
    window: str = "hamming"

    def group_delay_samples(self, rate_hz: float) -> float:
        """Delay the filter adds at low frequency, samples: (taps − 1)/2 for the linear-phase
        FIR; (1 − α)/α for ``y += α (x − y)``, α = 1 − exp(−2π fc/fs) (its DC group delay)."""
        if self.kind == "fir":
            return (self.taps - 1) / 2.0
        if self.kind == "first_order":
            alpha = -math.expm1(-2.0 * math.pi * self.cutoff_hz / rate_hz)
            return (1.0 - alpha) / alpha
        return 0.0

    def build(self, rate_hz: float) -> Any:
        """The core filter (:class:`iaac.FirFilter`, :class:`iaac.FirstOrderLowPass`) or None."""
        import iaac

        if self.kind == "fir":
            return iaac.FirFilter(self.cutoff_hz, rate_hz, self.taps, self.window)
        if self.kind == "first_order":
            return iaac.FirstOrderLowPass(self.cutoff_hz, rate_hz)
        return None


@dataclass(frozen=True)
class ControllerConfig:
    """The force controller: ``law``, the force axes it acts on, per-axis gains m (kg), b (N·s/m),
    k (N/m), ki (1/s), u_max (N, ``inf`` for no saturation), the realization, the force filter,
    the contact stiffness estimate ``ke`` (N/m) of the stability check, and the override."""

    law: str = "iaac"
    axes: tuple[int, ...] = (2,)
    m: tuple[float, ...] = (1.0,) * 6
    b: tuple[float, ...] = (300.0,) * 6
    k: tuple[float, ...] = (0.0,) * 6
    ki: tuple[float, ...] = (5.0,) * 6
    u_max: tuple[float, ...] = (math.inf,) * 6
    realization: Literal["cascade", "direct"] = "cascade"
    filter: FilterConfig = field(default_factory=FilterConfig)
    ke: tuple[float, ...] = (27_000.0,) * 6
    allow_unstable: bool = False

    def loop_delay_samples(self, rate_hz: float) -> int:
        """Measurement delay of the sampled loop, whole samples: one (DESIGN §2.4) plus the
        filter's group delay rounded up."""
        return 1 + math.ceil(self.filter.group_delay_samples(rate_hz) - 1e-9)


@dataclass(frozen=True)
class ApproachPhase:
    """Move along ``direction`` (task frame, normalized) at ``speed`` (m/s) with the force law off
    until the force on the force axis reaches ``contact_force`` (N); a fault after ``timeout``
    (s) without contact."""

    speed: float
    contact_force: float
    timeout: float
    direction: tuple[float, ...] = (0.0, 0.0, -1.0)
    kind: Literal["approach"] = "approach"

    @property
    def max_distance(self) -> float:
        """Distance after which the approach gives up, m (speed × timeout)."""
        return self.speed * self.timeout


@dataclass(frozen=True)
class HoldPhase:
    """Hold the pose where the previous phase ended and track ``fd`` (N, phase time) for
    ``duration`` (s)."""

    fd: ProfileSpec
    duration: float
    kind: Literal["hold"] = "hold"


@dataclass(frozen=True)
class MovePhase:
    """Move xd along the straight line ``start`` → ``end`` (m, task frame) at the average
    ``speed`` (m/s; quintic time law, no velocity step at either end) while tracking ``fd``. The
    line is travelled from the pose the previous phase ended at: it gives the displacement
    ``end − start``, not absolute points (the contact is where the surface is)."""

    start: tuple[float, ...]
    end: tuple[float, ...]
    speed: float
    fd: ProfileSpec
    kind: Literal["move"] = "move"

    @property
    def displacement(self) -> tuple[float, ...]:
        """``end − start``, m."""
        return tuple(e - s for s, e in zip(self.start, self.end, strict=True))

    @property
    def duration(self) -> float:
        """Length / speed, s."""
        return math.dist(self.start, self.end) / self.speed


Phase = ApproachPhase | HoldPhase | MovePhase


@dataclass(frozen=True)
class TaskConfig:
    """The task: a sequence of phases."""

    phases: tuple[Phase, ...] = ()

    def phase_names(self) -> list[str]:
        """``"0 approach"``, ``"1 hold"``, … for tables."""
        return [f"{i} {p.kind}" for i, p in enumerate(self.phases)]


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits: |f| limit per axis (N, N·m), sensor range (≥ the limit), consecutive lost
    frames and working-counter errors tolerated, the supervisor watchdog (s), a margin inside the
    joint limits (deg), identical sensor readings meaning stuck (0: off; by default
    :data:`STUCK_SAMPLES`, or off for a noise-free emulated sensor, which repeats itself
    legitimately), the longest standstill of the sensor's sample counter (s, 0: off), the bound
    on the reference's motion (m/s, m/s², deg/s, deg/s²), the stop's force ramp (s) and retract
    (m, m/s)."""

    force_limit: tuple[float, ...] = (50.0, 50.0, 50.0, 5.0, 5.0, 5.0)
    sensor_range: tuple[float, ...] = (500.0, 500.0, 500.0, 20.0, 20.0, 20.0)
    max_lost_frames: int = 3
    max_wkc_errors: int = 3
    watchdog_timeout: float = 0.5
    joint_limit_margin_deg: float = 5.0
    stuck_samples: int = 100
    sensor_counter_timeout: float = 0.02
    reference_speed: float = 0.25
    reference_acceleration: float = 5.0
    reference_angular_speed_deg_s: float = 60.0
    reference_angular_acceleration_deg_s2: float = 1200.0
    force_ramp_time: float = 0.5
    retract_distance: float = 0.01
    retract_speed: float = 0.02


@dataclass(frozen=True)
class TelemetryConfig:
    """Telemetry: the MCAP file (empty: none), how often it is flushed (s, at most
    :data:`MAX_FLUSH_PERIOD`), and whether a PNG of force tracking is written beside it."""

    file: str = "iaac-run.mcap"
    flush_period: float = 0.5
    png: bool = True


@dataclass(frozen=True)
class ApiConfig:
    """The control API's Unix socket path (``"auto"``: :func:`default_socket_path`; empty: no
    API), and the supervisor's heartbeat period (s, at most half the watchdog timeout)."""

    socket: str = "auto"
    heartbeat_period: float = 0.05

    def socket_path(self) -> str | None:
        """The socket path to serve on, or None for no API (``"auto"``: its directory is
        created if need be; :class:`UnsafeSocketError` when it is not safe)."""
        if self.socket == "auto":
            return default_socket_path(create=True)
        return self.socket or None


class UnsafeSocketError(OSError):
    """A control socket, or its directory, that another user could hold: refused by ``iaac run``
    and ``iaac ctl`` alike. The message is one line naming the path, what was found there and
    what is required."""


def uid_label(uid: int) -> str:
    """``uid 1000 (alice)`` — a uid as the socket messages name it."""
    import pwd

    try:
        return f"uid {uid} ({pwd.getpwuid(uid).pw_name})"
    except KeyError:
        return f"uid {uid}"


def trusted_uids() -> tuple[int, ...]:
    """Who may own a control socket or serve on it, for this process: itself and root."""
    import os

    return tuple(dict.fromkeys((os.geteuid(), 0)))


def default_socket_path(create: bool = False) -> str:
    """The control socket's default path, for the daemon and ``iaac ctl`` alike (docs/api.md).

    ``$IAAC_SOCKET`` if set; else ``$XDG_RUNTIME_DIR/iaac.sock`` when that is a directory owned
    by this user and writable by nobody else; else ``iaac.sock`` in ``$TMPDIR/iaac-<uid>``
    (``/tmp`` without TMPDIR): a directory that must be this user's, mode 0700, and no link.
    ``create`` (the daemon) makes it so when it does not exist (``mkdir`` fails when it does:
    nobody else's directory is ever taken over); ``iaac ctl`` only checks it.

    Raises:
        UnsafeSocketError: that directory exists and is not as required, or cannot be made.
    """
    import contextlib
    import os
    import stat

    env = os.environ.get("IAAC_SOCKET")
    if env:
        return env
    uid = os.geteuid()
    run = os.environ.get("XDG_RUNTIME_DIR")
    if run:
        try:
            st = os.stat(run)
        except OSError:
            st = None
        if (st is not None and stat.S_ISDIR(st.st_mode) and st.st_uid == uid
                and not st.st_mode & 0o022):
            return os.path.join(run, "iaac.sock")
    directory = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"iaac-{uid}")
    if create:
        try:
            os.mkdir(directory, 0o700)
        except FileExistsError:
            pass
        except OSError as exc:
            raise UnsafeSocketError(f"{directory}: cannot create the socket directory: "
                                    f"{exc.strerror or exc}; required: a directory owned by "
                                    f"{uid_label(uid)} with mode 0700") from exc
        else:
            # The umask may have taken bits off 0700: restored without following a link (a
            # directory replaced meanwhile fails the check below).
            with contextlib.suppress(OSError):
                fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
                try:
                    os.fchmod(fd, 0o700)
                finally:
                    os.close(fd)
    try:
        st = os.lstat(directory)
    except FileNotFoundError:
        return os.path.join(directory, "iaac.sock")  # no daemon there (iaac ctl says so)
    mode = stat.S_IMODE(st.st_mode)
    if not (stat.S_ISDIR(st.st_mode) and st.st_uid == uid and mode == 0o700):
        kind = ("a symbolic link" if stat.S_ISLNK(st.st_mode) else
                "a directory" if stat.S_ISDIR(st.st_mode) else "not a directory")
        raise UnsafeSocketError(
            f"{directory} is {kind} owned by {uid_label(st.st_uid)} with mode {mode:04o}; "
            f"required: a directory (not a link) owned by {uid_label(uid)} with mode 0700 "
            "(remove it, or give a socket path with $IAAC_SOCKET or --socket)")
    return os.path.join(directory, "iaac.sock")


@dataclass(frozen=True)
class Config:
    """A validated configuration."""

    bus: BusConfig = field(default_factory=BusConfig)
    cycle: CycleConfig = field(default_factory=CycleConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    force_sensor: ForceSensorConfig = field(default_factory=ForceSensorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    telemetry: TelemetryConfig = field(default_factory=TelemetryConfig)
    api: ApiConfig = field(default_factory=ApiConfig)

    @property
    def dt(self) -> float:
        """The control period, s."""
        return self.cycle.dt

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain data (JSON-friendly: inf → "inf")."""
        def fix(x: Any) -> Any:
            if isinstance(x, float) and math.isinf(x):
                return "inf" if x > 0 else "-inf"
            if isinstance(x, dict):
                return {k: fix(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [fix(v) for v in x]
            return x
        d = asdict(self)
        d["task"]["phases"] = [_phase_dict(p) for p in self.task.phases]
        return fix(d)

    def with_overrides(self, **changes: Any) -> Config:
        """A copy with top-level sections replaced, re-validated (the stability check included)."""
        new = replace(self, **changes)
        _cross_checks(new)
        return new


def _phase_dict(p: Phase) -> dict[str, Any]:
    d = asdict(p)
    if isinstance(p, (HoldPhase, MovePhase)):
        d["fd"] = p.fd.to_dict()
    return d


# --------------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------------


def _axis_name(key: str, value: object) -> int:
    return AXIS_NAMES.index(_choice(key, value, AXIS_NAMES))


def _read_bus(t: _Table) -> BusConfig:
    d = BusConfig()
    iface = _string(t.key("interface"), t.raw("interface", d.interface))
    w = t.sub("world")
    dw = EmulatedWorld()
    world = EmulatedWorld(
        gap=_ranged(w.key("gap"), w.raw("gap", dw.gap), 0.0, 0.5),
        amplitude=_ranged(w.key("amplitude"), w.raw("amplitude", dw.amplitude), 0.0, 0.1),
        wavelength=_ranged(w.key("wavelength"), w.raw("wavelength", dw.wavelength), 0.0, 10.0,
                           lo_open=True),
        ke=_ranged(w.key("ke"), w.raw("ke", dw.ke), 0.0, 1e9, lo_open=True),
        noise=_ranged(w.key("noise"), w.raw("noise", dw.noise), 0.0, 100.0),
        seed=_integer(w.key("seed"), w.raw("seed", dw.seed), 0, 2**63 - 1),
        encoder_counts_per_rev=_integer(
            w.key("encoder_counts_per_rev"),
            w.raw("encoder_counts_per_rev", dw.encoder_counts_per_rev), 2**10, 2**28),
    )
    w.done()
    pdu_timeout = _ranged(t.key("pdu_timeout"), t.raw("pdu_timeout", d.pdu_timeout), 0.0, 1.0)
    if not iface.replace("-", "").replace("_", "").replace(".", "").replace("@", "").isalnum():
        raise ConfigError(t.key("interface"), iface, '"emulated" or a network interface name')
    t.done()
    return BusConfig(iface, world, pdu_timeout)


def _read_cycle(t: _Table) -> CycleConfig:
    d = CycleConfig()
    rate = _ranged(t.key("rate_hz"), t.raw("rate_hz", d.rate_hz), MIN_RATE_HZ, MAX_RATE_HZ)
    period = 1e9 / rate
    if abs(period - round(period)) > 1e-3:
        raise ConfigError(t.key("rate_hz"), rate, "a rate whose period is a whole number of ns "
                          f"in [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}] Hz")
    clock = _choice(t.key("clock"), t.raw("clock", d.clock), ("realtime", "virtual"))
    duration = _non_negative(t.key("duration"), t.raw("duration", d.duration))
    fifo = _integer(t.key("fifo_priority"), t.raw("fifo_priority", d.fifo_priority), 0, 99)
    cpus = t.raw("cpus", list(d.cpus))
    if isinstance(cpus, str) or not isinstance(cpus, Sequence):
        raise ConfigError(t.key("cpus"), cpus, "a list of CPU numbers (empty: any CPU)")
    cpus = tuple(_integer(f"{t.key('cpus')}[{i}]", c, 0, 1023) for i, c in enumerate(cpus))
    lock = _bool(t.key("lock_memory"), t.raw("lock_memory", d.lock_memory))
    slack = _integer(t.key("timer_slack_ns"), t.raw("timer_slack_ns", d.timer_slack_ns), 0,
                     2**32 - 1)
    t.done()
    return CycleConfig(rate, clock, duration, fifo, cpus, lock, slack)  # type: ignore[arg-type]


def _read_arm(t: _Table) -> ArmConfig:
    d = ArmConfig()
    links = {name: _ranged(t.key(name), t.raw(name, getattr(d, name)), 0.0, 2.0, lo_open=True)
             for name in ("base_to_shoulder", "shoulder_to_elbow", "elbow_to_wrist",
                          "wrist_to_flange")}
    tool = _ranged(t.key("tool"), t.raw("tool", d.tool), 0.0, 1.0)
    lower = _vector(t.key("lower_deg"), t.raw("lower_deg", d.lower_deg), JOINTS,
                    lambda k, v: _ranged(k, v, -360.0, 360.0))
    upper = _vector(t.key("upper_deg"), t.raw("upper_deg", d.upper_deg), JOINTS,
                    lambda k, v: _ranged(k, v, -360.0, 360.0))
    for j in range(JOINTS):
        if not lower[j] < upper[j]:
            raise ConfigError(f"{t.key('upper_deg')}[{j}]", upper[j],
                              f"a limit > lower_deg[{j}] = {lower[j]:g}")
    initial = _vector(t.key("initial_deg"), t.raw("initial_deg", d.initial_deg), JOINTS)
    for j in range(JOINTS):
        if not lower[j] <= initial[j] <= upper[j]:
            raise ConfigError(f"{t.key('initial_deg')}[{j}]", initial[j],
                              f"[{lower[j]:g}, {upper[j]:g}] (the joint's limits)")
    speed = _vector(t.key("joint_speed_limit_deg_s"),
                    t.raw("joint_speed_limit_deg_s", d.joint_speed_limit_deg_s), JOINTS,
                    lambda k, v: _ranged(k, v, 0.0, 3600.0, lo_open=True))
    t.done()
    return ArmConfig(tool=tool, lower_deg=lower, upper_deg=upper, initial_deg=initial,
                     joint_speed_limit_deg_s=speed, **links)


def _read_sensor(t: _Table) -> SensorConfig:
    d = SensorConfig()
    raw_rot = t.raw("rotation", [list(r) for r in d.rotation])
    key = t.key("rotation")
    if isinstance(raw_rot, str) or not isinstance(raw_rot, Sequence) or len(raw_rot) != 3:
        raise ConfigError(key, raw_rot, "a 3×3 rotation matrix (three rows of three numbers)")
    rot = tuple(_vector(f"{key}[{i}]", row, 3) for i, row in enumerate(raw_rot))
    # A rotation: orthonormal rows and determinant +1 (a reflection would flip the sign
    # silently; the sign has its own key).
    for i in range(3):
        for j in range(3):
            dot = sum(rot[i][c] * rot[j][c] for c in range(3))
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                raise ConfigError(key, raw_rot, "an orthonormal matrix (R Rᵀ = I within 1e-6)")
    det = (rot[0][0] * (rot[1][1] * rot[2][2] - rot[1][2] * rot[2][1])
           - rot[0][1] * (rot[1][0] * rot[2][2] - rot[1][2] * rot[2][0])
           + rot[0][2] * (rot[1][0] * rot[2][1] - rot[1][1] * rot[2][0]))
    if det < 0.0:
        raise ConfigError(key, raw_rot, "a proper rotation (det = +1); use `sign` to flip")
    sign_v = _number(t.key("sign"), t.raw("sign", d.sign))
    if sign_v not in (1.0, -1.0):
        raise ConfigError(t.key("sign"), sign_v, "1 or -1")
    bias = _per_axis(t.key("bias"), t.raw("bias", list(d.bias)), _number)
    scale = _per_axis(t.key("scale"), t.raw("scale", list(d.scale)), _positive)
    tare = _integer(t.key("tare_samples"), t.raw("tare_samples", d.tare_samples), 0, 1_000_000)
    t.done()
    return SensorConfig(rot, sign_v, bias, scale, tare)


def _can_interface(key: str, value: object) -> str:
    from can.interfaces import VALID_INTERFACES  # python-can's names, plug-ins included

    return _choice(key, value, sorted(VALID_INTERFACES))


def _read_sensor_fault(t: _Table) -> SensorFault:
    f = SensorFault(_choice(t.key("kind"), t.raw("kind"), CAN_FAULT_KINDS),
                    _ranged(t.key("at"), t.raw("at"), 0.0, 86_400.0),
                    _integer(t.key("count"), t.raw("count", 1), 1, 10_000_000))
    t.done()
    return f


def _read_force_sensor(t: _Table, emulated: bool) -> ForceSensorConfig:
    d = ForceSensorConfig()
    source = _choice(t.key("source"), t.raw("source", d.source), ("ethercat", "can"))
    interface = t.raw("interface", d.interface)
    interface = _can_interface(t.key("interface"), interface) if source == "can" else (
        _string(t.key("interface"), interface))
    channel = t.raw("channel", d.channel)
    if isinstance(channel, bool) or not (isinstance(channel, str) and channel
                                         or isinstance(channel, int) and channel >= 0):
        raise ConfigError(t.key("channel"), channel, 'the interface\'s channel: a non-empty '
                          'string ("can0", "PCAN_USBBUS1", a multicast group) or an integer >= 0')
    bitrate = _integer(t.key("bitrate"), t.raw("bitrate", d.bitrate), 10_000, 1_000_000)
    log = t.raw("log", d.log)
    if not isinstance(log, str) or log not in ("auto", "") and (
            Path(log).suffix.lower() not in CAN_LOG_SUFFIXES):
        raise ConfigError(t.key("log"), log, '"auto", "" (none) or a file ending in '
                          + " or ".join(CAN_LOG_SUFFIXES) + " (python-can's ASC or BLF)")
    raw_faults = t.raw("faults", [])
    if isinstance(raw_faults, str) or not isinstance(raw_faults, Sequence):
        raise ConfigError(t.key("faults"), raw_faults,
                          "an array of tables ([[force_sensor.faults]] kind, at, count)")
    fs = ForceSensorConfig(
        source=source,  # type: ignore[arg-type]
        interface=interface, channel=channel, bitrate=bitrate,
        base_id=_integer(t.key("base_id"), t.raw("base_id", d.base_id), 0, 0x7FE),
        max_age=_ranged(t.key("max_age"), t.raw("max_age", d.max_age), 0.0, 1.0, lo_open=True),
        max_bad_frames=_integer(t.key("max_bad_frames"),
                                t.raw("max_bad_frames", d.max_bad_frames), 0, 1000),
        log=log,
        shared_bus=_bool(t.key("shared_bus"), t.raw("shared_bus", d.shared_bus)),
        rate_hz=_ranged(t.key("rate_hz"), t.raw("rate_hz", d.rate_hz), 0.0, 4000.0,
                        lo_open=True),
        noise=_ranged(t.key("noise"), t.raw("noise", d.noise), 0.0, 100.0),
        seed=_integer(t.key("seed"), t.raw("seed", d.seed), 0, 2**63 - 1),
        faults=tuple(_read_sensor_fault(_Table(f, f"{t.key('faults')}[{i}]"))
                     for i, f in enumerate(raw_faults)))
    t.done()
    if fs.can and fs.interface == "virtual" and not emulated:
        raise ConfigError(t.key("interface"), "virtual", "an interface that reaches the sensor "
                          '("socketcan", "pcan", "kvaser", "udp_multicast", …): python-can\'s '
                          '"virtual" bus exists only inside this process, where only the emulated '
                          'arm (bus.interface = "emulated") has a sensor')
    if fs.can and emulated:
        # The emulated sensor's traffic must fit the bus, and its period the age limit.
        most = CAN_MAX_LOAD * fs.bitrate / (2 * CAN_FRAME_BITS)
        if fs.rate_hz > most:
            raise ConfigError(t.key("rate_hz"), fs.rate_hz,
                              f"(0, {most:.0f}] Hz at bitrate = {fs.bitrate}: two frames of up "
                              f"to {CAN_FRAME_BITS} bits per sample, at most "
                              f"{CAN_MAX_LOAD:.0%} bus load")
        if fs.max_age < 2.0 / fs.rate_hz:
            raise ConfigError(t.key("max_age"), fs.max_age,
                              f"[{2.0 / fs.rate_hz:g}, 1] s: at least two periods of the "
                              f"emulated sensor (rate_hz = {fs.rate_hz:g})")
    return fs


def _read_filter(t: _Table, rate_hz: float) -> FilterConfig:
    kind = _choice(t.key("kind"), t.raw("kind", "none"), ("none", "fir", "first_order"))
    if kind == "none":
        t.done()
        return FilterConfig()
    nyquist = rate_hz / 2.0
    cutoff = _ranged(t.key("cutoff_hz"), t.raw("cutoff_hz"), 0.0, nyquist, lo_open=True,
                     hi_open=True)
    if kind == "first_order":
        t.done()
        return FilterConfig("first_order", cutoff)
    taps = _integer(t.key("taps"), t.raw("taps"), 3, MAX_TAPS)
    window = _choice(t.key("window"), t.raw("window", "hamming"), WINDOWS)
    t.done()
    return FilterConfig("fir", cutoff, taps, window)


def parse_gains(path: str, t: _Table | Mapping[str, Any], defaults: ControllerConfig
                ) -> dict[str, tuple[float, ...]]:
    """Reads the gain keys present in ``t`` (m, b, k, ki, u_max; one number or six each), with
    their ranges: m > 0, b > 0, k ≥ 0, ki ≥ 0, u_max > 0 or ``"inf"``. Keys absent keep
    ``defaults``'. Used by the file and by the control API's ``set_gains``."""
    table = t if isinstance(t, _Table) else _Table(t, path)
    out: dict[str, tuple[float, ...]] = {}
    checks: dict[str, Callable[[str, object], float]] = {
        "m": _positive, "b": _positive, "k": _non_negative, "ki": _non_negative,
        "u_max": _u_max}
    for name, check in checks.items():
        table.seen.add(name)
        if table.has(name):
            out[name] = _per_axis(table.key(name), table.raw(name), check)
        else:
            out[name] = getattr(defaults, name)
    return out


def _u_max(key: str, value: object) -> float:
    if value == "inf":
        return math.inf
    if isinstance(value, float) and math.isinf(value) and value > 0:
        return math.inf
    return _ranged(key, value, 0.0, lo_open=True)


def _read_controller(t: _Table, rate_hz: float) -> ControllerConfig:
    d = ControllerConfig()
    law = t.raw("law", d.law)
    if law in ("adaptive_velocity", "adaptive_position"):
        raise ConfigError(t.key("law"), law, "one of " + ", ".join(repr(x) for x in LAWS),
                          f"{t.key('law')} = {law!r} is not run by the engine's cycle (the "
                          f"traditional adaptive laws are offline models: iaac.AdaptiveVelocity); "
                          f"allowed: " + ", ".join(repr(x) for x in LAWS))
    law = _choice(t.key("law"), law, LAWS)
    raw_axes = t.raw("axes", [AXIS_NAMES[a] for a in d.axes])
    if isinstance(raw_axes, str) or not isinstance(raw_axes, Sequence) or not raw_axes:
        raise ConfigError(t.key("axes"), raw_axes, "a non-empty list of axis names "
                          + ", ".join(AXIS_NAMES))
    axes = tuple(_axis_name(f"{t.key('axes')}[{i}]", a) for i, a in enumerate(raw_axes))
    if len(set(axes)) != len(axes):
        raise ConfigError(t.key("axes"), raw_axes, "distinct axis names")
    gains = parse_gains(t.path, t, d)
    if law == "classical":
        if t.has("ki"):
            raise ConfigError(t.key("ki"), t.raw("ki"), "no ki with law = 'classical' "
                              "(it has no integral action; use law = 'iaac')")
        gains["ki"] = (0.0,) * 6
    realization = _choice(t.key("realization"), t.raw("realization", d.realization),
                          ("cascade", "direct"))
    if realization == "direct" and any(math.isfinite(u) for u in gains["u_max"]):
        raise ConfigError(t.key("u_max"), t.raw("u_max"), "inf (omitted) with realization = "
                          "'direct': eq. (14) fuses the PI stage and cannot saturate")
    filt = _read_filter(t.sub("filter"), rate_hz)
    ke = _per_axis(t.key("ke"), t.raw("ke", list(d.ke)), _positive)
    allow = _bool(t.key("allow_unstable"), t.raw("allow_unstable", d.allow_unstable))
    t.done()
    return ControllerConfig(law, axes, gains["m"], gains["b"], gains["k"], gains["ki"],
                            gains["u_max"], realization, filt, ke, allow)  # type: ignore[arg-type]


def _read_phase(t: _Table) -> Phase:
    kind = _choice(t.key("kind"), t.raw("kind"), ("approach", "hold", "move"))
    if kind == "approach":
        direction = _vector(t.key("direction"), t.raw("direction", [0.0, 0.0, -1.0]), 3)
        norm = math.sqrt(sum(x * x for x in direction))
        if norm == 0.0:
            raise ConfigError(t.key("direction"), list(direction), "a non-zero vector")
        p: Phase = ApproachPhase(
            speed=_ranged(t.key("speed"), t.raw("speed"), 0.0, 0.25, lo_open=True),
            contact_force=_positive(t.key("contact_force"), t.raw("contact_force")),
            timeout=_positive(t.key("timeout"), t.raw("timeout")),
            direction=tuple(x / norm for x in direction))
    elif kind == "hold":
        p = HoldPhase(fd=parse_profile(t.key("fd"), t.raw("fd")),
                      duration=_positive(t.key("duration"), t.raw("duration")))
    else:
        line = t.sub("line", required=True)
        start = _vector(line.key("from"), line.raw("from"), 3)
        end = _vector(line.key("to"), line.raw("to"), 3)
        line.done()
        if start == end:
            raise ConfigError(line.key("to"), list(end), "a point other than `from`")
        p = MovePhase(start=start, end=end,
                      speed=_ranged(t.key("speed"), t.raw("speed"), 0.0, 0.25, lo_open=True),
                      fd=parse_profile(t.key("fd"), t.raw("fd")))
    t.done()
    return p


def _read_task(t: _Table) -> TaskConfig:
    raw = t.raw("phases")
    if isinstance(raw, str) or not isinstance(raw, Sequence) or not raw:
        raise ConfigError(t.key("phases"), raw, "a non-empty array of tables ([[task.phases]])")
    phases = tuple(_read_phase(_Table(p, f"{t.key('phases')}[{i}]")) for i, p in enumerate(raw))
    t.done()
    return TaskConfig(phases)


#: Identical readings in a row that mean a stuck sensor, by default. A live sensor's noise
#: changes some count every sample: the emulator's ±0.2 N (1 mN counts, ±0.02 N m on the torques)
#: repeats all six channels with a probability near 1e-12 per sample, so 100 in a row never
#: happens by chance (BENCHMARKS.md: 0 trips in 1e6 cycles).
STUCK_SAMPLES = 100


def _stuck_samples(key: str, value: object, auto: int) -> int:
    """``"auto"`` (the default for the sensor in use), 0 (off) or a count >= 2."""
    if value == "auto":
        return auto
    n = _integer(key, value, 0, 1_000_000)
    if n == 1:
        raise ConfigError(key, 1, '"auto", 0 (off) or an integer >= 2')
    return n


def _read_safety(t: _Table, quiet_sensor: bool) -> SafetyConfig:
    d = SafetyConfig(stuck_samples=0 if quiet_sensor else STUCK_SAMPLES)
    limit = _per_axis(t.key("force_limit"), t.raw("force_limit", list(d.force_limit)), _positive)
    rng = _per_axis(t.key("sensor_range"), t.raw("sensor_range", list(d.sensor_range)), _positive)
    for i in range(6):
        if rng[i] < limit[i]:
            raise ConfigError(f"{t.key('sensor_range')}[{i}]", rng[i],
                              f"a range >= force_limit[{i}] = {limit[i]:g}")
    s = SafetyConfig(
        force_limit=limit,
        sensor_range=rng,
        max_lost_frames=_integer(t.key("max_lost_frames"),
                                 t.raw("max_lost_frames", d.max_lost_frames), 0, 1000),
        max_wkc_errors=_integer(t.key("max_wkc_errors"),
                                t.raw("max_wkc_errors", d.max_wkc_errors), 0, 1000),
        watchdog_timeout=_ranged(t.key("watchdog_timeout"),
                                 t.raw("watchdog_timeout", d.watchdog_timeout), 0.0, 60.0,
                                 lo_open=True),
        joint_limit_margin_deg=_ranged(t.key("joint_limit_margin_deg"),
                                       t.raw("joint_limit_margin_deg", d.joint_limit_margin_deg),
                                       0.0, 45.0),
        stuck_samples=_stuck_samples(t.key("stuck_samples"),
                                     t.raw("stuck_samples", "auto"), d.stuck_samples),
        sensor_counter_timeout=_ranged(t.key("sensor_counter_timeout"),
                                       t.raw("sensor_counter_timeout", d.sensor_counter_timeout),
                                       0.0, 10.0),
        reference_speed=_ranged(t.key("reference_speed"),
                                t.raw("reference_speed", d.reference_speed), 0.0, 5.0,
                                lo_open=True),
        reference_acceleration=_ranged(t.key("reference_acceleration"),
                                       t.raw("reference_acceleration", d.reference_acceleration),
                                       0.0, 100.0, lo_open=True),
        reference_angular_speed_deg_s=_ranged(
            t.key("reference_angular_speed_deg_s"),
            t.raw("reference_angular_speed_deg_s", d.reference_angular_speed_deg_s), 0.0, 720.0,
            lo_open=True),
        reference_angular_acceleration_deg_s2=_ranged(
            t.key("reference_angular_acceleration_deg_s2"),
            t.raw("reference_angular_acceleration_deg_s2",
                  d.reference_angular_acceleration_deg_s2), 0.0, 36000.0, lo_open=True),
        force_ramp_time=_positive(t.key("force_ramp_time"),
                                  t.raw("force_ramp_time", d.force_ramp_time)),
        retract_distance=_ranged(t.key("retract_distance"),
                                 t.raw("retract_distance", d.retract_distance), 0.0, 0.5),
        retract_speed=_ranged(t.key("retract_speed"), t.raw("retract_speed", d.retract_speed),
                              0.0, 0.25, lo_open=True),
    )
    t.done()
    return s


def _read_telemetry(t: _Table) -> TelemetryConfig:
    d = TelemetryConfig()
    file = t.raw("file", d.file)
    if not isinstance(file, str):
        raise ConfigError(t.key("file"), file, "a path (a string; empty for none)")
    tc = TelemetryConfig(
        file=file,
        flush_period=_ranged(t.key("flush_period"), t.raw("flush_period", d.flush_period),
                             0.01, MAX_FLUSH_PERIOD),
        png=_bool(t.key("png"), t.raw("png", d.png)))
    t.done()
    return tc


def _read_api(t: _Table) -> ApiConfig:
    d = ApiConfig()
    sock = t.raw("socket", d.socket)
    if not isinstance(sock, str):
        raise ConfigError(t.key("socket"), sock, "a path (a string; empty for no API)")
    # sun_path holds 108 bytes with the terminating NUL.
    if len(sock.encode()) > 107:
        raise ConfigError(t.key("socket"), sock, "a path of at most 107 bytes (AF_UNIX limit)")
    a = ApiConfig(sock, _ranged(t.key("heartbeat_period"),
                                t.raw("heartbeat_period", d.heartbeat_period), 0.001, 10.0))
    t.done()
    return a


# --------------------------------------------------------------------------------------------------
# Cross-section checks: watchdog vs heartbeat, the stability check
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AxisStability:
    """The stability verdict of one force axis' sampled loop."""

    axis: int
    stable: bool
    delay: int
    ki: float
    ki_bound: float

    @property
    def name(self) -> str:
        """The axis name (x … rz)."""
        return AXIS_NAMES[self.axis]


def _classical_stable(m: float, b: float, k: float, ke: float, dt: float, delay: int) -> bool:
    """The sampled loop of ``H = 1/(m s² + b s + k)`` with ``delay`` samples, judged in the bilinear
    variable p = (z − 1)/(z + 1) as :mod:`iaac.analysis` does (|z| < 1 iff Re p < 0): Tustin is
    ``s = p/h``, h = dt/2, and ``z^-1 = (1 − p)/(1 + p)``, so the characteristic polynomial is
    ``(1 + p)^d (m p² + b h p + k h²) + ke h² (1 − p)^d``."""
    import numpy as np

    h = 0.5 * dt
    lead = np.array([1.0])
    lag = np.array([1.0])
    for _ in range(delay):
        lead = np.polymul(lead, [1.0, 1.0])
        lag = np.polymul(lag, [-1.0, 1.0])
    char = np.polyadd(np.polymul(lead, [m, b * h, k * h * h]), ke * h * h * lag)
    return bool(np.max(np.roots(char).real) < 0.0)


def check_stability(controller: ControllerConfig, rate_hz: float) -> list[AxisStability]:
    """The sampled-loop verdict of every selected force axis (see the module docs).

    Raises:
        ConfigError: the loop delay exceeds what the analysis handles
            (:data:`iaac.analysis.MAX_DELAY`), naming the filter key.
    """
    from iaac import analysis

    dt = 1.0 / rate_hz
    delay = controller.loop_delay_samples(rate_hz)
    if delay > analysis.MAX_DELAY:
        f = controller.filter
        key = "controller.filter.taps" if f.kind == "fir" else "controller.filter.cutoff_hz"
        value = f.taps if f.kind == "fir" else f.cutoff_hz
        raise ConfigError(key, value, f"a filter whose group delay is at most "
                          f"{analysis.MAX_DELAY - 1} samples at {rate_hz:g} Hz",
                          f"{key} = {value:g}: the filter delays the loop by "
                          f"{f.group_delay_samples(rate_hz):.3g} samples, more than the "
                          f"stability check handles ({analysis.MAX_DELAY - 1} samples at "
                          f"{rate_hz:g} Hz); use fewer taps or a higher cutoff")
    out = []
    for a in controller.axes:
        m, b, k, ki, ke = (controller.m[a], controller.b[a], controller.k[a], controller.ki[a],
                           controller.ke[a])
        if controller.law == "classical":
            stable = _classical_stable(m, b, k, ke, dt, delay)
            bound = math.nan
        else:
            stable = analysis.discrete_stable(m, b, k, ki, ke, dt, delay=delay)
            bound = analysis.discrete_ki_bound(m, b, k, ke, dt, delay=delay)
        out.append(AxisStability(a, stable, delay, ki, bound))
    return out


def gain_range_error(controller: ControllerConfig, rate_hz: float,
                     prefix: str = "controller.") -> ConfigError | None:
    """The error refusing gains outside the range where the sampled analysis describes the law
    at ``rate_hz`` (the engine's own rule, ``AxisParams::check_sampled``: natural frequency and
    fastest mode of the admittance within the sampling, m in [1e-6, 1e6]), or None. Not
    overridden by ``allow_unstable``: the engine refuses such gains in any case."""
    from iaac import _core

    dt = 1.0 / rate_hz
    for a in controller.axes:
        err = _core.sampled_gain_error(controller.m[a], controller.b[a], controller.k[a],
                                       controller.ki[a], dt)
        if err is None:
            continue
        name, value, allowed = err
        key = f"{prefix}{name}[{a}]"
        rule = f"{allowed}; T = {dt * 1e3:g} ms at {rate_hz:g} Hz"
        return ConfigError(key, value, rule, f"{key} = {_show(value)} is outside the range the "
                           f"sampled analysis describes on axis {AXIS_NAMES[a]}; allowed: {rule}")
    return None


def force_bandwidth_hz(controller: ControllerConfig, rate_hz: float, axis: int) -> float:
    """The force loop's −3 dB bandwidth on ``axis`` (Hz): the sampled loop with its measurement
    and filter delay against the configured stiffness estimate ke
    (:func:`iaac.analysis.discrete_force_bandwidth_hz`)."""
    from iaac import analysis

    c = controller
    return analysis.discrete_force_bandwidth_hz(c.m[axis], c.b[axis], c.k[axis], c.ki[axis],
                                                c.ke[axis], 1.0 / rate_hz,
                                                delay=c.loop_delay_samples(rate_hz))


def profile_error(key: str, spec: ProfileSpec, controller: ControllerConfig, rate_hz: float,
                  force_limit: Sequence[float], axis: int,
                  duration: float = math.inf) -> ConfigError | None:
    """The error refusing a force profile fd(t) on ``axis`` over t in [0, ``duration``), or
    None: its largest |value| there, computed exactly from its pieces (``Profile.max_abs``;
    sampling misses what falls between samples), must stay within the force limit, and its
    highest frequency within the force loop's bandwidth (:func:`force_bandwidth_hz`): the loop
    cannot follow a faster one."""
    profile = spec.build()
    peak = float(profile.max_abs(0.0, duration))
    if peak > force_limit[axis]:
        allowed = f"|fd| <= {force_limit[axis]:g} (safety.force_limit[{axis}])"
        return ConfigError(key, spec.to_dict(), allowed,
                           f"{key} reaches |fd| = {peak:g}; allowed: {allowed}")
    freq = float(profile.max_frequency_hz(0.0, duration))
    if freq > 0.0:
        bw = force_bandwidth_hz(controller, rate_hz, axis)
        if freq > bw:
            c = controller
            allowed = (f"at most {bw:.3g} Hz, the force loop's -3 dB bandwidth on axis "
                       f"{AXIS_NAMES[axis]} (m = {c.m[axis]:g}, b = {c.b[axis]:g}, "
                       f"ki = {c.ki[axis]:g}, ke = {c.ke[axis]:g} N/m, {rate_hz:g} Hz, loop "
                       f"delay {c.loop_delay_samples(rate_hz)} samples)")
            return ConfigError(key, spec.to_dict(), allowed,
                               f"{key} has a {freq:g} Hz component, faster than the loop can "
                               f"follow; allowed: {allowed}")
    return None


def stability_error(controller: ControllerConfig, rate_hz: float,
                    prefix: str = "controller.") -> ConfigError | None:
    """The error refusing ``controller``'s gains (first unstable axis), or None when every
    selected axis is stable or ``allow_unstable`` is set. ``prefix`` starts the key path."""
    if controller.allow_unstable:
        return None
    for s in check_stability(controller, rate_hz):
        if s.stable:
            continue
        i = s.axis
        where = (f"m = {controller.m[i]:g}, b = {controller.b[i]:g}, k = {controller.k[i]:g}, "
                 f"ke = {controller.ke[i]:g} N/m, {rate_hz:g} Hz, loop delay {s.delay} samples")
        if controller.law == "classical":
            key, value = f"{prefix}b[{i}]", controller.b[i]
            allowed = "gains whose sampled loop is stable"
            msg = (f"{key} = {value:g}: the sampled loop of axis {s.name} is unstable ({where}); "
                   f"raise b or lower ke's estimate; set controller.allow_unstable = true to "
                   f"override")
        else:
            key, value = f"{prefix}ki[{i}]", controller.ki[i]
            if s.ki == 0.0:
                allowed = f"0 < ki < {s.ki_bound:.6g} 1/s"
                msg = (f"{key} = 0: without integral action the IAAC loop is not asymptotically "
                       f"stable (integrator on z = 1); allowed: {allowed} ({where}); use law = "
                       f"'classical' for no integral")
            else:
                allowed = f"ki < {s.ki_bound:.6g} 1/s (the sampled loop's bound)"
                msg = (f"{key} = {value:g} makes the sampled loop of axis {s.name} unstable; "
                       f"allowed: {allowed} ({where}); set controller.allow_unstable = true to "
                       f"override")
        return ConfigError(key, value, allowed, msg)
    return None


def _cross_checks(c: Config) -> None:
    if c.api.heartbeat_period >= c.safety.watchdog_timeout / 2.0:
        raise ConfigError("api.heartbeat_period", c.api.heartbeat_period,
                          f"(0, {c.safety.watchdog_timeout / 2.0:g}] s: at most half of "
                          f"safety.watchdog_timeout = {c.safety.watchdog_timeout:g} s")
    if not c.task.phases:
        raise ConfigError("task.phases", [], "at least one phase")
    if c.force_sensor.can and c.cycle.clock == "virtual":
        raise ConfigError("force_sensor.source", "can",
                          '"ethercat" with cycle.clock = "virtual" (a CAN sensor runs on its own '
                          'clock and cannot be judged against simulated time; use "realtime")')
    force_axis_candidates = [a for a in c.controller.axes if a < 3]
    for i, p in enumerate(c.task.phases):
        if isinstance(p, ApproachPhase) and not force_axis_candidates:
            raise ConfigError(f"task.phases[{i}].kind", "approach",
                              "an approach only with a translational force axis (x, y or z) "
                              "in controller.axes")
    err = (gain_range_error(c.controller, c.cycle.rate_hz)
           or stability_error(c.controller, c.cycle.rate_hz))
    if err is not None:
        raise err
    _check_task_forces(c)


def _check_task_forces(c: Config) -> None:
    """Every force the task asks for within the force limit on its axis, and every fd profile
    one the loop can follow (:func:`profile_error`), as the control API checks a live one."""
    translational = [a for a in c.controller.axes if a < 3]
    if not translational:
        return
    axis = translational[0]
    limit = c.safety.force_limit
    for i, p in enumerate(c.task.phases):
        if isinstance(p, ApproachPhase):
            if p.contact_force > limit[axis]:
                raise ConfigError(f"task.phases[{i}].contact_force", p.contact_force,
                                  f"at most safety.force_limit[{axis}] = {limit[axis]:g} N")
            continue
        err = profile_error(f"task.phases[{i}].fd", p.fd, c.controller, c.cycle.rate_hz, limit,
                            axis, p.duration)
        if err is not None:
            raise err


_SECTIONS = ("bus", "cycle", "arm", "sensor", "force_sensor", "controller", "task", "safety",
             "telemetry", "api")


def from_dict(data: Mapping[str, Any]) -> Config:
    """A validated :class:`Config` from a parsed TOML table; sections absent take their defaults
    (``task`` is required)."""
    top = _Table(data, "")
    bus = _read_bus(top.sub("bus"))
    cycle = _read_cycle(top.sub("cycle"))
    arm = _read_arm(top.sub("arm"))
    sensor = _read_sensor(top.sub("sensor"))
    force_sensor = _read_force_sensor(top.sub("force_sensor"), bus.emulated)
    controller = _read_controller(top.sub("controller"), cycle.rate_hz)
    task = _read_task(top.sub("task", required=True))
    quiet = bus.emulated and bus.world.noise == 0.0 and not force_sensor.can
    safety = _read_safety(top.sub("safety"), quiet)
    telemetry = _read_telemetry(top.sub("telemetry"))
    api = _read_api(top.sub("api"))
    top.done()
    config = Config(bus, cycle, arm, sensor, force_sensor, controller, task, safety,
                    telemetry, api)
    _cross_checks(config)
    return config


def loads(text: str) -> Config:
    """A validated :class:`Config` from TOML text (a TOML syntax error is a ConfigError too)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("(file)", None, "valid TOML", f"invalid TOML: {exc}") from exc
    return from_dict(data)


def load(path: str | Path) -> Config:
    """A validated :class:`Config` from a TOML file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError("(file)", str(path), "a readable file",
                          f"cannot read {path}: {exc.strerror or exc}") from exc
    return loads(text)


def default() -> Config:
    """The embedded default configuration (:data:`DEFAULT_TOML`)."""
    return loads(DEFAULT_TOML)
