"""The cycle's overruns while a hostile local client attacks the control API, against a quiet
window of the same run: `iaac run` in real time on the emulated arm (the default task with a
long hold), by default with the cycle at SCHED_FIFO on a CPU of its own (`[cycle] fifo_priority`,
`cpus`, `lock_memory`: root and two CPUs), so the API's thread runs on the other CPU below it.

One daemon; a quiet window of ``--seconds`` (nothing but a `status` every 50 ms), then an attack
window as long: malformed and 2000-deep JSON, numbers no double holds (NaN, 1e400, a 400-digit
integer), 2 MB lines, 300-request pipelined floods, 200 concurrent connections, lines never
finished and a client that never reads, in a loop, from this process (on the same cores as the
daemon), while `status` is polled every 50 ms. Reported per window: cycles, overrun events (the
engine's count of cycles that found their deadline passed) and their rate, the wake-up jitter's
p99/max over the run, the `status` latency (median/p99/max, ms), the requests sent and how many
replies were missing (none may be). Then `shutdown`.

Usage: ``python benches/python/bench_api_attack.py [--seconds S] [--no-rt] [--json FILE]``;
one JSON line. ``--no-rt`` runs the cycle on the normal scheduler on any CPU (the comparison).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import threading
import time
from pathlib import Path
from typing import Any

import daemon_run
from iaac.run import api, config


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1)))]


def _connect(path: str) -> socket.socket:
    while True:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(20)
        try:
            s.connect(path)
            return s
        except BlockingIOError:
            s.close()
            threading.Event().wait(0.002)


def _replies(s: socket.socket, n: int) -> int:
    """Reads ``n`` reply lines; the number that did not come."""
    buf = b""
    with contextlib.suppress(OSError):
        while buf.count(b"\n") < n:
            chunk = s.recv(1 << 16)
            if not chunk:
                break
            buf += chunk
    return n - buf.count(b"\n")


_LINES = [
    b'{"cmd": "status"',
    b"\xff\xfe",
    b"[]",
    b'{"cmd": 1}',
    b"[" * 2000 + b"]" * 2000,
    b'{"a":' * 3000 + b"1" + b"}" * 3000,
    b'{"cmd": "set_force", "value": ' + b"9" * 400 + b"}",
    b'{"cmd": "set_force", "value": 1e400}',
    b'{"cmd": "set_force", "value": NaN}',
    b'{"cmd": "set_gains", "axis": "z", "b": 1e308}',
    b'{"cmd": "set_gains", "axis": "z", "ki": Infinity}',
    b'{"cmd": "status", "id": NaN}',
]


class _Attack:
    """The hostile client, in a loop on threads of this process until stopped."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.sent = 0
        self.missing = 0
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=f, daemon=True)
            for f in (self._malformed, self._floods, self._crowds, self._stallers)
        ]

    def __enter__(self) -> _Attack:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=60)

    def _malformed(self) -> None:
        while not self._stop.is_set():
            for line in _LINES:
                with _connect(self.path) as s:
                    s.sendall(line + b"\n")
                    self.missing += _replies(s, 1)
                    self.sent += 1
            with _connect(self.path) as s:  # a 2 MB line, then one more request
                s.sendall(b'{"pad": "' + b"x" * 2_000_000 + b'"}\n{"cmd": "status"}\n')
                self.missing += _replies(s, 2)
                self.sent += 2

    def _floods(self) -> None:
        while not self._stop.is_set():
            with _connect(self.path) as s:
                s.sendall(b'{"cmd": "status"}\n' * 300)
                self.missing += _replies(s, 300)
                self.sent += 300

    def _crowds(self) -> None:
        while not self._stop.is_set():
            conns = [_connect(self.path) for _ in range(200)]
            for c in conns:
                c.sendall(b'{"cmd": "status"}\n')
            for c in conns:
                self.missing += _replies(c, 1)
                c.close()
            self.sent += 200
            self._stop.wait(0.5)

    def _stallers(self) -> None:
        while not self._stop.is_set():
            half = _connect(self.path)
            half.sendall(b'{"cmd": "sta')
            mute = _connect(self.path)
            mute.sendall(b'{"cmd": "status"}\n' * 3000)
            self.sent += 3001
            self._stop.wait(api.LINE_TIMEOUT + 1)
            half.close()
            mute.close()


def _poll(path: str, stop: threading.Event, out: list[float]) -> None:
    while not stop.wait(0.05):
        t = time.perf_counter()
        with contextlib.suppress(OSError):
            if api.request(path, {"cmd": "status"}, timeout=10).get("ok"):
                out.append((time.perf_counter() - t) * 1e3)


def _status(path: str) -> dict[str, Any]:
    return api.request(path, {"cmd": "status"})["status"]


def _window(path: str, seconds: float, attack: bool) -> dict[str, Any]:
    stop = threading.Event()
    lat: list[float] = []
    poller = threading.Thread(target=_poll, args=(path, stop, lat), daemon=True)
    a0 = _status(path)
    poller.start()
    sent = missing = 0
    if attack:
        with _Attack(path) as a:
            stop.wait(seconds)
        sent, missing = a.sent, a.missing
    else:
        stop.wait(seconds)
    stop.set()
    poller.join()
    a1 = _status(path)
    cycles = a1["cycles"] - a0["cycles"]
    overruns = a1["overruns"] - a0["overruns"]
    return {
        "cycles": cycles,
        "overruns": overruns,
        "overrun_rate": overruns / cycles if cycles else None,
        "status_ms": {
            "polls": len(lat),
            "median": statistics.median(lat),
            "p99": _pct(lat, 0.99),
            "max": max(lat),
        },
        "requests": sent,
        "replies_missing": missing,
        "load": os.getloadavg(),
    }


def run(seconds: float, rt: bool) -> dict[str, Any]:
    text = config.DEFAULT_TOML.replace("duration = 2.0", "duration = 3600.0", 1)
    if rt:
        cpu = max(os.sched_getaffinity(0))
        text = (
            text.replace("fifo_priority = 0 ", "fifo_priority = 80", 1)
            .replace("cpus = []", f"cpus = [{cpu}]", 1)
            .replace("lock_memory = false", "lock_memory = true", 1)
        )
    proc, sock, summary = daemon_run.spawn(text, "iaac-attack-")
    try:
        daemon_run.wait_for_hold(sock, proc)
        quiet = _window(sock, seconds, attack=False)
        attack = _window(sock, seconds, attack=True)
        api.request(sock, {"cmd": "shutdown"})
        _out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    s = json.loads(summary.read_text())
    return {
        "rt": rt,
        "seconds": seconds,
        "quiet": quiet,
        "attack": attack,
        "stop": s["stop"]["kind"],
        "exit": proc.returncode,
        "traceback_in_stderr": "Traceback" in err,
        "cycle": s.get("cycle"),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--no-rt", dest="rt", action="store_false")
    p.add_argument("--json", help="also write the result here")
    a = p.parse_args()
    out = run(a.seconds, a.rt)
    line = json.dumps(out)
    print(line)
    if a.json:
        Path(a.json).write_text(line + "\n")


if __name__ == "__main__":
    main()
