"""Subcommands of the ``iaac`` command line, one module each (see :mod:`iaac.cli`).

A subcommand module exposes ``register(subparsers)``, which adds its parser and binds its handler
with ``parser.set_defaults(handler=...)``. A handler takes the parsed ``argparse.Namespace`` and
returns the exit status (:class:`iaac._cli.exits.Exit`); it raises :class:`InputError` for input
that argparse accepted but the command rejects. Heavy imports belong inside the handler, so that
``iaac --help`` stays fast.
"""

from __future__ import annotations

from iaac._cli.exits import Exit

__all__ = ["Exit", "InputError"]


class InputError(Exception):
    """Input that parsed but is invalid; the message names the parameter, value and range."""
