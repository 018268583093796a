"""Type stubs of the private native module ``iaac._core``. Use the public API in ``iaac``."""

from collections.abc import Sequence
from typing import Any, Literal, Self, TypedDict, final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import disjoint_base

__version__: str
__all__ = [
    "CAN_FAULT_KINDS",
    "CAN_FRAME_BITS",
    "CAN_LOG_SUFFIXES",
    "CAN_MAX_LOAD",
    "CLEAN_STOP_KINDS",
    "COMMAND_NAMES",
    "CYCLE_STAGES",
    "DEFAULT_TOML",
    "FAULT_BITS",
    "MAX_FIFO_PRIORITY",
    "MIN_FIFO_PRIORITY",
    "REQUESTED_STOP_KINDS",
    "STOP_KINDS",
    "TELEMETRY_DTYPE",
    "WARNING_BITS",
    "AdaptivePosition",
    "AdaptiveVelocity",
    "ClassicalAdmittance",
    "Command",
    "ConfigError",
    "Emulator",
    "Engine",
    "EngineError",
    "FirFilter",
    "FirstOrderLowPass",
    "Heartbeat",
    "IntegralAdmittance",
    "Pause",
    "Profile",
    "RealtimeRefused",
    "RunConfig",
    "SetForce",
    "SetForceProfile",
    "SetGains",
    "Shutdown",
    "Spring",
    "SrsArm",
    "Start",
    "StiffnessEstimator",
    "Stop",
    "UniformNoise",
    "__version__",
    "accuracy_drift",
    "emulator_dictionaries",
    "sampled_gain_error",
    "sampled_loop_b_floor",
    "sampled_loop_ki_bound",
    "sampled_loop_pole_radius",
    "sampled_loop_stable",
    "simulate",
    "sweep_batch",
    "write_esi",
]

# Aliases of this stub only (the module has no such names).
_PerAxis = float | Sequence[float] | NDArray[np.float64]
_Vec = NDArray[np.float64]

@final
class IntegralAdmittance:
    """Integral adaptive admittance control on six axes (x, y, z, rx, ry, rz), eq. (9)–(14).

    Per axis: m ëx + b ėx + k ex = sat(ef + ki ∫ef dt) with ef = f − fd and ex = xr − xd (a positive
    ex retracts). Each of ``m``, ``b``, ``k``, ``ki``, ``u_max`` is one number for all axes or six.
    ``realization="cascade"`` (default): integrator → saturation with anti-windup → Tustin
    admittance, accurate in float64 and able to saturate; ``"direct"``: eq. (14) verbatim.
    Raises ValueError/TypeError naming the parameter for any invalid value.
    """

    def __new__(
        cls,
        m: _PerAxis,
        b: _PerAxis,
        k: _PerAxis,
        ki: _PerAxis,
        dt: float,
        u_max: _PerAxis | None = None,
        realization: Literal["cascade", "direct"] = "cascade",
    ) -> Self: ...
    def step(self, force_error: ArrayLike) -> _Vec:
        """One sample: the force error (6,) → the position correction ex (6,)."""
    def filter(self, force_error: ArrayLike) -> _Vec:
        """A whole (N, 6) force-error record → (N, 6) corrections, continuing from the current
        state (the GIL is released while it runs)."""
    def coefficients(self, axis: int = 0) -> tuple[_Vec, _Vec]:
        """(num, den) of eq. (13) for one axis, four each, normalized so that den[0] = 1."""
    def reset(self) -> None:
        """Returns every axis to rest."""
    def set_enabled(self, axis: int, enabled: bool) -> None:
        """Enables or disables force control on one axis (a disabled axis yields ex = 0)."""
    @property
    def enabled(self) -> list[bool]: ...
    @property
    def dt(self) -> float: ...
    @property
    def realization(self) -> Literal["cascade", "direct"]: ...
    @property
    def m(self) -> _Vec: ...
    @m.setter
    def m(self, value: _PerAxis) -> None: ...
    @property
    def b(self) -> _Vec: ...
    @b.setter
    def b(self, value: _PerAxis) -> None: ...
    @property
    def k(self) -> _Vec: ...
    @k.setter
    def k(self, value: _PerAxis) -> None: ...
    @property
    def ki(self) -> _Vec: ...
    @ki.setter
    def ki(self, value: _PerAxis) -> None: ...
    @property
    def u_max(self) -> _Vec | None: ...
    @u_max.setter
    def u_max(self, value: _PerAxis | None) -> None: ...
    @property
    def u(self) -> _Vec | None:
        """The admittance input u after saturation at the last step (cascade only)."""
    @property
    def saturated(self) -> list[bool]:
        """Which axes were saturated at the last step."""

class _SixAxisLaw:
    def step(self, force_error: ArrayLike) -> _Vec:
        """One sample: force error (6,) → correction (6,)."""
    def filter(self, force_error: ArrayLike) -> _Vec:
        """(N, 6) force errors → (N, 6) corrections, continuing from the current state."""
    def reset(self) -> None:
        """Returns every axis to rest."""
    @property
    def dt(self) -> float:
        """The sample period the law was made for, s."""

@final
class ClassicalAdmittance(_SixAxisLaw):
    """Classical admittance m ëx + b ėx + k ex = ef on six axes (no integral: a steady error)."""

    def __new__(cls, m: _PerAxis, b: _PerAxis, k: _PerAxis, dt: float) -> Self: ...

class _Adaptive(_SixAxisLaw):
    @property
    def eta_bound(self) -> _Vec:
        """The paper's stated bound on η per axis, T b / (T b + m), eq. (3)/(6)."""
    @property
    def omega(self) -> _Vec:
        """The compensation term Ω per axis."""

@final
class AdaptivePosition(_Adaptive):
    """Traditional adaptive admittance, Ω in the position term, eqs. (1)–(2) (k > 0).

    ``reading="literal"``: (2) as printed, no T (an integral gain of η/T); ``"continuous"``: the
    limit (7), an integral gain of η. ``update``: Ω updated ``"before"`` or ``"after"`` its use.
    """

    def __new__(
        cls,
        m: _PerAxis,
        b: _PerAxis,
        k: _PerAxis,
        eta: _PerAxis,
        dt: float,
        reading: Literal["literal", "continuous"] = "literal",
        update: Literal["before", "after"] = "before",
    ) -> Self: ...

@final
class AdaptiveVelocity(_Adaptive):
    """Traditional adaptive admittance, Ω in the velocity term, eqs. (4)–(5) (b > 0)."""

    def __new__(
        cls,
        m: _PerAxis,
        b: _PerAxis,
        eta: _PerAxis,
        dt: float,
        reading: Literal["literal", "continuous"] = "literal",
        update: Literal["before", "after"] = "before",
    ) -> Self: ...

@final
class Profile:
    """A function of time for xd(t), fd(t) or the surface height xe(t)."""

    @staticmethod
    def constant(value: float) -> Profile: ...
    @staticmethod
    def step(at: float, before: float, after: float) -> Profile: ...
    @staticmethod
    def ramp(t0: float, v0: float, slope: float) -> Profile: ...
    @staticmethod
    def sinusoid(
        offset: float, amplitude: float, frequency_hz: float, phase: float = 0.0
    ) -> Profile: ...
    @staticmethod
    def quintic(t0: float, t1: float, v0: float, v1: float) -> Profile: ...
    @staticmethod
    def piecewise(pieces: Sequence[tuple[float, Profile]]) -> Profile: ...
    @staticmethod
    def from_spec(spec: str, key: str = "profile") -> Profile: ...
    def max_abs(self, t0: float = 0.0, t1: float = ...) -> float: ...
    def max_frequency_hz(self, t0: float = 0.0, t1: float = ...) -> float: ...
    def eval(self, t: float) -> float: ...
    def __call__(self, t: float) -> float: ...
    def sample(self, t0: float, dt: float, n: int) -> _Vec: ...

DEFAULT_TOML: str
CAN_FAULT_KINDS: list[str]
CAN_LOG_SUFFIXES: list[str]
CAN_MAX_LOAD: float
CAN_FRAME_BITS: float

class ConfigError(ValueError):
    key: str
    value: str
    allowed: str
    unstable: bool

class EngineError(RuntimeError): ...

@final
class RunConfig:
    @staticmethod
    def from_toml(text: str) -> RunConfig: ...
    @staticmethod
    def from_bytes(data: bytes) -> RunConfig: ...
    @staticmethod
    def default() -> RunConfig: ...
    def with_changes(self, changes: str) -> RunConfig: ...
    def to_toml(self) -> str: ...
    def to_json(self) -> str: ...
    def ranges(self) -> list[dict[str, Any]]:
        """Every numeric range the schema's checks hold this configuration's keys to: ``key``,
        ``low``, ``high``, ``low_open``, ``high_open``, ``integer``, first per key."""
    def force_axis(self) -> int: ...
    def stuck_samples(self) -> int: ...
    def command_ramp_time(self) -> float: ...
    @property
    def longest_run_s(self) -> float: ...
    @property
    def longest_stop_s(self) -> float: ...
    def force_bandwidth_hz(self, axis: int) -> float: ...
    def ki_bound(self, axis: int) -> float: ...
    def check_profile(
        self, key: str, profile_json: str, axis: int, duration: float = ...
    ) -> None: ...

def sampled_gain_error(
    m: float, b: float, k: float, ki: float, dt: float
) -> tuple[str, float, str] | None: ...

@final
class FirFilter:
    """A windowed-sinc FIR low-pass on six channels: unit DC gain, linear phase."""

    def __new__(
        cls,
        cutoff_hz: float,
        sample_rate_hz: float,
        taps: int,
        window: Literal["hamming", "blackman", "hann", "rectangular", "kaiser"] = "hamming",
        attenuation_db: float | None = None,
    ) -> Self: ...
    @property
    def taps(self) -> _Vec: ...
    @property
    def cutoff_hz(self) -> float: ...
    @property
    def sample_rate_hz(self) -> float: ...
    @property
    def window(self) -> str: ...
    @property
    def stopband_attenuation_db(self) -> float: ...
    @property
    def stopband_edge_hz(self) -> float: ...
    @property
    def transition_width_hz(self) -> float: ...
    @property
    def group_delay_samples(self) -> float: ...
    def gain(self, freq_hz: ArrayLike) -> _Vec: ...
    def step(self, x: ArrayLike) -> _Vec: ...
    def filter(self, x: ArrayLike) -> _Vec: ...
    def reset(self) -> None: ...

@final
class FirstOrderLowPass:
    """y += α(x − y), α = 1 − exp(−2π fc/fs), on six channels."""

    def __new__(cls, cutoff_hz: float, sample_rate_hz: float) -> Self: ...
    @property
    def cutoff_hz(self) -> float: ...
    @property
    def sample_rate_hz(self) -> float: ...
    def step(self, x: ArrayLike) -> _Vec: ...
    def filter(self, x: ArrayLike) -> _Vec: ...
    def reset(self) -> None: ...

class _StiffnessEstimate(TypedDict):
    ke: float
    sigma: float
    samples: float
    confident: bool
    upper: float

@final
class StiffnessEstimator:
    """Least squares with forgetting on f = c0 + c1 s − ke x in contact (s: the tool's travel
    along the surface), sampled only while the force changes (docs/design.md §2.10)."""

    def __new__(
        cls,
        dt: float,
        *,
        memory_s: float | None = None,
        contact_force: float | None = None,
        min_excitation: float | None = None,
        excitation_window_s: float | None = None,
        min_samples: float | None = None,
        max_relative_sigma: float | None = None,
        confidence_z: float | None = None,
    ) -> Self: ...
    def update(self, x: float, f: float, s: float = 0.0) -> bool: ...
    def update_many(self, x: np.ndarray, f: np.ndarray, s: np.ndarray | None = None) -> int: ...
    def reset(self) -> None: ...
    def estimate(self) -> _StiffnessEstimate | None: ...

@final
class Spring:
    """Six springs f = ke·max(0, xe − x) (unilateral) or ke·(xe − x) (bilateral), eq. (15)."""

    def __new__(
        cls, ke: _PerAxis, contact: Literal["unilateral", "bilateral"] = "unilateral"
    ) -> Self: ...
    def force(self, xe: ArrayLike, x: ArrayLike) -> _Vec:
        """The contact force (6,), positive in compression."""
    @property
    def ke(self) -> _Vec: ...
    @property
    def contact(self) -> str: ...

@final
class UniformNoise:
    """Uniform noise on [−a, a) per axis, deterministic for a seed."""

    def __new__(cls, amplitude: _PerAxis, seed: int = 0) -> Self: ...
    def sample(self, n: int) -> _Vec:
        """The next n samples of all six axes, (n, 6)."""
    @property
    def amplitude(self) -> _Vec: ...

@final
class SrsArm:
    """Kinematics of the 7-DOF SRS arm; poses are 4×4 homogeneous matrices, joints (7,) rad."""

    # The defaults are the paper's arm (m): 0.20, 0.33, 0.33, 0.14.
    def __new__(
        cls,
        base_to_shoulder: float = ...,
        shoulder_to_elbow: float = ...,
        elbow_to_wrist: float = ...,
        wrist_to_flange: float = ...,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        tool: ArrayLike | None = None,
    ) -> Self: ...
    def forward(self, q: ArrayLike) -> _Vec: ...
    def inverse(self, target: ArrayLike, current: ArrayLike) -> _Vec: ...
    def inverse_with_arm_angle(self, target: ArrayLike, psi: float, current: ArrayLike) -> _Vec: ...
    def arm_angle(self, q: ArrayLike) -> float: ...
    def jacobian(self, q: ArrayLike) -> _Vec: ...
    def elbow(self, q: ArrayLike) -> _Vec: ...
    def wrist_centre(self, q: ArrayLike) -> _Vec: ...
    @property
    def limits(self) -> tuple[_Vec, _Vec]: ...
    @property
    def reach(self) -> float: ...
    @staticmethod
    def paper_pose() -> _Vec: ...

def simulate(
    law: IntegralAdmittance | ClassicalAdmittance | AdaptivePosition | AdaptiveVelocity,
    *,
    dt: float | None = None,
    duration: float | None = None,
    steps: int | None = None,
    ke: object = None,
    contact: str = "unilateral",
    surface: object = None,
    desired_position: object = None,
    desired_force: object = None,
    noise: object = None,
    seed: int = 0,
    filter: FirFilter | FirstOrderLowPass | None = None,
    initial_position: object = None,
    axis: int | None = None,
) -> dict[str, _Vec]: ...
def accuracy_drift(
    *,
    m: float,
    b: float,
    k: float,
    ki: float,
    dt: float,
    checkpoints: Sequence[float],
    seed: int = 0x1AAC,
    noise: float = 1.0,
    ke: float | None = None,
    fd: float = 5.0,
) -> dict[str, list[float] | float]:
    """Relative drift max|ex − ref|/max|ref| of the direct form (14) and of the cascade against
    (14) in double-double, at each checkpoint (s); open loop (white-noise force error ±noise) or,
    with ``ke``, closed through a spring with the one-sample delay (fd plus noise ±noise).
    Keys: t, direct, cascade, reference_cross, scale."""

def sampled_loop_stable(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    delay: int = 1,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
) -> bool:
    """Whether one axis' sampled closed loop is asymptotically stable (every pole strictly inside
    the unit circle), by the Routh–Hurwitz sign test on its bilinear image (no root finding; ki = 0
    is not: the integrator's pole is on z = 1). The loop: the Tustin admittance (13), the spring
    ``ke``, ``delay`` samples (0 to 32) between command and measurement, and the law acting on the
    force through the FIR ``taps`` (newest sample first, at most 64) or the first-order low-pass
    y(n) = y(n−1) + α (x(n) − y(n−1)), α = ``first_order_alpha`` in (0, 1] (at most one of them).
    Raises ValueError naming the parameter."""

def sampled_loop_pole_radius(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    delay: int = 1,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
) -> float:
    """max |z| over the poles of the loop of :func:`sampled_loop_stable`, to about 2e-13 near 1
    (bisection on the sign test; the verdict is :func:`sampled_loop_stable`'s)."""

def sampled_loop_ki_bound(
    m: float,
    b: float,
    k: float,
    ke: float,
    dt: float,
    delay: int = 1,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
    rtol: float = ...,  # 1e-9
) -> float:
    """The largest ki for which the loop of :func:`sampled_loop_stable` is stable (upper end of the
    stable interval from ki = 0+), by the scan and bisection of
    :func:`iaac.analysis.discrete_ki_bound` on the sign test, to ``rtol`` in [1e-15, 0.1];
    0.0 when no scanned ki is stable, inf when none destabilizes the loop."""

def sampled_loop_b_floor(
    m: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    b_max: float,
    delay: int = 1,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
    max_radius: float = 1.0,
    rtol: float = ...,  # 1e-9
) -> float | None:
    """The smallest b <= ``b_max`` at which every pole of the loop of :func:`sampled_loop_stable`
    lies strictly inside |z| < ``max_radius`` (in (0, 1]; below 1 is a margin): the lower end of
    that interval reaching down from ``b_max`` (geometric scan, then bisection to ``rtol``);
    None when ``b_max`` itself does not achieve it."""

def sweep_batch(
    points: dict[str, _Vec],
    *,
    duration: float = 30.0,
    force: float = 10.0,
    load_time: float = 0.0,
    hold_start: float = 5.0,
    surface_start: float = 10.0,
    gap: float = 0.0,
    contact: str = "unilateral",
    filter: str = "first_order",
    fir_taps: int = 31,
    fir_window: str = "hamming",
    fir_attenuation_db: float = 60.0,
    divergence_force: float = 5.0,
    settling_threshold: float = 0.02,
    fd: Profile | None = None,
    xd: Profile | None = None,
    surface: Profile | None = None,
    phase_ends: Sequence[float] = ...,  # none
) -> dict[str, _Vec | list[str | None]]: ...

#: The range of a SCHED_FIFO priority (crates/iaac-proto ``rt``): ``Emulator(fifo_priority=)``,
#: ``iaac sim --fifo``, the engine's ``cycle.fifo_priority``.
MIN_FIFO_PRIORITY: int
MAX_FIFO_PRIORITY: int

class RealtimeRefused(OSError):
    """The kernel refused a real-time option of the emulator's serving thread, before any socket
    was opened; ``option`` is ``"fifo"`` or ``"cpu"``."""

    option: str

@final
class Emulator:
    """The ecat-sim EtherCAT emulator (default: the arm, 7 CiA 402 drives + F/T sensor)."""

    def __new__(
        cls,
        *,
        iface: str | None = None,
        udp: str | None = None,
        config: str | None = None,
        config_text: str | None = None,
        pcap: str | None = None,
        fifo_priority: int | None = None,
        cpu: int | None = None,
    ) -> Self: ...
    def start(self) -> None: ...
    def stop(self) -> dict[str, int]: ...
    def stats(self) -> dict[str, int]: ...
    def wait(self, timeout: float | None = None) -> bool: ...
    @property
    def running(self) -> bool: ...
    @property
    def udp_address(self) -> str | None: ...
    def world_wrench(self) -> tuple[float, NDArray[np.float64]] | None:
        """The emulated world's newest contact wrench (F/T sensor frame, N and N·m,
        noise-free) as ``(stamp, wrench)``, stamp in seconds on CLOCK_MONOTONIC, written each
        time a frame moved the world; None before the first frame (the last one after
        ``stop()``)."""
    @property
    def devices(self) -> int: ...

def emulator_dictionaries() -> dict[
    int, list[tuple[int, str, int, int, list[tuple[int, str, int, int, int]]]]
]:
    """The object dictionary of each device type of the emulated arm, by product code: objects
    ``(index, name, data_type, object_code, entries)``, entries ``(subindex, name, data_type,
    bit_length, access)`` — what SDO Information serves (ecat-sim's ``describe``)."""

def write_esi(directory: str) -> str:
    """Write the emulated arm's ESI file (ETG.2000) into ``directory``; returns its path.
    ValueError (one line) for a missing, non-directory or unwritable ``directory``."""

# --- the engine (crates/iaac-py/src/engine.rs) ---------------------------------------------------

#: NumPy structured dtype of one telemetry sample, built from the engine's
#: ``TelemetrySample::LAYOUT`` (cycle, time_ns, wake_ns, busy_ns, missed, faults, q, q_cmd,
#: wrench_raw, wrench_filtered, fd, ex, xd, xr, statuswords, force_age_ns — the age of the
#: external force sample used in the cycle, ns, 2**64 - 1 when none or the EtherCAT sensor —,
#: phase — the task phase of the cycle, -1 before the task, the number of phases after it).
TELEMETRY_DTYPE: np.dtype[np.void]

#: The engine's fault and warning bits (crates/iaac-proto ``FAULT_BITS``): bit → snake_case name.
FAULT_BITS: dict[int, str]
#: The bits of ``FAULT_BITS`` that are warnings (the cycle held or clamped a value and went on).
WARNING_BITS: frozenset[int]
#: The stages of the engine's cycle, in the order a cycle runs them (crates/iaac-engine
#: ``stage::Stage``): the keys of the statistics' ``stages``.
CYCLE_STAGES: tuple[str, ...]
#: Every kind of stop a run can end with, in order (crates/iaac-proto ``STOP_KINDS``).
STOP_KINDS: tuple[str, ...]
#: The kinds of ``STOP_KINDS`` that are not faults: completed and the stops on request.
CLEAN_STOP_KINDS: frozenset[str]
#: The kinds of ``STOP_KINDS`` that are stops on request before the task's end: commanded,
#: shutdown, signal, duration.
REQUESTED_STOP_KINDS: frozenset[str]

@disjoint_base
class Command:
    """A request to the control cycle (crates/iaac-proto ``Command``); build one of its kinds,
    which checks its values (``ValueError`` naming the field)."""

    @property
    def name(self) -> str:
        """The command's name, one of ``COMMAND_NAMES``."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class SetForce(Command):
    """Set the desired wrench fd (task frame, fx … tz, N and N·m)."""

    def __new__(cls, fd: Sequence[float]) -> Self: ...
    @property
    def fd(self) -> tuple[float, ...]: ...

@final
class SetForceProfile(Command):
    """Follow fd(t) on one force axis (0 = fx … 5 = tz) from now on, at most 8 pieces."""

    def __new__(cls, axis: int, profile: Profile) -> Self: ...
    @property
    def axis(self) -> int: ...
    @property
    def profile(self) -> Profile: ...

@final
class SetGains(Command):
    """Set one force axis' gains (0 = x … 5 = rz); applied bumplessly."""

    def __new__(
        cls, axis: int, m: float, b: float, k: float, ki: float, u_max: float | None = None
    ) -> Self: ...
    @property
    def axis(self) -> int: ...
    @property
    def m(self) -> float: ...
    @property
    def b(self) -> float: ...
    @property
    def k(self) -> float: ...
    @property
    def ki(self) -> float: ...
    @property
    def u_max(self) -> float: ...

@final
class Start(Command):
    """Start (or resume) the task."""

    def __new__(cls) -> Self: ...

@final
class Pause(Command):
    """Pause the task: hold the current reference."""

    def __new__(cls) -> Self: ...

@final
class Stop(Command):
    """Stop the task: ramp the force down and retract."""

    def __new__(cls) -> Self: ...

@final
class Heartbeat(Command):
    """The supervisor is alive (feeds the engine's watchdog)."""

    def __new__(cls, seq: int) -> Self: ...
    @property
    def seq(self) -> int: ...

@final
class Shutdown(Command):
    """Stop and leave the cycle: drives disabled, bus down."""

    def __new__(cls) -> Self: ...

#: Every command kind's ``name``, in the order of crates/iaac-proto ``Command``.
COMMAND_NAMES: tuple[str, ...]

@final
class Engine:
    """The real-time engine of one run of a validated ``RunConfig``; nothing starts until
    ``start()``. Construction makes every check the engine makes before it starts (its
    configuration's validation: the cycle, the task, the period's encoding, the rings, the
    real-time options), so it refuses what ``start()`` would for the configuration's sake."""

    def __new__(cls, config: RunConfig) -> Self: ...
    def start(self) -> None:
        """Starts the cycle thread (bring-up, then the cycle); GIL released. ``RuntimeError`` if
        already started or the engine refuses to start."""
    def send(self, command: Command) -> None:
        """Queues a command (each kind checked its values when it was built). ``RuntimeError``
        if the engine is not running or the command ring is full."""
    def drain(self, max: int | None = None) -> NDArray[np.void]:
        """Up to ``max`` queued telemetry samples (all if None), oldest first, as a structured
        ``numpy.ndarray`` of ``TELEMETRY_DTYPE``; empty when none. Never blocks; works after
        ``join()`` for what was left."""
    def publish_force(
        self, wrench: ArrayLike, stamp: float, seq: int, status: int | None = None
    ) -> None:
        """Publishes a sample of the external force source (``force_source = {"kind":
        "external", "max_age_s": …}``): ``wrench`` 6 numbers, N and N·m, sensor frame (NaN/inf
        passed on so the cycle's rule trips); ``stamp`` seconds on CLOCK_MONOTONIC
        (``time.monotonic()``) when measured/received; ``seq`` the source's counter (0 to
        2**64 - 1; a sample is new to the cycle only when it moved); ``status`` 0 valid, else the
        sensor-status fault (0 to 2**32 - 1). Wait-free for the cycle, callable from any thread,
        before ``start()`` too. ``ValueError`` naming the argument (``wrench``, ``stamp``,
        ``seq``, ``status``, or ``force_source`` when the engine reads the EtherCAT sensor);
        ``TypeError`` when ``wrench`` is not a sequence of numbers."""
    def world_wrench(self) -> tuple[float, NDArray[np.float64]] | None:
        """The emulated world's newest contact wrench (F/T sensor frame, N and N·m,
        noise-free) as ``(stamp, wrench)`` with ``stamp`` in seconds on CLOCK_MONOTONIC; None on
        a network interface, before the emulator first stepped, and after ``join()``."""
    def state(self) -> dict[str, Any]:
        """Where the cycle stands as of its newest cycle: time_ns (its bus time), mode (the
        engine's, snake case),
        paused, phase (as the telemetry's), phase_elapsed_s (the task's time in it),
        phase_duration_s (None for an approach or outside the task), ramp_remaining_s (until
        the live commands' transitions end); mode ``finished`` once the cycle ended."""
    def stats(self) -> dict[str, Any]:
        """The newest cycle statistics: nominal_period_ns, cycles, period_min/mean/max_ns,
        jitter_p50/p99/p999/max_ns, jitter_overflow, missed_deadlines, overrun_events,
        stall_max_ns (the longest the cycle thread stood still beyond one period), lost_frames
        (no reply ever came), late_replies (a reply came after its cycle's deadline),
        late_max_ns, wkc_errors, dc_offset_max_ns, frames_after_sync0; the cycle's timing:
        ``stages`` (each of :data:`CYCLE_STAGES` → {count, min_ns, mean_ns, p50_ns, p99_ns,
        p999_ns, max_ns}), ``work`` (the same of the whole work, wake-up to encoded outputs),
        ``compute`` (the work without the exchange) and ``stage_bin_ns`` (the percentiles'
        resolution)."""
    @property
    def finished(self) -> bool:
        """Whether the cycle thread has ended."""
    def join(self) -> dict[str, Any]:
        """Waits for the cycle thread (GIL released; other threads may drain meanwhile) and
        returns the run report: ``stop`` {kind, message, reaction, at_ns, phase, stall_ns (how
        long the cycle thread stood still just before a fault stop, else None)} or None,
        ``disable``, ``stats``, ``phases`` [{cycles, mean, rms, max_abs, max_force,
        max_force_raw}], ``contact_ns``, ``bias``, ``telemetry_dropped``, ``ik_failures``,
        ``expected_wkc``, ``interpolation``, ``emergencies`` [{position, device, at_ns, code,
        register, data (the five manufacturer bytes), meaning (CiA 301)}] (the CoE emergencies
        the devices sent, the first 64), ``emergency_count``, ``bus_final`` {state, failed,
        detail, emulator}."""
