"""Network-namespace and veth helpers for the tests that run a MainDevice against the emulator.

They need root and iproute2. Outside CI a missing prerequisite skips the test; with ``CI=true`` it
fails it, so CI never passes by skipping (``unavailable``).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
IN_CI = os.environ.get("CI", "").lower() == "true"


def unavailable(reason: str) -> None:
    """Skip for a missing prerequisite, or fail under ``CI=true``."""
    if IN_CI:
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


def run(*args: str) -> subprocess.CompletedProcess[str]:
    """Runs a command without raising; the caller reads returncode and stderr."""
    return subprocess.run(args, check=False, capture_output=True, text=True)


def _require_root_and_ip(what: str) -> None:
    if os.geteuid() != 0:
        unavailable(f"not root: cannot create {what}")
    if shutil.which("ip") is None:
        unavailable("iproute2 (ip) is not installed")


def _run_all(cmds) -> None:
    for cmd in cmds:
        r = run(*cmd)
        if r.returncode != 0:
            unavailable(f"{' '.join(cmd)} failed: {r.stderr.strip()}")


def _new_namespace(prefix: str) -> tuple[str, str]:
    """Adds a namespace named prefix + a random tag (runs don't collide); (name, tag)."""
    _require_root_and_ip("network namespaces")
    tag = uuid.uuid4().hex[:6]
    ns = f"{prefix}{tag}"
    r = run("ip", "netns", "add", ns)
    if r.returncode != 0:
        unavailable(f"ip netns add failed: {r.stderr.strip()}")
    return ns, tag


@contextmanager
def namespaced_veth(
    ns_prefix: str, host_prefix: str, peer_prefix: str
) -> Iterator[tuple[str, str, str]]:
    """A new namespace holding one end of a new veth pair, both ends up; yields (namespace, host
    end, namespaced end) and deletes both on exit. Names get a random tag so runs don't collide."""
    ns, tag = _new_namespace(ns_prefix)
    host, peer = f"{host_prefix}{tag}", f"{peer_prefix}{tag}"
    try:
        _run_all(
            (
                ("ip", "link", "add", host, "type", "veth", "peer", "name", peer),
                ("ip", "link", "set", peer, "netns", ns),
                ("ip", "link", "set", host, "up"),
                ("ip", "netns", "exec", ns, "ip", "link", "set", peer, "up"),
            )
        )
        yield ns, host, peer
    finally:
        run("ip", "link", "del", host)
        run("ip", "netns", "del", ns)


@contextmanager
def local_veth(host_prefix: str, peer_prefix: str) -> Iterator[tuple[str, str]]:
    """A new veth pair with both ends up in this namespace; yields (host end, peer end)."""
    _require_root_and_ip("veth pairs")
    tag = uuid.uuid4().hex[:6]
    host, peer = f"{host_prefix}{tag}", f"{peer_prefix}{tag}"
    try:
        _run_all(
            (
                ("ip", "link", "add", host, "type", "veth", "peer", "name", peer),
                ("ip", "link", "set", host, "up"),
                ("ip", "link", "set", peer, "up"),
            )
        )
        yield host, peer
    finally:
        run("ip", "link", "del", host)


@contextmanager
def multicast_namespace(ns_prefix: str, veth_prefix: str) -> Iterator[tuple[str, str, str]]:
    """A new namespace whose loopback carries IPv4 multicast (a route sends 224.0.0.0/4 there, so
    python-can's udp_multicast stays inside it) and holds both ends of a new veth pair, up;
    yields (namespace, one end, the other end) and deletes all of it on exit."""
    ns, tag = _new_namespace(ns_prefix)
    a, b = f"{veth_prefix}a{tag}", f"{veth_prefix}b{tag}"
    try:
        _run_all(
            (
                ("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up"),
                ("ip", "netns", "exec", ns, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"),
                ("ip", "link", "add", a, "type", "veth", "peer", "name", b),
                ("ip", "link", "set", a, "netns", ns),
                ("ip", "link", "set", b, "netns", ns),
                ("ip", "netns", "exec", ns, "ip", "link", "set", a, "up"),
                ("ip", "netns", "exec", ns, "ip", "link", "set", b, "up"),
            )
        )
        yield ns, a, b
    finally:
        run("ip", "netns", "del", ns)  # the veth pair goes with it


def ecat_sim_binary() -> Path:
    """The ``ecat-sim`` executable: ``$ECAT_SIM_BIN``, else built by cargo (debug profile)."""
    env_bin = os.environ.get("ECAT_SIM_BIN")
    if env_bin:
        return Path(env_bin)
    cargo = shutil.which("cargo")
    if cargo is None:
        unavailable("cargo is not on PATH")
    build = subprocess.run(
        [cargo, "build", "-p", "ecat-sim", "--bin", "ecat-sim", "--message-format=json"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    for line in build.stdout.splitlines():
        msg = json.loads(line)
        if (
            msg.get("reason") == "compiler-artifact"
            and msg.get("executable")
            and msg["target"]["name"] == "ecat-sim"
        ):
            return Path(msg["executable"])
    raise AssertionError("cargo did not report the ecat-sim executable")


def tshark_lines(pcap: Path, *args: str) -> list[str]:
    """tshark's non-blank output lines for the pcap (one per frame shown)."""
    tshark = shutil.which("tshark")
    if tshark is None:
        unavailable("tshark is not installed (apt-get install tshark)")
    r = subprocess.run([tshark, "-r", str(pcap), *args], check=True, capture_output=True, text=True)
    return [ln for ln in r.stdout.splitlines() if ln.strip()]


@contextmanager
def served_arm(ns: str, peer: str, *options: str) -> Iterator[subprocess.Popen[str]]:
    """``iaac sim --iface PEER [options]`` inside namespace ``ns``, announced on its stderr;
    yields the process (``ip netns exec`` execs the command, so its pid is the interpreter's).
    On a normal exit it is stopped with SIGINT (unless the test stopped it) and must have ended
    cleanly; on an error it is killed."""
    cmd = ["ip", "netns", "exec", ns, sys.executable, "-m", "iaac", "sim", "--iface", peer]
    proc = subprocess.Popen(
        [*cmd, *options],
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert f"8 SubDevices on interface {peer}" in first, first + proc.stderr.read()
        yield proc
        # The test may have stopped it itself (and read what it said).
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=10)
            assert proc.returncode == 0, err
        assert proc.returncode == 0, f"iaac sim exited {proc.returncode}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)


def soem_into_op(m: Any, pysoem: Any) -> None:
    """A pysoem master in SAFE-OP brought to OP, exchanging process data until every
    SubDevice reports it (the drives refuse OP before valid outputs came)."""
    assert m.state_check(pysoem.SAFEOP_STATE, 50_000) == pysoem.SAFEOP_STATE
    m.send_processdata()
    m.receive_processdata(100_000)
    m.state = pysoem.OP_STATE
    m.write_state()
    for _ in range(400):
        m.send_processdata()
        m.receive_processdata(100_000)
        if m.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE:
            break
