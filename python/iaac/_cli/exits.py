"""The exit statuses of the ``iaac`` command line: one table, which README's table is checked
against, and the one place an outcome or an error becomes a status and a line on stderr."""

from __future__ import annotations

import enum
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["EXIT_TABLE", "Exit", "for_stop", "internal_error", "status_of_error"]


class Exit(enum.IntEnum):
    """An exit status of ``iaac`` (their meanings: :data:`EXIT_TABLE`)."""

    OK = 0
    NEGATIVE = 1
    USAGE = 2
    FAULT = 3
    STOPPED = 4
    INTERNAL = 70


_MEANINGS: dict[Exit, str] = {
    Exit.OK: "the task completed, or the command did what was asked",
    Exit.NEGATIVE: "the command ran and its answer is no: `analyze` found a loop unstable, the "
    "daemon refused `iaac ctl`'s request, `sim`/`sim-can` could not go on serving",
    Exit.USAGE: "refused before anything moved: a bad option, configuration, path or "
    "environment (the bus was not opened)",
    Exit.FAULT: "stopped by a fault — the bus, a device, the safety monitor, the task (the "
    "summary's `stop` says which) — or a run that could not be had",
    Exit.STOPPED: "stopped on request before the task's end: SIGINT or SIGTERM, `--duration`, "
    "`iaac ctl stop` or `shutdown` (the summary's `stop.kind`: signal, duration, "
    "commanded, shutdown)",
    Exit.INTERNAL: "an internal error: one line on stderr, the traceback in the log file it names",
}

#: (status, name, meaning) for every status, in order: what README documents.
EXIT_TABLE: tuple[tuple[int, str, str], ...] = tuple(
    (int(e), e.name.lower(), _MEANINGS[e]) for e in Exit
)


def for_stop(stop: dict[str, Any] | None) -> Exit:
    """The status of a run that ended with the stop record ``stop`` (None: the engine gave
    none, a fault)."""
    from iaac import _core

    kind = None if stop is None else stop.get("kind")
    if kind == "completed":
        return Exit.OK
    if kind in _core.REQUESTED_STOP_KINDS:
        return Exit.STOPPED
    return Exit.FAULT


def status_of_error(exc: BaseException) -> Exit | None:
    """The status of an error iaac raises on purpose (None: not one of them)."""
    from iaac import errors

    if isinstance(
        exc,
        (
            errors.ConfigError,
            errors.RunRefused,
            errors.UnsafeSocketError,
            errors.EngineUnavailable,
            errors.RealtimeRefused,
        ),
    ):
        return Exit.USAGE
    if isinstance(exc, (errors.RunFailed, errors.EngineError, errors.CanSourceError)):
        return Exit.FAULT
    return None


def internal_error(prog: str, exc: BaseException, log_dir: str | Path | None = None) -> Exit:
    """Reports an unexpected error as one line on stderr, with its traceback written to
    ``iaac-error.log`` in ``log_dir`` (else the current directory, else the temporary
    directory), and returns :attr:`Exit.INTERNAL`."""
    text = "".join(traceback.format_exception(exc))
    stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
    where = None
    for d in (log_dir, Path.cwd(), tempfile.gettempdir()):
        if d is None:
            continue
        path = Path(d) / "iaac-error.log"
        try:
            with open(path, "a", encoding="utf-8") as f:
                f.write(f"--- {stamp} {prog} (pid {os.getpid()})\n{text}\n")
        except OSError:
            continue
        where = path
        break
    detail = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
    log = f"; the traceback is in {where}" if where else ""
    print(f"{prog}: internal error: {detail}{log}", file=sys.stderr)
    return Exit.INTERNAL
