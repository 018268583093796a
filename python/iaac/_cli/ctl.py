"""``iaac ctl``: send one request to a running daemon's control API (see docs/api.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Send one request to the control API of a running `iaac run` and print the reply (JSON).

Nothing is sent unless the socket (and, for the default path, its directory) is owned by your
uid or root and the daemon answering runs as your uid or root (docs/api.md).

Every number must be finite (no nan, inf, or 1e400); JSON (--profile, raw) is read by the
daemon's own rules (at most 64 KiB and 32 levels deep) before anything is sent.

Exit status: 0 when the daemon accepted the request, 1 when it refused it (the reply says why),
2 on bad usage (one line naming the argument), when no daemon serves on the socket, or when the
socket is another user's."""

#: Longest --timeout, s.
MAX_TIMEOUT = 3600.0


def register(subparsers: Any) -> None:
    """Add the ``ctl`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "ctl",
        help="send a request to a running daemon",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--socket",
        metavar="PATH",
        help="the daemon's socket (default: $IAAC_SOCKET, else "
        "$XDG_RUNTIME_DIR/iaac.sock, else $TMPDIR/iaac-<uid>/iaac.sock, "
        "TMPDIR defaulting to /tmp)",
    )
    parser.add_argument(
        "--timeout",
        default="5",
        metavar="S",
        help="seconds to wait in all: for the connection (retried while the "
        "daemon's queue is full) and the reply (default 5, at most 3600)",
    )
    sub = parser.add_subparsers(dest="request", metavar="REQUEST", required=True)
    sub.add_parser("status", help="the daemon's status")
    sf = sub.add_parser("set-force", help="set the desired force (a value or a profile)")
    sf.add_argument("value", nargs="*", help="one value (N, on --axis) or six (fx fy fz tx ty tz)")
    sf.add_argument(
        "--axis", help="force axis of a single value or a profile (default: the first force axis)"
    )
    sf.add_argument(
        "--profile",
        metavar="JSON",
        help='a profile, e.g. \'{"kind": "sinusoid", "offset": 5, "amplitude": 2, '
        '"frequency_hz": 0.2}\'',
    )
    sg = sub.add_parser("set-gains", help="set one force axis' gains (validated, bumpless)")
    sg.add_argument("--axis", required=True, help="the force axis (x, y, z, rx, ry, rz)")
    for name, unit in (("m", "kg"), ("b", "N s/m"), ("k", "N/m"), ("ki", "1/s")):
        sg.add_argument(f"--{name}", help=f"{name} ({unit})")
    sg.add_argument("--u-max", dest="u_max", help='saturation (N), or "inf"')
    for name, text in (
        ("start", "start or resume the task"),
        ("pause", "pause the task"),
        ("stop", "stop the task (ramp the force down, retract)"),
        ("shutdown", "stop and shut the daemon down"),
    ):
        sub.add_parser(name, help=text)
    raw = sub.add_parser("raw", help="send a JSON request as given")
    raw.add_argument("json", help='e.g. \'{"cmd": "status"}\'')
    parser.set_defaults(handler=run)


def _number(argument: str, text: str) -> float:
    """A finite number given on the command line, or InputError naming ``argument``."""
    from iaac.run.api import shown

    try:
        x = float(text)
    except ValueError:
        raise InputError(
            f"{argument} = {shown(text)} is not a number; allowed: a finite number"
        ) from None
    if not math.isfinite(x):
        raise InputError(
            f"{argument} = {shown(text)} is not a finite number; allowed: a "
            "finite number within ±1.8e308 (no nan, inf)"
        )
    return x


def _json(argument: str, text: str) -> Any:
    """JSON given on the command line, read by the daemon's own rules (size, depth, finite
    numbers), or InputError naming ``argument``."""
    from iaac.errors import ApiError
    from iaac.run.api import parse_json

    try:
        return parse_json(text, argument)
    except ApiError as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(argument) else f"{argument}: {msg}") from None


def timeout_of(args: argparse.Namespace) -> float:
    """``--timeout``: a finite number of seconds, > 0 and at most :data:`MAX_TIMEOUT`."""
    t = _number("--timeout", str(args.timeout))
    if not 0 < t <= MAX_TIMEOUT:
        raise InputError(
            f"--timeout = {args.timeout} is out of range; allowed: (0, {MAX_TIMEOUT:g}] s"
        )
    return t


def build_request(args: argparse.Namespace) -> dict[str, Any]:
    """The JSON request of parsed ``iaac ctl`` arguments (InputError, one line naming the
    argument, for anything the request could not carry)."""
    r = args.request
    if r == "raw":
        raw: object = _json("raw", args.json)
        if not isinstance(raw, dict):
            from iaac.run.api import shown

            raise InputError(
                f"raw = {shown(args.json)} is not a JSON object; allowed: an "
                'object with a "cmd", e.g. \'{"cmd": "status"}\''
            )
        return raw
    if r == "set-force":
        msg: dict[str, Any] = {"cmd": "set_force"}
        if args.profile is not None:
            if args.value:
                raise InputError("set-force: give a value or --profile, not both")
            msg["profile"] = _json("--profile", args.profile)
        elif len(args.value) == 1:
            msg["value"] = _number("value", args.value[0])
        elif len(args.value) == 6:
            if args.axis is not None:
                raise InputError("set-force: --axis goes with one value, not six")
            msg["value"] = [_number(f"value[{i}]", v) for i, v in enumerate(args.value)]
        else:
            raise InputError(f"set-force: give one value or six, got {len(args.value)}")
        if args.axis is not None:
            msg["axis"] = args.axis
        return msg
    if r == "set-gains":
        msg = {"cmd": "set_gains", "axis": args.axis}
        for name in ("m", "b", "k", "ki"):
            if getattr(args, name) is not None:
                msg[name] = _number(f"--{name}", getattr(args, name))
        if args.u_max is not None:
            if args.u_max == "inf":
                msg["u_max"] = "inf"
            else:
                from iaac.run.api import shown

                try:
                    msg["u_max"] = _number("--u-max", args.u_max)
                except InputError:
                    raise InputError(
                        f"--u-max = {shown(args.u_max)} is invalid; allowed: a "
                        "finite number, or inf for none"
                    ) from None
        return msg
    return {"cmd": r}


def run(args: argparse.Namespace) -> int:
    """Send the request; print the reply; 0 accepted, 1 refused, 2 no daemon (or another
    user's socket: nothing sent)."""
    from iaac.errors import UnsafeSocketError
    from iaac.run import api
    from iaac.run.sockets import default_socket_path

    msg = build_request(args)
    timeout = timeout_of(args)
    path = args.socket or ""
    try:
        path = args.socket or default_socket_path()
        reply = api.request(path, msg, timeout=timeout)
    except UnsafeSocketError as exc:
        print(f"iaac ctl: refusing the socket: {exc}", file=sys.stderr)
        return Exit.USAGE
    except OSError as exc:
        print(f"iaac ctl: no daemon answers on {api.shown(path, 120)}: {exc}", file=sys.stderr)
        return Exit.USAGE
    except ValueError as exc:  # a path the system cannot take (a NUL byte in it)
        raise InputError(
            f"--socket = {api.shown(path)} is not a usable path ({exc}); "
            "allowed: a file system path"
        ) from None
    print(json.dumps(reply, indent=2))
    if not reply.get("ok"):
        err = reply.get("error", {})
        print(f"iaac ctl: refused ({err.get('code')}): {err.get('message')}", file=sys.stderr)
        return Exit.NEGATIVE
    return Exit.OK
