"""SIGINT and SIGTERM, latched from the moment a command installs the latch: the first signal is
kept and every registered event is set, so a signal during start-up, bring-up, the run or the
stop is seen by whoever looks next and becomes a clean stop — never the interpreter's default
(KeyboardInterrupt in the middle of a call, or death by SIGTERM)."""

from __future__ import annotations

import signal
import threading
from types import FrameType

__all__ = ["SIGNALS", "SignalLatch"]

#: The signals a run stops cleanly on.
SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)


class SignalLatch:
    """The first of :data:`SIGNALS` since :meth:`install`."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._events: list[threading.Event] = []
        self._old: dict[int, object] = {}

    @property
    def name(self) -> str | None:
        """The signal's name (``SIGTERM``), or None before one came."""
        return None if self.signum is None else signal.Signals(self.signum).name

    def install(self) -> SignalLatch:
        """Takes SIGINT and SIGTERM over (on the main thread; elsewhere Python allows no
        handler, and the latch only reports what :meth:`catch` is told)."""
        if threading.current_thread() is threading.main_thread() and not self._old:
            self._old = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        return self

    def restore(self) -> None:
        """Gives the signals back to the handlers :meth:`install` found."""
        for s, handler in self._old.items():
            signal.signal(s, handler)  # type: ignore[arg-type]  # what signal.signal returned
        self._old = {}

    def wake(self, event: threading.Event) -> None:
        """Sets ``event`` when a signal comes (at once if one came already)."""
        self._events.append(event)
        if self.signum is not None:
            event.set()

    def catch(self, signum: int) -> None:
        """Latches ``signum`` as a handler would."""
        if self.signum is None:
            self.signum = signum
        for event in self._events:
            event.set()

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.catch(signum)
