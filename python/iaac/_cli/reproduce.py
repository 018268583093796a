"""``iaac reproduce``: rerun the paper's claims and write report.md, figures and results.json."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Reproduce the paper with iaac: the parameter study of Fig. 5, the stability bounds, the
section 4 simulation, the section 5 experiments on the full stack (the engine against the
emulated arm, virtual clock) and the calculation accuracy of (14). Writes report.md (its top
table: paper claim | our measurement | holds or not | why), PNG figures and results.json into DIR.

The full run takes well under five minutes; --quick shortens the long runs (for tests).
Exit status: 0 when the report was written, 2 on bad input (DIR not a directory that can be
written included), 3 when a run of the full stack (section 5) could not be had or stopped before
its end (no report is written then)."""


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "reproduce",
        help="rerun the paper's claims, write a report",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("reproduction"),
        metavar="DIR",
        help="output directory (default: ./reproduction)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="shorter runs (accuracy over 120 s, coarser grids, 3 fixed-point periods)",
    )
    parser.set_defaults(handler=run)


def _unwritable(out: Path, exc: OSError) -> str:
    return (
        f"--out = {str(out)!r} cannot be written ({exc.strerror or exc}); allowed: a "
        "directory to write into, or a path where one can be made"
    )


def _check_writable(out: Path) -> None:
    """Make ``out`` and write a file in it before the run, so that a directory that cannot
    be written is refused at once (exit 2) rather than after a minute of work.

    Raises:
        InputError: naming --out, its value and the reason.
    """
    import tempfile

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise InputError(_unwritable(out, exc)) from exc


def run(args: argparse.Namespace) -> int:
    """Run the reproduction with a progress bar on stderr; print where the report is."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from iaac.errors import EngineError
    from iaac.tools.reproduce import reproduce, total_steps

    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise InputError(
            f"--out = {str(out)!r} exists and is not a directory; allowed: a "
            "directory to write into, or a path where one can be made"
        )
    _check_writable(out)
    console = Console(file=sys.stderr)
    with Progress(
        TextColumn("[bold]reproduce[/bold]"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("{task.description}"),
        console=console,
        transient=False,
    ) as progress:
        task = progress.add_task("starting", total=total_steps(args.quick))

        def advance(what: str) -> None:
            progress.update(task, advance=1, description=what)

        try:
            results = reproduce(out, quick=args.quick, advance=advance)
        except EngineError as exc:
            progress.stop()
            print(f"iaac reproduce: {exc}; no report written", file=sys.stderr)
            return Exit.FAULT
        except OSError as exc:  # the directory became unwritable (or full) during the run
            progress.stop()
            if exc.filename is None or not Path(exc.filename).is_relative_to(out):
                raise
            raise InputError(_unwritable(out, exc)) from exc
    claims = results["claims"]
    held = sum(c["holds"] is True for c in claims)
    failed = sum(c["holds"] is False for c in claims)
    print(
        f"report: {out / 'report.md'} ({len(claims)} claims: {held} hold, {failed} do not; "
        f"{results['elapsed_s']:.0f} s)"
    )
    return Exit.OK
