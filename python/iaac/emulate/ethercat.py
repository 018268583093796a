"""The emulated EtherCAT line (ecat-sim) as a Python handle.

:class:`Emulator` serves the arm of the paper — seven CiA 402 drives and the six-axis F/T
sensor, over a surface — or any line a TOML configuration describes (``docs/ecat-sim.md``), on a
raw Linux interface or on EtherCAT over UDP (port 34980). Frames are answered by a native thread
that never takes the GIL, so a MainDevice in the same process that holds the GIL while it waits
(pysoem's ``config_init``) is still served::

    with Emulator(udp="127.0.0.1:34980") as emu:
        ...                      # point a master at it
        print(emu.stats())       # Stats(frames_in=..., frames_out=..., malformed=0, lost=0,
                                 #       oversized=0, send_failed=0)

Configuration errors raise :class:`ValueError` naming the key (``world.ke``,
``faults.event[2].device``, ...); an interface or address that cannot be opened raises
:class:`OSError` from :meth:`Emulator.start`. Nothing a frame carries stops serving: a frame too
long to be an EtherCAT frame, or a reply the socket cannot send back to the frame's source, is
dropped and counted (:attr:`Stats.oversized`, :attr:`Stats.send_failed`); only the socket or
the pcap failing ends it, and :meth:`Emulator.stop` then raises that :class:`OSError`.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from iaac import _core

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray


class Stats(NamedTuple):
    """Frame counters of a serving emulator."""

    #: EtherCAT frames received (requests; the emulator's own replies are not counted).
    frames_in: int
    #: Replies sent.
    frames_out: int
    #: Frames refused as malformed (no reply, as from a real ESC).
    malformed: int
    #: Frames lost to injected faults (``drop_rate``, ``link_down``).
    lost: int
    #: Frames longer than an EtherCAT frame can be (over UDP a payload over 1514 bytes), dropped
    #: unprocessed: no reply, not in the pcap.
    oversized: int = 0
    #: Replies the socket refused to send (a source no reply can reach: port 0, a broadcast
    #: address), dropped: the frame went through the line, serving goes on.
    send_failed: int = 0


class Emulator:
    """An emulated EtherCAT line served on one endpoint.

    Args:
        iface: serve raw Ethernet (EtherType 0x88A4) on this interface (needs CAP_NET_RAW).
        udp: serve EtherCAT over UDP on ``host:port`` (port 0 picks a free one).
        config: path of a TOML configuration; ``config_text``: the TOML itself; neither: the arm.
        pcap: record every frame in and out to this pcap file.
        fifo_priority: run the serving thread at SCHED_FIFO with this priority
            (:data:`iaac._core.MIN_FIFO_PRIORITY` to :data:`iaac._core.MAX_FIFO_PRIORITY`) and
            the process's memory locked (``mlockall``), so a real-time master can be tested
            against it on a busy host.
        cpu: pin the serving thread to this CPU.

    Exactly one of ``iface`` and ``udp``. The configuration and the real-time options' ranges
    are validated here; whether the kernel grants them at :meth:`start`, before any socket is
    opened (:class:`iaac.errors.RealtimeRefused`, an :class:`OSError`, when not).
    """

    def __init__(
        self,
        *,
        iface: str | None = None,
        udp: str | None = None,
        config: str | None = None,
        config_text: str | None = None,
        pcap: str | None = None,
        fifo_priority: int | None = None,
        cpu: int | None = None,
    ) -> None:
        self._inner = _core.Emulator(
            iface=iface,
            udp=udp,
            config=None if config is None else str(config),
            config_text=config_text,
            pcap=None if pcap is None else str(pcap),
            fifo_priority=fifo_priority,
            cpu=cpu,
        )

    def start(self) -> Emulator:
        """Bind the endpoint and start serving; returns self."""
        self._inner.start()
        return self

    def stop(self) -> Stats:
        """Stop serving (within 100 ms), flush the pcap; the final counters. Idempotent."""
        return Stats(**self._inner.stop())

    def stats(self) -> Stats:
        """The counters so far (of the last run once stopped)."""
        return Stats(**self._inner.stats())

    def wait(self, timeout: float | None = None) -> bool:
        """Block (GIL released, signals handled every 50 ms) until serving ends or ``timeout``
        seconds pass; whether it has ended. SIGINT raises :class:`KeyboardInterrupt` here."""
        return self._inner.wait(timeout)

    @property
    def running(self) -> bool:
        """Whether the line is being served."""
        return self._inner.running

    @property
    def udp_address(self) -> str | None:
        """``host:port`` actually bound when serving on UDP, else None."""
        return self._inner.udp_address

    @property
    def devices(self) -> int:
        """Number of SubDevices on the line."""
        return self._inner.devices

    def world_wrench(self) -> tuple[float, NDArray[np.float64]] | None:
        """The emulated world's newest contact wrench (F/T sensor frame, N and N·m,
        noise-free) as ``(stamp, wrench)``, ``stamp`` in seconds on CLOCK_MONOTONIC
        (``time.monotonic()``), written each time a frame moved the world; None before the
        first frame (the last one after :meth:`stop`). What a CAN sensor emulated beside the
        line publishes as its measurement."""
        return self._inner.world_wrench()

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


#: One object of a device's dictionary: ``(index, name, data_type, object_code, entries)``, each
#: entry ``(subindex, name, data_type, bit_length, access)``.
ObjectListing = tuple[int, str, int, int, list[tuple[int, str, int, int, int]]]


def dictionaries() -> dict[int, list[ObjectListing]]:
    """The object dictionary of each device type of the emulated arm, by product code: what the
    devices serve by SDO Information and the ESI file lists."""
    return _core.emulator_dictionaries()


def write_esi(directory: str | Path) -> Path:
    """Write the emulated arm's ESI file (ETG.2000) into ``directory``; returns its path.

    Raises :class:`ValueError` (one line naming the directory) when it does not exist, is not a
    directory or cannot be written.
    """
    return Path(_core.write_esi(str(directory)))
