"""``iaac run``: run the force-control daemon (see :mod:`iaac.run.supervisor`)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from iaac._cli import InputError

_DESCRIPTION = """\
Run integral adaptive admittance force control on an EtherCAT arm: bring the bus up (the emulated
arm in-process by default, a network card with --iface), enable the drives, run the task of the
configuration (by default the embedded one: the paper's unknown-surface task — approach, then 5 N
while moving along a line over a curved surface), with live status on a terminal, the control API
on a Unix socket (`iaac ctl`), telemetry to an MCAP file and a summary at the end. SIGINT or
SIGTERM stops cleanly: force ramped down, retract, drives disabled, bus down, telemetry flushed.

Exit status: 0 the task completed; 2 refused before the bus was opened (a bad option,
configuration or path; an API socket another daemon serves); 3 stopped by a fault; 4 stopped on
request before the task's end (SIGINT, SIGTERM, --duration, iaac ctl stop or shutdown); 70 an
internal error (its traceback in iaac-error.log beside the telemetry)."""


def register(subparsers: Any) -> None:
    """Add the ``run`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "run",
        help="run the force-control daemon",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="configuration file (TOML; default: the embedded one, `iaac config --default`)",
    )
    parser.add_argument(
        "--iface",
        metavar="IFACE",
        help='bus: "emulated" or a network interface (overrides bus.interface)',
    )
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stop after S seconds of bus time (0: when the task ends)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="cycle rate, 3.92 Hz (255 ms) to 20 kHz (overrides cycle.rate_hz)",
    )
    parser.add_argument(
        "--telemetry",
        metavar="FILE",
        help='MCAP telemetry file ("" for none; overrides telemetry.file)',
    )
    parser.add_argument("--summary", metavar="FILE", help="also write the summary as JSON")
    parser.add_argument(
        "--socket", metavar="PATH", help='control API socket ("" for none; overrides api.socket)'
    )
    parser.add_argument(
        "--clock", choices=("realtime", "virtual"), help="cycle clock (overrides cycle.clock)"
    )
    parser.add_argument(
        "--live",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="ADDR",
        dest="live_view",
        help="serve the live view to Foxglove (WebSocket, foxglove.websocket.v1) "
        "on ADDR, HOST:PORT (default 127.0.0.1:8765; docs/telemetry.md)",
    )
    parser.set_defaults(handler=run)


def load_config(args: argparse.Namespace) -> Any:
    """The validated configuration: the file (or the default) with the options applied over its
    keys, validated as one. Raises :class:`InputError` naming the option or the key."""
    from iaac.errors import ConfigError
    from iaac.run import config

    source = args.config or "(default)"
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= 0):
        raise InputError(f"--duration = {args.duration:g} is out of range; allowed: >= 0 s")
    overrides = {
        "--iface": ("bus", "interface", args.iface),
        "--rate": ("cycle", "rate_hz", args.rate),
        "--clock": ("cycle", "clock", args.clock),
        "--duration": ("cycle", "duration", args.duration),
        "--telemetry": ("telemetry", "file", args.telemetry),
        "--socket": ("api", "socket", args.socket),
    }
    changes: dict[str, dict[str, Any]] = {}
    by_key = {}
    for option, (section, key, value) in overrides.items():
        if value is not None:
            changes.setdefault(section, {})[key] = value
            by_key[f"{section}.{key}"] = (option, value)
    try:
        base = config.load(args.config) if args.config else config.default()
    except ConfigError as exc:
        where = f"--config = {args.config!r}" if exc.key == "(file)" else source
        raise InputError(f"{where}: {exc}") from exc
    try:
        # The options over the file's keys, validated as one: what the engine cannot do is
        # refused here, by key, before anything starts.
        return base.with_changes(changes) if changes else base
    except ConfigError as exc:
        if exc.key in by_key:
            option, value = by_key[exc.key]
            raise InputError(f"{option} = {value!r} is invalid; allowed: {exc.allowed}") from exc
        raise InputError(f"{source}: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    """Validate, then supervise the engine; the exit status. SIGINT and SIGTERM are latched
    from the first line, so a signal while the configuration loads still ends in a clean stop
    with its summary."""
    from pathlib import Path

    from iaac.run.signals import SignalLatch

    latch = SignalLatch().install()  # before the heavier imports: a signal meets the latch
    try:
        from iaac._cli.exits import for_stop
        from iaac.run import supervisor

        cfg = load_config(args)
        tele = args.telemetry if args.telemetry is not None else cfg.telemetry.file
        if tele:
            args.log_dir = str(Path(tele).parent)
        if args.live_view is not None:
            from iaac.run.live import parse_address

            try:
                parse_address(args.live_view)
            except ValueError as exc:
                raise InputError(str(exc)) from exc
        options = supervisor.RunOptions(
            summary=args.summary,
            telemetry=args.telemetry,
            latch=latch,
            exit_status=for_stop,
            live_view=args.live_view,
        )
        return int(for_stop(supervisor.run(cfg, options).stop))
    finally:
        latch.restore()
