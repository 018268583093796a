"""The run configuration as Python reads it.

The schema is the Rust one (crates/iaac-daemon/src/config/: every section, key, range and
cross-section check, the embedded default with its comments); ``iaac._core.RunConfig`` is it,
bound. This module only wraps a validated configuration for attribute access — ``c.cycle.rate_hz``,
``c.controller.m[2]``, ``c.task.phases[0].kind`` — and adds what Python alone knows (python-can's
interface names). Nothing here re-states a key, a default or a range.

:func:`load` (a path), :func:`loads` (TOML text) and :func:`default` return a :class:`Config` or
raise :class:`ConfigError` (``key``, ``value``, ``allowed``, one-line message). A file gives only
what differs from the default (:data:`DEFAULT_TOML`, ``iaac config --default``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from iaac._core import DEFAULT_TOML, ConfigError
from iaac._core import RunConfig as NativeRunConfig

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_TOML",
    "Config",
    "ConfigError",
    "Section",
    "config_error",
    "default",
    "load",
    "loads",
    "loads_bytes",
]

#: Task-frame axis names, in the order of the six-vectors (x, y, z, rx, ry, rz).
AXIS_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz")


def config_error(key: str, value: object, allowed: str, message: str | None = None) -> ConfigError:
    """A :class:`ConfigError` raised from Python (what only Python checks), shaped as the Rust
    ones: ``key``, ``value``, ``allowed`` and the one-line message."""
    shown = str(value) if len(str(value)) <= 48 else str(value)[:48] + "…"
    err = ConfigError(message or f"{key} = {shown} is invalid; allowed: {allowed}")
    err.key, err.value, err.allowed, err.unstable = key, shown, allowed, False
    return err


def _wrap(path: str, value: Any) -> Any:
    if isinstance(value, dict):
        return Section(path, value)
    if isinstance(value, list):
        return tuple(_wrap(f"{path}[{i}]", v) for i, v in enumerate(value))
    if value == "inf":
        return math.inf
    return value


class Section:
    """A read-only view of one table of a validated configuration (``c.controller``,
    ``c.task.phases[1]``): its keys as attributes, nested tables as sections, arrays as tuples,
    ``"inf"`` as ``math.inf``."""

    __slots__ = ("_data", "_path")

    def __init__(self, path: str, data: Mapping[str, Any]) -> None:
        self._path = path
        self._data = dict(data)

    def __getattr__(self, name: str) -> Any:
        try:
            value = self._data[name]
        except KeyError:
            raise AttributeError(f"{self._path} has no key {name!r}") from None
        return _wrap(f"{self._path}.{name}", value)

    def __getitem__(self, name: str) -> Any:
        return self.__getattr__(name)

    def __contains__(self, name: object) -> bool:
        return name in self._data

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Section) and other._data == self._data

    def __hash__(self) -> int:
        return hash(json.dumps(self._data, sort_keys=True))

    def __repr__(self) -> str:
        keys = ", ".join(list(self._data)[:6])
        more = ", …" if len(self._data) > 6 else ""
        return f"<{self._path}: {keys}{more}>"

    def to_dict(self) -> dict[str, Any]:
        """The table as plain data (a copy)."""
        data: dict[str, Any] = json.loads(json.dumps(self._data))
        return data


class Config:
    """A validated run configuration: its sections as attributes (:class:`Section`), with the
    few derived values Python code needs. Build it with :func:`load`, :func:`loads`,
    :func:`default`, or :meth:`with_changes` of another."""

    def __init__(self, native: NativeRunConfig) -> None:
        _check_python_side(native)
        self.native = native
        self._data: dict[str, Any] = json.loads(native.to_json())

    def __getattr__(self, name: str) -> Any:
        data = self.__dict__.get("_data")
        if data is None or name not in data:
            raise AttributeError(f"the run configuration has no section {name!r}")
        return Section(name, data[name])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other._data == self._data

    def __hash__(self) -> int:
        return hash(json.dumps(self._data, sort_keys=True))

    def __repr__(self) -> str:
        return repr(self.native)

    # ---- derived values ------------------------------------------------------------------------

    @property
    def rate_hz(self) -> float:
        """The cycle rate, Hz."""
        return float(self._data["cycle"]["rate_hz"])

    @property
    def period_ns(self) -> int:
        """The cycle period, ns (one the drives' interpolation period, 0x60C2, expresses)."""
        return round(1e9 / self.rate_hz)

    @property
    def dt(self) -> float:
        """The cycle period, s."""
        return self.period_ns * 1e-9

    @property
    def force_axes(self) -> tuple[int, ...]:
        """The force-controlled axes, as indices 0 (x) … 5 (rz), in the file's order."""
        return tuple(AXIS_NAMES.index(a) for a in self._data["controller"]["axes"])

    @property
    def force_axis(self) -> int:
        """The task's force axis: the first translational one of :attr:`force_axes`."""
        return int(self.native.force_axis())

    @property
    def emulated(self) -> bool:
        """Whether the bus is the in-process emulated arm."""
        interface: str = self._data["bus"]["interface"]
        return interface == "emulated"

    @property
    def can(self) -> bool:
        """Whether the force comes over CAN."""
        source: str = self._data["force_sensor"]["source"]
        return source == "can"

    @property
    def stuck_samples(self) -> int:
        """The stuck-sensor threshold in effect (0: off; ``"auto"`` resolved)."""
        return int(self.native.stuck_samples())

    @property
    def command_ramp_time(self) -> float:
        """How long a live ``set_force`` or ``set_gains`` takes to come into force, s
        (``api.command_ramp_time``, ``"auto"`` resolved by the schema)."""
        return float(self.native.command_ramp_time())

    def gains(self, axis: int) -> dict[str, float]:
        """The gains of ``axis``: m, b, k, ki (0 for the classical law) and u_max (inf: none)."""
        c = self._data["controller"]
        ki = 0.0 if c["law"] == "classical" else float(c["ki"][axis])
        u = c["u_max"][axis]
        return {
            "m": float(c["m"][axis]),
            "b": float(c["b"][axis]),
            "k": float(c["k"][axis]),
            "ki": ki,
            "u_max": math.inf if u == "inf" else float(u),
        }

    def ki_bound(self, axis: int) -> float:
        """The largest stable ki of ``axis``' sampled loop, 1/s."""
        return float(self.native.ki_bound(axis))

    def force_bandwidth_hz(self, axis: int) -> float:
        """The force loop's −3 dB bandwidth on ``axis``, Hz."""
        return float(self.native.force_bandwidth_hz(axis))

    def check_profile(
        self, key: str, profile: object, axis: int, duration: float = math.inf
    ) -> None:
        """Refuses a force profile on ``axis`` (a number or a profile table) by ``key``: its
        exact largest |fd| within the force limit, its frequencies within the loop's bandwidth
        (raises :class:`ConfigError`)."""
        self.native.check_profile(key, _json(key, profile), axis, duration)

    # ---- another configuration -----------------------------------------------------------------

    def with_changes(self, changes: Mapping[str, Any]) -> Config:
        """This configuration with ``changes`` (a table in the file's shape, e.g.
        ``{"cycle": {"clock": "virtual"}}``) merged in, validated again."""
        return Config(self.native.with_changes(_json("(changes)", changes)))

    def to_dict(self) -> dict[str, Any]:
        """Every key as plain data (JSON types; ``"inf"`` for no saturation)."""
        data: dict[str, Any] = json.loads(json.dumps(self._data))
        return data

    def to_toml(self) -> str:
        """Every key as TOML text."""
        return str(self.native.to_toml())


def _json(key: str, value: object) -> str:
    try:
        return json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise config_error(
            key, repr(value), "JSON data (numbers, strings, lists, tables)", f"{key}: {exc}"
        ) from None


def _check_python_side(native: NativeRunConfig) -> None:
    """What the Rust schema leaves to Python: the CAN adapter's interface is one python-can
    knows (its names, plug-ins included)."""
    fs = json.loads(native.to_json())["force_sensor"]
    if fs["source"] != "can":
        return
    from can.interfaces import VALID_INTERFACES

    names = sorted(VALID_INTERFACES)
    if fs["interface"] not in names:
        import difflib

        near = difflib.get_close_matches(fs["interface"], names, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise config_error(
            "force_sensor.interface",
            repr(fs["interface"]),
            "one of python-can's interfaces: " + ", ".join(names),
            f"force_sensor.interface = {fs['interface']!r} is not a python-can "
            f"interface{hint}; allowed: " + ", ".join(names),
        )


def loads(text: str) -> Config:
    """The configuration of TOML text, merged over the default and validated."""
    return Config(NativeRunConfig.from_toml(text))


def loads_bytes(data: bytes) -> Config:
    """The configuration of a file's bytes (refused unless UTF-8 TOML)."""
    return Config(NativeRunConfig.from_bytes(data))


def load(path: str | Path) -> Config:
    """The configuration of a TOML file (its bytes must be UTF-8)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise config_error(
            "(file)", str(path), "a readable file", f"cannot read {path}: {exc.strerror or exc}"
        ) from None
    return loads_bytes(data)


def default() -> Config:
    """The embedded default (:data:`DEFAULT_TOML`)."""
    return Config(NativeRunConfig.default())
