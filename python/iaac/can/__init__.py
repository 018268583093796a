"""The six-axis F/T sensor over CAN (python-can): frame layout, codec, reader, emulator, log.

- :mod:`iaac.can.layout` — the frame layout (also the package file ``iaac_ft.dbc``);
- :mod:`iaac.can.codec` — frames ↔ values (:func:`encode`, :func:`decode`, :class:`FrameError`);
- :mod:`iaac.can.reader` — :class:`SensorReader`, the Notifier listener that hands samples to the
  cycle (``Engine.publish_force``);
- :mod:`iaac.can.log` — the traffic in ASC/BLF, python-can's own writer; :func:`replay`,
  :func:`log_path`;
- :mod:`iaac.can.source` — :class:`CanForceSource`, all of it for one run of the supervisor;
- :mod:`iaac.can.priority` — the CAN threads' CPU priority.

The emulated sensor is :mod:`iaac.emulate.can` (``iaac sim-can``). docs/can.md documents the
layout and how to use a real adapter.
"""

from iaac.can.codec import FRAME_ERRORS, Frame, FrameError, decode, encode, encode_sample
from iaac.can.layout import DEFAULT_BASE_ID, FrameLayout, dbc_path, dbc_text
from iaac.can.log import SensorLog, log_path, open_log, replay
from iaac.can.reader import BAD_KINDS, ReaderStats, SensorReader, to_monotonic
from iaac.can.source import CanForceSource
from iaac.errors import CanSourceError

__all__ = [
    "BAD_KINDS",
    "DEFAULT_BASE_ID",
    "FRAME_ERRORS",
    "CanForceSource",
    "CanSourceError",
    "Frame",
    "FrameError",
    "FrameLayout",
    "ReaderStats",
    "SensorLog",
    "SensorReader",
    "dbc_path",
    "dbc_text",
    "decode",
    "encode",
    "encode_sample",
    "log_path",
    "open_log",
    "replay",
    "to_monotonic",
]
