"""Subcommands of the ``iaac`` command line, one module each (see :mod:`iaac.cli`).

A subcommand module exposes ``register(subparsers)``, which adds its parser and binds its handler
with ``parser.set_defaults(handler=...)``. A handler takes the parsed ``argparse.Namespace`` and
returns the exit status; it raises :class:`InputError` for input that argparse accepted but the
command rejects. Heavy imports belong inside the handler, so that ``iaac --help`` stays fast.
"""

from __future__ import annotations

#: Exit status: success (for ``analyze``: both loops stable).
EXIT_OK = 0
#: Exit status: the command ran and its verdict is negative (for ``analyze``: a loop is unstable).
EXIT_FAILURE = 1
#: Exit status: bad command line or bad input (argparse uses it for its own usage errors).
EXIT_USAGE = 2


class InputError(Exception):
    """Input that parsed but is invalid; the message names the parameter, value and range."""
