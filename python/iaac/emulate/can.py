"""The CAN F/T sensor emulator: the emulated world's contact force sent as the sensor's frames.

:class:`SensorEmulator` runs a thread that, every ``1 / rate_hz`` seconds (absolute deadlines on
CLOCK_MONOTONIC; a period that is overrun is skipped, as a sensor's oscillator does not wait),
reads the newest wrench of its source, adds seeded uniform noise of ±``noise`` N to the forces,
and sends the two frames of :mod:`iaac.can.layout` with the next counter value.

The source is a callable returning ``(time, wrench)`` or None: ``world_wrench`` of the in-process
engine or of the ``iaac sim`` emulator object (:class:`WorldSource`), or a force profile
(:class:`ProfileSource`). Before the emulated world's first step it has no contact to report, and
the sensor reads zero (plus its noise), as a real one in free air.

Faults, on demand (:meth:`SensorEmulator.inject`) or scripted (:class:`Fault` ``at`` seconds
after the start):

- ``drop``: the next ``count`` frames are not sent;
- ``stale``: the next ``count`` samples repeat the last one sent, counter included (a frozen
  firmware); then the counter goes on from where it stopped;
- ``garble``: the next ``count`` frames have one payload bit flipped after the CRC was computed;
- ``bus_off``: the sensor leaves the bus and sends nothing more (``count`` ignored) until
  :meth:`SensorEmulator.recover`.
"""

from __future__ import annotations

import math
import random
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import can

from iaac._core import CAN_FAULT_KINDS
from iaac.can.codec import encode_sample
from iaac.can.layout import COUNTER_MODULO, FrameLayout
from iaac.can.priority import favour_this_thread

__all__ = [
    "FAULT_KINDS",
    "EmulatorStats",
    "Fault",
    "ProfileSource",
    "SensorEmulator",
    "WorldSource",
    "parse_fault",
]

#: Kinds of injected fault (the configuration's ``force_sensor.faults`` kinds).
FAULT_KINDS: tuple[str, ...] = tuple(CAN_FAULT_KINDS)
#: ``source() -> (time_s, wrench) | None``.
Source = Callable[[], "tuple[float, Sequence[float]] | None"]


@dataclass(frozen=True)
class Fault:
    """A fault of kind :data:`FAULT_KINDS` at ``at`` seconds after the emulator started, for
    ``count`` frames (``drop``, ``garble``) or samples (``stale``)."""

    kind: str
    at: float = 0.0
    count: int = 1

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(
                f"kind = {self.kind!r} is invalid; allowed: one of "
                + ", ".join(repr(k) for k in FAULT_KINDS)
            )
        if not (math.isfinite(self.at) and self.at >= 0.0):
            raise ValueError(f"at = {self.at!r} is out of range; allowed: >= 0 s")
        if (
            isinstance(self.count, bool)
            or not isinstance(self.count, int)
            or not (1 <= self.count <= 10_000_000)
        ):
            raise ValueError(
                f"count = {self.count!r} is out of range; allowed: an integer in [1, 10000000]"
            )


def parse_fault(text: str) -> Fault:
    """``KIND@AT[:COUNT]`` (``garble@2.5:20``, ``bus_off@3``) as a :class:`Fault`.

    Raises:
        ValueError: naming the part that is wrong and what is allowed.
    """
    kind, sep, rest = text.partition("@")
    if not sep:
        raise ValueError(
            f"{text!r} is invalid; allowed: KIND@AT[:COUNT], KIND one of "
            + ", ".join(FAULT_KINDS)
            + " (e.g. garble@2.5:20)"
        )
    at_s, _, count_s = rest.partition(":")
    try:
        at = float(at_s)
    except ValueError:
        raise ValueError(f"{text!r}: AT = {at_s!r} is not a number of seconds") from None
    try:
        count = int(count_s) if count_s else 1
    except ValueError:
        raise ValueError(f"{text!r}: COUNT = {count_s!r} is not an integer") from None
    return Fault(kind.strip(), at, count)


class WorldSource:
    """The emulated world's contact wrench: ``owner.world_wrench()`` (the engine's or the ``iaac
    sim`` emulator's) as ``(time, wrench)``; zero force before the world's first step."""

    def __init__(self, owner: Any) -> None:
        self._read = owner.world_wrench

    def __call__(self) -> tuple[float, Sequence[float]] | None:
        got = self._read()
        if got is None:
            return None
        t, wrench = got
        return float(t), [float(v) for v in wrench]


class ProfileSource:
    """A scripted wrench: ``profile(t)`` (an :class:`iaac.Profile`, t in s since the first call)
    on one axis (0 = fx … 5 = tz), zero on the others."""

    def __init__(self, profile: Any, axis: int = 2) -> None:
        if not 0 <= axis <= 5:
            raise ValueError(f"axis = {axis!r} is out of range; allowed: 0 (fx) to 5 (tz)")
        self._profile = profile
        self._axis = axis
        self._t0: float | None = None

    def __call__(self) -> tuple[float, Sequence[float]]:
        now = time.monotonic()
        if self._t0 is None:
            self._t0 = now
        wrench = [0.0] * 6
        wrench[self._axis] = float(self._profile.eval(now - self._t0))
        return now, wrench


@dataclass
class EmulatorStats:
    """What the emulator did."""

    samples: int = 0
    frames_sent: int = 0
    dropped: int = 0
    stale: int = 0
    garbled: int = 0
    bus_off: bool = False
    #: bus.send failures (a full transmit queue, an adapter error), each a frame not sent.
    send_errors: int = 0
    #: Periods skipped because the thread woke too late.
    overruns: int = 0


class SensorEmulator:
    """Sends ``source``'s wrench as the sensor's frames on ``bus`` (see the module docs).

    Args:
        bus: an open python-can bus (the emulator sends; it does not close it).
        source: ``() -> (time, wrench) | None``.
        layout: the identifiers.
        rate_hz: samples per second (two frames each).
        noise: uniform noise on Fx, Fy, Fz, ± N (torques are sent as they are).
        seed: of the noise and of the garbling.
        faults: scripted faults.
    """

    def __init__(
        self,
        bus: can.BusABC,
        source: Source,
        layout: FrameLayout | None = None,
        rate_hz: float = 1000.0,
        noise: float = 0.0,
        seed: int = 0,
        faults: Sequence[Fault] = (),
    ) -> None:
        if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= 10_000.0):
            raise ValueError(f"rate_hz = {rate_hz!r} is out of range; allowed: (0, 10000] Hz")
        if not (math.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"noise = {noise!r} is out of range; allowed: >= 0 N")
        self._bus = bus
        self._source = source
        self.layout = layout or FrameLayout()
        self.rate_hz = float(rate_hz)
        self.noise = float(noise)
        self._rng = random.Random(seed)
        self._script = sorted(faults, key=lambda f: f.at)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._counter = 0
        self._last: tuple[bytes, bytes] | None = None
        self._drop = self._stale = self._garble = 0
        self._bus_off = False
        self.stats = EmulatorStats()
        self.started_at: float | None = None

    # ---- control ---------------------------------------------------------------------------

    def start(self) -> SensorEmulator:
        """Start sending (a thread); returns self."""
        if self._thread is not None:
            raise RuntimeError("the emulator is already started")
        self.started_at = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="iaac-can-sensor", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> EmulatorStats:
        """Stop sending (within one period); the counters. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        return self.stats

    def inject(self, kind: str, count: int = 1) -> None:
        """Inject a fault now (:data:`FAULT_KINDS`)."""
        f = Fault(kind, 0.0, count)
        with self._lock:
            if f.kind == "drop":
                self._drop += f.count
            elif f.kind == "stale":
                self._stale += f.count
            elif f.kind == "garble":
                self._garble += f.count
            else:
                self._bus_off = True
                self.stats.bus_off = True

    def recover(self) -> None:
        """Back on the bus after ``bus_off``."""
        with self._lock:
            self._bus_off = False
            self.stats.bus_off = False

    # ---- the thread ------------------------------------------------------------------------

    def _run(self) -> None:
        favour_this_thread()  # a late sample is an old sample
        period = 1.0 / self.rate_hz
        t0 = self.started_at or time.monotonic()
        k = 0
        while True:
            wait = t0 + k * period - time.monotonic()
            if wait > 0:
                # clock_nanosleep: on a busy machine it wakes closer to the deadline than a
                # timed wait on the stop event does. A stop is seen within a period.
                time.sleep(wait)
            if self._stop.is_set():
                return
            now = time.monotonic()
            while self._script and self._script[0].at <= now - t0:
                f = self._script.pop(0)
                self.inject(f.kind, f.count)
            self.step()
            nxt = math.floor((now - t0) / period) + 1
            if nxt > k + 1:
                self.stats.overruns += nxt - k - 1
            k = max(k + 1, nxt)

    def step(self) -> None:
        """Send one sample now, faults applied (the thread does every period; a test or a
        caller with its own clock may call it without :meth:`start`)."""
        with self._lock:
            if self._bus_off:
                return
            if self._stale and self._last is not None:
                self._stale -= 1
                self.stats.stale += 1
                frames = self._last
            else:
                frames = self._fresh()
            self.stats.samples += 1
            for arbitration_id, data in zip(self.layout.ids, frames, strict=True):
                self._send(arbitration_id, data)

    def _fresh(self) -> tuple[bytes, bytes]:
        got = self._source()
        wrench = [0.0] * 6 if got is None else list(got[1])
        if self.noise:
            for i in range(3):
                wrench[i] += self._rng.uniform(-self.noise, self.noise)
        frames = encode_sample(self.layout, wrench, self._counter)
        self._counter = (self._counter + 1) % COUNTER_MODULO
        self._last = frames
        return frames

    def _send(self, arbitration_id: int, data: bytes) -> None:
        if self._drop:
            self._drop -= 1
            self.stats.dropped += 1
            return
        if self._garble:
            self._garble -= 1
            self.stats.garbled += 1
            bit = self._rng.randrange(56)  # a payload bit (bytes 0–6), not the CRC itself
            buf = bytearray(data)
            buf[bit // 8] ^= 1 << (bit % 8)
            data = bytes(buf)
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        try:
            self._bus.send(msg)
        except can.CanError:
            self.stats.send_errors += 1
            return
        self.stats.frames_sent += 1
