"""The sweep specification: a TOML file parsed with :mod:`tomllib` and validated up front.

Every error names the key (``parameters.ki.stop``) and what is allowed, and is raised before
anything runs. See ``docs/sweep.md`` for the reference and :data:`EXAMPLE` for a commented example.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iaac.tools.sweep.task import PROFILE_KEYS, Task, TaskError, parse_task

#: A sweep with more points than this is refused unless forced (``--force``).
MAX_POINTS = 10**8

#: The swept parameters, in table column order, with their allowed range (checked per value).
PARAMETERS: dict[str, str] = {
    "m": "> 0",
    "b": ">= 0",
    "k": ">= 0",
    "ki": ">= 0",
    "u_max": '> 0, or "none"',
    "dt": "> 0",
    "ke": "> 0",
    "noise": ">= 0",
    "surface_amplitude": "any finite value",
    "surface_frequency": ">= 0",
    "filter_cutoff": "> 0 (Hz, below 1/(2 dt))",
}

_DEFAULTS: dict[str, float] = {
    "m": 1.0,
    "b": 300.0,
    "k": 0.0,
    "ki": 20.0,
    "u_max": math.nan,
    "dt": 1e-3,
    "ke": 27_000.0,
    "noise": 0.2,
    "surface_amplitude": 0.01,
    "surface_frequency": 0.2,
    "filter_cutoff": 30.0,
}

#: The scenarios and their template defaults (see iaac_core::sweep::Template).
SCENARIOS: dict[str, dict[str, Any]] = {
    # The paper's section 4 (Fig. 7): 30 s, a 10 N step, the surface moves from 10 s on.
    "section4": {
        "duration": 30.0,
        "force": 10.0,
        "load_time": 0.0,
        "hold_start": 5.0,
        "surface_start": 10.0,
        "gap": 0.0,
        "contact": "unilateral",
        "divergence_force": 5.0,
        "settling_threshold": 0.02,
    },
    # A task profile: fd(t), xd(t) and/or the surface from [scenario] (iaac.tools.sweep.task), 10 s,
    # still surface unless given (no track window unless surface_start is set).
    "profile": {
        "duration": 10.0,
        "force": 10.0,
        "load_time": 0.0,
        "hold_start": 5.0,
        "surface_start": 10.0,
        "gap": 0.0,
        "contact": "unilateral",
        "divergence_force": 5.0,
        "settling_threshold": 0.02,
    },
    # A force step on a still surface (no track window).
    "force_step": {
        "duration": 5.0,
        "force": 10.0,
        "load_time": 0.0,
        "hold_start": 2.5,
        "surface_start": 5.0,
        "gap": 0.0,
        "contact": "unilateral",
        "divergence_force": 5.0,
        "settling_threshold": 0.02,
    },
}

#: Metrics of the results table that can be an objective (all minimized).
METRICS: tuple[str, ...] = (
    "rise_time",
    "overshoot",
    "settling_time",
    "steady_state_error",
    "peak_force",
    "contact_time",
    "hold_max_error",
    "hold_rms_error",
    "track_max_error",
    "track_rms_error",
    "final_max_error",
)

_FILTER_KINDS = ("none", "first_order", "fir")
_WINDOWS = ("rectangular", "hann", "hamming", "blackman", "kaiser")
_TOP_KEYS = ("sweep", "scenario", "filter", "parameters", "maps")
_SWEEP_KEYS = ("name", "scenario", "seed", "samples", "batch_size", "objective", "pareto")
_FILTER_KEYS = ("kind", "taps", "window", "attenuation_db")
_GRID_KEYS = ("start", "stop", "num", "scale")
_RANDOM_KEYS = ("low", "high", "scale", "random")
_MAP_KEYS = ("x", "y", "value")


class SpecError(ValueError):
    """An invalid specification; the message names the key and what is allowed."""


@dataclass(frozen=True)
class Axis:
    """One parameter: fixed (one value), a grid of values, or a random range."""

    name: str
    values: NDArray[np.float64] | None = None  # grid (a fixed value is a grid of one)
    low: float = math.nan  # random range
    high: float = math.nan
    log: bool = False

    @property
    def random(self) -> bool:
        """Whether the parameter is drawn per point rather than gridded."""
        return self.values is None

    @property
    def size(self) -> int:
        """Number of grid values (1 for a random parameter)."""
        return 1 if self.values is None else len(self.values)


@dataclass(frozen=True)
class MapSpec:
    """A heatmap: ``value`` (a metric or ``"simulated_stable"``) over ``x`` × ``y``."""

    x: str
    y: str
    value: str


@dataclass(frozen=True)
class Spec:
    """A validated sweep specification."""

    name: str
    scenario: str
    template: dict[str, Any]
    filter: dict[str, Any]  # window and attenuation_db, shared by every FIR point
    axes: tuple[Axis, ...]
    seed: int
    samples: int
    batch_size: int | None  # None: chosen when the sweep starts (execute.choose_batch_size)
    objective: str
    pareto: tuple[str, str]
    maps: tuple[MapSpec, ...]
    task: Task = field(default_factory=Task)
    filter_kinds: tuple[str, ...] = ("first_order",)  # a grid dimension (``filter.kind``)
    fir_taps: tuple[int, ...] = (31,)  # a grid dimension (``filter.taps``, FIR points only)
    source: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Sizes of the grid axes, in :data:`PARAMETERS` order, then the filter kinds, the FIR
        tap counts and the samples per grid point."""
        return (
            *(a.size for a in self.axes),
            len(self.filter_kinds),
            len(self.fir_taps),
            self.samples,
        )

    @property
    def metrics(self) -> tuple[str, ...]:
        """The metric columns of the results table: :data:`METRICS` and the task's phases'."""
        return (*METRICS, *self.task.phase_metrics())

    @property
    def n_points(self) -> int:
        """The number of points of the sweep."""
        return math.prod(self.grid_shape)

    def axis(self, name: str) -> Axis:
        """The axis of parameter ``name``."""
        return next(a for a in self.axes if a.name == name)

    def digest(self) -> str:
        """A hash of everything that determines the results (to refuse resuming another sweep)."""
        data = json.dumps(self.source, sort_keys=True, default=str).encode()
        return hashlib.sha256(data).hexdigest()[:16]

    def template_kwargs(self, filter_kind: str, fir_taps: int) -> dict[str, Any]:
        """Keyword arguments of ``iaac._core.sweep_batch`` for the template and one filter."""
        return {
            **self.template,
            **self.task.kwargs(),
            "filter": filter_kind,
            "fir_taps": fir_taps,
            "fir_window": self.filter["window"],
            "fir_attenuation_db": self.filter["attenuation_db"],
        }


def _fail(key: str, message: str) -> SpecError:
    return SpecError(f"`{key}`: {message}")


def _check_keys(table: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise _fail(where, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in allowed:
            path = f"{where}.{key}" if where else key
            raise _fail(path, f"unknown key; allowed: {', '.join(allowed)}")
    return table


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(key, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise _fail(key, f"must be finite, got {v}")
    return v


def _integer(key: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(key, f"must be an integer, got {value!r}")
    if value < low:
        raise _fail(key, f"= {value} is out of range; allowed: an integer >= {low}")
    return value


def _grid_list(key: str, value: Any) -> list[tuple[str, Any]]:
    """A value or a non-empty list of distinct values (a grid), each with its key."""
    if not isinstance(value, list):
        return [(key, value)]
    if not value:
        raise _fail(key, "is an empty list; give at least one value")
    if len(set(map(repr, value))) != len(value):
        raise _fail(key, f"= {value!r} repeats a value")
    return [(f"{key}[{i}]", v) for i, v in enumerate(value)]


def _choices(key: str, value: Any, allowed: tuple[str, ...]) -> list[str]:
    out = []
    for k, v in _grid_list(key, value):
        if v not in allowed:
            raise _fail(k, f"= {v!r}; allowed: {', '.join(allowed)}")
        out.append(v)
    return out


_POSITIVE = ("m", "u_max", "dt", "ke", "filter_cutoff")
_NON_NEGATIVE = ("b", "k", "ki", "noise", "surface_frequency")


def _check_range(key: str, name: str, v: float) -> float:
    rule = PARAMETERS[name]
    if (name in _POSITIVE and not v > 0) or (name in _NON_NEGATIVE and not v >= 0):
        raise _fail(key, f"= {v!r} is out of range; allowed: {rule}")
    return v


def _value(key: str, name: str, value: Any) -> float:
    if name == "u_max" and value == "none":
        return math.nan
    return _check_range(key, name, _number(key, value))


def _axis(name: str, raw: Any) -> Axis:
    key = f"parameters.{name}"
    if isinstance(raw, list):
        if not raw:
            raise _fail(key, "is an empty list; give at least one value")
        return Axis(
            name,
            values=np.array(
                [_value(f"{key}[{i}]", name, v) for i, v in enumerate(raw)], dtype=np.float64
            ),
        )
    if isinstance(raw, dict):
        log = False
        if "scale" in raw:
            if raw["scale"] not in ("linear", "log"):
                raise _fail(f"{key}.scale", f'= {raw["scale"]!r}; allowed: "linear", "log"')
            log = raw["scale"] == "log"
        if "random" in raw or "low" in raw or "high" in raw:
            _check_keys(raw, _RANDOM_KEYS, key)
            if raw.get("random", True) is not True:
                raise _fail(f"{key}.random", "must be true (or left out) for a random range")
            for k in ("low", "high"):
                if k not in raw:
                    raise _fail(f"{key}.{k}", "is required for a random range")
            low = _value(f"{key}.low", name, raw["low"])
            high = _value(f"{key}.high", name, raw["high"])
            if not low < high:
                raise _fail(
                    key,
                    f"is an empty or inverted range: low = {low!r} must be below high = {high!r}",
                )
            if log and low <= 0:
                raise _fail(f"{key}.low", f"= {low!r}; a log range needs low > 0")
            return Axis(name, low=low, high=high, log=log)
        _check_keys(raw, _GRID_KEYS, key)
        for k in ("start", "stop", "num"):
            if k not in raw:
                raise _fail(
                    f"{key}.{k}",
                    "is required for a grid (or give low/high for a "
                    "random range, or a list of values)",
                )
        start = _value(f"{key}.start", name, raw["start"])
        stop = _value(f"{key}.stop", name, raw["stop"])
        num = _integer(f"{key}.num", raw["num"], 1)
        if num > 1 and not start < stop:
            raise _fail(
                key,
                f"is an empty or inverted range: start = {start!r} must be below stop = {stop!r}",
            )
        if log:
            if start <= 0:
                raise _fail(f"{key}.start", f"= {start!r}; a log grid needs start > 0")
            values = np.geomspace(start, stop, num)
        else:
            values = np.linspace(start, stop, num)
        return Axis(name, values=values.astype(np.float64))
    return Axis(name, values=np.array([_value(key, name, raw)], dtype=np.float64))


def parse(data: dict[str, Any], *, force: bool = False) -> Spec:
    """Validate a parsed TOML document and return the :class:`Spec`.

    Raises:
        SpecError: an unknown key, an empty or inverted range, a non-finite or out-of-range
            value, or more than :data:`MAX_POINTS` points without ``force``.
    """
    _check_keys(data, _TOP_KEYS, "")
    sweep = _check_keys(data.get("sweep", {}), _SWEEP_KEYS, "sweep")
    scenario = sweep.get("scenario", "section4")
    if scenario not in SCENARIOS:
        raise _fail("sweep.scenario", f"= {scenario!r}; allowed: {', '.join(SCENARIOS)}")
    template = dict(SCENARIOS[scenario])
    overrides = _check_keys(
        data.get("scenario", {}), (*template, *PROFILE_KEYS, "phases"), "scenario"
    )
    for k, v in overrides.items():
        if k in PROFILE_KEYS or k == "phases":
            continue
        if k == "contact":
            if v not in ("unilateral", "bilateral"):
                raise _fail("scenario.contact", f'= {v!r}; allowed: "unilateral", "bilateral"')
            template[k] = v
        else:
            template[k] = _number(f"scenario.{k}", v)
    if scenario in ("force_step", "profile") and "surface_start" not in overrides:
        template["surface_start"] = template["duration"]  # a still surface: no track window
        if "hold_start" not in overrides:
            template["hold_start"] = 0.5 * template["duration"]
    if "surface_start" in overrides and "hold_start" not in overrides:
        template["hold_start"] = 0.5 * template["surface_start"]
    for k in ("duration", "force", "divergence_force", "surface_start"):
        if not template[k] > 0:
            raise _fail(f"scenario.{k}", f"= {template[k]!r} is out of range; allowed: > 0")
    for k in ("load_time", "gap", "hold_start"):
        if not template[k] >= 0:
            raise _fail(f"scenario.{k}", f"= {template[k]!r} is out of range; allowed: >= 0")
    if template["surface_start"] > template["duration"]:
        raise _fail("scenario.surface_start", "must not be after scenario.duration")
    if not template["hold_start"] < template["surface_start"]:
        raise _fail("scenario.hold_start", "must be before scenario.surface_start")
    if not 0 < template["settling_threshold"] < 1:
        raise _fail("scenario.settling_threshold", "is out of range; allowed: between 0 and 1")
    try:
        task = parse_task(overrides, template["duration"])
    except TaskError as exc:
        raise _fail(exc.key, str(exc)) from exc
    if scenario == "profile" and "fd" not in overrides:
        raise _fail(
            "scenario.fd",
            'is required with sweep.scenario = "profile" (a profile: '
            "a number or { kind = ..., ... })",
        )

    filt = _check_keys(data.get("filter", {}), _FILTER_KEYS, "filter")
    kinds = tuple(_choices("filter.kind", filt.get("kind", "first_order"), _FILTER_KINDS))
    taps = tuple(_integer(key, v, 3) for key, v in _grid_list("filter.taps", filt.get("taps", 31)))
    fspec = {
        "window": filt.get("window", "hamming"),
        "attenuation_db": _number("filter.attenuation_db", filt.get("attenuation_db", 60.0)),
    }
    if fspec["window"] not in _WINDOWS:
        raise _fail("filter.window", f"= {fspec['window']!r}; allowed: {', '.join(_WINDOWS)}")

    params = _check_keys(data.get("parameters", {}), tuple(PARAMETERS), "parameters")
    if "surface" in overrides:
        for name in ("surface_amplitude", "surface_frequency"):
            if name in params:
                raise _fail(
                    f"parameters.{name}",
                    "is unused with scenario.surface (the surface "
                    "profile replaces it); remove one of them",
                )
    axes = tuple(
        _axis(
            name, params.get(name, _DEFAULTS[name]) if name != "u_max" else params.get(name, "none")
        )
        for name in PARAMETERS
    )

    seed = _integer("sweep.seed", sweep.get("seed", 0), 0)
    if seed >= 2**63:
        raise _fail("sweep.seed", "is out of range; allowed: 0 to 2**63 - 1")
    samples = _integer("sweep.samples", sweep.get("samples", 1), 1)
    raw_batch = sweep.get("batch_size", "auto")
    if isinstance(raw_batch, str) and raw_batch != "auto":
        raise _fail("sweep.batch_size", f'= {raw_batch!r}; allowed: an integer >= 1 or "auto"')
    batch_size = None if raw_batch == "auto" else _integer("sweep.batch_size", raw_batch, 1)
    metrics = (*METRICS, *task.phase_metrics())
    objective = sweep.get("objective", "hold_rms_error")
    if objective not in metrics:
        raise _fail("sweep.objective", f"= {objective!r}; allowed: {', '.join(metrics)}")
    pareto = sweep.get("pareto", ["settling_time", "track_rms_error"])
    if (
        not isinstance(pareto, list)
        or len(pareto) != 2
        or any(p not in metrics for p in pareto)
        or pareto[0] == pareto[1]
    ):
        raise _fail(
            "sweep.pareto", f"= {pareto!r}; must be two different metrics of: {', '.join(metrics)}"
        )
    name = sweep.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise _fail("sweep.name", "must be a non-empty string")

    raw_maps = data.get("maps", [])
    if not isinstance(raw_maps, list):
        raise _fail("maps", "must be an array of tables ([[maps]])")
    maps = []
    for i, raw in enumerate(raw_maps):
        where = f"maps[{i}]"
        _check_keys(raw, _MAP_KEYS, where)
        for k in _MAP_KEYS:
            if k not in raw:
                raise _fail(f"{where}.{k}", "is required")
        for k in ("x", "y"):
            if raw[k] not in PARAMETERS:
                raise _fail(f"{where}.{k}", f"= {raw[k]!r}; allowed: {', '.join(PARAMETERS)}")
        if raw["value"] not in (*metrics, "simulated_stable"):
            raise _fail(
                f"{where}.value",
                f"= {raw['value']!r}; allowed: simulated_stable, {', '.join(metrics)}",
            )
        maps.append(MapSpec(raw["x"], raw["y"], raw["value"]))

    spec = Spec(
        name=name,
        scenario=scenario,
        template=template,
        filter=fspec,
        axes=axes,
        seed=seed,
        samples=samples,
        batch_size=batch_size,
        objective=objective,
        pareto=(pareto[0], pareto[1]),
        maps=tuple(maps),
        task=task,
        filter_kinds=kinds,
        fir_taps=taps,
        source=data,
    )
    if spec.n_points > MAX_POINTS and not force:
        raise _fail(
            "parameters",
            f"the sweep has {spec.n_points:.3g} points, more than "
            f"{MAX_POINTS:.0e}; pass --force to run it anyway",
        )
    return spec


def load(path: str | Path, *, force: bool = False) -> Spec:
    """Read and validate a specification file (see :func:`parse`)."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from exc
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror}") from exc
    return parse(data, force=force)
