"""The sensor's traffic in a python-can log file, beside the telemetry.

:func:`open_log` is python-can's own writer for the file's format — Vector ASC (``.asc``, text)
or BLF (``.blf``, binary) — a :class:`can.Listener` that goes on the reader's Notifier next to
the :class:`~iaac.can.reader.SensorReader`, so it records every frame the reader was given, bad
ones included, with the bus's timestamps, all on the log's channel 1 (the file holds one bus: the
sensor's). The file opens in CANalyzer, SavvyCAN, asammdf and
python-can's own tools: ``python -m can.player FILE`` puts the traffic back on a bus,
``python -m can.logconvert`` converts it, :class:`can.LogReader` reads it; :func:`replay` runs it
through a fresh reader (what the run's reader made of it, again).
"""

from __future__ import annotations

import contextlib
import copy
from pathlib import Path

import can

from iaac._core import CAN_LOG_SUFFIXES
from iaac.can.layout import FrameLayout
from iaac.can.reader import ReaderStats, SensorReader, Sink

__all__ = ["LOG_SUFFIXES", "SensorLog", "open_log", "replay"]

#: File suffixes of the formats written (python-can picks the writer by the suffix).
LOG_SUFFIXES: tuple[str, ...] = tuple(CAN_LOG_SUFFIXES)


def open_log(path: str | Path) -> SensorLog:
    """python-can's writer for ``path`` (ASC or BLF, by the suffix), created or truncated, in a
    :class:`SensorLog`.

    Raises:
        ValueError: another suffix (naming it and the allowed ones).
        OSError: the file cannot be created.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise ValueError(
            f"log = {str(path)!r} has suffix {suffix!r}; allowed: " + ", ".join(LOG_SUFFIXES)
        )
    return SensorLog(can.Logger(str(path)), str(path))


def replay(
    path: str | Path, sink: Sink, layout: FrameLayout | None = None, max_bad_frames: int = 3
) -> ReaderStats:
    """Feeds every frame of the log, in order, to a new :class:`SensorReader` on ``sink``
    (stamps: the log's own times, s); the reader's counters at the end."""
    reader = SensorReader(sink, layout, max_bad_frames, clock=float)
    with can.LogReader(str(path)) as log:
        for msg in log:
            reader.on_message_received(msg)
    return reader.stats()


class SensorLog(can.Listener):
    """python-can's writer with every frame on the log's channel 1, that never stops the reader.

    python-can's writers number a frame's channel from the trailing digits of the bus's channel
    name, and BLF stores that number in 16 bits: a bus named ``ft-700000`` (or a generated name
    ending in digits) would make the writer raise on the first frame. The log holds one bus, so
    its channel is fixed instead; the frames the reader sees are not changed (the log writes a
    copy). A writer that fails (the disk full, the file gone) must not take the reader with it —
    an exception here would end the Notifier's thread, and the sensor would go stale — so the
    first failure is kept in :attr:`error`, the writer is closed (what it wrote stays readable)
    and later frames are only counted in :attr:`dropped`.
    """

    def __init__(self, writer: can.Listener, path: str) -> None:
        self._writer: can.Listener | None = writer
        self.path = path
        #: Frames handed to the writer (those still in its buffer when it failed are lost with
        #: it: written does not mean on disk).
        self.written = 0
        #: Frames not written after the writer failed.
        self.dropped = 0
        #: The writer's failure (the path and the exception), None while it works.
        self.error: str | None = None

    def on_message_received(self, msg: can.Message) -> None:
        if self._writer is None:
            self.dropped += 1
            return
        frame = copy.copy(msg)
        frame.channel = None  # the writer's own channel: 1
        try:
            self._writer.on_message_received(frame)
        except Exception as exc:  # noqa: BLE001 - any writer failure; it is reported, not raised
            self.error = f"the CAN log {self.path!r} stopped after {self.written} frames: {exc}"
            self.dropped += 1
            self._close()
        else:
            self.written += 1

    def stop(self) -> None:
        self._close()

    def _close(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.stop()
            except Exception as exc:  # noqa: BLE001 - closing a failed file may fail again
                if self.error is None:
                    self.error = f"the CAN log {self.path!r} could not be closed: {exc}"
                # The writer's closing lines failed before it closed its file; close it here
                # (the file object closes its descriptor even when its own flush fails).
                file = getattr(writer, "file", None)
                if file is not None:
                    with contextlib.suppress(Exception):
                        file.close()


def log_path(setting: str, telemetry: str | None) -> str | None:
    """The CAN log file of a run for ``force_sensor.log`` = ``setting`` whose telemetry file is
    ``telemetry``: ``"auto"`` beside it with the suffix ``.asc`` (none without telemetry), ``""``
    none, else the path given."""
    if setting != "auto":
        return setting or None
    from pathlib import Path

    return str(Path(telemetry).with_suffix(".asc")) if telemetry else None
