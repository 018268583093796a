"""``iaac plot``: re-plot a telemetry recording (the PNG ``iaac run`` writes beside it)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Plot a telemetry file of `iaac run` (docs/telemetry.md): the filtered task-frame force f against
fd on the force axis, the error f − fd, the admittance offset ex, the position along the force
axis (xr, xd, the tool tip from the measured joints, the surface under the tip where the run
knows it), and the cycle's timing; the task phases shaded and named. A file cut short by a
killed run is plotted as far as it goes. The run's own PNG is this plot.

Exit status: 0 the PNG was written; 2 a FILE that cannot be read as a recording, or an --out
that cannot be written."""


def register(subparsers: Any) -> None:
    """Add the ``plot`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "plot",
        help="plot a telemetry recording as a PNG",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", help="an MCAP telemetry file of `iaac run`")
    parser.add_argument(
        "--out", metavar="PNG", help="the PNG to write (default: FILE with the suffix .png)"
    )
    parser.add_argument(
        "--axis",
        choices=("x", "y", "z", "rx", "ry", "rz"),
        help="the force axis to plot (default: the recorded controller.axes' first)",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Load, plot, say where."""
    from iaac.run.plot import plot
    from iaac.run.telemetry import load

    src = Path(args.file)
    out = Path(args.out) if args.out else src.with_suffix(".png")
    try:
        rec = load(src)
    except OSError as exc:
        raise InputError(f"FILE = {str(src)!r} cannot be read ({exc.strerror or exc})") from exc
    except ValueError as exc:
        raise InputError(
            f"FILE = {str(src)!r} is not a telemetry recording of `iaac run` ({exc})"
        ) from exc
    if rec.samples.size == 0:
        raise InputError(
            f"FILE = {str(src)!r} has no telemetry samples to plot; allowed: a "
            "recording with /iaac/telemetry messages"
        )
    axis = None if args.axis is None else ("x", "y", "z", "rx", "ry", "rz").index(args.axis)
    try:
        plot(rec, out, axis=axis)
    except OSError as exc:
        raise InputError(f"--out = {str(out)!r} cannot be written ({exc.strerror or exc})") from exc
    note = "" if rec.complete else " (the recording was cut short)"
    print(f"{out}: {rec.samples.size} samples, {rec['time_ns'][-1] * 1e-9:.2f} s{note}")
    return Exit.OK
