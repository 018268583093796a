"""Telemetry: every cycle's sample recorded to an MCAP file, read back and recovered.

:class:`TelemetryWriter` writes what the supervisor drains from the engine, through the Foxglove
SDK's MCAP writer (``foxglove-sdk``): chunked, each chunk zstd-compressed and followed by its
message indexes, and at the end a summary section with statistics, chunk indexes and the schemas.
The schema of every topic is in :mod:`iaac.run.schemas` (docs/telemetry.md lists them):

- ``/iaac/telemetry``: one message per cycle (protobuf ``iaac.TelemetrySample``), log time =
  the run's start (Unix ns) + the sample's bus time;
- ``/iaac/config``: the run's configuration, once, first;
- ``/robot_description``: the arm's URDF (:func:`iaac.run.scene.urdf`), once;
- ``/tf``: the arm's link frames (``foxglove.FrameTransforms``) from the measured joints, and
  ``/iaac/scene``: the measured and desired force at the tool tip (``foxglove.SceneUpdate``),
  both at ``scene_rate_hz`` (30 Hz: smooth in the 3D panel, ~4 B a sample);
- ``/iaac/surface``: the surface where the run knows it (the emulated world), once;
- ``/iaac/phase``: a task phase began; ``/iaac/event``: what the supervisor did (API commands,
  signals); ``/iaac/stop``: the stop/summary record, last.

Crash safety: a chunk is closed and handed to the OS (with its message indexes) every
``flush_period`` (≤ 1 s), so a chunk never spans more than one flush period, and a writer killed
with SIGKILL leaves a file whose every closed chunk is readable: it loses at most the samples of
its last flush period (plus what the engine had not handed over yet). :func:`load` reads such a
file as it is; :func:`recover` (``iaac telemetry recover FILE``) rewrites it as a complete,
indexed one.

``TelemetryWriter.samples_written`` counts the samples of the chunks a flush handed to the OS,
``samples_pending`` those accepted since (always: accepted = written + pending). A write error
(the disk full) is raised as :class:`OSError` from the call that met it; the samples it cost are
those still pending then (the supervisor counts them as unrecorded).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from iaac.run import scene, schemas

__all__ = [
    "CHANNELS",
    "LiveSink",
    "Recording",
    "RecoverError",
    "TelemetryWriter",
    "load",
    "recover",
]

#: Topic of each channel.
CHANNELS: dict[str, str] = {
    "telemetry": "/iaac/telemetry",
    "config": "/iaac/config",
    "robot_description": "/robot_description",
    "tf": "/tf",
    "scene": "/iaac/scene",
    "surface": "/iaac/surface",
    "phase": "/iaac/phase",
    "event": "/iaac/event",
    "stop": "/iaac/stop",
}

#: Schema name of each JSON channel (Foxglove recognises the foxglove.* ones by name).
_SCHEMA_NAMES: dict[str, str] = {
    "config": "iaac.RunConfig",
    "robot_description": "std_msgs/String",
    "tf": "foxglove.FrameTransforms",
    "scene": "foxglove.SceneUpdate",
    "surface": "foxglove.SceneUpdate",
    "phase": "iaac.Phase",
    "event": "iaac.Event",
    "stop": "iaac.Stop",
}

_NONE_U64 = 2**64 - 1
#: The first 8 bytes of an MCAP file.
_MAGIC = b"\x89MCAP0\r\n"


class LiveSink(Protocol):
    """Where the writer hands every message too (the live server, :mod:`iaac.run.live`)."""

    def advertise(
        self,
        key: str,
        topic: str,
        encoding: str,
        schema_name: str,
        schema_encoding: str,
        schema: bytes,
    ) -> None: ...

    def publish(self, key: str, messages: list[tuple[int, bytes]]) -> None: ...


def _jsonable(x: Any) -> Any:
    """Plain JSON data; a non-finite float as null (a number that is not one)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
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
    try:  # plain finite data (the scene's messages): no walk
        return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
    except (TypeError, ValueError):
        return json.dumps(_jsonable(obj), separators=(",", ":"), allow_nan=False).encode()


class _File:
    """The file under the SDK's writer: remembers the first OS error for the caller (the SDK
    would report a failed write as its own error, without the errno, and print it on every
    message logged after). From the first error on, the file takes nothing more — it ends
    where the disk filled — and every call succeeds for the SDK; the writer raises the error
    after each call into the SDK."""

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f
        self.error: OSError | None = None
        self._at = 0  # the position the SDK believes in, once the file takes nothing more

    def _call(self, op: Callable[[], Any], instead: Any) -> Any:
        if self.error is None:
            try:
                return op()
            except OSError as exc:
                self.error = exc
        return instead

    def write(self, data: bytes | bytearray) -> int:
        written = int(self._call(lambda: self._f.write(data), len(data)))
        if self.error is not None:
            self._at += len(data)
        return written

    def seek(self, offset: int, whence: int = 0) -> int:
        # A buffered file's seek writes its buffer out first: a full disk fails here too.
        if self.error is None:
            at = self._call(lambda: self._f.seek(offset, whence), None)
            if at is not None:
                self._at = int(at)
                return self._at
        self._at = offset if whence == 0 else self._at + offset
        return self._at

    def tell(self) -> int:
        if self.error is None:
            at = self._call(self._f.tell, None)
            if at is not None:
                self._at = int(at)
        return self._at

    def flush(self) -> None:
        self._call(self._f.flush, None)

    def close(self) -> None:
        try:
            self._f.close()
        except OSError as exc:
            self.error = self.error or exc


class TelemetryWriter:
    """Writes a run's telemetry to an MCAP file (see the module docs for the channels).

    Args:
        path: the file (created or replaced); None: no file (messages go to ``live`` only).
        flush_period: seconds between chunks handed to the OS, in (0, 1].
        config: the run's configuration, recorded first (its ``arm`` and emulated world give
            the URDF, the frames and the surface).
        clock: monotonic seconds for the flush schedule (injectable for tests).
        start_unix_ns: Unix time of bus time 0, for the log times (default: now).
        live: a :class:`LiveSink` that gets every message as well.
        scene_rate_hz: rate of ``/tf`` and ``/iaac/scene``, Hz (at most one per sample).
        compression_level: zstd's level for the chunks (1 to 19).
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        flush_period: float = 0.5,
        config: Mapping[str, Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
        start_unix_ns: int | None = None,
        live: LiveSink | None = None,
        scene_rate_hz: float = 30.0,
        compression_level: int = 9,
    ) -> None:
        if not (isinstance(flush_period, (int, float)) and 0.0 < flush_period <= 1.0):
            raise ValueError(f"flush_period = {flush_period!r} is out of range; allowed: (0, 1] s")
        if not (isinstance(scene_rate_hz, (int, float)) and 0.0 < scene_rate_hz <= 1000.0):
            raise ValueError(
                f"scene_rate_hz = {scene_rate_hz!r} is out of range; allowed: (0, 1000] Hz"
            )
        self.path = Path(path) if path is not None else None
        self.flush_period = float(flush_period)
        self._clock = clock
        self._t0 = time.time_ns() if start_unix_ns is None else int(start_unix_ns)
        self._config = dict(config) if config is not None else None
        self._arm = dict((config or {}).get("arm") or {})
        self._live = live
        if not (isinstance(compression_level, int) and 1 <= compression_level <= 19):
            raise ValueError(
                f"compression_level = {compression_level!r} is out of range; allowed: 1 to 19"
            )
        self._level = compression_level
        self._scene_ns = round(1e9 / scene_rate_hz)
        self._scene_bucket = -1
        self._codec = schemas.SampleCodec()
        self._file: _File | None = None
        self._mcap: Any = None
        self._channels: dict[str, Any] = {}
        self._last_ns = 0
        self._last_flush = clock()
        self._flush_ns = round(self.flush_period * 1e9)
        self._chunk_ns: int | None = None  # bus time of the chunk's first sample
        #: Samples of the chunks a flush handed to the OS.
        self.samples_written = 0
        #: Samples accepted since the last flush (lost with the chunk if a write fails).
        self.samples_pending = 0
        self._in_chunk = 0  # of the pending samples, those in the chunk in progress
        self.closed = False
        try:
            self._open()
            if self._config is not None:
                self._message("config", 0, {"config": self._config})
                self._message("robot_description", 0, {"data": scene.urdf(self._arm)})
                surface = scene.surface_update(self._config, self._t0)
                if surface is not None:
                    self._message("surface", 0, surface)
            self.flush()
        except BaseException:
            self.closed = True
            if self._file is not None:
                self._file.close()
            raise

    # ---- the file ------------------------------------------------------------------------------

    def _open(self) -> None:
        js = schemas.json_schemas(self._config)
        specs: dict[str, tuple[str, str, str, bytes]] = {
            "telemetry": (
                "protobuf",
                schemas.SAMPLE_SCHEMA_NAME,
                "protobuf",
                schemas.sample_descriptor(),
            )
        }
        for key, name in _SCHEMA_NAMES.items():
            specs[key] = ("json", name, "jsonschema", json.dumps(js[key]).encode())
        if self._live is not None:
            for key, (enc, name, senc, data) in specs.items():
                self._live.advertise(key, CHANNELS[key], enc, name, senc, data)
        if self.path is None:
            return
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self._file = _File(open(self.path, "wb"))  # noqa: SIM115 — closed in finish()
        # Held for the writer's life: a context that is collected closes its channels.
        self._ctx = ctx = foxglove.Context()
        opts = MCAPWriteOptions(
            compression=MCAPCompression.Zstd,
            profile="",
            # A chunk ends at the flush period, not at a size.
            chunk_size=64 << 20,
            compression_level=self._level,
            # In this thread: no compression thread against the cycle's.
            compression_threads=0,
        )
        try:
            self._mcap = foxglove.open_mcap(self._file, context=ctx, writer_options=opts)
        except Exception as exc:  # noqa: BLE001 — the SDK's errors (RuntimeError), the file's
            self._raise_write_error(exc)
        for key, (enc, name, senc, data) in specs.items():
            self._channels[key] = foxglove.Channel(
                CHANNELS[key],
                schema=foxglove.Schema(name=name, encoding=senc, data=data),
                message_encoding=enc,
                context=ctx,
            )

    def _raise_write_error(self, exc: BaseException) -> None:
        err = self._file.error if self._file is not None else None
        if err is not None:
            raise err from exc
        if isinstance(exc, OSError):
            raise exc
        raise OSError(f"the MCAP writer failed: {exc}") from exc

    def _log(self, key: str, messages: list[tuple[int, bytes]]) -> None:
        if self._live is not None:
            self._live.publish(key, messages)
        ch = self._channels.get(key)
        if ch is None:
            return
        log = ch.log
        try:
            for t, data in messages:
                log(data, log_time=t)
        except Exception as exc:  # noqa: BLE001 — the SDK's errors (RuntimeError), the file's
            self._raise_write_error(exc)
        if self._file is not None and self._file.error is not None:
            raise self._file.error

    def _message(self, key: str, bus_ns: int, payload: Mapping[str, Any]) -> None:
        self._log(key, [(self._t0 + int(bus_ns), _dumps(payload))])

    # ---- samples -------------------------------------------------------------------------------

    def write(self, samples: NDArray[np.void]) -> int:
        """Records a block of engine samples (with the engine's fields); hands the chunk to
        the OS when the flush period has passed. Returns how many were written."""
        if self.closed:
            raise ValueError("the telemetry writer is closed")
        n = int(samples.size)
        if n:
            missing = [
                f.name for f in schemas.SAMPLE_FIELDS if f.name not in (samples.dtype.names or ())
            ]
            if missing:
                raise ValueError(
                    f"a telemetry sample needs the engine's fields; missing: {', '.join(missing)}"
                )
            bus = samples["time_ns"].astype(np.int64)
            # Pending from here: a write error below leaves the block's rest pending, lost
            # with the chunk in progress.
            self.samples_pending += n
            # A chunk spans at most one flush period of bus time too (a virtual clock runs
            # faster than the wall clock, and drains a long block at once).
            start = 0
            while start < n:
                if self._chunk_ns is None:
                    self._chunk_ns = int(bus[start])
                end = int(np.searchsorted(bus, self._chunk_ns + self._flush_ns, "left"))
                if end <= start:  # the chunk in progress is one flush period long
                    self.flush()
                    continue
                self._write_block(samples[start:end], bus[start:end])
                start = end
            self.maybe_flush()
            self._last_ns = int(bus[-1])
        else:
            self.maybe_flush()
        return n

    def _write_block(self, samples: NDArray[np.void], bus: NDArray[np.int64]) -> None:
        times = (self._t0 + bus).tolist()
        self._log("telemetry", list(zip(times, self._codec.encode(samples), strict=True)))
        self._in_chunk += int(samples.size)
        self._scene(samples, times)

    def _scene(self, samples: NDArray[np.void], times: list[int]) -> None:
        """``/tf`` and ``/iaac/scene`` for the first sample of every scene period."""
        bucket = samples["time_ns"].astype(np.int64) // self._scene_ns
        first = np.flatnonzero(np.diff(bucket, prepend=self._scene_bucket) != 0)
        self._scene_bucket = int(bucket[-1])
        if first.size == 0:
            return
        picked = samples[first]
        at = [times[i] for i in first.tolist()]
        self._log(
            "tf",
            [
                (t, _dumps(m))
                for t, m in zip(at, scene.frame_transforms(self._arm, picked["q"], at), strict=True)
            ],
        )
        self._log(
            "scene",
            [
                (t, _dumps(m))
                for t, m in zip(at, scene.wrench_update(self._arm, picked, at), strict=True)
            ],
        )

    def phase(self, phase: int, name: str, start_ns: int) -> None:
        """Records that task phase ``phase`` (``name``) began at bus time ``start_ns`` (the
        message's log time is the newest sample's, when the supervisor saw it: a chunk holds
        one flush period)."""
        at = max(self._last_ns, int(start_ns))
        self._guarded(
            lambda: self._message(
                "phase", at, {"phase": int(phase), "name": name, "start_ns": int(start_ns)}
            )
        )

    def event(self, kind: str, bus_ns: int | None = None, **fields: Any) -> None:
        """Records a supervisor event (``kind`` and its fields: see the event schema)."""
        at = self._last_ns if bus_ns is None else int(bus_ns)
        self._guarded(lambda: self._message("event", at, {"kind": kind, "at_ns": at, **fields}))

    def _guarded(self, write: Callable[[], None]) -> None:
        if self.closed:
            raise ValueError("the telemetry writer is closed")
        write()

    def maybe_flush(self) -> bool:
        """Closes the chunk if the flush period has passed since the last; returns whether."""
        if self._clock() - self._last_flush >= self.flush_period:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Closes the chunk in progress and hands it, with its message indexes, to the OS (it
        survives the process being killed)."""
        self._last_flush = self._clock()
        self._chunk_ns = None
        if self._mcap is not None:
            try:
                self._mcap.flush()
            # The chunk stays pending, lost with the file's end.
            except Exception as exc:  # noqa: BLE001 — the SDK's errors (RuntimeError), the file's
                self._raise_write_error(exc)
        if self._file is not None and self._file.error is not None:
            raise self._file.error  # the chunk stays pending, lost with the file's end
        self.samples_written += self._in_chunk
        self.samples_pending -= self._in_chunk
        self._in_chunk = 0

    def finish(
        self,
        stop: Mapping[str, Any] | None = None,
        summary: Mapping[str, Any] | None = None,
        exit_status: int | None = None,
    ) -> None:
        """Writes the stop/summary record, the MCAP summary section, and closes the file."""
        if self.closed:
            return
        self.closed = True
        try:
            self._message(
                "stop",
                self._last_ns,
                {
                    "stop": stop,
                    "summary": summary,
                    "exit_status": exit_status,
                    "samples": self.samples_written + self.samples_pending,
                },
            )
            if self._mcap is not None:
                try:
                    self._mcap.close()
                except Exception as exc:  # noqa: BLE001 — the SDK's errors (RuntimeError), the file's
                    self._raise_write_error(exc)
            if self._file is not None and self._file.error is not None:
                raise self._file.error
            self.samples_written += self._in_chunk
            self.samples_pending -= self._in_chunk
            self._in_chunk = 0
        finally:
            if self._file is not None:
                self._file.close()
        if self._file is not None and self._file.error is not None:
            raise self._file.error

    def __enter__(self) -> TelemetryWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()


# --------------------------------------------------------------------------------------------------
# Reading back
# --------------------------------------------------------------------------------------------------


@dataclass
class Recording:
    """A telemetry file read back.

    ``samples`` is the structured array of every sample (the engine's fields; ``force_age_ns``
    in float64 ns, NaN for a cycle that used no external sample); ``recording[name]`` is one
    field's column (``(N,)`` or ``(N, k)``). ``complete`` is False for a file cut short (a
    killed writer): then ``stop`` is None; ``recovered`` says the file went through
    :func:`recover`.
    """

    samples: NDArray[np.void]
    config: dict[str, Any] | None = None
    phases: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    stop: dict[str, Any] | None = None
    complete: bool = False
    urdf: str | None = None
    recovered: bool = False
    #: Messages per topic.
    counts: dict[str, int] = field(default_factory=dict)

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


class RecoverError(ValueError):
    """A file that is not an MCAP telemetry file (one line naming it and what was found)."""


def _records(path: Path) -> Iterator[tuple[str, Any]]:
    """``(kind, record)`` of every complete record (chunks opened); ("truncated", the error)
    where the file is cut short or damaged, last."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from zstandard import ZstdError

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
                elif isinstance(rec, Metadata):
                    yield "metadata", rec
                elif isinstance(rec, Footer):
                    yield "footer", rec
        except (McapError, EOFError, ValueError, OSError, ZstdError, RuntimeError) as exc:
            # A record cut by the kill (EndOfFile), a chunk whose compressed bytes did not all
            # reach the disk, or bytes damaged since (zstd's or lz4's decompression fails, the
            # CRC does not match): what came before is kept.
            yield "truncated", exc


def _json_samples(layout: list[list[Any]], rows: list[dict[str, Any]]) -> NDArray[np.void]:
    """Samples of an older recording (JSON messages with an ``x-numpy-dtype`` schema)."""
    dtype = np.dtype([(n, t) if c == 0 else (n, t, (c,)) for n, t, c in layout])
    samples = np.zeros(len(rows), dtype=dtype)
    for name, typ, count in layout:
        if not rows:
            break
        col = [r[name] for r in rows]
        col = [
            [math.nan if v is None else float(v) if isinstance(v, str) else v for v in c]
            if isinstance(c, list)
            else (math.nan if c is None else float(c) if isinstance(c, str) else c)
            for c in col
        ]
        values = np.asarray(col, dtype=typ)
        samples[name] = values.reshape((len(rows),) + ((count,) if count else ()))
    return samples


def load(path: str | Path) -> Recording:
    """Reads a telemetry file with the mcap library's stream reader, tolerating a file cut short
    by a killed writer (every closed chunk is kept)."""
    path = Path(path)
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic != _MAGIC:
        raise ValueError(f"not an MCAP file (it starts with {magic!r})")
    schemas_by_id: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    proto: list[bytes] = []
    rows: list[dict[str, Any]] = []
    layout: list[list[Any]] | None = None
    rec = Recording(samples=np.zeros(0, dtype=schemas.SampleCodec().dtype))
    footer = False
    for kind, r in _records(path):
        if kind == "schema":
            schemas_by_id[r.id] = r
        elif kind == "channel":
            channels[r.id] = r
        elif kind == "metadata" and r.name == "iaac.recovered":
            rec.recovered = True
        elif kind == "message":
            ch = channels.get(r.channel_id)
            if ch is None:
                continue
            topic = ch.topic
            rec.counts[topic] = rec.counts.get(topic, 0) + 1
            if topic == CHANNELS["telemetry"]:
                if ch.message_encoding == "protobuf":
                    proto.append(r.data)
                else:
                    if layout is None:
                        layout = json.loads(schemas_by_id[ch.schema_id].data)["x-numpy-dtype"]
                    rows.append(json.loads(r.data))
                continue
            payload = json.loads(r.data)
            if topic == CHANNELS["config"]:
                rec.config = payload.get("config")
            elif topic == CHANNELS["robot_description"]:
                rec.urdf = payload.get("data")
            elif topic == CHANNELS["phase"]:
                rec.phases.append(payload)
            elif topic == CHANNELS["event"]:
                rec.events.append(payload)
            elif topic == CHANNELS["stop"]:
                rec.stop = payload
        elif kind == "footer":
            footer = True
    rec.complete = footer and rec.stop is not None
    if proto:
        rec.samples = schemas.SampleCodec().decode(proto)
    elif layout is not None:
        rec.samples = _json_samples(layout, rows)
    return rec


# --------------------------------------------------------------------------------------------------
# Recovering a file cut short
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover` wrote."""

    path: Path
    messages: int
    samples: int
    #: Bus time of the last sample kept, s (None: no sample).
    last_s: float | None
    #: The file was already complete (nothing was lost; it was rewritten as it was).
    was_complete: bool


def recover(path: str | Path, out: str | Path | None = None) -> Recovered:
    """Rewrites a telemetry file that was cut short (a killed writer) as a complete, indexed
    MCAP file with every message of its closed chunks, in their order, with their log times and
    sequence numbers: chunked and zstd-compressed, message indexes, a summary with statistics,
    and a metadata record ``iaac.recovered``. ``out`` None: in place (through a temporary file
    beside it, renamed over it).

    Raises:
        RecoverError: ``path`` is not an MCAP file (its first bytes are not MCAP's magic).
        OSError: it cannot be read, or ``out`` cannot be written.
    """
    from mcap.writer import CompressionType, Writer

    src = Path(path)
    with open(src, "rb") as f:
        magic = f.read(8)
    if magic != _MAGIC:
        raise RecoverError(
            f"{str(src)!r} is not an MCAP file (it starts with {magic[:8]!r}); "
            "allowed: a telemetry file of `iaac run`"
        )
    dest = Path(out) if out is not None else src
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent or ".")
    messages = samples = 0
    last_ns: int | None = None
    complete = False
    try:
        with os.fdopen(fd, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library="iaac telemetry recover")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            tele_channels: set[int] = set()
            for kind, r in _records(src):
                if kind == "schema":
                    if r.id not in schema_ids:
                        schema_ids[r.id] = w.register_schema(r.name, r.encoding, r.data)
                elif kind == "channel":
                    if r.id not in channel_ids:
                        channel_ids[r.id] = w.register_channel(
                            r.topic,
                            r.message_encoding,
                            schema_ids.get(r.schema_id, 0),
                            dict(r.metadata),
                        )
                        if r.topic == CHANNELS["telemetry"]:
                            tele_channels.add(r.id)
                elif kind == "message" and r.channel_id in channel_ids:
                    w.add_message(
                        channel_ids[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence
                    )
                    messages += 1
                    if r.channel_id in tele_channels:
                        samples += 1
                        last_ns = r.log_time
                elif kind == "footer":
                    complete = True
            w.add_metadata(
                "iaac.recovered",
                {
                    "from": str(src),
                    "messages": str(messages),
                    "complete_before": "true" if complete else "false",
                },
            )
            w.finish()
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    last_s = None
    if last_ns is not None:
        rec_first = _first_log_time(dest)
        last_s = (last_ns - rec_first) * 1e-9 if rec_first is not None else None
    return Recovered(dest, messages, samples, last_s, complete)


def _first_log_time(path: Path) -> int | None:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        return None
    return int(summary.statistics.message_start_time)
