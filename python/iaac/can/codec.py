"""Encoding and decoding of the sensor's frames (the layout: :mod:`iaac.can.layout`).

:func:`encode` turns three channel values into the 8 data bytes of one frame, :func:`decode`
checks a received frame (identifier, kind, length, CRC) and returns its :class:`Frame`, or raises
:class:`FrameError` whose ``kind`` is one of :data:`FRAME_ERRORS` — the reader counts them by it.
The CRC is fastcrc's CRC-8/SAE-J1850 (a compiled implementation: the frames arrive at 2 kHz and
cantools' own dependency, crccheck, is pure Python and 50 times slower at it).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NamedTuple

from fastcrc import crc8

from iaac.can.layout import (
    COUNTER_MODULO,
    DLC,
    FORCE,
    MAX_COUNT,
    STATUS_OVERRANGE,
    TORQUE,
    FrameLayout,
)

__all__ = ["FRAME_ERRORS", "Frame", "FrameError", "crc", "decode", "encode", "encode_sample"]

#: Kinds of :class:`FrameError`: a frame of the wrong length on one of the sensor's identifiers,
#: an identifier that is not the sensor's (an extended one included), a CRC that does not match
#: (a corrupted payload), a remote or error frame instead of data.
FRAME_ERRORS: tuple[str, ...] = ("wrong_length", "unknown_id", "bad_crc", "not_data")

_BODY = struct.Struct("<hhhB")  # three channels, counter | status << 4 (the CRC follows)
_CHANNELS = (("fx", "fy", "fz"), ("tx", "ty", "tz"))


class FrameError(ValueError):
    """A frame the sensor cannot have sent; ``kind`` is one of :data:`FRAME_ERRORS`."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


class Frame(NamedTuple):
    """One decoded frame."""

    #: :data:`~iaac.can.layout.FORCE` or :data:`~iaac.can.layout.TORQUE`.
    frame: int
    #: Fx, Fy, Fz in N, or Tx, Ty, Tz in N·m (sensor frame).
    values: tuple[float, float, float]
    #: Sequence counter, 0…15.
    counter: int
    #: Status bits, 0…15 (0 = valid).
    status: int


def crc(arbitration_id: int, body: bytes) -> int:
    """CRC-8/SAE-J1850 over the identifier (2 bytes, little-endian) and ``body`` (bytes 0–6)."""
    return crc8.sae_j1850(arbitration_id.to_bytes(2, "little") + body)


def encode(
    layout: FrameLayout, frame: int, values: Sequence[float], counter: int, status: int = 0
) -> bytes:
    """The 8 data bytes of ``frame`` (FORCE or TORQUE) carrying ``values`` (3, in N or N·m).

    A value beyond the range is sent clipped, with :data:`STATUS_OVERRANGE` set.

    Raises:
        ValueError: a value that is not finite (naming the channel), a counter outside 0…15, a
            status outside 0…15, not three values, a frame index other than FORCE or TORQUE.
    """
    if frame not in (FORCE, TORQUE):
        raise ValueError(f"frame = {frame!r} is invalid; allowed: FORCE (0) or TORQUE (1)")
    if len(values) != 3:
        raise ValueError(
            f"values must have 3 channels ({', '.join(_CHANNELS[frame])}), got {len(values)}"
        )
    if not (isinstance(counter, int) and 0 <= counter < COUNTER_MODULO):
        raise ValueError(
            f"counter = {counter!r} is out of range; allowed: 0 to {COUNTER_MODULO - 1}"
        )
    if not (isinstance(status, int) and 0 <= status <= 0xF):
        raise ValueError(f"status = {status!r} is out of range; allowed: 0 to 15 (4 bits)")
    res = layout.resolution(frame)
    counts = []
    for name, v in zip(_CHANNELS[frame], values, strict=True):
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"{name} = {x!r} cannot be sent; allowed: a finite number")
        n = round(x / res)
        if abs(n) > MAX_COUNT:
            n = MAX_COUNT if n > 0 else -MAX_COUNT
            status |= STATUS_OVERRANGE
        counts.append(n)
    body = _BODY.pack(counts[0], counts[1], counts[2], counter | status << 4)
    return body + bytes((crc(layout.ids[frame], body),))


def encode_sample(
    layout: FrameLayout, wrench: Sequence[float], counter: int, status: int = 0
) -> tuple[bytes, bytes]:
    """The force frame's and the torque frame's data for one wrench (Fx … Tz)."""
    if len(wrench) != 6:
        raise ValueError(
            f"wrench must have 6 components (fx, fy, fz, tx, ty, tz), got {len(wrench)}"
        )
    return (
        encode(layout, FORCE, wrench[:3], counter, status),
        encode(layout, TORQUE, wrench[3:], counter, status),
    )


def decode(
    layout: FrameLayout,
    arbitration_id: int,
    data: bytes | bytearray,
    *,
    is_extended_id: bool = False,
    is_remote_frame: bool = False,
    is_error_frame: bool = False,
) -> Frame:
    """The :class:`Frame` a received CAN frame carries.

    Raises:
        FrameError: see :data:`FRAME_ERRORS` (the message names the identifier and what is
            wrong).
    """
    if is_error_frame or is_remote_frame:
        what = "an error frame" if is_error_frame else "a remote frame"
        raise FrameError("not_data", f"{what} on 0x{arbitration_id:X}; allowed: data frames")
    frame = None if is_extended_id else layout.frame_of(arbitration_id)
    if frame is None:
        width = 8 if is_extended_id else 3
        raise FrameError(
            "unknown_id",
            f"identifier 0x{arbitration_id:0{width}X}"
            f"{' (extended)' if is_extended_id else ''} is not the sensor's; "
            f"allowed: 0x{layout.ids[0]:03X} or 0x{layout.ids[1]:03X}",
        )
    if len(data) != DLC:
        raise FrameError(
            "wrong_length", f"0x{arbitration_id:03X} has {len(data)} data bytes; allowed: {DLC}"
        )
    body = bytes(data[:7])
    if crc(arbitration_id, body) != data[7]:
        raise FrameError(
            "bad_crc",
            f"0x{arbitration_id:03X}: CRC 0x{data[7]:02X} does not "
            f"match the payload (0x{crc(arbitration_id, body):02X})",
        )
    a, b, c, cs = _BODY.unpack(body)
    res = layout.resolution(frame)
    return Frame(frame, (a * res, b * res, c * res), cs & 0xF, cs >> 4)
