"""The control API under a flood of valid requests, against a real-time `iaac run` on the
emulated arm (its 0.5 s watchdog fed by the supervisor's heartbeat thread).

One daemon runs the default task with a long hold. One client sends N back-to-back valid
``set_gains`` (each validated in full: ranges, the sampled loop's stability and ki bound) over
the Unix socket, one connection per request as ``iaac ctl`` does; a second client polls
``status`` throughout. Then ``shutdown``. Reported: the latency of a ``set_gains`` round trip and
of a ``status`` answered during the flood (median, p99, max, ms), the requests per second, and
the run's stop as its summary records it (``shutdown`` means the watchdog never fired).

Usage: ``python benches/python/bench_api_flood.py [--requests N] [--json FILE]``; one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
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


def _stats(ms: list[float]) -> dict[str, float]:
    return {"median_ms": statistics.median(ms), "p99_ms": _pct(ms, 0.99), "max_ms": max(ms)}


def run(requests: int) -> dict[str, Any]:
    text = config.DEFAULT_TOML.replace("duration = 2.0", "duration = 600.0", 1)
    proc, sock, summary = daemon_run.spawn(text, "iaac-flood-")
    try:
        daemon_run.wait_for_hold(sock, proc)
        done = threading.Event()
        status_ms: list[float] = []

        def poll() -> None:
            while not done.is_set():
                t = time.perf_counter()
                api.request(sock, {"cmd": "status"})
                status_ms.append((time.perf_counter() - t) * 1e3)

        poller = threading.Thread(target=poll)
        poller.start()
        gains_ms: list[float] = []
        refused = 0
        t0 = time.perf_counter()
        for n in range(requests):
            t = time.perf_counter()
            r = api.request(
                sock, {"cmd": "set_gains", "axis": "z", "ki": 4.0 + n % 3, "b": 290.0 + n % 5}
            )
            gains_ms.append((time.perf_counter() - t) * 1e3)
            refused += not r["ok"]
        wall = time.perf_counter() - t0
        done.set()
        poller.join()
        api.request(sock, {"cmd": "shutdown"})
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    stop = json.loads(summary.read_text())["stop"]
    return {
        "requests": requests,
        "refused": refused,
        "per_second": requests / wall,
        "set_gains": _stats(gains_ms),
        "status_during_flood": _stats(status_ms),
        "status_polls": len(status_ms),
        "stop": stop["kind"],
        "stop_message": stop["message"],
        "exit_status": proc.returncode,
        "load_average": os.getloadavg(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--requests", type=int, default=1000)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    out = run(args.requests)
    line = json.dumps(out)
    print(line)
    if args.json:
        args.json.write_text(line + "\n")


if __name__ == "__main__":
    main()
