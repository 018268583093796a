"""SOEM (pysoem 1.1.13) against the arm's devices: seven CiA 402 drives and the F/T sensor.

The ``arm_serve`` example of ecat-sim serves them on one end of a veth pair inside a network
namespace (the paper's pose, a level surface 1 mm under the probe); pysoem opens the other end,
finds the eight SubDevices with their SII names and identities, reads the PDO mapping by CoE
(0x1C00, 0x1C12/0x1C13, 0x16xx/0x1Axx), reads objects by SDO, reaches OP, enables every drive
through the CiA 402 controlword sequence in CSP, moves the elbow into the surface and sees the
F/T reading go negative along the sensor z. Needs root; skipped only outside CI.
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import time
import uuid
from pathlib import Path

import pytest

pysoem = pytest.importorskip("pysoem")

REPO = Path(__file__).resolve().parents[2]
IN_CI = os.environ.get("CI", "").lower() == "true"
VENDOR, DRIVE, FT = 0x000A1AAC, 0x402, 0x6
COUNTS_PER_RAD = 2**19 / (2 * 3.141592653589793)


def _unavailable(reason: str) -> None:
    if IN_CI:
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, check=False, capture_output=True, text=True)


def _server() -> Path:
    cargo = shutil.which("cargo")
    if cargo is None:
        _unavailable("cargo is not on PATH")
    build = subprocess.run(
        [cargo, "build", "-p", "ecat-sim", "--example", "arm_serve", "--message-format=json"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    for line in build.stdout.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg.get("executable") and msg["target"]["name"] == "arm_serve":
            return Path(msg["executable"])
    raise AssertionError("cargo did not report the arm_serve executable")


@pytest.fixture(scope="module")
def line():
    """The arm's bus served in a namespace; yields the host-side interface for SOEM."""
    if os.geteuid() != 0:
        _unavailable("not root: cannot create network namespaces")
    if shutil.which("ip") is None:
        _unavailable("iproute2 (ip) is not installed")
    server = _server()
    tag = uuid.uuid4().hex[:6]
    ns, host, peer = f"ecarm{tag}", f"eam{tag}", f"eas{tag}"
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
        proc = subprocess.Popen(["ip", "netns", "exec", ns, str(server), peer, "120"], stderr=subprocess.PIPE, text=True)
        first = proc.stderr.readline()
        assert "SubDevices on interface" in first, first
        yield host
    finally:
        if proc is not None:
            proc.terminate()
            proc.communicate(timeout=10)
        _run("ip", "link", "del", host)
        _run("ip", "netns", "del", ns)


def test_soem_brings_the_arm_to_op_enables_csp_and_reads_the_contact(line):
    m = pysoem.Master()
    m.open(line)
    try:
        assert m.config_init() == 8
        for i, s in enumerate(m.slaves):
            want = ("IAAC-JD7 joint drive", DRIVE) if i < 7 else ("IAAC-FT6 force/torque sensor", FT)
            assert (s.name, s.man, s.id, s.rev) == (want[0], VENDOR, want[1], 1)
        # The mapping comes by CoE: 7 + 15 bytes per drive, 28 input bytes for the sensor.
        assert m.config_map() == 7 * (7 + 15) + 28
        assert [(len(s.output), len(s.input)) for s in m.slaves] == [(7, 15)] * 7 + [(0, 28)]
        assert struct.unpack("<I", m.slaves[0].sdo_read(0x1018, 1))[0] == VENDOR
        assert struct.unpack("<I", m.slaves[3].sdo_read(0x6091, 1))[0] == 100, "elbow 100:1"
        assert struct.unpack("<I", m.slaves[5].sdo_read(0x6091, 1))[0] == 50, "wrist 50:1"
        assert m.slaves[7].sdo_read(0x1008, 0) == b"IAAC-FT6 force/torque sensor"
        with pytest.raises(pysoem.SdoError):
            m.slaves[0].sdo_read(0x1234, 0)
        assert m.state_check(pysoem.SAFEOP_STATE, 50_000) == pysoem.SAFEOP_STATE
        m.send_processdata()
        m.receive_processdata(2000)
        m.state = pysoem.OP_STATE
        m.write_state()
        for _ in range(400):
            m.send_processdata()
            m.receive_processdata(2000)
            if m.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE:
                break
        m.read_state()
        assert [s.state for s in m.slaves] == [pysoem.OP_STATE] * 8

        hold = [struct.unpack_from("<i", bytes(s.input), 2)[0] for s in m.slaves[:7]]
        good = 0
        fz = []
        cycles = 3000
        for cycle in range(cycles):
            word = 0x06 if cycle < 10 else (0x07 if cycle < 20 else 0x0F)
            for k, s in enumerate(m.slaves[:7]):
                # The elbow turns 0.01 rad over 1 s: the probe goes about 3 mm down, 2 mm in.
                ramp = min(max(cycle - 100, 0), 1000) / 1000 * 0.01 if k == 3 else 0.0
                s.output = struct.pack("<Hib", word, hold[k] + round(ramp * COUNTS_PER_RAD), 8)
            m.send_processdata()
            good += m.receive_processdata(2000) == m.expected_wkc
            fz.append(struct.unpack_from("<i", bytes(m.slaves[7].input), 8)[0])
            time.sleep(0.001)
        assert m.expected_wkc == 7 * 3 + 1
        # A frame can miss the 2 ms receive time-out on a loaded host; nearly all must arrive.
        assert good >= cycles - 10, good
        for s in m.slaves[:7]:
            assert struct.unpack_from("<H", bytes(s.input), 0)[0] & 0x6F == 0x27, "operation enabled"
        assert abs(fz[50]) <= 200, "free space: noise only (±0.2 N = ±200 counts)"
        assert fz[-1] < -30_000, f"pressing reads negative along the sensor z: {fz[-1]}"
    finally:
        m.close()
