"""``iaac telemetry``: work on telemetry files (``recover``: make a killed run's file whole)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Telemetry files of `iaac run` (docs/telemetry.md).

  iaac telemetry recover FILE [--out FILE]

A run killed without warning (SIGKILL, a power cut) leaves a file without its summary section:
every chunk it had closed — everything up to its last flush period — is there, but readers that
need the index refuse it. `recover` rewrites it as a complete, indexed MCAP file with every
message of those chunks (their log times and sequence numbers kept): zstd chunks, message
indexes, a summary with statistics, and a metadata record iaac.recovered. Without --out the file
is replaced (through a temporary file beside it). A file that is already complete is rewritten
as it is.

Exit status: 0 written; 2 FILE is not an MCAP file or cannot be read, or --out cannot be
written."""


def register(subparsers: Any) -> None:
    """Add the ``telemetry`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "telemetry",
        help="recover a killed run's telemetry file",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    rec = sub.add_parser(
        "recover",
        help="rewrite a file cut short as a complete, indexed one",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rec.add_argument("file", metavar="FILE", help="the telemetry file")
    rec.add_argument("--out", metavar="FILE", help="write here instead of replacing FILE")
    rec.set_defaults(handler=recover)


def recover(args: argparse.Namespace) -> int:
    """Recover, then say what the file holds."""
    from iaac.run.telemetry import RecoverError
    from iaac.run.telemetry import recover as _recover

    src = Path(args.file)
    if not src.is_file():
        what = "is a directory" if src.is_dir() else "does not exist"
        raise InputError(f"FILE = {str(src)!r} {what}; allowed: a telemetry file")
    try:
        done = _recover(src, args.out)
    except RecoverError as exc:
        raise InputError(str(exc)) from exc
    except OSError as exc:
        where = f"--out = {args.out!r}" if args.out else f"FILE = {str(src)!r}"
        raise InputError(f"{where}: {exc.strerror or exc}") from exc
    upto = "" if done.last_s is None else f", samples up to {done.last_s:.3f} s"
    state = "was already complete" if done.was_complete else "recovered"
    print(
        f"{done.path}: {state}: {done.messages} messages, {done.samples} samples{upto}; "
        "indexed, with a summary"
    )
    return Exit.OK
