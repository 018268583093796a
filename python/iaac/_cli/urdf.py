"""``iaac urdf``: print the URDF of the configured SRS arm (``[arm]``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Print the URDF of the SRS arm of a run configuration's [arm] table (default: the embedded one):
links base_link, link1 … link7, flange, tool (the probe's tip); revolute joints 1 … 7 with axes
z, y, z, y, z, y, z at the shoulder centre, the elbow and the wrist centre, the joint limits and
speed limits of [arm]; plain cylinders as visuals. Its forward kinematics is iaac.SrsArm's. The
telemetry records it on /robot_description, and Foxglove's 3D panel draws it from there (or from
this output, as a URDF layer's file).

Exit status: 0 printed; 2 a --config that cannot be read or is invalid (the message names the
key)."""


def register(subparsers: Any) -> None:
    """Add the ``urdf`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "urdf",
        help="print the URDF of the configured arm",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--config", metavar="FILE", help="run configuration (TOML; default: the embedded one)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Print the URDF."""
    from iaac.errors import ConfigError
    from iaac.run import config
    from iaac.run.scene import urdf

    try:
        cfg = config.load(args.config) if args.config else config.default()
    except ConfigError as exc:
        where = f"--config = {args.config!r}" if exc.key == "(file)" else str(args.config)
        raise InputError(f"{where}: {exc}") from exc
    sys.stdout.write(urdf(cfg.to_dict()["arm"]))
    return Exit.OK
