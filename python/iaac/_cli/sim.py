"""``iaac sim``: serve the emulated arm (ecat-sim) to any EtherCAT MainDevice."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from types import FrameType
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Serve an emulated EtherCAT line until SIGINT or SIGTERM: by default the arm of the paper, seven
CiA 402 drives in cyclic synchronous position mode and a six-axis force/torque sensor, moving a
simulated 7-DOF arm over a surface (docs/ecat-sim.md documents the devices and every key of the
TOML configuration: devices, world geometry, surface profile, sensor noise, faults over time).
Point any MainDevice (SOEM, TwinCAT, ethercrab) at the interface, or at the UDP address for
EtherCAT over UDP (port 34980).

A frame is never the end of serving: one longer than an EtherCAT frame can be (over UDP, a
payload over 1514 bytes) is dropped, and so is a reply that cannot be sent back to its source
(port 0, a broadcast address); both are counted in the final line.

With --esi DIR it serves nothing: it writes the arm's devices' ESI file (ETG.2000 EtherCATInfo,
DIR/IAAC-arm.xml) for configuration tools, generated from the dictionaries and SII images the
devices serve, and exits.

Exit status: 0 on a clean stop (or the ESI written), 1 when serving fails (interface, socket,
pcap), 2 on bad arguments or configuration (the message names the key)."""


class _Terminated(Exception):
    """SIGTERM arrived."""


def register(subparsers: Any) -> None:
    """Add the ``sim`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "sim",
        help="serve the emulated arm on an interface or UDP",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--iface", metavar="IFACE", help="serve raw Ethernet on this interface (needs CAP_NET_RAW)"
    )
    where.add_argument(
        "--udp", metavar="ADDR", help="serve EtherCAT over UDP on HOST:PORT (port 0 picks one)"
    )
    where.add_argument(
        "--esi", metavar="DIR", help="write the arm's ESI file (ETG.2000) into DIR and exit"
    )
    parser.add_argument("--config", metavar="FILE", help="TOML configuration (default: the arm)")
    parser.add_argument("--pcap", metavar="FILE", help="record every frame in and out")
    parser.set_defaults(handler=run)


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM; 0 on a clean stop, 1 if serving fails."""
    from iaac.emulate.ethercat import Emulator, write_esi

    if args.esi is not None:
        try:
            path = write_esi(args.esi)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        print(f"iaac sim: ESI written to {path}", file=sys.stderr)
        return Exit.OK
    try:
        emu = Emulator(iface=args.iface, udp=args.udp, config=args.config, pcap=args.pcap)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        try:
            emu.start()
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        except OSError as exc:
            print(f"iaac sim: {exc}", file=sys.stderr)
            return Exit.NEGATIVE
        where = f"UDP {emu.udp_address}" if args.udp is not None else f"interface {args.iface}"
        print(f"iaac sim: {emu.devices} SubDevices on {where}", file=sys.stderr, flush=True)
        with contextlib.suppress(KeyboardInterrupt, _Terminated):
            emu.wait()
        try:
            stats = emu.stop()
        except OSError as exc:
            print(f"iaac sim: serving failed: {exc}", file=sys.stderr)
            return Exit.NEGATIVE
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(
        f"iaac sim: stopped: {stats.frames_in} frames in, {stats.frames_out} out, "
        f"{stats.malformed} malformed, {stats.lost} lost, {stats.oversized} oversized, "
        f"{stats.send_failed} send failed",
        file=sys.stderr,
        flush=True,
    )
    return Exit.OK
