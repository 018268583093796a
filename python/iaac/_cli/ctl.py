"""``iaac ctl``: send one request to a running daemon's control API (see docs/api.md)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from iaac._cli import Exit, InputError

_DESCRIPTION = """\
Send one request to the control API of a running `iaac run` and print the reply (JSON).

Nothing is sent unless the socket (and, for the default path, its directory) is owned by your
uid or root and the daemon answering runs as your uid or root (docs/api.md).

Exit status: 0 when the daemon accepted the request, 1 when it refused it (the reply says why),
2 on bad usage, when no daemon serves on the socket, or when the socket is another user's."""


def register(subparsers: Any) -> None:
    """Add the ``ctl`` subcommand to an ``argparse`` subparsers object."""
    parser = subparsers.add_parser(
        "ctl", help="send a request to a running daemon", description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--socket", metavar="PATH",
                        help="the daemon's socket (default: $IAAC_SOCKET, else "
                             "$XDG_RUNTIME_DIR/iaac.sock, else $TMPDIR/iaac-<uid>/iaac.sock, "
                             "TMPDIR defaulting to /tmp)")
    parser.add_argument("--timeout", type=float, default=5.0, metavar="S",
                        help="seconds to wait in all: for the connection (retried while the "
                             "daemon's queue is full) and the reply (default 5)")
    sub = parser.add_subparsers(dest="request", metavar="REQUEST", required=True)
    sub.add_parser("status", help="the daemon's status")
    sf = sub.add_parser("set-force", help="set the desired force (a value or a profile)")
    sf.add_argument("value", nargs="*", type=float,
                    help="one value (N, on --axis) or six (fx fy fz tx ty tz)")
    sf.add_argument("--axis", help="force axis of a single value or a profile "
                                   "(default: the first force axis)")
    sf.add_argument("--profile", metavar="JSON",
                    help='a profile, e.g. \'{"kind": "sinusoid", "offset": 5, "amplitude": 2, '
                         '"frequency_hz": 0.2}\'')
    sg = sub.add_parser("set-gains", help="set one force axis' gains (validated, bumpless)")
    sg.add_argument("--axis", required=True, help="the force axis (x, y, z, rx, ry, rz)")
    for name, unit in (("m", "kg"), ("b", "N s/m"), ("k", "N/m"), ("ki", "1/s")):
        sg.add_argument(f"--{name}", type=float, help=f"{name} ({unit})")
    sg.add_argument("--u-max", dest="u_max", help='saturation (N), or "inf"')
    for name, text in (("start", "start or resume the task"), ("pause", "pause the task"),
                       ("stop", "stop the task (ramp the force down, retract)"),
                       ("shutdown", "stop and shut the daemon down")):
        sub.add_parser(name, help=text)
    raw = sub.add_parser("raw", help="send a JSON request as given")
    raw.add_argument("json", help='e.g. \'{"cmd": "status"}\'')
    parser.set_defaults(handler=run)


def build_request(args: argparse.Namespace) -> dict[str, Any]:
    """The JSON request of parsed ``iaac ctl`` arguments."""
    r = args.request
    if r == "raw":
        try:
            msg = json.loads(args.json)
        except ValueError as exc:
            raise InputError(f"raw: not JSON: {exc}") from exc
        if not isinstance(msg, dict):
            raise InputError("raw: the request must be a JSON object")
        return msg
    if r == "set-force":
        msg: dict[str, Any] = {"cmd": "set_force"}
        if args.profile is not None:
            if args.value:
                raise InputError("set-force: give a value or --profile, not both")
            try:
                msg["profile"] = json.loads(args.profile)
            except ValueError as exc:
                raise InputError(f"--profile: not JSON: {exc}") from exc
        elif len(args.value) == 1:
            msg["value"] = args.value[0]
        elif len(args.value) == 6:
            if args.axis is not None:
                raise InputError("set-force: --axis goes with one value, not six")
            msg["value"] = list(args.value)
        else:
            raise InputError(f"set-force: give one value or six, got {len(args.value)}")
        if args.axis is not None:
            msg["axis"] = args.axis
        return msg
    if r == "set-gains":
        msg = {"cmd": "set_gains", "axis": args.axis}
        for name in ("m", "b", "k", "ki"):
            if getattr(args, name) is not None:
                msg[name] = getattr(args, name)
        if args.u_max is not None:
            if args.u_max == "inf":
                msg["u_max"] = "inf"
            else:
                try:
                    msg["u_max"] = float(args.u_max)
                except ValueError as exc:
                    raise InputError(f"--u-max = {args.u_max!r}: a number or inf") from exc
        return msg
    return {"cmd": r}


def run(args: argparse.Namespace) -> int:
    """Send the request; print the reply; 0 accepted, 1 refused, 2 no daemon (or another
    user's socket: nothing sent)."""
    from iaac.errors import UnsafeSocketError
    from iaac.run import api
    from iaac.run.sockets import default_socket_path

    msg = build_request(args)
    try:
        path = args.socket or default_socket_path()
        reply = api.request(path, msg, timeout=args.timeout)
    except UnsafeSocketError as exc:
        print(f"iaac ctl: refusing the socket: {exc}", file=sys.stderr)
        return Exit.USAGE
    except OSError as exc:
        print(f"iaac ctl: no daemon answers on {path}: {exc}", file=sys.stderr)
        return Exit.USAGE
    print(json.dumps(reply, indent=2))
    if not reply.get("ok"):
        err = reply.get("error", {})
        print(f"iaac ctl: refused ({err.get('code')}): {err.get('message')}", file=sys.stderr)
        return Exit.NEGATIVE
    return Exit.OK
