"""``iaac sweep``: gain sweeps and robustness maps on dask.distributed.

See :mod:`iaac.tools.sweep`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Run a gain sweep of integral adaptive admittance control through the section 4 closed loop:
every point of the specification (a TOML file; `iaac sweep --example` prints a commented one)
is simulated in Rust, batched into dask tasks, on a LocalCluster with one worker per core or on
an existing cluster (--scheduler). Results go to DIR incrementally (Parquet), so an interrupted
sweep resumes where it stopped; at the end DIR holds results.parquet, results.csv, heatmaps,
the Pareto front, best.toml (a [controller] fragment) and summary.json.

Exit status: 0 when the sweep finished, 2 on a bad specification or command line."""


def register(subparsers: Any) -> None:
    """Add the ``sweep`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "sweep",
        help="gain sweeps and robustness maps (dask)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("spec", nargs="?", metavar="SPEC", help="the sweep specification (TOML)")
    parser.add_argument(
        "--example", action="store_true", help="print a commented example specification and exit"
    )
    parser.add_argument("--out", metavar="DIR", help="output directory (resumed if it exists)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing dask cluster, e.g. tcp://host:8786",
    )
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="LocalCluster workers (default: one per core); 0 runs serially in this process",
    )
    parser.add_argument("--force", action="store_true", help="run a sweep of more than 10^8 points")
    parser.add_argument(
        "--restart", action="store_true", help="discard the results in DIR instead of resuming"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary table")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Print the example, or validate the specification and run the sweep."""
    from iaac.tools import sweep

    if args.example:
        sys.stdout.write(sweep.EXAMPLE)
        return Exit.OK
    if args.spec is None or args.out is None:
        raise InputError("give a specification and --out DIR (or --example)")
    if args.workers is not None and args.workers < 0:
        raise InputError(f"--workers = {args.workers} is out of range; allowed: >= 0")
    try:
        text = Path(args.spec).read_text()
    except OSError as exc:
        raise InputError(f"{args.spec}: cannot read: {exc.strerror}") from exc
    try:
        spec = sweep.parse_spec(text, force=args.force)
    except sweep.SpecError as exc:
        raise InputError(f"{args.spec}: {exc}") from exc

    client, cluster = _client(args)
    try:
        with _Progress(args.quiet, spec.n_points) as progress:
            info = sweep.run_sweep(
                spec,
                args.out,
                spec_text=text,
                client=client,
                restart=args.restart,
                progress=progress,
            )
    except sweep.ResumeError as exc:
        raise InputError(str(exc)) from exc
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    if not args.quiet:
        _print_summary(info, Path(args.out))
    return Exit.OK


def _client(args: argparse.Namespace) -> tuple[Any, Any]:
    if args.workers == 0:
        return None, None
    from dask.distributed import Client

    from iaac.tools.sweep.cluster import local_cluster

    if args.scheduler:
        try:
            return Client(args.scheduler, timeout="30s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {args.scheduler}: cannot connect: {exc}") from exc
    return local_cluster(args.workers or os.cpu_count() or 1)


class _Progress:
    """A rich progress bar fed by ``(done, total)`` calls; silent when quiet."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet = quiet
        self.total = total
        self.bar: Any = None

    def __enter__(self) -> _Progress:
        if not self.quiet:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            self.bar = Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
                transient=False,
            )
            self.bar.start()
            self.task = self.bar.add_task("points", total=self.total)
        return self

    def __call__(self, done: int, total: int) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=done)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()


def _print_summary(info: dict[str, Any], out: Path) -> None:
    from rich.console import Console
    from rich.markup import escape

    c = Console(file=sys.stdout, highlight=False)
    c.print(
        f"[bold]{escape(str(info['name']))}[/bold]: {info['points']} points "
        f"({info['computed']} computed, {info['reused']} resumed) in {info['seconds']} s"
    )
    c.print(
        f"simulated stable {info['simulated_stable']}, diverged {info['diverged']}, "
        f"refused {info['refused']}"
    )
    c.print(
        f"predicted stable: Routh {info['routh_stable']}, sampled loop "
        f"{info['discrete_stable']}; disagreements with the simulation: Routh "
        f"{info['disagree_routh']}, sampled loop {info['disagree_discrete']}"
    )
    if info["best"]:
        c.print(f"best: point {info['best']['point']} → {escape(str(out / 'best.toml'))}")
    c.print(
        f"outputs in {escape(str(out))}: results.parquet, results.csv, "
        f"{len(info['maps'])} maps, pareto.csv, summary.json"
    )
