"""Issue 4 item 7 through the product path: ``iaac._core.Engine`` on a raw socket against the
arm served by ``iaac sim --iface`` (ecat-sim's default line: the paper's pose, a level surface
1 mm under the probe, real time) at the other end of a veth pair inside a network namespace.

The engine runs at 500 Hz with a 50 ms reply time-out and 20 lost frames tolerated in a row
(real time on a shared 2-core machine; see crates/iaac-daemon/tests/veth.rs for why not the
engine's ¾-period default). Needs root; skipped only outside CI (with CI=true it must run).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import uuid

import pytest

from iaac import _core

IN_CI = os.environ.get("CI", "").lower() == "true"


def _unavailable(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, check=False, capture_output=True, text=True)


@pytest.fixture
def served():
    """``iaac sim --iface PEER`` in a namespace; yields (host interface, process)."""
    if os.geteuid() != 0:
        _unavailable("not root: cannot create network namespaces")
    if shutil.which("ip") is None:
        _unavailable("iproute2 (ip) is not installed")
    tag = uuid.uuid4().hex[:6]
    ns, host, peer = f"iaeng{tag}", f"ieh{tag}", f"iep{tag}"
    if _run("ip", "netns", "add", ns).returncode != 0:
        _unavailable("ip netns add failed")
    proc = None
    try:
        for cmd in (
            ("ip", "link", "add", host, "type", "veth", "peer", "name", peer),
            ("ip", "link", "set", peer, "netns", ns),
            ("ip", "link", "set", host, "up"),
            ("ip", "netns", "exec", ns, "ip", "link", "set", peer, "up"),
        ):
            r = _run(*cmd)
            if r.returncode != 0:
                _unavailable(f"{' '.join(cmd)} failed: {r.stderr.strip()}")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, "-m", "iaac", "sim", "--iface", peer],
            stderr=subprocess.PIPE, text=True, env=env)
        assert proc.stderr is not None
        first = proc.stderr.readline()  # announced once the socket is bound
        assert f"8 SubDevices on interface {peer}" in first, first + proc.stderr.read()
        yield host, proc
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
        _run("ip", "link", "del", host)
        _run("ip", "netns", "del", ns)


def test_the_engine_runs_the_served_arm_over_a_veth_pair(served):
    host, proc = served
    config = json.loads(_core.default_run_config())
    config.update({
        "bus": {"interface": host},
        "clock": "realtime",
        "rate_hz": 500,
        "pdu_timeout_ms": 50,
        "safety": {"max_lost_frames": 20},
        "task": [
            {"kind": "approach", "direction": [0, 0, -1], "speed": 0.02, "contact_force": 1,
             "timeout": 1},
            {"kind": "hold", "duration": 0.5, "fd": 3},
        ],
    })
    engine = _core.Engine(json.dumps(config))
    engine.start()
    report = engine.join()
    samples = engine.drain()
    assert report["stop"]["kind"] == "completed", report["stop"]
    assert report["bus_final"]["state"] == "init"
    assert report["bus_final"]["emulator"] is None  # a network card, not the in-process arm
    assert report["contact_ns"] is not None
    cycles = report["stats"]["cycles"]
    assert report["stats"]["lost_frames"] * 20 < cycles, report["stats"]
    hold = report["phases"][1]
    assert hold["cycles"] >= 249  # 0.5 s at 500 Hz
    assert 2.0 < hold["max_force"] < 4.5, hold
    # The telemetry saw the drives enabled (statusword "operation enabled") and the contact.
    assert len(samples) == cycles
    assert any((s & 0x6F) == 0x27 for s in samples["statuswords"][:, 0])
    assert samples["wrench_filtered"][:, 2].max() > 2.0
    # The server is still healthy and stops cleanly.
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
