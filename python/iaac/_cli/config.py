"""``iaac config``: print the embedded default configuration, or validate a file."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from iaac._cli import EXIT_OK, EXIT_USAGE

_DESCRIPTION = """\
Print the embedded default configuration of `iaac run` (the paper's unknown-surface task on the
emulated arm), or check a configuration file: every key is validated (unknown keys refused, values
against their ranges), the gains of each force axis against the sampled loop at the configured
rate, filter delay and stiffness estimate, and then the engine's own checks of the run it would
start (nothing is started).

Exit status: 0 when the file is valid, 2 when it is not (the message names the key)."""


def register(subparsers: Any) -> None:
    """Add the ``config`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "config", help="print the default configuration or check a file",
        description=_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--default", action="store_true",
                       help="print the embedded default configuration (TOML)")
    group.add_argument("--check", metavar="FILE", help="validate a configuration file")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Print the default, or check ``args.check``; 0 if valid, 2 if not."""
    from iaac import config
    from iaac.run_config import check_with_engine

    if args.default:
        sys.stdout.write(config.DEFAULT_TOML)
        return EXIT_OK
    try:
        cfg = config.load(args.check)
        check_with_engine(cfg)
    except config.ConfigError as exc:
        print(f"iaac config: {args.check}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"iaac config: {args.check}: refused by the engine: {exc}", file=sys.stderr)
        return EXIT_USAGE
    axes = ", ".join(
        f"{s.name}: ki = {s.ki:g}" + ("" if s.ki_bound != s.ki_bound else f" < {s.ki_bound:.4g}")
        + f" (delay {s.delay} samples)" + ("" if s.stable else " UNSTABLE, allowed by override")
        for s in config.check_stability(cfg.controller, cfg.cycle.rate_hz))
    print(f"{args.check}: valid; {len(cfg.task.phases)} phases, {cfg.cycle.rate_hz:g} Hz, "
          f"bus {cfg.bus.interface}; {axes}")
    return EXIT_OK
