"""The control API: JSON lines over a local Unix-domain socket (see docs/api.md).

Each request is one JSON object on one line; each gets one reply line, ``{"ok": true, ...}`` or
``{"ok": false, "error": {"code": ..., "message": ...}}`` whose message is one line naming the
field, the value (a short prefix of it) and what is allowed. A malformed or out-of-range request
changes nothing: every field is validated (gains against the same rules as the configuration
file, the sampled-loop stability check included) before anything is sent to the engine.

Whatever a client sends, it gets a reply with a reason or, beyond the bounds below, one refusal
line and the end of its connection; the daemon never raises, never recurses on the client's
data and never waits on one client:

- a line is at most :data:`MAX_LINE` bytes (a longer one is refused, its rest read and dropped,
  and the connection goes on), nests arrays and objects at most :data:`MAX_DEPTH` deep (checked
  before it is parsed: :func:`json.loads` recurses), and holds finite numbers only (NaN,
  Infinity, 1e400, an integer beyond a double) — each refused naming its field;
- at most :data:`MAX_CONNECTIONS` connections are served at once; one more is refused
  (``busy``) and closed;
- a line begun must end within :data:`LINE_TIMEOUT`, and a client must read its replies: beyond
  :data:`MAX_PENDING_OUTPUT` bytes unread, nothing more is read from it, and a reply that waits
  :data:`WRITE_TIMEOUT` ends the connection.

- :func:`dispatch` maps one request to a reply against a :class:`ControlTarget` (the supervisor);
- :class:`ControlServer` serves it on a socket (mode 0600) from one thread (non-blocking I/O on
  every connection, one request per connection in turn), with a clean shutdown, to peers of its
  own uid or root only (``SO_PEERCRED``; anyone else gets ``forbidden``); given the cycle's
  reserved CPUs it runs on the others, at the normal scheduler's priority (never the cycle's);
- :func:`request` is the client (``iaac ctl``): it talks only to a socket owned by, and a daemon
  running as, its own uid or root, and retries its connection while the daemon's queue is full.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import random
import re
import selectors
import socket
import stat
import struct
import threading
import time
from collections import deque
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol

from iaac.errors import ApiError, ConfigError, EngineError, UnsafeSocketError
from iaac.run import config as cfg
from iaac.run import sockets

__all__ = [
    "COMMANDS",
    "ERROR_CODES",
    "LINE_TIMEOUT",
    "LISTEN_BACKLOG",
    "MAX_CONNECTIONS",
    "MAX_DEPTH",
    "MAX_LINE",
    "MAX_PENDING_OUTPUT",
    "WRITE_TIMEOUT",
    "ApiError",
    "ControlServer",
    "ControlTarget",
    "check_json",
    "dispatch",
    "parse_json",
    "peer_uid",
    "request",
    "shown",
]

#: Commands of the protocol.
COMMANDS: tuple[str, ...] = (
    "status",
    "set_force",
    "set_gains",
    "start",
    "pause",
    "stop",
    "shutdown",
)
#: Error codes a reply may carry.
ERROR_CODES: tuple[str, ...] = (
    "bad_json",
    "bad_request",
    "unknown_command",
    "invalid_value",
    "unstable_gains",
    "engine_error",
    "internal_error",
    "forbidden",
    "busy",
    "timeout",
)
#: Longest request line accepted, bytes.
MAX_LINE = 65536
#: Deepest nesting of arrays and objects in a request (the request object is level 1; a
#: profile of 8 pieces needs 5).
MAX_DEPTH = 32
#: Connections served at once; one more gets a ``busy`` line and is closed.
MAX_CONNECTIONS = 256
#: Seconds a client may take to finish a request line it began (then a ``timeout`` line, and
#: the connection is closed).
LINE_TIMEOUT = 10.0
#: Seconds a reply may wait for a client that does not read it (then the connection is closed).
WRITE_TIMEOUT = 10.0
#: Bytes of replies a client may leave unread before nothing more is read from it.
MAX_PENDING_OUTPUT = 1 << 20
#: Bytes of an over-long line read and dropped after its refusal, before the connection is
#: closed instead.
MAX_DISCARD = 64 << 20
#: Connections the kernel holds for the daemon before it accepts them (listen(2)'s backlog).
LISTEN_BACKLOG = 128
#: How long :func:`request` retries a refused connection while the socket file exists (a daemon
#: between bind and listen), s: a dead daemon's socket is reported this soon.
REFUSED_RETRY = 0.5
#: Characters of a value a message quotes.
SHOWN = 40

_GAIN_KEYS = ("m", "b", "k", "ki", "u_max")


# ---- values as messages show them, and JSON as the API reads it ------------------------------


def shown(value: object, limit: int = SHOWN) -> str:
    """A value as a message quotes it: its repr (its text as the request wrote it, for a
    number JSON cannot hold), cut to ``limit`` characters with the length said."""
    text = getattr(value, "text", None)
    if text is None:
        try:
            text = repr(value)
        except ValueError:  # an integer past Python's own conversion limit
            text = "an integer of more than 4300 digits"
    if len(text) <= limit:
        return text
    return f"{text[:limit]}… ({len(text)} characters)"


class _NotFinite(float):
    """A number JSON text holds but a double cannot (NaN, Infinity, 1e400), with its text, so
    that the refusal quotes what the client wrote."""

    text: str

    def __new__(cls, text: str) -> _NotFinite:
        x = super().__new__(cls, float(text.replace("Infinity", "inf")))
        x.text = text
        return x


def _parse_float(text: str) -> float:
    x = float(text)
    return x if math.isfinite(x) else _NotFinite(text)


_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.S)
_NOT_BRACKET = re.compile(rb"[^\[\]{}]+")


def nesting_depth(data: bytes | str, limit: int = MAX_DEPTH) -> int:
    """How deep arrays and objects nest in JSON text ``data``, without parsing it (a linear
    scan, no recursion): at most ``limit`` when they nest no deeper (an upper bound: the count
    of opening brackets when it is that small), else ``limit + 1``. Strings are skipped; for
    text that stops being JSON somewhere the scan counts on, so it never finds less than a
    parser would reach."""
    raw = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else bytes(data)
    opening = raw.count(b"[") + raw.count(b"{")
    if opening <= limit:
        return opening
    brackets = _NOT_BRACKET.sub(b"", _STRING.sub(b"", raw))
    depth = deepest = 0
    for c in brackets:
        if c in (0x5B, 0x7B):
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return limit + 1
        else:
            depth = max(depth - 1, 0)
    return deepest


def _path(parent: str, key: object) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    k = str(key)
    k = k if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,31}", k) else shown(k, 24)
    return f"{parent}.{k}" if parent else k


def check_json(value: object, where: str = "") -> None:
    """Refuses (``ApiError``, ``invalid_value``) the first number of a parsed request that a
    double cannot hold, by its path: NaN or Infinity, a float beyond the double range (1e400,
    parsed as infinite), an integer beyond it (a 400-digit one)."""
    stack: list[tuple[str, object]] = [(where, value)]
    while stack:
        path, v = stack.pop()
        name = path or "the request"
        if isinstance(v, float) and not math.isfinite(v):
            raise ApiError(
                "invalid_value",
                f"{name} = {shown(v)} is not a finite number; "
                f"allowed: finite numbers within ±1.8e308 (JSON has no NaN or "
                f"Infinity)",
            )
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 1 << 1024:
            raise ApiError(
                "invalid_value",
                f"{name} = {shown(v)} is out of range; allowed: "
                "a number within ±1.8e308 (a double)",
            )
        if isinstance(v, dict):
            stack.extend((_path(path, k), x) for k, x in reversed(list(v.items())))
        elif isinstance(v, list):
            stack.extend((_path(path, i), x) for i, x in reversed(list(enumerate(v))))


def parse_json(line: bytes | str, what: str = "the request") -> Any:
    """``line`` parsed as the API reads a request: at most :data:`MAX_LINE` bytes and
    :data:`MAX_DEPTH` levels deep, checked before it is parsed, every number finite (NaN,
    Infinity, 1e400 and integers beyond a double refused naming their place). Raises
    ``ApiError`` (``bad_request``, ``bad_json`` or ``invalid_value``) with a one-line message
    naming ``what``."""
    size = len(line.encode("utf-8", "surrogatepass") if isinstance(line, str) else line)
    if size > MAX_LINE:
        raise ApiError(
            "bad_request",
            f"{what} is {size} bytes long; allowed: at most {MAX_LINE} bytes on one line",
        )
    if nesting_depth(line) > MAX_DEPTH:
        raise ApiError(
            "bad_request",
            f"{what} nests arrays and objects more than {MAX_DEPTH} "
            f"levels deep; allowed: at most {MAX_DEPTH}",
        )
    try:
        value = json.loads(line, parse_float=_parse_float, parse_constant=_NotFinite)
    except UnicodeDecodeError as exc:
        raise ApiError(
            "bad_json",
            f"{what} is not UTF-8 text (byte {exc.start}); allowed: one JSON object per line",
        ) from None
    except RecursionError:  # not expected below MAX_DEPTH; a refusal all the same
        raise ApiError(
            "bad_request", f"{what} nests too deeply to parse; allowed: at most {MAX_DEPTH} levels"
        ) from None
    except ValueError as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ApiError(
            "bad_json",
            f"{what} is not JSON ({shown(text, 120)}); allowed: one JSON object per line",
        ) from None
    check_json(value)
    return value


class ControlTarget(Protocol):
    """What the API acts on (the supervisor). Methods are called only with validated values."""

    def status(self) -> dict[str, Any]:
        """A JSON-able status snapshot."""

    def current_config(self) -> cfg.Config:
        """The configuration in force now (its gains as changed by ``set_gains``)."""

    def current_fd(self) -> tuple[float, ...]:
        """The desired wrench commanded now."""

    def set_force(self, fd: tuple[float, ...] | None, profile: Any, axis: int) -> None:
        """A constant wrench, or a profile fd(t) on ``axis`` from now on (its description:
        a number or a profile table)."""

    def set_gains(self, config: cfg.Config, axis: int) -> None:
        """Apply ``config``'s gains of ``axis`` (bumpless, in the engine)."""

    def start(self) -> None:
        """Start or resume the task."""

    def pause(self) -> None:
        """Pause the task."""

    def stop(self) -> None:
        """Stop the task (ramp down, retract)."""

    def shutdown(self) -> None:
        """Stop and shut the daemon down."""


def _axis(value: object, force_axes: tuple[int, ...], field: str = "axis") -> int:
    if not isinstance(value, str) or value not in cfg.AXIS_NAMES:
        raise ApiError(
            "invalid_value",
            f"{field} = {shown(value)} is invalid; allowed: one of " + ", ".join(cfg.AXIS_NAMES),
        )
    a = cfg.AXIS_NAMES.index(value)
    if a not in force_axes:
        raise ApiError(
            "invalid_value",
            f"{field} = {shown(value)} is not a force-controlled "
            "axis; allowed: " + ", ".join(cfg.AXIS_NAMES[i] for i in force_axes),
        )
    return a


def _number(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ApiError("invalid_value", f"{field} = {shown(value)} is invalid; allowed: a number")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise ApiError(
            "invalid_value",
            f"{field} = {shown(value)} is not a finite number; "
            "allowed: a finite number within ±1.8e308",
        )
    return x


def _check_keys(req: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    extra = sorted(str(k) for k in set(req) - set(allowed) - {"cmd", "id"})
    if extra:
        raise ApiError(
            "bad_request",
            f"unknown field {shown(extra[0], 24)} for "
            f"{shown(req['cmd'], 24)}; allowed: " + ", ".join(allowed or ("none",)),
        )


def _set_force(req: Mapping[str, Any], target: ControlTarget) -> dict[str, Any]:
    _check_keys(req, ("value", "profile", "axis"))
    config = target.current_config()
    limit = config.safety.force_limit
    has_value, has_profile = "value" in req, "profile" in req
    if has_value == has_profile:
        raise ApiError(
            "bad_request",
            "set_force needs exactly one of `value` (a number, or six for fx … tz) and `profile`",
        )
    axes = config.force_axes
    axis = axes[0] if "axis" not in req else _axis(req["axis"], axes)
    if has_value:
        value = req["value"]
        if isinstance(value, list):
            if "axis" in req:
                raise ApiError("bad_request", "`axis` goes with a single `value`, not six")
            if len(value) != 6:
                raise ApiError(
                    "invalid_value",
                    f"value = {shown(value)} has {len(value)} "
                    "components; allowed: a number or six (fx, fy, fz, tx, ty, tz)",
                )
            fd = tuple(_number(f"value[{i}]", v) for i, v in enumerate(value))
        else:
            v = _number("value", value)
            fd_list = list(target.current_fd())
            fd_list[axis] = v
            fd = tuple(fd_list)
        for i, v in enumerate(fd):
            if abs(v) > limit[i]:
                field = "value" if not isinstance(value, list) else f"value[{i}]"
                raise ApiError(
                    "invalid_value",
                    f"{field} = {v:g} is out of range; allowed: "
                    f"|fd| <= {limit[i]:g} (safety.force_limit[{i}])",
                )
        target.set_force(fd, None, axis)
        return {"fd": list(fd)}
    profile = req["profile"]
    try:
        # Within the force limit for all time (exactly, from its pieces) and no faster than
        # the loop can follow: the same rule as a task's fd in the configuration.
        config.check_profile("profile", profile, axis)
    except ConfigError as exc:
        raise ApiError("invalid_value", _one_line(exc)) from exc
    target.set_force(None, profile, axis)
    return {"profile": profile, "axis": cfg.AXIS_NAMES[axis]}


def _gain_value(name: str, value: object) -> float | str:
    """A gain as the request gives it: a finite number, or ``"inf"`` for ``u_max``."""
    if name == "u_max" and value == "inf":
        return "inf"
    return _number(name, value)


def _set_gains(req: Mapping[str, Any], target: ControlTarget) -> dict[str, Any]:
    _check_keys(req, ("axis", *_GAIN_KEYS))
    config = target.current_config()
    axes = config.force_axes
    if "axis" not in req:
        raise ApiError(
            "bad_request",
            "set_gains needs `axis` (one of " + ", ".join(cfg.AXIS_NAMES[i] for i in axes) + ")",
        )
    axis = _axis(req["axis"], axes)
    given = {k: _gain_value(k, req[k]) for k in _GAIN_KEYS if k in req}
    if not given:
        raise ApiError("bad_request", "set_gains needs at least one of " + ", ".join(_GAIN_KEYS))
    if config.controller.law == "classical" and "ki" in given:
        raise ApiError("invalid_value", "ki is not a gain of law = 'classical'")
    controller = config.to_dict()["controller"]
    changes = {}
    for name, v in given.items():
        values = list(controller[name])
        values[axis] = v
        changes[name] = values
    try:
        # The file's own rules: ranges, the range the sampled analysis describes, and the
        # sampled loop's stability with the cycle's filter and delay.
        new = config.with_changes({"controller": changes})
    except ConfigError as exc:
        raise ApiError(
            "unstable_gains" if getattr(exc, "unstable", False) else "invalid_value", _one_line(exc)
        ) from exc
    _check_transition(config, new, axis)
    target.set_gains(new, axis)
    gains = new.gains(axis)
    out: dict[str, Any] = {
        "axis": cfg.AXIS_NAMES[axis],
        "gains": {k: ("inf" if math.isinf(v) else v) for k, v in gains.items()},
    }
    if new.controller.law == "iaac":
        out["ki_bound"] = new.ki_bound(axis)
        out["stable"] = True
    return out


#: Points of the way from the old gains to the new ones at which the loop is checked too.
_TRANSITION_CHECKS = (0.25, 0.5, 0.75)


def _check_transition(old: cfg.Config, new: cfg.Config, axis: int) -> None:
    """The engine moves m, b, k and ki along the straight line from the gains in force to the
    new ones (docs/api.md): both ends are in the sampled range, so is the line, and the loop
    must be stable along it too (checked at a few points; ``unstable_gains`` otherwise)."""
    if new.controller.law != "iaac" or new.controller.allow_unstable:
        return
    a, b = old.gains(axis), new.gains(axis)
    moving = [n for n in ("m", "b", "k", "ki") if a[n] != b[n]]
    if not moving:
        return
    controller = new.to_dict()["controller"]
    for s in _TRANSITION_CHECKS:
        changes = {}
        for name in moving:
            values = list(controller[name])
            values[axis] = a[name] + s * (b[name] - a[name])
            changes[name] = values
        try:
            new.with_changes({"controller": changes})
        except ConfigError as exc:
            raise ApiError(
                "unstable_gains",
                f"set_gains: the transition from the gains in "
                f"force ({', '.join(f'{n} = {a[n]:g}' for n in moving)}) passes an "
                f"unstable loop {s:.0%} of the way ({_one_line(exc, 200)}); "
                "allowed: a change whose every intermediate set is stable (make it "
                "in smaller steps)",
            ) from exc


def _simple(name: str) -> Any:
    def run(req: Mapping[str, Any], target: ControlTarget) -> dict[str, Any]:
        _check_keys(req, ())
        getattr(target, name)()
        return {}

    return run


def _status(req: Mapping[str, Any], target: ControlTarget) -> dict[str, Any]:
    _check_keys(req, ())
    return {"status": target.status()}


_HANDLERS = {
    "status": _status,
    "set_force": _set_force,
    "set_gains": _set_gains,
    "start": _simple("start"),
    "pause": _simple("pause"),
    "stop": _simple("stop"),
    "shutdown": _simple("shutdown"),
}


def _one_line(exc: BaseException, limit: int = 400) -> str:
    """An exception's message as a reply carries it: its first line, at most ``limit``
    characters."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text if len(text) <= limit else text[:limit] + "…"


def _error(code: str, message: str, rid: object = None) -> dict[str, Any]:
    out: dict[str, Any] = {"ok": False, "error": {"code": code, "message": message}}
    if rid is not None:
        out["id"] = rid
    return out


def dispatch(line: str | bytes, target: ControlTarget) -> dict[str, Any]:
    """The reply to one request line (never raises)."""
    try:
        req = parse_json(line)
    except ApiError as exc:
        return _error(exc.code, str(exc))
    if not isinstance(req, dict):
        return _error(
            "bad_request",
            f"the request = {shown(req)} is not an object; allowed: a JSON object with a `cmd`",
        )
    rid = req.get("id")
    cmd = req.get("cmd")
    if not isinstance(cmd, str):
        what = "cmd is missing" if "cmd" not in req else f"cmd = {shown(cmd)} is not a string"
        return _error("bad_request", f"{what}; allowed: " + ", ".join(COMMANDS), rid)
    handler = _HANDLERS.get(cmd)
    if handler is None:
        import difflib

        near = difflib.get_close_matches(cmd[:64], COMMANDS, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        return _error(
            "unknown_command",
            f"cmd = {shown(cmd)} is unknown{hint}; allowed: " + ", ".join(COMMANDS),
            rid,
        )
    try:
        body = handler(req, target)
    except ApiError as exc:
        return _error(exc.code, str(exc), rid)
    except EngineError as exc:
        return _error("engine_error", _one_line(exc), rid)
    except ValueError as exc:  # a command's own check (iaac.run.engine)
        return _error("invalid_value", _one_line(exc), rid)
    except Exception as exc:  # noqa: BLE001 — a reply, not a dead connection
        return _error("internal_error", f"{type(exc).__name__}: {_one_line(exc)}", rid)
    out = {"ok": True, **body}
    if rid is not None:
        out["id"] = rid
    return out


def _encode(reply: Mapping[str, Any]) -> bytes:
    def fix(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
        if isinstance(x, dict):
            return {k: fix(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [fix(v) for v in x]
        return x

    try:
        return json.dumps(fix(reply), allow_nan=False).encode() + b"\n"
    except (TypeError, ValueError, RecursionError) as exc:
        rid = reply.get("id") if isinstance(reply.get("id"), (str, int, type(None))) else None
        return (
            json.dumps(
                _error("internal_error", f"the reply could not be encoded: {_one_line(exc)}", rid)
            ).encode()
            + b"\n"
        )


_PEERCRED = struct.Struct("3i")  # struct ucred: pid, uid, gid


def peer_uid(sock: socket.socket) -> int:
    """The uid of the process at the other end of a connected Unix socket (``SO_PEERCRED``: for
    a client, the daemon's at its listen(); for the daemon, the client's at its connect())."""
    _pid, uid, _gid = _PEERCRED.unpack(
        sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, _PEERCRED.size)
    )
    return int(uid)


def _allowed() -> str:
    mine = os.geteuid()
    return f"{sockets.uid_label(mine)} (this process)" + ("" if mine == 0 else " or uid 0 (root)")


class _Conn:
    """One client connection of the server: what it sent that was not answered yet, the
    replies it has not read, and when its current line began."""

    __slots__ = (
        "closing",
        "discarded",
        "discarding",
        "eof",
        "inbuf",
        "line_since",
        "mask",
        "outbuf",
        "sock",
        "stalled_since",
    )

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.line_since = 0.0  # when the unfinished line at the end of inbuf began
        self.stalled_since = 0.0  # when outbuf last could not be written in full
        self.discarding = False  # dropping the rest of an over-long line
        self.discarded = 0
        self.eof = False  # the client shut its side: answer what is there, then close
        self.closing = False  # close once outbuf is written
        self.mask = 0

    def has_line(self) -> bool:
        return not self.discarding and (b"\n" in self.inbuf or (self.eof and bool(self.inbuf)))

    def wants_read(self) -> bool:
        return (
            not (self.eof or self.closing)
            and len(self.outbuf) < MAX_PENDING_OUTPUT
            and len(self.inbuf) <= 2 * MAX_LINE
        )


def thread_policy(avoid_cpus: Iterable[int]) -> str | None:
    """Keeps the calling thread off ``avoid_cpus`` (the cycle's reserved CPUs) and on the normal
    scheduler (never a real-time priority it might have inherited), so that nothing it does
    competes with the cycle. Returns a warning when that cannot be done (every CPU it may use
    is reserved), else None."""
    avoid = {int(c) for c in avoid_cpus}
    note = None
    if avoid and hasattr(os, "sched_setaffinity"):
        allowed = os.sched_getaffinity(0)
        others = allowed - avoid
        if not others:
            note = (
                f"the control API runs on CPUs {sorted(allowed)}, all reserved for the "
                "cycle (cycle.cpus): it competes with the cycle there"
            )
        elif others != allowed:
            os.sched_setaffinity(0, others)
    if hasattr(os, "sched_getscheduler"):
        with contextlib.suppress(OSError):
            if os.sched_getscheduler(0) in (os.SCHED_FIFO, os.SCHED_RR):
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return note


class _Server:
    """The listening socket and the loop that serves every connection from one thread."""

    def __init__(
        self,
        path: str,
        target: ControlTarget,
        on_request: Any,
        max_connections: int,
        avoid_cpus: tuple[int, ...],
    ) -> None:
        self.path = path
        self.target = target
        self.on_request = on_request
        self.max_connections = max_connections
        self.avoid_cpus = avoid_cpus
        self.conns: dict[int, _Conn] = {}
        self.refused_busy = 0
        self.thread_note: str | None = None
        self.native_id: int | None = None
        self._closing = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            # Created 0600 from the start (umask), not chmod-ed after a window.
            old = os.umask(0o177)
            try:
                self.listener.bind(path)
            finally:
                os.umask(old)
            os.chmod(path, 0o600)
            self.listener.listen(LISTEN_BACKLOG)
            self.listener.setblocking(False)
        except BaseException:
            self.close_sockets()
            raise

    def close_sockets(self) -> None:
        for s in (self.listener, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                s.close()

    def wake(self) -> None:
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")

    def shutdown(self) -> None:
        self._closing.set()
        self.wake()

    # ---- the loop --------------------------------------------------------------------------

    def serve_forever(self) -> None:
        self.native_id = threading.get_native_id()
        with contextlib.suppress(OSError):
            self.thread_note = thread_policy(self.avoid_cpus)
        sel = selectors.DefaultSelector()
        sel.register(self.listener, selectors.EVENT_READ, "listen")
        sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        ready: deque[_Conn] = deque()
        next_sweep = 0.0
        try:
            while not self._closing.is_set():
                events = sel.select(0 if ready else 0.25)
                now = time.monotonic()
                for key, mask in events:
                    if key.data == "listen":
                        self._accept(sel, now)
                    elif key.data == "wake":
                        with contextlib.suppress(OSError):
                            self._wake_r.recv(4096)
                    else:
                        conn: _Conn = key.data
                        if mask & selectors.EVENT_WRITE:
                            self._flush(conn, now)
                        if mask & selectors.EVENT_READ and not conn.closing:
                            self._read(conn, now)
                        if conn.has_line() and conn not in ready:
                            ready.append(conn)
                        self._update(sel, conn)
                # One request of each connection that has one, in turn: a flood on one
                # connection delays the others by one request each, not by the flood.
                for _ in range(len(ready)):
                    conn = ready.popleft()
                    if conn.sock.fileno() < 0 or conn.closing:
                        continue
                    self._answer_one(conn, time.monotonic())
                    if conn.has_line() and len(conn.outbuf) < MAX_PENDING_OUTPUT:
                        ready.append(conn)
                    self._update(sel, conn)
                if now >= next_sweep:
                    next_sweep = now + 0.1
                    self._sweep(sel, now)
        finally:
            for conn in list(self.conns.values()):
                self._close(sel, conn)
            sel.close()

    def _accept(self, sel: selectors.BaseSelector, now: float) -> None:
        for _ in range(64):
            try:
                sock, _addr = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            refusal = self._refusal(sock)
            if refusal is not None:
                with contextlib.suppress(OSError):
                    sock.send(_encode(refusal), socket.MSG_DONTWAIT)
                with contextlib.suppress(OSError):
                    sock.close()
                continue
            sock.setblocking(False)
            conn = _Conn(sock)
            self.conns[sock.fileno()] = conn
            self._update(sel, conn)

    def _refusal(self, sock: socket.socket) -> dict[str, Any] | None:
        """Peers of the daemon's uid or root only; and no more than ``max_connections`` at
        once. A refused peer gets one line, sent without waiting, and is closed."""
        try:
            uid = peer_uid(sock)
        except OSError:
            return _error(
                "forbidden", "the connection's credentials cannot be read; allowed: " + _allowed()
            )
        if uid not in sockets.trusted_uids():
            return _error(
                "forbidden",
                f"connection from {sockets.uid_label(uid)} refused; allowed: " + _allowed(),
            )
        if len(self.conns) >= self.max_connections:
            self.refused_busy += 1
            return _error(
                "busy",
                f"connections = {len(self.conns)} open is the most served at "
                f"once; allowed: at most {self.max_connections} (close one, or retry)",
            )
        return None

    def _read(self, conn: _Conn, now: float) -> None:
        if not conn.wants_read():
            return
        try:
            data = conn.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            conn.closing, conn.outbuf = True, bytearray()
            return
        if not data:
            conn.eof = True
            return
        if conn.discarding:
            nl = data.find(b"\n")
            if nl < 0:
                conn.discarded += len(data)
                if conn.discarded > MAX_DISCARD:
                    conn.closing = True
                return
            conn.discarding = False
            data = data[nl + 1 :]
            if not data:
                return
        if not conn.inbuf or conn.inbuf.endswith(b"\n"):
            conn.line_since = now
        conn.inbuf += data
        self._check_length(conn, now)

    def _check_length(self, conn: _Conn, now: float) -> None:
        """An unfinished line longer than :data:`MAX_LINE`: refused now, the rest of it dropped
        as it comes (the connection goes on after it). Complete lines before it are answered
        first (this is looked at again after each)."""
        if len(conn.inbuf) <= MAX_LINE or b"\n" in conn.inbuf:
            return
        tail = len(conn.inbuf)
        head = bytes(conn.inbuf[:SHOWN])
        conn.inbuf = bytearray()
        conn.discarding, conn.discarded = True, tail
        conn.line_since = now
        self._reply(
            conn,
            _error(
                "bad_request",
                f"the request = {shown(head.decode('utf-8', 'replace'))} "
                f"is longer than {MAX_LINE} bytes without a newline; allowed: "
                f"at most {MAX_LINE} bytes on one line (the rest of this line "
                "is dropped)",
            ),
        )

    def _answer_one(self, conn: _Conn, now: float) -> None:
        nl = conn.inbuf.find(b"\n")
        if nl < 0:  # the last line of a client that shut its side
            line, conn.inbuf = bytes(conn.inbuf), bytearray()
        else:
            line, conn.inbuf = bytes(conn.inbuf[: nl + 1]), conn.inbuf[nl + 1 :]
        if conn.inbuf:
            conn.line_since = now
            self._check_length(conn, now)
        if not line.strip():
            return
        reply = dispatch(line, self.target)
        if self.on_request is not None:
            with contextlib.suppress(Exception):
                self.on_request(line, reply)
        self._reply(conn, reply)

    def _reply(self, conn: _Conn, reply: Mapping[str, Any]) -> None:
        if not conn.outbuf:
            conn.stalled_since = time.monotonic()
        conn.outbuf += _encode(reply)
        self._flush(conn, time.monotonic())

    def _flush(self, conn: _Conn, now: float) -> None:
        while conn.outbuf:
            try:
                n = conn.sock.send(conn.outbuf)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # the client went away: nothing more to say to it
                conn.outbuf = bytearray()
                conn.closing = True
                return
            del conn.outbuf[:n]
            conn.stalled_since = now

    def _update(self, sel: selectors.BaseSelector, conn: _Conn) -> None:
        """The connection's interest (reading while it may, writing while replies wait), or its
        end: closing and written, or shut by the client and answered."""
        if conn.sock.fileno() < 0:
            return
        if (conn.closing and not conn.outbuf) or (
            conn.eof and not conn.has_line() and not conn.outbuf
        ):
            self._close(sel, conn)
            return
        mask = (selectors.EVENT_READ if conn.wants_read() else 0) | (
            selectors.EVENT_WRITE if conn.outbuf else 0
        )
        if mask == conn.mask:
            return
        if conn.mask and mask:
            sel.modify(conn.sock, mask, conn)
        elif mask:
            sel.register(conn.sock, mask, conn)
        else:
            sel.unregister(conn.sock)
        conn.mask = mask

    def _close(self, sel: selectors.BaseSelector, conn: _Conn) -> None:
        fd = conn.sock.fileno()
        if fd < 0:
            return
        if conn.mask:
            with contextlib.suppress(KeyError, ValueError):
                sel.unregister(conn.sock)
            conn.mask = 0
        self.conns.pop(fd, None)
        with contextlib.suppress(OSError):
            conn.sock.close()

    def _sweep(self, sel: selectors.BaseSelector, now: float) -> None:
        """The timeouts: a line begun :data:`LINE_TIMEOUT` ago and not finished gets a
        ``timeout`` line and the end of its connection; replies unread for
        :data:`WRITE_TIMEOUT` end it at once."""
        for conn in list(self.conns.values()):
            if conn.outbuf and now - conn.stalled_since > WRITE_TIMEOUT:
                conn.outbuf = bytearray()
                conn.closing = True
            elif (
                not conn.closing
                and (conn.discarding or (conn.inbuf and not conn.has_line()))
                and now - conn.line_since > LINE_TIMEOUT
            ):
                conn.inbuf = bytearray()
                conn.closing = True
                self._reply(
                    conn,
                    _error(
                        "timeout",
                        f"the request line was not finished within "
                        f"{LINE_TIMEOUT:g} s; allowed: a whole line within "
                        f"{LINE_TIMEOUT:g} s of its first byte",
                    ),
                )
            self._update(sel, conn)


def _clear_stale(path: str) -> None:
    """Removes a socket file nobody serves on; refuses a live one (its queue full included), a
    non-socket, or one that cannot be probed."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(st.st_mode):
        raise OSError(
            f"{path} exists and is not a socket; refusing to replace it (allowed: no "
            "file, or the socket of a daemon that has ended)"
        )
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.settimeout(1.0)
        probe.connect(path)
    except ConnectionRefusedError:
        os.unlink(path)
        return
    except FileNotFoundError:
        return
    except OSError as exc:
        if exc.errno != errno.EAGAIN:  # EAGAIN: a daemon whose queue is full
            raise OSError(
                f"{path} exists and cannot be probed ({exc.strerror or exc}); refusing "
                "to replace it"
            ) from exc
    finally:
        probe.close()
    raise OSError(
        f"another iaac daemon is serving on {path}; allowed: a path nobody serves on "
        "(stop that daemon, or give another --socket)"
    )


class ControlServer:
    """Serves the API on a Unix socket from one thread (see the module docs for its bounds).

    Args:
        path: the socket path (a stale socket there is replaced; a live one is refused).
        target: what the requests act on.
        on_request: called with (line, reply) after each request (e.g. to log it).
        serve: answer from now on; False binds and listens only (connections wait in the
            queue) until :meth:`serve` — the daemon binds before its bus comes up.
        max_connections: connections served at once (:data:`MAX_CONNECTIONS`).
        avoid_cpus: CPUs reserved for the cycle (``cycle.cpus``): the server's thread runs on
            the others, at the normal scheduler's priority (:func:`thread_policy`).

    Raises:
        OSError: the path is in use or cannot be bound (one line naming it).
    """

    def __init__(
        self,
        path: str | Path,
        target: ControlTarget,
        on_request: Any = None,
        serve: bool = True,
        max_connections: int = MAX_CONNECTIONS,
        avoid_cpus: Iterable[int] = (),
    ) -> None:
        self.path = str(path)
        _clear_stale(self.path)
        try:
            self._server = _Server(
                self.path, target, on_request, max_connections, tuple(avoid_cpus)
            )
            st = os.lstat(self.path)
        except OSError as exc:
            with contextlib.suppress(AttributeError):
                self._server.close_sockets()
            raise OSError(
                f"cannot serve the control API on {self.path}: {exc.strerror or exc}"
            ) from exc
        self._identity = (st.st_dev, st.st_ino)
        self._thread: threading.Thread | None = None
        if serve:
            self.serve()

    @property
    def native_id(self) -> int | None:
        """The serving thread's id (its ``gettid``), once it runs."""
        return self._server.native_id

    @property
    def thread_note(self) -> str | None:
        """Why the thread could not be kept off the cycle's CPUs, if it could not."""
        return self._server.thread_note

    @property
    def connections(self) -> int:
        """Connections open now."""
        return len(self._server.conns)

    @property
    def refused_busy(self) -> int:
        """Connections refused so far because :data:`MAX_CONNECTIONS` were open."""
        return self._server.refused_busy

    def serve(self) -> None:
        """Starts answering (from a thread), the connections already queued first."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._server.serve_forever, name="iaac-api", daemon=True
            )
            self._thread.start()

    def close(self) -> None:
        """Stops serving, closes open connections and removes the socket file (if it is still
        this server's)."""
        if self._thread is not None:
            self._server.shutdown()
            self._thread.join(timeout=5.0)
        self._server.close_sockets()
        with contextlib.suppress(FileNotFoundError):
            st = os.lstat(self.path)
            if (st.st_dev, st.st_ino) == self._identity:
                os.unlink(self.path)

    def __enter__(self) -> ControlServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_owner(path: str) -> None:
    """Refuses a socket file owned by anyone but this process's uid or root."""
    st = os.stat(path)  # FileNotFoundError: no daemon
    if st.st_uid not in sockets.trusted_uids():
        raise UnsafeSocketError(
            f"{path} is owned by {sockets.uid_label(st.st_uid)}; allowed: "
            f"{_allowed()}; nothing was sent"
        )


def _connect(path: str, deadline: float) -> socket.socket:
    """A connection to ``path``, retried with a short backoff while the daemon's queue is full
    (EAGAIN), until ``deadline``, or refused while the file exists, for :data:`REFUSED_RETRY`."""
    refused_until = min(deadline, time.monotonic() + REFUSED_RETRY)
    delay = 0.002
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            s.settimeout(max(deadline - time.monotonic(), 0.001))
            s.connect(path)
            return s
        except ConnectionRefusedError:
            s.close()
            if time.monotonic() >= refused_until or not os.path.exists(path):
                raise
        except OSError as exc:
            s.close()
            if exc.errno != errno.EAGAIN:
                raise
            if time.monotonic() >= deadline:
                raise OSError(errno.EAGAIN, "its connection queue stayed full") from exc
        except BaseException:
            s.close()
            raise
        time.sleep(min(delay * random.uniform(0.5, 1.5), max(deadline - time.monotonic(), 0)))
        delay = min(delay * 2, 0.05)


def request(path: str | Path, message: Mapping[str, Any], timeout: float = 5.0) -> dict[str, Any]:
    """Sends one request and returns the reply (the client side of ``iaac ctl``).

    Before anything is sent, the socket file must be owned by this process's uid or root, and
    so must the daemon answering on it be (``SO_PEERCRED``). ``timeout`` bounds the whole
    exchange: the connection (retried while the daemon's queue is full) and the reply.

    Raises:
        iaac.errors.UnsafeSocketError: the socket or the daemon is another user's.
        OSError: nobody serves on ``path`` (or the connection failed, or timed out).
    """
    path = str(path)
    deadline = time.monotonic() + timeout
    data = json.dumps(message, allow_nan=False).encode() + b"\n"
    _check_owner(path)
    with _connect(path, deadline) as s:
        uid = peer_uid(s)
        if uid not in sockets.trusted_uids():
            raise UnsafeSocketError(
                f"the daemon on {path} runs as {sockets.uid_label(uid)}; "
                f"allowed: {_allowed()}; nothing was sent"
            )
        s.settimeout(max(deadline - time.monotonic(), 0.001))
        s.sendall(data)
        buf = b""
        while not buf.endswith(b"\n"):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no reply within {timeout:g} s")
            s.settimeout(remaining)
            chunk = s.recv(65536)
            if not chunk:
                raise OSError("the daemon closed the connection without a reply")
            buf += chunk
    try:
        reply: dict[str, Any] = json.loads(buf)
    except ValueError as exc:
        raise OSError(f"the reply is not JSON: {exc}") from exc
    return reply
