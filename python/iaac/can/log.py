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

import copy
from pathlib import Path

import can

from iaac.can.layout import FrameLayout
from iaac.can.reader import ReaderStats, SensorReader, Sink
from iaac.config import CAN_LOG_SUFFIXES

__all__ = ["LOG_SUFFIXES", "SensorLog", "open_log", "replay"]

#: File suffixes of the formats written (python-can picks the writer by the suffix).
LOG_SUFFIXES: tuple[str, ...] = CAN_LOG_SUFFIXES


def open_log(path: str | Path) -> can.Listener:
    """python-can's writer for ``path`` (ASC or BLF, by the suffix), created or truncated.

    Raises:
        ValueError: another suffix (naming it and the allowed ones).
        OSError: the file cannot be created.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise ValueError(f"log = {str(path)!r} has suffix {suffix!r}; allowed: "
                         + ", ".join(LOG_SUFFIXES))
    return SensorLog(can.Logger(str(path)))


class SensorLog(can.Listener):
    """python-can's writer with every frame on the log's channel 1.

    python-can's writers number a frame's channel from the trailing digits of the bus's channel
    name, and BLF stores that number in 16 bits: a bus named ``ft-700000`` (or a generated name
    ending in digits) would make the writer raise on the first frame and stop recording. The log
    holds one bus, so its channel is fixed instead; the frames the reader sees are not changed
    (the log writes a copy).
    """

    def __init__(self, writer: can.Listener) -> None:
        self._writer = writer

    def on_message_received(self, msg: can.Message) -> None:
        frame = copy.copy(msg)
        frame.channel = None  # the writer's own channel: 1
        self._writer.on_message_received(frame)

    def stop(self) -> None:
        self._writer.stop()


def replay(path: str | Path, sink: Sink, layout: FrameLayout | None = None,
           max_bad_frames: int = 3) -> ReaderStats:
    """Feeds every frame of the log, in order, to a new :class:`SensorReader` on ``sink``
    (stamps: the log's own times, s); the reader's counters at the end."""
    reader = SensorReader(sink, layout, max_bad_frames, clock=float)
    with can.LogReader(str(path)) as log:
        for msg in log:
            reader.on_message_received(msg)
    return reader.stats()
