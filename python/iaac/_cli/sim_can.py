"""``iaac sim-can``: the CAN F/T sensor emulator as a command (:mod:`iaac.emulate.can`)."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import sys
import threading
from types import FrameType
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Emulate the six-axis F/T sensor on a CAN bus (python-can; docs/can.md has the frame layout):
every 1/RATE s the force and torque frames of one sample, with seeded uniform noise on the
forces. With --iface IFACE the emulated arm is served over EtherCAT on that interface in the same
process (as `iaac sim --iface`) and the frames carry that world's contact force; without it, a
force profile (--profile). Faults on demand: --fault KIND@AT[:COUNT] (repeatable, AT in s after
the start), or a line on standard input while it runs: `drop N`, `stale N`, `garble N`,
`bus_off`, `recover`. Runs until SIGINT or SIGTERM (or --duration).

Exit status: 0 on a clean stop, 1 when the bus or the interface cannot be served, 2 on bad
arguments."""

_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_DEFAULT_PROFILE = '{"kind": "sinusoid", "offset": 5.0, "amplitude": 2.0, "frequency_hz": 0.5}'


class _Stop(Exception):
    """SIGINT or SIGTERM arrived."""


def register(subparsers: Any) -> None:
    """Add the ``sim-can`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "sim-can",
        help="emulate the CAN F/T sensor (and optionally serve the arm)",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--interface",
        required=True,
        help='python-can interface: "udp_multicast", "socketcan", "pcan", …',
    )
    parser.add_argument(
        "--channel",
        help="its channel (can0, PCAN_USBBUS1, …; udp_multicast: the group, "
        "default python-can's 239.74.163.2)",
    )
    parser.add_argument("--bitrate", type=int, default=1_000_000, help="bit/s (default 1000000)")
    parser.add_argument(
        "--base-id",
        type=lambda s: int(s, 0),
        default=0x1A0,
        help="the force frame's identifier; torques on BASE_ID + 1 (default 0x1A0)",
    )
    parser.add_argument("--rate", type=float, default=1000.0, help="samples/s (default 1000)")
    parser.add_argument(
        "--noise", type=float, default=0.2, help="uniform noise on the forces, ± N (default 0.2)"
    )
    parser.add_argument("--seed", type=int, default=1, help="of the noise (default 1)")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND@AT[:COUNT]",
        help="drop/garble COUNT frames, stale COUNT samples, or bus_off, at AT s",
    )
    parser.add_argument(
        "--iface",
        metavar="IFACE",
        help="also serve the emulated arm over EtherCAT on this interface "
        "(raw Ethernet, needs CAP_NET_RAW) and send its contact force",
    )
    parser.add_argument(
        "--config", metavar="FILE", help="with --iface: the EtherCAT line's TOML (docs/ecat-sim.md)"
    )
    parser.add_argument(
        "--profile",
        default=_DEFAULT_PROFILE,
        metavar="JSON",
        help="without --iface: the force profile, JSON as in the TOML "
        f"(default {_DEFAULT_PROFILE})",
    )
    parser.add_argument(
        "--axis", choices=_AXES, default="fz", help="the profile's channel (default fz)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="stop after S seconds (0: on SIGINT/SIGTERM)",
    )
    parser.set_defaults(handler=run)


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    """The checked arguments (InputError naming the option otherwise)."""
    from can.interfaces import VALID_INTERFACES

    from iaac import Profile
    from iaac._core import CAN_FRAME_BITS, CAN_MAX_LOAD
    from iaac.can import FrameLayout
    from iaac.emulate.can import parse_fault
    from iaac.errors import ConfigError

    if args.interface not in VALID_INTERFACES:
        raise InputError(
            f"--interface = {args.interface!r} is invalid; allowed: one of "
            + ", ".join(sorted(VALID_INTERFACES))
        )
    if args.interface == "virtual":
        raise InputError(
            "--interface = 'virtual' is invalid here; allowed: an interface that "
            "reaches another process (udp_multicast, socketcan on a vcan, …): "
            "python-can's virtual bus exists only inside one process"
        )
    channel = args.channel
    if channel is None:
        if args.interface != "udp_multicast":
            raise InputError(f"--channel is required with --interface {args.interface}")
        from can.interfaces.udp_multicast import UdpMulticastBus

        channel = UdpMulticastBus.DEFAULT_GROUP_IPv4
    if not 10_000 <= args.bitrate <= 1_000_000:
        raise InputError(
            f"--bitrate = {args.bitrate} is out of range; allowed: 10000 to "
            "1000000 bit/s (classic CAN)"
        )
    try:
        layout = FrameLayout(args.base_id)
    except ValueError as exc:
        raise InputError(f"--base-id: {exc}") from exc
    most = CAN_MAX_LOAD * args.bitrate / (2 * CAN_FRAME_BITS)
    if not (math.isfinite(args.rate) and 0 < args.rate <= most):
        raise InputError(
            f"--rate = {args.rate:g} is out of range; allowed: (0, {most:.0f}] Hz "
            f"at --bitrate {args.bitrate}"
        )
    if not (math.isfinite(args.noise) and 0 <= args.noise <= 100):
        raise InputError(f"--noise = {args.noise:g} is out of range; allowed: 0 to 100 N")
    if not (math.isfinite(args.duration) and args.duration >= 0):
        raise InputError(f"--duration = {args.duration:g} is out of range; allowed: >= 0 s")
    if args.seed < 0:
        raise InputError(f"--seed = {args.seed} is out of range; allowed: >= 0")
    faults = []
    for text in args.fault:
        try:
            faults.append(parse_fault(text))
        except ValueError as exc:
            raise InputError(f"--fault: {exc}") from exc
    if args.config and not args.iface:
        raise InputError("--config is the EtherCAT line's: allowed only with --iface")
    profile = None
    if not args.iface:
        try:
            json.loads(args.profile)
            profile = Profile.from_spec(args.profile)
        except json.JSONDecodeError as exc:
            raise InputError(f"--profile = {args.profile!r} is not JSON: {exc}") from exc
        except ConfigError as exc:
            raise InputError(f"--profile: {exc}") from exc
    return {"channel": channel, "layout": layout, "faults": faults, "profile": profile}


def _stdin_commands(sensor: Any) -> None:
    """``drop N``, ``stale N``, ``garble N``, ``bus_off``, ``recover`` lines from stdin."""
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        try:
            if words[0] == "recover" and len(words) == 1:
                sensor.recover()
            else:
                sensor.inject(words[0], int(words[1]) if len(words) > 1 else 1)
        except (ValueError, IndexError) as exc:
            print(
                f"iaac sim-can: {line.strip()!r}: {exc}; allowed: drop N, stale N, garble N, "
                "bus_off, recover",
                file=sys.stderr,
                flush=True,
            )
            continue
        print(f"iaac sim-can: {line.strip()}", file=sys.stderr, flush=True)


def _on_signal(signum: int, frame: FrameType | None) -> None:
    raise _Stop


def run(args: argparse.Namespace) -> int:
    """Emulate until SIGINT/SIGTERM or the duration; 0 on a clean stop, 1 if serving fails."""
    from iaac.can.source import open_bus
    from iaac.emulate.can import ProfileSource, SensorEmulator, WorldSource
    from iaac.errors import CanSourceError

    s = _settings(args)
    emu = None
    if args.iface:
        from iaac.emulate.ethercat import Emulator

        try:
            emu = Emulator(iface=args.iface, config=args.config)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
    old = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    sensor = bus = None
    try:
        if emu is not None:
            try:
                emu.start()
            except OSError as exc:
                print(f"iaac sim-can: {exc}", file=sys.stderr)
                return Exit.NEGATIVE
            print(
                f"iaac sim-can: {emu.devices} SubDevices on interface {args.iface}",
                file=sys.stderr,
                flush=True,
            )
        try:
            bus = open_bus(args.interface, s["channel"], args.bitrate)
        except CanSourceError as exc:
            print(f"iaac sim-can: {exc}", file=sys.stderr)
            return Exit.NEGATIVE
        source = (
            WorldSource(emu)
            if emu is not None
            else ProfileSource(s["profile"], _AXES.index(args.axis))
        )
        sensor = SensorEmulator(
            bus, source, s["layout"], args.rate, args.noise, args.seed, s["faults"]
        ).start()
        ids = "/".join(f"0x{i:03X}" for i in s["layout"].ids)
        print(
            f"iaac sim-can: sending {ids} at {args.rate:g} Hz on {args.interface} {s['channel']}",
            file=sys.stderr,
            flush=True,
        )
        threading.Thread(
            target=_stdin_commands, args=(sensor,), daemon=True, name="iaac-sim-can-stdin"
        ).start()
        done = threading.Event()
        with contextlib.suppress(_Stop):
            done.wait(args.duration if args.duration > 0 else None)
    except _Stop:
        pass
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        stats = sensor.stop() if sensor is not None else None
        if bus is not None:
            bus.shutdown()
        ecat = emu.stop() if emu is not None else None
    if stats is not None:
        print(
            f"iaac sim-can: stopped: {stats.samples} samples, {stats.frames_sent} frames "
            f"sent, {stats.dropped} dropped, {stats.stale} stale, {stats.garbled} garbled, "
            f"{stats.send_errors} send errors, {stats.overruns} periods skipped"
            + (
                f"; EtherCAT: {ecat.frames_in} frames in, {ecat.frames_out} out"
                if ecat is not None
                else ""
            ),
            file=sys.stderr,
            flush=True,
        )
    return Exit.OK
