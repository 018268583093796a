"""The CAN force source of a run: the bus, its Notifier with the reader and the logger, and — with
the emulated arm — the sensor emulator in-process.

:class:`CanForceSource` is what the supervisor starts before the engine and stops after it::

    src = CanForceSource(config.force_sensor, sink=engine.publish_force,
                         world=engine, log="run.asc")   # world: only with the emulated arm
    src.start()
    ...                                                 # the run
    src.stop()
    src.summary()                                       # frames, bad frames by kind, the log

The reader's bus is opened with ``can.Bus(interface, channel, bitrate)``; the emulator, when
there is one, opens a second bus on the same interface and channel (python-can's ``virtual``
interface connects the buses of one process that share a channel name).

While it runs, the interpreter's thread switch interval is lowered to :data:`SWITCH_INTERVAL`
(from 5 ms): the reader and the emulator are Python threads, and a thread that holds the GIL —
the supervisor's drain encoding telemetry — would otherwise keep a frame waiting up to 5 ms,
which is the sample's age in the cycle. For the same reason the Notifier's and the emulated
sensor's threads run at a raised priority where that is allowed (:mod:`iaac.can.priority`).
"""

from __future__ import annotations

import contextlib
import sys
from typing import Any

import can

from iaac.can.layout import FrameLayout
from iaac.can.log import SensorLog, open_log
from iaac.can.reader import SensorReader, Sink
from iaac.emulate.can import EmulatorStats, Fault, SensorEmulator, WorldSource
from iaac.errors import CanSourceError

__all__ = ["SWITCH_INTERVAL", "CanForceSource", "CanSourceError", "open_bus"]

#: The interpreter's thread switch interval while a CAN source runs, s.
SWITCH_INTERVAL = 0.0005


def open_bus(
    interface: str, channel: str | int, bitrate: int, only: tuple[int, ...] | None = None
) -> can.BusABC:
    """``can.Bus(interface=..., channel=..., bitrate=...)``; with ``only``, acceptance filters
    for those 11-bit identifiers (python-can sets them in the adapter where it has filters and
    applies them itself otherwise).

    Raises:
        CanSourceError: python-can could not open it (the interface's driver is missing, the
            channel does not exist, …), naming the interface and channel.
    """
    filters = (
        None
        if only is None
        else [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in only]
    )
    try:
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate, can_filters=filters)
    except (can.CanError, OSError, ImportError, ValueError) as exc:
        raise CanSourceError(
            f"force_sensor.interface = {interface!r}, channel = {channel!r}: python-can could "
            f"not open the bus: {exc}"
        ) from exc


class CanForceSource:
    """The reader (and logger, and emulator) of one run.

    Args:
        config: the run's ``force_sensor`` table (:attr:`iaac.run.config.Config.force_sensor`).
        sink: ``publish_force(wrench, stamp, seq, status)``.
        world: an object with ``world_wrench()`` (the engine on the emulated arm, the ``iaac
            sim`` emulator): an emulator sends its force; None: a real sensor on the bus.
        log: the ASC/BLF file to record the traffic in (None: none).
    """

    def __init__(
        self, config: Any, sink: Sink, world: Any | None = None, log: str | None = None
    ) -> None:
        self.config = config
        self.layout = FrameLayout(config.base_id)
        self.reader = SensorReader(sink, self.layout, config.max_bad_frames, favour_thread=True)
        self._world = world
        self.log = log
        self.emulator: SensorEmulator | None = None
        self._buses: list[can.BusABC] = []
        self._notifier: can.Notifier | None = None
        self._log_writer: SensorLog | None = None
        self._switch: float | None = None  # the interval to restore

    def start(self) -> CanForceSource:
        """Open the bus(es) and the log, start the Notifier, then the emulator; returns self.

        Raises:
            CanSourceError: nothing is left open then.
        """
        c = self.config
        try:
            bus = open_bus(
                c.interface, c.channel, c.bitrate, self.layout.ids if c.shared_bus else None
            )
            self._buses.append(bus)
            listeners: list[can.Listener] = [self.reader]
            if self.log:
                try:
                    self._log_writer = open_log(self.log)
                except (OSError, ValueError) as exc:
                    raise CanSourceError(f"force_sensor.log = {self.log!r}: {exc}") from exc
                listeners.append(self._log_writer)
            if self._world is not None:
                sensor_bus = open_bus(c.interface, c.channel, c.bitrate)
                self._buses.append(sensor_bus)
                faults = [Fault(f.kind, f.at, f.count) for f in c.faults]
                self.emulator = SensorEmulator(
                    sensor_bus,
                    WorldSource(self._world),
                    self.layout,
                    c.rate_hz,
                    c.noise,
                    c.seed,
                    faults,
                )
            self._switch = sys.getswitchinterval()
            sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL))
            # Listeners in this order: the sample is published before the frame is logged.
            self._notifier = can.Notifier(bus, listeners, timeout=0.05)
            if self.emulator is not None:
                self.emulator.start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop the emulator, the Notifier (which closes the log) and the buses. Idempotent."""
        if self.emulator is not None:
            self.emulator.stop()
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        elif self._log_writer is not None:
            self._log_writer.stop()
        while self._buses:
            with contextlib.suppress(Exception):
                self._buses.pop().shutdown()
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None

    def emulator_stats(self) -> EmulatorStats | None:
        """The emulator's counters (None without one)."""
        return None if self.emulator is None else self.emulator.stats

    def summary(self) -> dict[str, Any]:
        """What the run's CAN side did (the summary's ``force_sensor``, less the ages)."""
        c = self.config
        out: dict[str, Any] = {
            "source": "can",
            "interface": c.interface,
            "channel": c.channel,
            "base_id": f"0x{c.base_id:03X}",
            "shared_bus": c.shared_bus,
            "reader": self.reader.stats().to_dict(),
            "errors": list(self.reader.errors),
            "log": self.log,
        }
        if self._log_writer is not None:
            w = self._log_writer
            out["log_frames"] = {"written": w.written, "dropped": w.dropped}
            if w.error is not None:
                out["log_error"] = w.error
        e = self.emulator_stats()
        if e is not None:
            out["emulator"] = dict(e.__dict__)
        return out
