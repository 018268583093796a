"""Helpers for tests that run the supervisor against the fake engine, or a whole `iaac run`."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console

from fake_engine import FakeEngine
from iaac._cli.exits import for_stop
from iaac.run import api, config, supervisor


def paper_config(clock: str = "virtual", **cycle: Any) -> config.Config:
    """The embedded default on the given clock (and the given ``cycle`` keys)."""
    return config.default().with_changes({"cycle": {"clock": clock, **cycle}})


def wait_for(predicate: Callable[[], bool], timeout: float = 30.0, what: str = "condition") -> None:
    """Polls ``predicate`` until true, with a bounded timeout (not a sleep standing in for a
    synchronisation: it returns as soon as the condition holds)."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        tick.wait(0.01)


@dataclass
class Running:
    sup: supervisor.Supervisor
    fake: FakeEngine
    socket: str
    thread: threading.Thread
    #: The exit status ``iaac run`` would give, once the run ended.
    result: list[int]
    console: Console


def _accepting(path: str) -> bool:
    """Whether a server listens on the Unix socket ``path`` (a connection is accepted)."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        try:
            s.connect(path)
        except (FileNotFoundError, ConnectionRefusedError):
            return False
    return True


@contextmanager
def running(
    tmp_path: Path, cfg: config.Config | None = None, **fake_args: Any
) -> Iterator[Running]:
    """A supervisor on a real-time paced fake engine, on a thread, serving the API."""
    cfg = cfg or paper_config("realtime")
    fake = FakeEngine(cfg, **fake_args)
    sock = str(tmp_path / "api.sock")
    console = Console(record=True, width=120, force_terminal=False)
    sup = supervisor.Supervisor(
        cfg,
        fake,
        supervisor.RunOptions(
            telemetry=str(tmp_path / "run.mcap"),
            summary=str(tmp_path / "summary.json"),
            socket=sock,
            live=False,
            signals=False,
            exit_status=for_stop,
        ),
        console,
    )
    result: list[int] = []
    thread = threading.Thread(
        target=lambda: result.append(int(for_stop(sup.run().stop))), daemon=True
    )
    thread.start()
    try:
        # The socket file exists from bind(); connections are taken from listen() on.
        wait_for(lambda: _accepting(sock), 30, "the API socket")
        yield Running(sup, fake, sock, thread, result, console)
    finally:
        if thread.is_alive():
            with contextlib.suppress(Exception):  # it may have ended meanwhile
                sup.shutdown()
            thread.join(timeout=60)


def spawn_daemon(directory: Path, hold_s: float) -> tuple[subprocess.Popen[str], str, Path]:
    """`iaac run` of the default task in real time, its hold ``hold_s`` long, serving the
    control API on a socket in ``directory`` (its summary there too, no telemetry); returns the
    process, the socket and the summary's path."""
    text = config.DEFAULT_TOML.replace("duration = 2.0", f"duration = {hold_s!r}", 1)
    assert text != config.DEFAULT_TOML
    cfg, summary, sock = directory / "long.toml", directory / "s.json", str(directory / "api.sock")
    cfg.write_text(text)
    argv = ["run", "--config", str(cfg), "--summary", str(summary), "--telemetry", ""]
    proc = subprocess.Popen(
        [sys.executable, "-m", "iaac", *argv, "--socket", sock],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "120"},
    )
    return proc, sock, summary


def wait_for_hold(proc: subprocess.Popen[str], sock: str, timeout: float = 60.0) -> None:
    """Waits until the daemon's status shows the hold phase (phase 1 or later); a daemon that
    ended first fails with what it printed."""

    def in_hold() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"iaac run ended: {proc.communicate()}")
        try:
            return (api.request(sock, {"cmd": "status"})["status"].get("phase") or 0) >= 1
        except OSError:
            return False

    wait_for(in_hold, timeout, "the hold phase")
