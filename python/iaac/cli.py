"""The ``iaac`` command line: an argparse dispatcher over one small module per subcommand.

Subcommands live in :mod:`iaac._cli` (``iaac._cli.<name>``, a dash in the name an underscore
in the module's, with a ``register(subparsers)`` function); list a new one in :data:`SUBCOMMANDS`. Exit status: what the subcommand returns, 2 for
usage errors (argparse's own and :class:`iaac._cli.InputError`), with the message on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from iaac._cli import EXIT_USAGE, InputError

#: Subcommand modules under ``iaac._cli``, in the order ``iaac --help`` lists them.
SUBCOMMANDS: tuple[str, ...] = ("run", "config", "ctl", "analyze", "sim", "sim-can", "reproduce",
                               "sweep")


def build_parser() -> argparse.ArgumentParser:
    """The ``iaac`` argument parser with every subcommand of :data:`SUBCOMMANDS` registered."""
    parser = argparse.ArgumentParser(
        prog="iaac", description="Integral adaptive admittance force control for EtherCAT arms.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"iaac._cli.{name.replace('-', '_')}").register(subparsers)
    return parser


def _status(code: object) -> int:
    """Exit status of a SystemExit code (None means success, a message means failure)."""
    if code is None:
        return 0
    return code if isinstance(code, int) else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``iaac`` command line with ``argv`` (default: ``sys.argv[1:]``).

    Returns:
        The exit status: the subcommand's, or 2 for a usage error or invalid input (message on
        stderr). ``--help`` returns 0.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse prints its message; return instead of exiting
        return _status(exc.code)
    try:
        return int(args.handler(args))
    except InputError as exc:
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
