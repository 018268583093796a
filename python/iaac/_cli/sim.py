"""``iaac sim``: serve the emulated arm (ecat-sim) to any EtherCAT MainDevice."""

from __future__ import annotations

import argparse
import contextlib
import os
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

--fifo PRIO runs the serving thread at SCHED_FIFO priority PRIO (1-99) with the process's
memory locked (mlockall), --cpu N pins it to CPU N: a real-time master can then be tested
against the emulator on a busy host. Both need privileges (root, or CAP_SYS_NICE and
CAP_IPC_LOCK); a refusal ends the command before the network is touched.

With --esi DIR it serves nothing: it writes the arm's devices' ESI file (ETG.2000 EtherCATInfo,
DIR/IAAC-arm.xml) for configuration tools, generated from the dictionaries and SII images the
devices serve, and exits; it takes no other option.

Exit status: 0 on a clean stop (or the ESI written), 1 when serving fails (interface, socket,
pcap), 2 on bad arguments or configuration (the message names the key) or a real-time option
refused."""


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
    parser.add_argument(
        "--fifo",
        metavar="PRIO",
        help="serve at SCHED_FIFO priority PRIO (1-99), memory locked (needs CAP_SYS_NICE)",
    )
    parser.add_argument("--cpu", metavar="N", help="pin the serving thread to CPU N")
    parser.set_defaults(handler=run)


def _fifo_priority(text: str | None) -> int | None:
    """``--fifo``'s priority, refused in one line outside the kernel's range."""
    from iaac import _core

    if text is None:
        return None
    low, high = _core.MIN_FIFO_PRIORITY, _core.MAX_FIFO_PRIORITY
    try:
        priority = int(text)
    except ValueError:
        priority = low - 1
    if not low <= priority <= high:
        allowed = f"a SCHED_FIFO priority is an integer from {low} to {high}"
        raise InputError(f"--fifo {text!r}: {allowed}")
    return priority


def _cpu(text: str | None) -> int | None:
    """``--cpu``'s CPU, refused in one line unless this process may run on it."""
    if text is None:
        return None
    allowed = sorted(os.sched_getaffinity(0))
    try:
        cpu = int(text)
    except ValueError:
        cpu = -1
    if cpu not in allowed:
        listed = ", ".join(map(str, allowed))
        raise InputError(f"--cpu {text!r}: allowed: a CPU this process may run on ({listed})")
    return cpu


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise _Terminated


def run(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM; 0 on a clean stop, 1 if serving fails."""
    from iaac.emulate.ethercat import Emulator, write_esi
    from iaac.errors import RealtimeRefused

    if args.esi is not None:
        # The file describes the arm's devices as they are built, whatever would serve them:
        # an option for serving given with it is refused, not ignored (as the binary does).
        given = [f"--{o}" for o in ("config", "pcap", "fifo", "cpu") if getattr(args, o)]
        if given:
            raise InputError(
                f"--esi takes no other option, got {' '.join(given)}; allowed: --esi DIR alone"
            )
        try:
            path = write_esi(args.esi)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        print(f"iaac sim: ESI written to {path}", file=sys.stderr)
        return Exit.OK
    fifo, cpu = _fifo_priority(args.fifo), _cpu(args.cpu)
    try:
        emu = Emulator(
            iface=args.iface,
            udp=args.udp,
            config=args.config,
            pcap=args.pcap,
            fifo_priority=fifo,
            cpu=cpu,
        )
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        try:
            emu.start()
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        except RealtimeRefused as exc:
            value = cpu if exc.option == "cpu" else fifo
            raise InputError(f"--{exc.option} {value}: {exc}") from exc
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
