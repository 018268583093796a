"""``iaac config``: print the embedded default configuration, or validate a file."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from iaac._cli import Exit

_DESCRIPTION = """\
Print the embedded default configuration of `iaac run` (the paper's unknown-surface task on the
emulated arm), or check a configuration file: every key is validated (unknown keys refused, values
against their ranges), the gains of each force axis against the sampled loop at the configured
rate, filter delay and stiffness estimate, and then the engine's own checks of the run it would
start (nothing is started). Or print the CAN F/T sensor's DBC file for the identifiers of
`force_sensor.base_id` (--dbc, with --base-id; docs/can.md).

Exit status: 0 when the file is valid, 2 when it is not (the message names the key) or on a bad
argument."""


def register(subparsers: Any) -> None:
    """Add the ``config`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "config",
        help="print the default configuration or check a file",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--default", action="store_true", help="print the embedded default configuration (TOML)"
    )
    group.add_argument("--check", metavar="FILE", help="validate a configuration file")
    group.add_argument(
        "--dbc", action="store_true", help="print the CAN sensor's DBC file for --base-id"
    )
    parser.add_argument(
        "--base-id",
        metavar="ID",
        default=None,
        help="with --dbc: the force frame's identifier, as force_sensor.base_id "
        "(default 0x1A0; torques on ID + 1)",
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Print the default, or check ``args.check``; 0 if valid, 2 if not."""
    from iaac.errors import ConfigError
    from iaac.run import config

    if args.base_id is not None and not args.dbc:
        print("iaac config: --base-id is only allowed with --dbc", file=sys.stderr)
        return Exit.USAGE
    if args.dbc:
        return _print_dbc(args.base_id)
    if args.default:
        sys.stdout.write(config.DEFAULT_TOML)
        return Exit.OK
    try:
        # The schema's every check, the engine's and the emulator's included: what passes
        # here is what `iaac run` starts.
        cfg = config.load(args.check)
    except ConfigError as exc:
        print(f"iaac config: {args.check}: {exc}", file=sys.stderr)
        return Exit.USAGE
    law = cfg.controller.law
    axes = ", ".join(_axis_line(cfg, a, law) for a in cfg.force_axes)
    print(
        f"{args.check}: valid; {len(cfg.task.phases)} phases, {cfg.rate_hz:g} Hz, "
        f"bus {cfg.bus.interface}; {axes}"
    )
    return Exit.OK


def _axis_line(cfg: Any, axis: int, law: str) -> str:
    from iaac.run.config import AXIS_NAMES

    name = AXIS_NAMES[axis]
    if law == "classical":
        return f"{name}: classical admittance"
    ki = cfg.gains(axis)["ki"]
    bound = cfg.ki_bound(axis)
    text = f"{name}: ki = {ki:g} < {bound:.4g}"
    return text if ki < bound else text + " UNSTABLE, allowed by override"


def _print_dbc(base_id: str | None) -> int:
    from iaac.can import DEFAULT_BASE_ID, dbc_text

    try:
        value = DEFAULT_BASE_ID if base_id is None else int(base_id, 0)
    except ValueError:
        print(
            f"iaac config: --base-id = {base_id!r} is not an integer; allowed: an 11-bit "
            "identifier in [0, 0x7FE], decimal or 0x-hex",
            file=sys.stderr,
        )
        return Exit.USAGE
    try:
        text = dbc_text(value)
    except ValueError as exc:
        print(f"iaac config: --base-id: {exc}", file=sys.stderr)
        return Exit.USAGE
    sys.stdout.write(text)
    return Exit.OK
