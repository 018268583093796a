"""Telemetry: every cycle's sample recorded to an MCAP file, read back, and plotted.

:class:`TelemetryWriter` writes what the supervisor drains from the engine. The file opens in the
mcap readers and in Foxglove: JSON messages (``message_encoding = "json"``) with a JSON Schema
each (``schema encoding = "jsonschema"``). Channels:

- ``/iaac/telemetry``: one message per cycle, the sample's fields (``time_ns``, ``q``,
  ``wrench_filtered``, ``fd``, …, ``phase``: the task phase index of the cycle), log time = the run's start (Unix ns) + the sample's bus time;
- ``/iaac/config``: the run's configuration, once, first;
- ``/iaac/phase``: a task phase began (``phase``, ``name``, ``start_ns`` in bus time);
- ``/iaac/event``: what the supervisor did (API commands, signals), with a ``kind``;
- ``/iaac/stop``: the stop/summary record, last (``stop`` = the engine's stop reason, ``summary``,
  ``exit_status``).

The schema of the sample carries its NumPy dtype (``x-numpy-dtype``), so :func:`load` rebuilds
the exact structured array.

Crash safety: the file is written without chunks (each message goes to the file as its own
record) and the file is flushed to the OS at least every ``flush_period`` (≤ 1 s) of wall time
and of bus time alike (a virtual clock runs ahead of the wall), so a writer killed with SIGKILL
leaves a file whose every complete record is readable: it loses at most the samples of its last
flush period (plus what the engine had not handed over yet). ``samples_written`` counts the
samples a flush handed to the OS, ``samples_pending`` those accepted since. Chunking with
zstd would make the file ~10× smaller, but the mcap writer closes a chunk only when it is full,
and a chunk that is not closed is lost whole. :func:`load` reads a complete file and a truncated
one alike (``Recording.complete`` says which).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CHANNELS",
    "Recording",
    "TelemetryWriter",
    "load",
    "plot",
    "sample_schema",
]

#: Topic of each channel.
CHANNELS: dict[str, str] = {
    "telemetry": "/iaac/telemetry",
    "config": "/iaac/config",
    "phase": "/iaac/phase",
    "event": "/iaac/event",
    "stop": "/iaac/stop",
}

_JSON_TYPES = {"u": "integer", "i": "integer", "f": "number", "b": "boolean"}

_OBJECT_SCHEMA = json.dumps({"type": "object"}).encode()


def _dtype_fields(dtype: np.dtype[Any]) -> list[tuple[str, str, int]]:
    """``(name, element type string, count)`` per field of a structured dtype."""
    out = []
    for name in dtype.names or ():
        sub = dtype.fields[name][0]  # type: ignore[index]
        base, shape = (sub.base, sub.shape) if sub.shape else (sub, ())
        count = int(np.prod(shape)) if shape else 1
        if len(shape) > 1:
            raise ValueError(f"field {name!r} has shape {shape}; only scalars and vectors")
        out.append((name, base.str, count if shape else 0))
    return out


def sample_schema(dtype: np.dtype[Any]) -> dict[str, Any]:
    """The JSON Schema of one sample of the structured ``dtype`` (with ``x-numpy-dtype``: the
    ``[name, type, count]`` triples, count 0 for a scalar)."""
    props: dict[str, Any] = {}
    for name, typ, count in _dtype_fields(dtype):
        item = {"type": _JSON_TYPES[np.dtype(typ).kind]}
        props[name] = item if count == 0 else {
            "type": "array", "items": item, "minItems": count, "maxItems": count}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "iaac.TelemetrySample",
        "description": "One control cycle of the iaac engine (task-frame vectors x, y, z, rx, "
                       "ry, rz; forces fx … tz; SI units; times in ns of bus time).",
        "type": "object",
        "properties": props,
        "required": list(props),
        "x-numpy-dtype": [list(f) for f in _dtype_fields(dtype)],
    }


def _jsonable(x: Any) -> Any:
    """Plain JSON data; non-finite floats as the strings "nan", "inf", "-inf"."""
    if isinstance(x, float):
        if math.isfinite(x):
            return x
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def _dumps(obj: Any) -> bytes:
    return json.dumps(_jsonable(obj), separators=(",", ":"), allow_nan=False).encode()


class TelemetryWriter:
    """Writes a run's telemetry to an MCAP file (see the module docs for the channels).

    Args:
        path: the file (created or replaced).
        flush_period: seconds between flushes to the OS, in (0, 1].
        config: the run's configuration, recorded first (any JSON-able mapping).
        clock: monotonic seconds for the flush schedule (injectable for tests).
        start_unix_ns: Unix time of bus time 0, for the log times (default: now).
    """

    def __init__(self, path: str | Path, *, flush_period: float = 0.5,
                 config: Mapping[str, Any] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 start_unix_ns: int | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        if not (isinstance(flush_period, (int, float)) and 0.0 < flush_period <= 1.0):
            raise ValueError(f"flush_period = {flush_period!r} is out of range; allowed: (0, 1] s")
        self.path = Path(path)
        self.flush_period = float(flush_period)
        self._clock = clock
        self._t0 = time.time_ns() if start_unix_ns is None else int(start_unix_ns)
        # A large buffer: the flush schedule, not the buffer size, decides when data reaches the OS.
        self._file: IO[bytes] = open(self.path, "wb", buffering=1 << 20)  # noqa: SIM115
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile="", library="iaac")
        self._channels: dict[str, int] = {}
        for key in ("config", "phase", "event", "stop"):
            sid = self._writer.register_schema(name=f"iaac.{key}", encoding="jsonschema",
                                               data=_OBJECT_SCHEMA)
            self._channels[key] = self._writer.register_channel(
                topic=CHANNELS[key], message_encoding="json", schema_id=sid)
        self._dtype: np.dtype[Any] | None = None
        self._names: tuple[str, ...] = ()
        self._seq = 0
        self._last_ns = 0
        self._last_flush = clock()
        self._flushed_ns = 0
        self.samples_written = 0
        self.samples_pending = 0
        self._unflushed = 0  # of the pending samples, those in the file's buffer
        self.closed = False
        if config is not None:
            self._message("config", 0, {"config": config})
        self.flush()

    def _log_time(self, bus_ns: int) -> int:
        return self._t0 + int(bus_ns)

    def _message(self, key: str, bus_ns: int, payload: Mapping[str, Any]) -> None:
        self._seq += 1
        t = self._log_time(bus_ns)
        self._writer.add_message(self._channels[key], log_time=t, publish_time=t,
                                 data=_dumps(payload), sequence=self._seq)

    def _register_samples(self, dtype: np.dtype[Any]) -> None:
        if "time_ns" not in (dtype.names or ()):
            raise ValueError("a telemetry sample needs a time_ns field")
        schema = _dumps(sample_schema(dtype))
        sid = self._writer.register_schema(name="iaac.TelemetrySample", encoding="jsonschema",
                                           data=schema)
        self._channels["telemetry"] = self._writer.register_channel(
            topic=CHANNELS["telemetry"], message_encoding="json", schema_id=sid)
        self._dtype = dtype
        self._names = tuple(dtype.names or ())

    def write(self, samples: NDArray[np.void]) -> int:
        """Records a block of samples (a structured array, the same dtype every call), flushing
        within it each time a flush period of its bus time has passed (a virtual clock drains
        long blocks at once). Returns how many were written."""
        if self.closed:
            raise ValueError("the telemetry writer is closed")
        if samples.size:
            if self._dtype is None:
                self._register_samples(samples.dtype)
            elif samples.dtype != self._dtype:
                raise ValueError(f"sample dtype changed from {self._dtype} to {samples.dtype}")
            # Pending from here: a write error below loses the block's rest with the unflushed.
            self.samples_pending += int(samples.size)
            period_ns = int(self.flush_period * 1e9)
            t = samples["time_ns"]
            cuts = np.arange(int(t[0]) + period_ns, int(t[-1]) + 1, period_ns)
            bounds = [0, *np.searchsorted(t, cuts).tolist(), int(samples.size)]
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                if hi > lo:
                    self._write_rows(samples[lo:hi])
                    self.maybe_flush()
        else:
            self.maybe_flush()
        return int(samples.size)

    def _write_rows(self, samples: NDArray[np.void]) -> None:
        cid = self._channels["telemetry"]
        names = self._names
        add = self._writer.add_message
        # Column by column: a structured row's tolist() leaves vector fields as arrays.
        columns = [samples[name].tolist() for name in names]
        for row in zip(*columns, strict=True):
            rec = dict(zip(names, row, strict=True))
            t = self._t0 + int(rec["time_ns"])
            self._seq += 1
            try:
                data = json.dumps(rec, separators=(",", ":"), allow_nan=False).encode()
            except ValueError:  # a NaN reading (a faulty sensor) is data too
                data = _dumps(rec)
            add(cid, log_time=t, publish_time=t, data=data, sequence=self._seq)
        self._last_ns = int(samples["time_ns"][-1])
        self._unflushed += int(samples.size)

    def phase(self, phase: int, name: str, start_ns: int) -> None:
        """Records that task phase ``phase`` (``name``) began at bus time ``start_ns``."""
        self._message("phase", start_ns, {"phase": int(phase), "name": name,
                                          "start_ns": int(start_ns)})

    def event(self, kind: str, bus_ns: int | None = None, **fields: Any) -> None:
        """Records a supervisor event (``kind`` and any JSON-able fields)."""
        at = self._last_ns if bus_ns is None else int(bus_ns)
        self._message("event", at, {"kind": kind, "at_ns": at, **fields})

    def maybe_flush(self) -> bool:
        """Flushes if the flush period has passed since the last flush, on the wall clock or in
        bus time; returns whether."""
        bus_elapsed = (self._last_ns - self._flushed_ns) * 1e-9
        if bus_elapsed >= self.flush_period or self._clock() - self._last_flush >= self.flush_period:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Hands everything written so far to the OS (it survives the process being killed)."""
        self._file.flush()
        self._last_flush = self._clock()
        self._flushed_ns = self._last_ns
        self.samples_written += self._unflushed
        self.samples_pending -= self._unflushed
        self._unflushed = 0

    def finish(self, stop: Mapping[str, Any] | None = None,
               summary: Mapping[str, Any] | None = None, exit_status: int | None = None) -> None:
        """Writes the stop/summary record, the MCAP summary section, and closes the file."""
        if self.closed:
            return
        self._message("stop", self._last_ns, {"stop": stop, "summary": summary,
                                              "exit_status": exit_status,
                                              "samples": self.samples_written
                                              + self.samples_pending})
        self._writer.finish()
        self.flush()
        self._file.close()
        self.closed = True

    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()


# --------------------------------------------------------------------------------------------------
# Reading back
# --------------------------------------------------------------------------------------------------


def _unjson(x: Any) -> Any:
    if isinstance(x, str) and x in ("nan", "inf", "-inf"):
        return float(x)
    if isinstance(x, list):
        return [_unjson(v) for v in x]
    return x


@dataclass
class Recording:
    """A telemetry file read back.

    ``samples`` is the structured array of every sample (the engine's dtype); ``recording[name]``
    is one field's column (``(N,)`` or ``(N, k)``). ``complete`` is False for a file cut short
    (a killed writer): then ``stop`` is None.
    """

    samples: NDArray[np.void]
    config: dict[str, Any] | None = None
    phases: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    stop: dict[str, Any] | None = None
    complete: bool = False

    def __getitem__(self, name: str) -> NDArray[Any]:
        return self.samples[name]

    @property
    def fields(self) -> tuple[str, ...]:
        """The sample's field names."""
        return tuple(self.samples.dtype.names or ())

    def as_arrays(self) -> dict[str, NDArray[Any]]:
        """Every field as its own array (``time`` in s is added, from ``time_ns``)."""
        out = {name: np.ascontiguousarray(self.samples[name]) for name in self.fields}
        if "time_ns" in out:
            out["time"] = out["time_ns"].astype(np.float64) * 1e-9
        return out

    def phase_index(self) -> NDArray[np.int64]:
        """The task phase of every sample (from a ``phase`` field, else from the phase records:
        a sample belongs to the last phase begun at or before its time), −1 before the first."""
        if "phase" in self.fields:
            return self.samples["phase"].astype(np.int64)
        out = np.full(self.samples.size, -1, dtype=np.int64)
        if self.samples.size == 0:
            return out
        t = self.samples["time_ns"]
        for rec in sorted(self.phases, key=lambda r: r["start_ns"]):
            out[t >= rec["start_ns"]] = rec["phase"]
        return out


def _records(path: Path) -> Iterator[tuple[str, Any]]:
    """``(kind, record)`` of every complete record; ("truncated", None) if the file is cut."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        reader = StreamReader(f)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    yield "schema", rec
                elif isinstance(rec, Channel):
                    yield "channel", rec
                elif isinstance(rec, Message):
                    yield "message", rec
                elif isinstance(rec, Footer):
                    yield "footer", rec
        except (EndOfFile, McapError, EOFError):
            yield "truncated", None


def load(path: str | Path) -> Recording:
    """Reads a telemetry file with the mcap library's stream reader, tolerating a file cut short
    by a killed writer (every complete record is kept)."""
    path = Path(path)
    schemas: dict[int, Any] = {}
    topics: dict[int, str] = {}
    sample_schema_of: dict[int, dict[str, Any]] = {}
    rows: list[dict[str, Any]] = []
    rec = Recording(samples=np.zeros(0))
    complete = False
    for kind, r in _records(path):
        if kind == "schema":
            schemas[r.id] = r
        elif kind == "channel":
            topics[r.id] = r.topic
            if r.topic == CHANNELS["telemetry"]:
                sample_schema_of[r.id] = json.loads(schemas[r.schema_id].data)
        elif kind == "message":
            topic = topics.get(r.channel_id)
            payload = json.loads(r.data)
            if topic == CHANNELS["telemetry"]:
                rows.append(payload)
            elif topic == CHANNELS["config"]:
                rec.config = payload.get("config")
            elif topic == CHANNELS["phase"]:
                rec.phases.append(payload)
            elif topic == CHANNELS["event"]:
                rec.events.append(payload)
            elif topic == CHANNELS["stop"]:
                rec.stop = payload
        elif kind == "footer":
            complete = True
    rec.complete = complete
    if sample_schema_of:
        layout = next(iter(sample_schema_of.values()))["x-numpy-dtype"]
        dtype = np.dtype([(n, t) if c == 0 else (n, t, (c,)) for n, t, c in layout])
        samples = np.zeros(len(rows), dtype=dtype)
        shape = (len(rows),)
        for name, typ, count in layout:
            if not rows:
                break
            col = [r[name] for r in rows]
            try:
                values = np.asarray(col, dtype=typ)
            except (ValueError, TypeError):  # "nan"/"inf" strings of a non-finite reading
                values = np.asarray([_unjson(v) for v in col], dtype=typ)
            samples[name] = values.reshape(shape + ((count,) if count else ()))
        rec.samples = samples
    return rec


# --------------------------------------------------------------------------------------------------
# Plot
# --------------------------------------------------------------------------------------------------


def _force_axis(rec: Recording) -> int:
    try:
        axes = rec.config["controller"]["axes"]  # type: ignore[index]
        return int(axes[0])
    except (TypeError, KeyError, IndexError, ValueError):
        return 2


def plot(data: str | Path | Recording, png: str | Path, axis: int | None = None) -> Path:
    """Force tracking and force error of a run, as a PNG (matplotlib, Agg).

    Top: the desired force fd, the filtered force f and the raw reading on the force axis (the
    first of ``controller.axes`` in the recorded configuration unless ``axis`` is given), with the
    phase starts marked; bottom: the error f − fd. Returns the PNG's path.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    rec = data if isinstance(data, Recording) else load(data)
    if rec.samples.size == 0:
        raise ValueError("the recording has no samples to plot")
    a = _force_axis(rec) if axis is None else axis
    name = ("fx", "fy", "fz", "tx", "ty", "tz")[a]
    t = rec["time_ns"].astype(np.float64) * 1e-9
    f = rec["wrench_filtered"][:, a]
    fd = rec["fd"][:, a]
    fig = Figure(figsize=(10, 6), constrained_layout=True)
    top, bottom = fig.subplots(2, 1, sharex=True)
    if "wrench_raw" in rec.fields:
        top.plot(t, rec["wrench_raw"][:, a], color="0.75", lw=0.5, label="raw reading")
    top.plot(t, f, lw=1.0, label=f"{name} (filtered)")
    top.plot(t, fd, "--", lw=1.0, label=f"{name}d (desired)")
    top.set_ylabel("force (N)")
    top.legend(loc="best")
    bottom.plot(t, f - fd, lw=0.8, color="C3")
    bottom.axhline(0.0, color="0.5", lw=0.5)
    bottom.set_ylabel("error f − fd (N)")
    bottom.set_xlabel("time (s)")
    for ph in rec.phases:
        for ax in (top, bottom):
            ax.axvline(ph["start_ns"] * 1e-9, color="0.6", lw=0.5, ls=":")
        top.annotate(ph.get("name", str(ph["phase"])), (ph["start_ns"] * 1e-9, 1.0),
                     xycoords=("data", "axes fraction"), fontsize=8, va="top")
    top.set_title("force tracking")
    out = Path(png)
    fig.savefig(out, dpi=100)
    return out
