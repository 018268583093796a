"""The ``iaac`` command line: an argparse dispatcher over one small module per subcommand.

Subcommands live in :mod:`iaac._cli` (``iaac._cli.<name>``, a dash in the name an underscore
in the module's, with a ``register(subparsers)`` function); list a new one in :data:`SUBCOMMANDS`.
Exit status (:mod:`iaac._cli.exits`): what the subcommand returns; 2 for usage errors
(argparse's own and :class:`iaac._cli.InputError`); for an error iaac raises on purpose the
status its kind has, with its one line on stderr; 70 for anything else, its traceback in a log
file. No traceback reaches the terminal.
"""

from __future__ import annotations

import argparse
import difflib
import functools
import importlib
import re
import sys
from collections.abc import Sequence
from typing import NoReturn

from iaac._cli import Exit, InputError
from iaac._cli.exits import internal_error, status_of_error

#: Subcommand modules under ``iaac._cli``, in the order ``iaac --help`` lists them.
SUBCOMMANDS: tuple[str, ...] = (
    "run",
    "config",
    "ctl",
    "plot",
    "telemetry",
    "urdf",
    "analyze",
    "sim",
    "sim-can",
    "reproduce",
    "sweep",
)


class _Parser(argparse.ArgumentParser):
    """argparse with the nearest choice suggested for a misspelt one (``runn``: did you mean
    ``run``?), for the subcommand and every option with choices."""

    def error(self, message: str) -> NoReturn:
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2))
            close = difflib.get_close_matches(m.group(1), choices, n=1)
            if close:
                message += f"; did you mean {close[0]!r}?"
        super().error(message)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("iaac")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The ``iaac`` argument parser with every subcommand of :data:`SUBCOMMANDS` registered."""
    parser = _Parser(
        prog="iaac", description="Integral adaptive admittance force control for EtherCAT arms."
    )
    parser.add_argument("--version", action="version", version=f"iaac {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"iaac._cli.{name.replace('-', '_')}").register(subparsers)
    return parser


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """The parser :func:`main` uses, built once per process (argparse builds its help text and
    looks up translations for every option, which costs more than most commands it runs)."""
    return build_parser()


def _status(code: object) -> int:
    """Exit status of a SystemExit code (None means success, a message means failure)."""
    if code is None:
        return 0
    return code if isinstance(code, int) else 1


def _unrecognized(parser: argparse.ArgumentParser, command: str, extra: list[str]) -> int:
    """Refuses the first argument the subcommand does not know, with its nearest option."""
    # argparse keeps its subparsers in a private, optional attribute, set by add_subparsers.
    sub = next(
        a
        for a in parser._subparsers._group_actions  # type: ignore[union-attr]
        if isinstance(a, argparse._SubParsersAction)
    ).choices[command]
    options = [o for a in sub._actions for o in a.option_strings]
    word = extra[0]
    close = difflib.get_close_matches(word.split("=", 1)[0], options, n=1)
    hint = f"; did you mean {close[0]}?" if close else f"; `iaac {command} --help` lists them"
    print(sub.format_usage().rstrip(), file=sys.stderr)
    print(f"iaac {command}: error: unrecognized argument {word!r}{hint}", file=sys.stderr)
    return Exit.USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``iaac`` command line with ``argv`` (default: ``sys.argv[1:]``).

    Returns:
        The exit status: the subcommand's, or 2 for a usage error or invalid input (message on
        stderr). ``--help`` returns 0.
    """
    parser = _parser()
    try:
        args, extra = parser.parse_known_args(argv)
    except SystemExit as exc:  # argparse prints its message; return instead of exiting
        return _status(exc.code)
    if extra:
        return _unrecognized(parser, args.command, extra)
    prog = f"{parser.prog} {args.command}"
    try:
        return int(args.handler(args))
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return Exit.USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return Exit.STOPPED
    except Exception as exc:  # noqa: BLE001 — mapped to an exit status or an internal error
        status = status_of_error(exc)
        if status is None:
            return internal_error(prog, exc, getattr(args, "log_dir", None))
        print(f"{prog}: {' '.join(str(exc).split())}", file=sys.stderr)
        return status
