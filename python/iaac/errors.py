"""Every exception iaac raises on purpose, in one place. Each message is one line that names
what was refused (the key, the argument, the path), the value and what is allowed.

- :class:`ConfigError` — a refused run configuration; created in Rust (the schema's own
  refusals) and raised from Python alike, with ``key``, ``value``, ``allowed`` and ``unstable``.
- :class:`EngineError` — the engine refused or failed; created in Rust, raised by the binding.
- :class:`EngineUnavailable` — this build has no engine.
- :class:`RealtimeRefused` — the kernel refused a real-time option of the emulator's serving
  thread (``iaac sim --fifo``/``--cpu``), with ``option``; created in Rust, an :class:`OSError`.
- :class:`UnsafeSocketError` — a control socket another user could hold.
- :class:`ApiError` — a refused control request, with its reply ``code``.
- :class:`CanSourceError` — the CAN force source could not be opened.
- :class:`RunRefused` — ``iaac run`` refused before it opened the bus (a path that cannot be
  written, a socket another daemon serves, an engine that refuses the configuration).
- :class:`RunFailed` — the run could not be had, or ended without a stop the engine reported
  (the bus did not come up, the CAN source failed); the telemetry file says so too.

The command line maps them to one line on stderr and an exit status (``iaac._cli.exits``).
"""

from __future__ import annotations

from iaac._core import ConfigError, EngineError, RealtimeRefused

__all__ = [
    "ApiError",
    "CanSourceError",
    "ConfigError",
    "EngineError",
    "EngineUnavailable",
    "RealtimeRefused",
    "RunFailed",
    "RunRefused",
    "UnsafeSocketError",
]


class EngineUnavailable(EngineError):
    """This build of iaac has no native engine binding."""


class UnsafeSocketError(OSError):
    """A control socket, or its directory, that another user could hold: refused by ``iaac run``
    and ``iaac ctl`` alike. The message is one line naming the path, what was found there and
    what is required."""


class ApiError(Exception):
    """A refused control request: ``code`` (one of ``iaac.run.api.ERROR_CODES``) and the
    message."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        super().__init__(message)


class CanSourceError(RuntimeError):
    """The CAN force source could not be started (the bus, the log or the emulated sensor)."""


class RunRefused(Exception):
    """``iaac run`` refused before it opened the bus: nothing was started, nothing moved. The
    message is one line naming the path, key or option, the value and what is allowed."""


class RunFailed(RuntimeError):
    """The run could not be had (the bus did not come up, the CAN source failed) or ended
    without a stop the engine reported; the telemetry file, when there is one, records it."""
