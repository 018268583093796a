"""The daemon the API benchmarks measure: `iaac run` of a given configuration in real time,
serving the control API on a socket in a fresh temporary directory, and the wait for its hold."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from iaac.run import api


def spawn(config_text: str, prefix: str) -> tuple[subprocess.Popen[str], str, Path]:
    """Starts `iaac run` on ``config_text`` (no telemetry); returns the process, its socket and
    its summary's path."""
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    cfg, summary, sock = tmp / "long.toml", tmp / "s.json", str(tmp / "api.sock")
    cfg.write_text(config_text)
    argv = ["run", "--config", str(cfg), "--summary", str(summary), "--telemetry", ""]
    proc = subprocess.Popen(
        [sys.executable, "-m", "iaac", *argv, "--socket", sock],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "120"},
    )
    return proc, sock, summary


def wait_for_hold(sock: str, proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    """Returns once the daemon's status shows the hold phase; exits the benchmark if the daemon
    ended first or the hold did not come within ``timeout`` s."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"iaac run ended early: {proc.communicate()}")
        try:
            if (api.request(sock, {"cmd": "status"})["status"].get("phase") or 0) >= 1:
                return
        except OSError:
            pass
        tick.wait(0.05)
    raise SystemExit(f"no hold phase within {timeout:g} s")
