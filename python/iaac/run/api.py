"""The control API: JSON lines over a local Unix-domain socket (see docs/api.md).

Each request is one JSON object on one line; each gets one reply line, ``{"ok": true, ...}`` or
``{"ok": false, "error": {"code": ..., "message": ...}}`` whose message names the field. A
malformed or out-of-range request changes nothing: every field is validated (gains against the
same rules as the configuration file, the sampled-loop stability check included) before anything
is sent to the engine.

- :func:`dispatch` maps one request to a reply against a :class:`ControlTarget` (the supervisor);
- :class:`ControlServer` serves it on a socket (mode 0600) from a thread, with a clean shutdown,
  to peers of its own uid or root only (``SO_PEERCRED``; anyone else gets ``forbidden``);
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
import socket
import socketserver
import stat
import struct
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from iaac.errors import ApiError, ConfigError, EngineError, UnsafeSocketError
from iaac.run import config as cfg
from iaac.run import sockets

__all__ = [
    "COMMANDS",
    "ERROR_CODES",
    "LISTEN_BACKLOG",
    "MAX_LINE",
    "ApiError",
    "ControlServer",
    "ControlTarget",
    "dispatch",
    "peer_uid",
    "request",
]

#: Commands of the protocol.
COMMANDS: tuple[str, ...] = ("status", "set_force", "set_gains", "start", "pause", "stop",
                             "shutdown")
#: Error codes a reply may carry.
ERROR_CODES: tuple[str, ...] = ("bad_json", "bad_request", "unknown_command", "invalid_value",
                                "unstable_gains", "engine_error", "internal_error", "forbidden")
#: Longest request line accepted, bytes.
MAX_LINE = 65536
#: Connections the kernel holds for the daemon before it accepts them (listen(2)'s backlog).
LISTEN_BACKLOG = 128
#: How long :func:`request` retries a refused connection while the socket file exists (a daemon
#: between bind and listen), s: a dead daemon's socket is reported this soon.
REFUSED_RETRY = 0.5

_GAIN_KEYS = ("m", "b", "k", "ki", "u_max")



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
        raise ApiError("invalid_value", f"{field} = {value!r} is invalid; allowed: one of "
                       + ", ".join(cfg.AXIS_NAMES))
    a = cfg.AXIS_NAMES.index(value)
    if a not in force_axes:
        raise ApiError("invalid_value", f"{field} = {value!r} is not a force-controlled axis; "
                       "allowed: " + ", ".join(cfg.AXIS_NAMES[i] for i in force_axes))
    return a


def _number(field: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ApiError("invalid_value", f"{field} = {value!r} is invalid; allowed: a number")
    x = float(value)
    if not math.isfinite(x):
        raise ApiError("invalid_value", f"{field} = {value!r} is invalid; allowed: a finite "
                       "number")
    return x


def _check_keys(req: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    extra = sorted(set(req) - set(allowed) - {"cmd", "id"})
    if extra:
        raise ApiError("bad_request", f"unknown field {extra[0]!r} for {req['cmd']!r}; "
                       "allowed: " + ", ".join(allowed or ("none",)))


def _set_force(req: Mapping[str, Any], target: ControlTarget) -> dict[str, Any]:
    _check_keys(req, ("value", "profile", "axis"))
    config = target.current_config()
    limit = config.safety.force_limit
    has_value, has_profile = "value" in req, "profile" in req
    if has_value == has_profile:
        raise ApiError("bad_request", "set_force needs exactly one of `value` (a number, or six "
                       "for fx … tz) and `profile`")
    axes = config.force_axes
    axis = axes[0] if "axis" not in req else _axis(req["axis"], axes)
    if has_value:
        value = req["value"]
        if isinstance(value, list):
            if "axis" in req:
                raise ApiError("bad_request", "`axis` goes with a single `value`, not six")
            if len(value) != 6:
                raise ApiError("invalid_value", f"value has {len(value)} components; allowed: "
                               "a number or six (fx, fy, fz, tx, ty, tz)")
            fd = tuple(_number(f"value[{i}]", v) for i, v in enumerate(value))
        else:
            v = _number("value", value)
            fd_list = list(target.current_fd())
            fd_list[axis] = v
            fd = tuple(fd_list)
        for i, v in enumerate(fd):
            if abs(v) > limit[i]:
                field = "value" if not isinstance(value, list) else f"value[{i}]"
                raise ApiError("invalid_value", f"{field} = {v:g} is out of range; allowed: "
                               f"|fd| <= {limit[i]:g} (safety.force_limit[{i}])")
        target.set_force(fd, None, axis)
        return {"fd": list(fd)}
    profile = req["profile"]
    try:
        # Within the force limit for all time (exactly, from its pieces) and no faster than
        # the loop can follow: the same rule as a task's fd in the configuration.
        config.check_profile("profile", profile, axis)
    except ConfigError as exc:
        raise ApiError("invalid_value", str(exc)) from exc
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
        raise ApiError("bad_request", "set_gains needs `axis` (one of "
                       + ", ".join(cfg.AXIS_NAMES[i] for i in axes) + ")")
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
        raise ApiError("unstable_gains" if exc.unstable else "invalid_value", str(exc)) from exc
    target.set_gains(new, axis)
    gains = new.gains(axis)
    out: dict[str, Any] = {"axis": cfg.AXIS_NAMES[axis],
                           "gains": {k: ("inf" if math.isinf(v) else v) for k, v in gains.items()}}
    if new.controller.law == "iaac":
        out["ki_bound"] = new.ki_bound(axis)
        out["stable"] = True
    return out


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


def _error(code: str, message: str, rid: object = None) -> dict[str, Any]:
    out: dict[str, Any] = {"ok": False, "error": {"code": code, "message": message}}
    if rid is not None:
        out["id"] = rid
    return out


def dispatch(line: str | bytes, target: ControlTarget) -> dict[str, Any]:
    """The reply to one request line (never raises)."""
    try:
        req = json.loads(line)
    except (ValueError, UnicodeDecodeError) as exc:
        return _error("bad_json", f"the request is not JSON: {exc}")
    if not isinstance(req, dict):
        return _error("bad_request", "the request must be a JSON object with a `cmd`")
    rid = req.get("id")
    cmd = req.get("cmd")
    if not isinstance(cmd, str):
        return _error("bad_request", "cmd is missing; allowed: " + ", ".join(COMMANDS), rid)
    handler = _HANDLERS.get(cmd)
    if handler is None:
        import difflib

        near = difflib.get_close_matches(cmd, COMMANDS, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        return _error("unknown_command", f"cmd = {cmd!r} is unknown{hint}; allowed: "
                      + ", ".join(COMMANDS), rid)
    try:
        body = handler(req, target)
    except ApiError as exc:
        return _error(exc.code, str(exc), rid)
    except EngineError as exc:
        return _error("engine_error", str(exc), rid)
    except ValueError as exc:  # a command's own check (iaac.run.engine)
        return _error("invalid_value", str(exc), rid)
    except Exception as exc:  # noqa: BLE001 — a reply, not a dead connection
        return _error("internal_error", f"{type(exc).__name__}: {exc}", rid)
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
    return json.dumps(fix(reply), allow_nan=False).encode() + b"\n"


class _Handler(socketserver.StreamRequestHandler):
    server: _Server

    def handle(self) -> None:
        self.server.track(self.connection, True)
        try:
            while True:
                line = self.rfile.readline(MAX_LINE + 1)
                if not line:
                    return
                if len(line) > MAX_LINE and not line.endswith(b"\n"):
                    self.wfile.write(_encode(_error("bad_request", f"request longer than "
                                                    f"{MAX_LINE} bytes")))
                    return
                if not line.strip():
                    continue
                reply = dispatch(line, self.server.target)
                if self.server.on_request is not None:
                    self.server.on_request(line, reply)
                self.wfile.write(_encode(reply))
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError, OSError):
            return
        finally:
            self.server.track(self.connection, False)


_PEERCRED = struct.Struct("3i")  # struct ucred: pid, uid, gid


def peer_uid(sock: socket.socket) -> int:
    """The uid of the process at the other end of a connected Unix socket (``SO_PEERCRED``: for
    a client, the daemon's at its listen(); for the daemon, the client's at its connect())."""
    _pid, uid, _gid = _PEERCRED.unpack(
        sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, _PEERCRED.size))
    return int(uid)


def _allowed() -> str:
    mine = os.geteuid()
    return f"{sockets.uid_label(mine)} (this process)" + ("" if mine == 0 else " or uid 0 (root)")


class _Server(socketserver.ThreadingMixIn, socketserver.UnixStreamServer):
    daemon_threads = True
    request_queue_size = LISTEN_BACKLOG
    target: ControlTarget
    on_request: Any = None

    def __init__(self, path: str) -> None:
        self._conns: set[socket.socket] = set()
        self._conns_lock = threading.Lock()
        super().__init__(path, _Handler, bind_and_activate=False)

    def server_bind(self) -> None:
        # Created 0600 from the start (umask), not chmod-ed after a window.
        old = os.umask(0o177)
        try:
            super().server_bind()
        finally:
            os.umask(old)
        os.chmod(self.server_address, 0o600)  # type: ignore[arg-type]

    def verify_request(self, request: Any, client_address: Any) -> bool:
        """Peers of the daemon's uid or root only; anyone else gets one ``forbidden`` line (sent
        without waiting: this is the accepting thread) and is closed."""
        try:
            uid = peer_uid(request)
        except OSError:
            return False
        if uid in sockets.trusted_uids():
            return True
        reply = _error("forbidden", f"connection from {sockets.uid_label(uid)} refused; allowed: "
                       + _allowed())
        with contextlib.suppress(OSError):
            request.send(_encode(reply), socket.MSG_DONTWAIT)
        return False

    def track(self, conn: socket.socket, add: bool) -> None:
        with self._conns_lock:
            (self._conns.add if add else self._conns.discard)(conn)

    def close_connections(self) -> None:
        with self._conns_lock:
            conns = list(self._conns)
        for c in conns:
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)


def _clear_stale(path: str) -> None:
    """Removes a socket file nobody serves on; refuses a live one (its queue full included), a
    non-socket, or one that cannot be probed."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISSOCK(st.st_mode):
        raise OSError(f"{path} exists and is not a socket; refusing to replace it (allowed: no "
                      "file, or the socket of a daemon that has ended)")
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
            raise OSError(f"{path} exists and cannot be probed ({exc.strerror or exc}); refusing "
                          "to replace it") from exc
    finally:
        probe.close()
    raise OSError(f"another iaac daemon is serving on {path}; allowed: a path nobody serves on "
                  "(stop that daemon, or give another --socket)")


class ControlServer:
    """Serves the API on a Unix socket from a thread.

    Args:
        path: the socket path (a stale socket there is replaced; a live one is refused).
        target: what the requests act on.
        on_request: called with (line, reply) after each request (e.g. to log it).
        serve: answer from now on; False binds and listens only (connections wait in the
            queue) until :meth:`serve` — the daemon binds before its bus comes up.

    Raises:
        OSError: the path is in use or cannot be bound (one line naming it).
    """

    def __init__(self, path: str | Path, target: ControlTarget,
                 on_request: Any = None, serve: bool = True) -> None:
        self.path = str(path)
        _clear_stale(self.path)
        self._server = _Server(self.path)
        self._server.target = target
        self._server.on_request = on_request
        try:
            self._server.server_bind()
            self._server.server_activate()
            st = os.lstat(self.path)
        except OSError as exc:
            self._server.server_close()
            raise OSError(f"cannot serve the control API on {self.path}: "
                          f"{exc.strerror or exc}") from exc
        except BaseException:
            self._server.server_close()
            raise
        self._identity = (st.st_dev, st.st_ino)
        self._thread: threading.Thread | None = None
        if serve:
            self.serve()

    def serve(self) -> None:
        """Starts answering (from a thread), the connections already queued first."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._server.serve_forever,
                                            kwargs={"poll_interval": 0.1},
                                            name="iaac-api", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stops serving, closes open connections and removes the socket file (if it is still
        this server's)."""
        if self._thread is not None:
            self._server.shutdown()
        self._server.close_connections()
        self._server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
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
        raise UnsafeSocketError(f"{path} is owned by {sockets.uid_label(st.st_uid)}; allowed: "
                                    f"{_allowed()}; nothing was sent")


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


def request(path: str | Path, message: Mapping[str, Any], timeout: float = 5.0
            ) -> dict[str, Any]:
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
            raise UnsafeSocketError(f"the daemon on {path} runs as {sockets.uid_label(uid)}; "
                                        f"allowed: {_allowed()}; nothing was sent")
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
