"""The wire the rate benchmark measures over: a network namespace holding one end of a veth pair,
``iaac sim --iface --fifo --cpu`` serving the emulated arm there (its serving thread pinned to
its own CPU at SCHED_FIFO, memory locked), the other end left to the master on the host."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        sys.exit(f"bench_rate: ip {' '.join(args)} failed: {r.stderr.strip()}")


@contextmanager
def served_line(server_cpu: int, server_fifo: int) -> Iterator[str]:
    """The served line; yields the host end's interface name."""
    tag = uuid.uuid4().hex[:6]
    ns, host, peer = f"iabr{tag}", f"ibh{tag}", f"ibp{tag}"
    _ip("netns", "add", ns)
    proc = None
    try:
        _ip("link", "add", host, "type", "veth", "peer", "name", peer)
        _ip("link", "set", peer, "netns", ns)
        _ip("link", "set", host, "up")
        _ip("-n", ns, "link", "set", peer, "up")
        argv = ["ip", "netns", "exec", ns, sys.executable, "-m", "iaac", "sim", "--iface", peer]
        proc = subprocess.Popen(
            [*argv, "--fifo", str(server_fifo), "--cpu", str(server_cpu)],
            stderr=subprocess.PIPE,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        assert proc.stderr is not None
        first = proc.stderr.readline()
        if "SubDevices on interface" not in first:
            sys.exit(f"bench_rate: iaac sim did not come up: {first}{proc.stderr.read()}")
        yield host
    finally:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
        subprocess.run(["ip", "link", "del", host], capture_output=True, check=False)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
