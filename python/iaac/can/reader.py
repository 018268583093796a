"""The supervisor's CAN reader: a python-can :class:`can.Listener` that turns the sensor's frames
into samples for the cycle.

:class:`SensorReader` runs in the :class:`can.Notifier`'s thread. For each frame it

1. decodes it (:func:`iaac.can.codec.decode`: identifier, length, CRC) — a frame that fails is a
   bad frame of that kind;
2. pairs it: a sample is the force frame followed by the torque frame with the same counter —
   a force frame not followed by its torque frame, or a torque frame without its force frame, is
   ``unpaired``;
3. checks the counter against the last sample's: the same value again is ``stale`` (the sample is
   not used), a step of more than one means samples are missing: ``gap`` counts each;
4. converts the force frame's timestamp (python-can stamps frames on the system clock,
   ``time.time()``) to ``CLOCK_MONOTONIC``, the clock the cycle judges a sample's age on;
5. hands the sample to the sink — ``Engine.publish_force(wrench, stamp, seq, status)`` — with an
   unwrapped sequence number and the sensor's status.

Bad frames in a row (no good sample between them; a gap counts its missing samples) beyond
``max_bad_frames`` latch the link fault: from then on every sample is published with
:data:`~iaac.can.layout.STATUS_LINK_FAULT` set, the first one at once (the last good wrench, or
zeros, with the bad frame's stamp), so the cycle stops on its sensor-status fault even if no good
frame ever follows. The reader never raises into the Notifier's thread: an exception of its own or
of the sink is counted (``internal``, ``sink``) with its message kept in
:attr:`SensorReader.errors`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can

from iaac.can.codec import FRAME_ERRORS, Frame, FrameError, decode
from iaac.can.layout import COUNTER_MODULO, FORCE, STATUS_LINK_FAULT, FrameLayout
from iaac.can.priority import favour_this_thread

__all__ = ["BAD_KINDS", "ERROR_KINDS", "ReaderStats", "SensorReader", "Sink", "to_monotonic"]

#: Kinds of bad frame, as counted (the codec's, then the reader's own).
BAD_KINDS: tuple[str, ...] = (*FRAME_ERRORS, "unpaired", "stale", "gap")
#: Kinds of failure that are not the bus's: the reader's own exception, the sink's, an error
#: python-can raised while receiving.
ERROR_KINDS: tuple[str, ...] = ("internal", "sink", "bus")
#: ``sink(wrench, stamp, seq, status)``: wrench 6 floats (N, N·m, sensor frame), stamp s on
#: CLOCK_MONOTONIC, seq the sample's unwrapped sequence number, status 0 when valid.
Sink = Callable[[Sequence[float], float, int, int], Any]
#: Messages of failures kept (the newest).
_KEEP_ERRORS = 10


def to_monotonic(timestamp: float) -> float:
    """A frame's python-can timestamp (s on the system clock) as CLOCK_MONOTONIC seconds.

    The frame's age is measured on the system clock at once and subtracted from the monotonic
    now, so a step of the system clock between frames does not move the result; a timestamp in
    the future (an adapter clock ahead of the system's) counts as received now."""
    age = time.time() - timestamp
    return time.monotonic() - max(age, 0.0)


@dataclass
class ReaderStats:
    """What the reader has seen (a snapshot: :meth:`SensorReader.stats`)."""

    #: Frames received (good and bad).
    frames: int = 0
    #: Samples handed to the sink.
    samples: int = 0
    #: Bad frames by kind (:data:`BAD_KINDS`; ``gap`` counts missing samples).
    bad: dict[str, int] = field(default_factory=lambda: dict.fromkeys(BAD_KINDS, 0))
    #: Failures that are not the bus's (:data:`ERROR_KINDS`).
    errors: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ERROR_KINDS, 0))
    #: Whether the link fault is latched, and why (the kind that tipped it).
    link_fault: bool = False
    link_fault_kind: str | None = None
    #: Frame time → publish, s (the newest sample's): the reader's own latency.
    last_latency: float = 0.0

    @property
    def bad_total(self) -> int:
        """All bad frames."""
        return sum(self.bad.values())

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the summary's ``force_sensor.reader``)."""
        return {
            "frames": self.frames,
            "samples": self.samples,
            "bad": dict(self.bad),
            "bad_total": self.bad_total,
            "errors": dict(self.errors),
            "link_fault": self.link_fault,
            "link_fault_kind": self.link_fault_kind,
        }


class SensorReader(can.Listener):
    """Pairs, checks and publishes the sensor's samples (see the module docs).

    Args:
        sink: where each sample goes (``Engine.publish_force``).
        layout: the sensor's identifiers.
        max_bad_frames: bad frames in a row tolerated; one more latches the link fault.
        clock: frame timestamp → CLOCK_MONOTONIC seconds (:func:`to_monotonic`; a replay passes
            its own).
        favour_thread: raise the priority of the thread that delivers the first frame (the
            Notifier's; :func:`iaac.can.priority.favour_this_thread`).
    """

    def __init__(
        self,
        sink: Sink,
        layout: FrameLayout | None = None,
        max_bad_frames: int = 3,
        clock: Callable[[float], float] = to_monotonic,
        favour_thread: bool = False,
    ) -> None:
        self._sink = sink
        self.layout = layout or FrameLayout()
        self.max_bad_frames = int(max_bad_frames)
        self._clock = clock
        self._favour = favour_thread
        self._lock = threading.Lock()  # stats snapshots vs the Notifier thread; never the cycle
        self._stats = ReaderStats()
        self._pending: tuple[Frame, float] | None = None  # a force frame waiting for its torques
        self._last_counter: int | None = None
        self._seq = 0
        self._in_row = 0
        self._last_wrench: tuple[float, ...] = (0.0,) * 6
        self._last_status = 0
        #: The newest failure messages (``"kind: message"``), oldest first.
        self.errors: list[str] = []

    # ---- the Listener interface (the Notifier's thread) ------------------------------------

    def on_message_received(self, msg: can.Message) -> None:
        """One frame from the bus. Never raises."""
        try:
            if self._favour:
                self._favour = False
                favour_this_thread()
            with self._lock:
                self._stats.frames += 1
                self._frame(msg)
        except Exception as exc:  # noqa: BLE001 — counted, never into the Notifier's thread
            self._error("internal", exc)

    def on_error(self, exc: Exception) -> None:
        """python-can failed to receive (an adapter error, a bus-off report). Counted; the
        Notifier goes on receiving. Pauses a millisecond so that an adapter that fails at
        every call does not spin a core."""
        self._error("bus", exc)
        time.sleep(0.001)

    def stop(self) -> None:
        """The Notifier stopped (nothing to flush)."""

    # ---- state -----------------------------------------------------------------------------

    def stats(self) -> ReaderStats:
        """A snapshot of the counters."""
        with self._lock:
            s = self._stats
            return ReaderStats(
                s.frames,
                s.samples,
                dict(s.bad),
                dict(s.errors),
                s.link_fault,
                s.link_fault_kind,
                s.last_latency,
            )

    # ---- the work (under the lock) ---------------------------------------------------------

    def _error(self, kind: str, exc: BaseException) -> None:
        try:
            with self._lock:
                self._note(kind, exc)
        except Exception:  # noqa: BLE001 — the last resort must not raise either
            pass

    def _note(self, kind: str, exc: BaseException) -> None:
        self._stats.errors[kind] += 1
        self.errors.append(f"{kind}: {type(exc).__name__}: {exc}")
        del self.errors[:-_KEEP_ERRORS]

    def _bad(self, kind: str, stamp: float | None, count: int = 1) -> None:
        self._stats.bad[kind] += count
        self._in_row += count
        if self._in_row > self.max_bad_frames and not self._stats.link_fault:
            self._stats.link_fault = True
            self._stats.link_fault_kind = kind
            # Publish the fault now: the sensor may never send a good frame again.
            self._seq += 1
            self._publish(
                self._last_wrench, time.monotonic() if stamp is None else stamp, self._last_status
            )

    def _frame(self, msg: can.Message) -> None:
        try:
            frame = decode(
                self.layout,
                msg.arbitration_id,
                msg.data,
                is_extended_id=msg.is_extended_id,
                is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame,
            )
        except FrameError as exc:
            self._bad(exc.kind, self._clock(msg.timestamp))
            return
        stamp = self._clock(msg.timestamp)
        if frame.frame == FORCE:
            if self._pending is not None:
                self._bad("unpaired", stamp)  # the previous force frame lost its torques
            self._pending = (frame, stamp)
            return
        pending, self._pending = self._pending, None
        if pending is None or pending[0].counter != frame.counter:
            self._bad("unpaired", stamp, 1 if pending is None else 2)
            return
        force, stamp = pending
        step = (
            1
            if self._last_counter is None
            else (frame.counter - self._last_counter) % (COUNTER_MODULO)
        )
        if step == 0:
            self._bad("stale", stamp)
            return
        if step > 1:
            self._bad("gap", stamp, step - 1)
        self._last_counter = frame.counter
        self._seq += step
        self._in_row = 0
        self._last_wrench = (*force.values, *frame.values)
        self._last_status = force.status | frame.status
        self._publish(self._last_wrench, stamp, self._last_status)

    def _publish(self, wrench: tuple[float, ...], stamp: float, status: int) -> None:
        if self._stats.link_fault:
            status |= STATUS_LINK_FAULT
        try:
            self._sink(wrench, stamp, self._seq, status)
        except Exception as exc:  # noqa: BLE001 — e.g. the engine gone at the end of a run
            self._note("sink", exc)
            return
        self._stats.samples += 1
        self._stats.last_latency = time.monotonic() - stamp
