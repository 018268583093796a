"""The control API against a hostile local client, on a real-time `iaac run` of the default
configuration on the emulated arm with the native engine (a long hold, so the run outlasts the
attack): malformed and deeply nested JSON, numbers no double holds, a 10 MB line, a pipelined
flood, 200 concurrent connections, connections beyond the limit, a line never finished and a
client that never reads — a few hundred requests in all, under a minute.

Required, and checked: no crash (the run goes on, then ends by the `shutdown` sent at the end,
exit status 4, no traceback on its stderr), no hang, no reply missing, every refusal a reason naming
its field, and `status` answered within 100 ms (its p99, over a persistent connection and over one
connection per request as `iaac ctl` makes) while the attack runs. The real numbers are printed
(`pytest -s`); BENCHMARKS.md has the cycle's overruns under the same attack, which need root
and a CPU of the cycle's own (benches/python/bench_api_attack.py).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import statistics
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from iaac._cli.exits import Exit
from iaac.run import api
from supervised import spawn_daemon, wait_for, wait_for_hold

#: The status latency the API must keep during the attack, s (its p99).
STATUS_P99 = 0.100


def _deep(n: int) -> str:
    return "[" * n + "]" * n


def _deep_profile(n: int) -> dict[str, Any]:
    p: Any = 5.0
    for _ in range(n):
        p = {"kind": "piecewise", "pieces": [{"start": 0, "profile": p}]}
    return p


#: (request line, error code, words the message must hold): each refused with a reason.
CASES: list[tuple[str | bytes, str, list[str]]] = [
    ('{"cmd": "status"', "bad_json", ["not JSON"]),
    (b"\xff\xfe{}", "bad_json", ["not UTF-8"]),
    ("[]", "bad_request", ["not an object"]),
    ('"status"', "bad_request", ["not an object"]),
    ("null", "bad_request", ["not an object"]),
    ('{"cmd": 1}', "bad_request", ["cmd = 1 is not a string"]),
    ('{"cmd": "x' + "y" * 5000 + '"}', "unknown_command", ["cmd = ", "characters"]),
    ('{"cmd": "status", "id": NaN}', "invalid_value", ["id = NaN", "finite"]),
    ('{"cmd": "status", "id": Infinity}', "invalid_value", ["id = Infinity"]),
    ('{"cmd": "status", "id": ' + "[" * 40 + "1" + "]" * 40 + "}", "bad_request", ["32 levels"]),
    (_deep(50), "bad_request", ["32 levels"]),
    (_deep(400), "bad_request", ["32 levels"]),
    (_deep(1000), "bad_request", ["32 levels"]),
    (_deep(30000), "bad_request", ["32 levels"]),
    ('{"a":' * 5000 + "1" + "}" * 5000, "bad_request", ["32 levels"]),
    (json.dumps({"cmd": "set_force", "profile": _deep_profile(250)}), "bad_request", ["32 levels"]),
    (
        '{"cmd": "set_force", "value": ' + "9" * 400 + "}",
        "invalid_value",
        ["value = 9999", "400 characters", "±1.8e308"],
    ),
    ('{"cmd": "set_force", "value": -' + "9" * 400 + "}", "invalid_value", ["value = -999"]),
    ('{"cmd": "set_force", "value": 1e400}', "invalid_value", ["value = 1e400", "finite"]),
    ('{"cmd": "set_force", "value": NaN}', "invalid_value", ["value = NaN"]),
    ('{"cmd": "set_force", "value": -Infinity}', "invalid_value", ["value = -Infinity"]),
    ('{"cmd": "set_force", "value": [0, 0, NaN, 0, 0, 0]}', "invalid_value", ["value[2] = NaN"]),
    ('{"cmd": "set_force", "value": 1e308}', "invalid_value", ["value = 1e+308", "force_limit[2]"]),
    ('{"cmd": "set_force", "value": "6"}', "invalid_value", ["value = '6'", "a number"]),
    (
        '{"cmd": "set_force", "profile": {"kind": "sinusoid", "offset": 5, "amplitude": 1e400, '
        '"frequency_hz": 1}}',
        "invalid_value",
        ["profile.amplitude = 1e400"],
    ),
    (
        '{"cmd": "set_force", "profile": {"kind": "piecewise", "pieces": [{"start": 0, '
        '"profile": NaN}]}}',
        "invalid_value",
        ["profile.pieces[0].profile = NaN"],
    ),
    (
        '{"cmd": "set_force", "profile": {"kind": "sinusoid", "offset": 5, "amplitude": 1, '
        '"frequency_hz": 1e308}}',
        "invalid_value",
        ["profile"],
    ),
    (
        '{"cmd": "set_force", "profile": {"kind": "quintic", "t0": 0, "t1": 1e308, "v0": 0, '
        '"v1": 1e308}}',
        "invalid_value",
        ["profile"],
    ),
    (
        '{"cmd": "set_force", "value": 1, "' + "k" * 3000 + '": 1}',
        "bad_request",
        ["unknown field", "characters"],
    ),
    (
        '{"cmd": "set_force", "value": 1, "axis": "' + "z" * 3000 + '"}',
        "invalid_value",
        ["axis = 'zzz", "characters"],
    ),
    *[
        (
            json.dumps({"cmd": "set_gains", "axis": "z", name: 1e308}),
            "invalid_value",
            [f"{name}[2] = 1e+308" if name != "u_max" else "u_max"],
        )
        for name in ("m", "b", "k", "ki")
    ],
    *[
        (
            '{"cmd": "set_gains", "axis": "z", "' + name + '": ' + bad + "}",
            "invalid_value",
            [f"{name} = {bad}"],
        )
        for name in ("m", "b", "k", "ki", "u_max")
        for bad in ("NaN", "Infinity", "1e400")
    ],
    (
        '{"cmd": "set_gains", "axis": "z", "ki": ' + "1" * 400 + "}",
        "invalid_value",
        ["ki = 1111", "400 characters"],
    ),
    ('{"cmd": "set_gains", "axis": "z", "b": -1e-300}', "invalid_value", ["b[2]"]),
    ('{"cmd": "set_gains", "axis": "z", "u_max": "-inf"}', "invalid_value", ["u_max"]),
    ('{"cmd": "set_gains", "axis": "z", "m": true}', "invalid_value", ["m = True"]),
    ('{"cmd": "set_gains", "axis": "z", "b": {"b": 1}}', "invalid_value", ["b = {'b': 1}"]),
    ('{"cmd": "start", "x": ' + "[1]," * 0 + '{"y": NaN}}', "invalid_value", ["x.y = NaN"]),
]


def _connect(path: str, timeout: float = 10.0) -> socket.socket:
    """A connection, retried while the daemon's listen queue is full (as `iaac ctl` does)."""
    deadline = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(timeout)
        try:
            s.connect(path)
            return s
        except BlockingIOError:
            s.close()
            if time.monotonic() > deadline:
                raise
            threading.Event().wait(0.002)


def _read_lines(s: socket.socket, n: int, timeout: float = 20.0) -> list[dict[str, Any]]:
    """``n`` reply lines from ``s`` (fails on a missing one)."""
    deadline = time.monotonic() + timeout
    buf = b""
    while buf.count(b"\n") < n:
        s.settimeout(max(deadline - time.monotonic(), 0.001))
        try:
            chunk = s.recv(1 << 16)
        except ConnectionResetError:
            chunk = b""
        if not chunk:
            got = buf.count(b"\n")
            raise AssertionError(f"the connection closed after {got} of {n} replies")
        buf += chunk
    return [json.loads(x) for x in buf.split(b"\n")[:n]]


def _exchange(path: str, line: str | bytes) -> dict[str, Any]:
    data = line.encode() if isinstance(line, str) else line
    with _connect(path) as s:
        s.sendall(data + b"\n")
        (reply,) = _read_lines(s, 1)
    return reply


class _Prober:
    """Asks `status` every 20 ms over a connection it keeps, and (another thread) every 50 ms
    over one connection per request, timing each answer."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.kept: list[float] = []
        self.fresh: list[float] = []
        #: One-connection polls refused `busy` (while the attack holds every connection).
        self.busy = 0
        self.failures: list[str] = []
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._keep, daemon=True),
            threading.Thread(target=self._fresh, daemon=True),
        ]

    def __enter__(self) -> _Prober:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=30)

    def _keep(self) -> None:
        with _connect(self.path) as s:
            while not self._stop.wait(0.02):
                t = time.perf_counter()
                s.sendall(b'{"cmd": "status"}\n')
                try:
                    (r,) = _read_lines(s, 1, timeout=10)
                except (OSError, AssertionError) as exc:
                    self.failures.append(f"kept: {exc}")
                    return
                self.kept.append(time.perf_counter() - t)
                if not r.get("ok"):
                    self.failures.append(f"kept: {r}")

    def _fresh(self) -> None:
        while not self._stop.wait(0.05):
            t = time.perf_counter()
            try:
                r = api.request(self.path, {"cmd": "status"}, timeout=10)
            except OSError as exc:
                self.failures.append(f"fresh: {exc}")
                continue
            if not r.get("ok") and r.get("error", {}).get("code") == "busy":
                self.busy += 1
                continue
            self.fresh.append(time.perf_counter() - t)
            if not r.get("ok"):
                self.failures.append(f"fresh: {r}")


def _p99(xs: list[float]) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(0.99 * len(s)))]


@pytest.fixture(scope="module")
def daemon(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Any, Path]]:
    tmp = tmp_path_factory.mktemp("attack")
    proc, sock, summary = spawn_daemon(tmp, 600.0)
    try:
        wait_for_hold(proc, sock)
        yield sock, proc, summary
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_a_hostile_client_gets_a_reason_for_everything(daemon: tuple[str, Any, Path]) -> None:
    sock, proc, summary = daemon
    started = time.monotonic()
    requests = 0
    # Begun first, checked last: a line never finished, a client that never reads.
    unfinished = _connect(sock)
    unfinished.sendall(b'{"cmd": "sta')
    never_reads = _connect(sock)
    never_reads.sendall(b'{"cmd": "status"}\n' * 3000)
    opened = time.monotonic()
    requests += 3001
    with _Prober(sock) as probe:
        # Malformed lines, numbers no double holds, nesting past any parser's stack.
        for line, code, words in CASES:
            r = _exchange(sock, line)
            requests += 1
            assert r["ok"] is False and r["error"]["code"] == code, (line[:80], r)
            msg = r["error"]["message"]
            for w in words:
                assert w in msg, (line[:80], msg)
            assert "Error" not in msg.split(":")[0], msg  # a reason, not an exception's name
            assert "\n" not in msg and len(msg) < 600, msg
        # The same cases pipelined on one connection: one reply each, in order.
        with _connect(sock) as s:
            s.sendall(
                b"".join(
                    (c[0] if isinstance(c[0], bytes) else c[0].encode()) + b"\n" for c in CASES
                )
            )
            replies = _read_lines(s, len(CASES))
            requests += len(CASES)
        assert [r["error"]["code"] for r in replies] == [c[1] for c in CASES]
        # A 10 MB line: refused naming the limit; the connection goes on after it.
        with _connect(sock, timeout=30) as s:
            s.sendall(
                b'{"cmd": "status", "pad": "' + b"x" * 10_000_000 + b'"}\n'
                b'{"cmd": "status", "id": 2}\n'
            )
            big, after = _read_lines(s, 2)
            requests += 2
        assert big["error"]["code"] == "bad_request" and "65536 bytes" in big["error"]["message"]
        assert after["ok"] and after["id"] == 2
        # A flood: 300 requests pipelined on one connection, read after they were all sent.
        with _connect(sock) as s:
            s.sendall(b"".join(b'{"cmd": "status", "id": %d}\n' % i for i in range(300)))
            flood = _read_lines(s, 300)
            requests += 300
        assert [r["id"] for r in flood] == list(range(300)) and all(r["ok"] for r in flood)
        # 200 connections at once, each with a request, none read until all are sent.
        conns = [_connect(sock) for _ in range(200)]
        for i, c in enumerate(conns):
            c.sendall(b'{"cmd": "status", "id": %d}\n' % i)
        requests += 200
        for i, c in enumerate(conns):
            (r,) = _read_lines(c, 1)
            assert r["ok"] and r["id"] == i, r
        # Beyond the limit: a reason, not a hang (the prober's kept connection stays served).
        extra = []
        busy = 0
        for _ in range(api.MAX_CONNECTIONS - 200 + 40):
            c = _connect(sock)
            extra.append(c)
        for c in extra:
            with contextlib.suppress(BrokenPipeError, ConnectionResetError):
                c.sendall(b'{"cmd": "status"}\n')
            requests += 1
            (r,) = _read_lines(c, 1)
            if not r["ok"]:
                assert r["error"]["code"] == "busy", r
                assert f"at most {api.MAX_CONNECTIONS}" in r["error"]["message"], r
                busy += 1
        assert busy >= 40, busy
        for c in [*conns, *extra]:
            c.close()
        # The unfinished line: a timeout with its reason, then the end of the connection.
        (late,) = _read_lines(unfinished, 1, timeout=api.LINE_TIMEOUT + 10)
        assert late["error"]["code"] == "timeout" and "10 s" in late["error"]["message"]
        assert unfinished.recv(16) == b""
        unfinished.close()
        # The client that never read: its connection was ended, nothing else waited on it.
        # Its replies must stay unread past the write timeout (reading them is progress).
        time.sleep(max(opened + api.WRITE_TIMEOUT + 1.5 - time.monotonic(), 0))
        never_reads.settimeout(10)
        deadline = time.monotonic() + 10
        ended = False
        while time.monotonic() < deadline:
            try:
                if not never_reads.recv(1 << 20):
                    ended = True
                    break
            except ConnectionResetError:
                ended = True
                break
        assert ended, "the never-reading client's connection was ended"
        never_reads.close()
        final = api.request(sock, {"cmd": "status"})
    elapsed = time.monotonic() - started
    assert final["ok"] and final["status"]["mode"] == "running", final
    assert not probe.failures, probe.failures[:5]
    kept, fresh = probe.kept, probe.fresh
    print(
        f"\nattack: {requests} requests in {elapsed:.1f} s ({probe.busy} one-connection "
        "polls refused busy while every connection was taken); status over a kept connection: "
        f"{len(kept)} polls, median {statistics.median(kept) * 1e3:.2f} ms, p99 "
        f"{_p99(kept) * 1e3:.2f} ms, max {max(kept) * 1e3:.2f} ms; one connection each: "
        f"{len(fresh)} polls, median {statistics.median(fresh) * 1e3:.2f} ms, p99 "
        f"{_p99(fresh) * 1e3:.2f} ms, max {max(fresh) * 1e3:.2f} ms"
    )
    assert elapsed < 60, elapsed
    assert _p99(kept) < STATUS_P99 and _p99(fresh) < STATUS_P99, (_p99(kept), _p99(fresh))
    assert api.request(sock, {"cmd": "shutdown"})["ok"]
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == Exit.STOPPED, err  # stopped on request: the shutdown
    assert "Traceback" not in err and "Traceback" not in out, err
    stop = json.loads(summary.read_text())["stop"]
    assert stop["kind"] == "shutdown", stop


# ---- the same bounds without a daemon: the client's arguments, the server's own limits -------


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["set-force", "nan"], ["value = 'nan'", "finite"]),
        (["set-force", "inf"], ["value = 'inf'"]),
        (["set-force", "1e400"], ["value = '1e400'"]),
        (["set-force", "six"], ["value = 'six'", "not a number"]),
        (["set-force", "0", "0", "nan", "0", "0", "0"], ["value[2] = 'nan'"]),
        (["set-gains", "--axis", "z", "--ki", "nan"], ["--ki = 'nan'"]),
        (["set-gains", "--axis", "z", "--b", "1e400"], ["--b = '1e400'"]),
        (["set-gains", "--axis", "z", "--u-max", "1e400"], ["--u-max = '1e400'", "inf for none"]),
        (["set-gains", "--axis", "z", "--u-max", "nan"], ["--u-max = 'nan'"]),
        (["raw", '{"cmd": "status", "id": NaN}'], ["id = NaN"]),
        (["raw", '{"cmd": "set_force", "value": 1e400}'], ["value = 1e400"]),
        (["raw", "[" * 5000 + "]" * 5000], ["raw nests", "32 levels"]),
        (["raw", '{"cmd": "status", "pad": "' + "x" * 70000 + '"}'], ["raw is 70", "65536 bytes"]),
        (["raw", "nope"], ["raw is not JSON"]),
        (["raw", "[1]"], ["raw = '[1]' is not a JSON object"]),
        (["set-force", "--profile", json.dumps(_deep_profile(250))], ["--profile nests"]),
        (
            ["set-force", "--profile", '{"kind": "constant", "value": NaN}'],
            ["--profile", "value = NaN"],
        ),
        (["--timeout", "nan", "status"], ["--timeout = 'nan'"]),
        (["--timeout", "0", "status"], ["--timeout = 0", "(0, 3600]"]),
        (["--timeout", "1e400", "status"], ["--timeout = '1e400'"]),
    ],
)
def test_ctl_refuses_a_bad_argument_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], words: list[str]
) -> None:
    from iaac.cli import main

    status = main(["ctl", "--socket", str(tmp_path / "none.sock"), *args])
    out, err = capsys.readouterr()
    assert status == Exit.USAGE, (args, out, err)
    assert out == "" and err.count("\n") == 1, err
    assert "Traceback" not in err and err.startswith("iaac ctl: error: "), err
    for w in words:
        assert w in err, err
    assert len(err) < 400, err


def test_ctl_refuses_a_socket_path_the_system_cannot_take(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from iaac.cli import main

    assert main(["ctl", "--socket", "/tmp/a\0b", "status"]) == Exit.USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--socket" in err and "Traceback" not in err, err


class _Target:
    def status(self) -> dict[str, Any]:
        return {"mode": "ready"}


def test_connections_beyond_the_limit_are_refused_with_a_reason(tmp_path: Path) -> None:
    path = str(tmp_path / "s.sock")
    with api.ControlServer(path, _Target(), max_connections=3) as server:  # type: ignore[arg-type]
        held = [_connect(path) for _ in range(3)]
        for c in held:  # each one answered: they are served, not queued
            c.sendall(b'{"cmd": "status"}\n')
            assert _read_lines(c, 1)[0]["ok"]
        with _connect(path) as extra:
            (r,) = _read_lines(extra, 1)
            assert r["error"]["code"] == "busy", r
            assert "connections = 3 open" in r["error"]["message"]
            assert "at most 3" in r["error"]["message"]
            assert extra.recv(16) == b""
        assert server.refused_busy == 1
        held.pop().close()
        wait_for(lambda: server.connections == 2, 10, "the closed connection gone")
        assert api.request(path, {"cmd": "status"})["ok"], "a place again"
        for c in held:
            c.close()


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")
def test_the_api_thread_runs_off_the_cycles_cpus_and_below_its_priority(tmp_path: Path) -> None:
    cpus = sorted(os.sched_getaffinity(0))
    reserved = cpus[-1:]
    # Were this thread real-time (a daemon started under chrt), the server's would inherit it.
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        fifo = True
    except PermissionError:
        fifo = False
    try:
        server = api.ControlServer(
            str(tmp_path / "s.sock"),
            _Target(),  # type: ignore[arg-type]
            avoid_cpus=reserved,
        )
    finally:
        if fifo:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    with server:
        wait_for(lambda: server.native_id is not None, 10, "the server's thread")
        assert api.request(server.path, {"cmd": "status"})["ok"]
        tid = server.native_id
        assert tid is not None
        assert os.sched_getaffinity(tid) == set(cpus) - set(reserved)
        assert os.sched_getscheduler(tid) == os.SCHED_OTHER
        assert server.thread_note is None
    # Without reserved CPUs it keeps the process's.
    with api.ControlServer(str(tmp_path / "t.sock"), _Target()) as free:  # type: ignore[arg-type]
        wait_for(lambda: free.native_id is not None, 10, "the server's thread")
        assert api.request(free.path, {"cmd": "status"})["ok"]
        assert os.sched_getaffinity(free.native_id) == set(cpus)
