"""SOEM (pysoem) runs the arm DC-synchronous against ``iaac sim --iface`` over a veth pair.

``config_dc`` measures the propagation delays and sets every clock's offset; in each drive's
PRE-OP → SAFE-OP hook ``dc_sync(True, 2 ms)`` programs its sync unit (start time, SYNC0 cycle,
activation) and the sync error counter limit 0x10F1:02 is raised (a Python loop on a loaded host
is no real-time master). In SAFE-OP every drive reports DC mode in 0x1C32:01 with SYNC0's cycle
in 0x1C32:02; the sensor, which runs free, does not take SYNC0. SOEM's FRMW of the reference
clock in every process-data frame runs the drives' drift compensation until their system time
difference 0x092C stays under 50 µs; the drives reach OP and follow a CSP move applied at their
SYNC0 edges. Needs root; skipped only outside CI.
"""

from __future__ import annotations

import struct
import time
from typing import Any

import pytest

from netns import namespaced_veth
from test_ecat_sim_arm_soem import COUNTS_PER_RAD, _Served

pysoem = pytest.importorskip("pysoem")

CYCLE_NS = 2_000_000
#: 0x092C over veth: the reference's time reaches the drives through two sockets and a Python
#: loop, so tens of µs is what the line allows.
MAX_DIFFERENCE_NS = 50_000


def _difference_ns(raw: bytes) -> int:
    v = struct.unpack("<I", raw)[0]
    return -(v & 0x7FFF_FFFF) if v & 0x8000_0000 else v


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with namespaced_veth("ecdc", "edm", "eds") as (ns, host, peer):
        server = None
        try:
            server = _Served(ns, peer, tmp_path_factory.mktemp("dc") / "dc.pcap")
            yield host, server
        finally:
            if server is not None and server.proc.poll() is None:
                server.proc.kill()
                server.proc.communicate(timeout=10)


def _cycle(m, until: float, outputs) -> int:
    """Process data as fast as the loop goes until ``until`` (monotonic s); returns how many
    frames came back with a working counter other than the expected one."""
    bad = 0
    while time.monotonic() < until:
        outputs()
        m.send_processdata()
        if m.receive_processdata(100_000) != m.expected_wkc:
            bad += 1
    return bad


def test_soem_runs_the_arm_dc_synchronous_and_the_drives_follow_csp(served):
    host, server = served
    m = pysoem.Master()
    m.open(host)
    try:
        assert m.config_init() == 8
        assert m.config_dc(), "the line has distributed clocks"

        def setup(pos: int) -> None:
            s = m.slaves[pos]
            s.sdo_write(0x10F1, 2, struct.pack("<H", 0xFFFF))
            s.dc_sync(True, CYCLE_NS)

        for s in m.slaves[:7]:
            s.config_func = setup
        assert m.config_map() == 7 * (7 + 15) + 28
        assert m.state_check(pysoem.SAFEOP_STATE, 50_000) == pysoem.SAFEOP_STATE

        def u16(s: Any, i: int, sub: int) -> int:
            return int(struct.unpack("<H", s.sdo_read(i, sub))[0])

        def u32(s: Any, i: int, sub: int) -> int:
            return int(struct.unpack("<I", s.sdo_read(i, sub))[0])

        for s in m.slaves[:7]:
            assert u16(s, 0x1C32, 1) == 2, "sync type: DC SYNC0"
            assert u32(s, 0x1C32, 2) == CYCLE_NS
            assert u16(s, 0x1C33, 1) == 2
            assert u16(s, 0x1C32, 4) & 0x0007 == 0x0007, "free run, SM-synchronous, DC"
            assert s._fprd(0x0984, 1)[0] & 0x01, "SYNC0 active"
        assert m.slaves[7]._fprd(0x0984, 1)[0] == 0, "the sensor runs free"

        hold = [0] * 7
        word = [0]
        ramp = [0.0]

        def outputs() -> None:
            for k, s in enumerate(m.slaves[:7]):
                target = hold[k] + (round(ramp[0] * COUNTS_PER_RAD) if k == 3 else 0)
                s.output = struct.pack("<Hib", word[0], target, 8)

        # Drift compensation and OP.
        assert _cycle(m, time.monotonic() + 1.0, outputs) == 0
        m.state = pysoem.OP_STATE
        m.write_state()
        deadline = time.monotonic() + 10.0
        while m.state_check(pysoem.OP_STATE, 1000) != pysoem.OP_STATE:
            assert time.monotonic() < deadline, [s.al_status for s in m.slaves]
            _cycle(m, time.monotonic() + 0.01, outputs)
        assert _cycle(m, time.monotonic() + 1.0, outputs) == 0
        diffs = [_difference_ns(s._fprd(0x092C, 4)) for s in m.slaves]
        assert max(abs(d) for d in diffs) < MAX_DIFFERENCE_NS, diffs
        assert m.dc_time > 0
        hold[:] = [struct.unpack_from("<i", bytes(s.input), 2)[0] for s in m.slaves[:7]]

        # CiA 402 enable, then the elbow turns 0.01 rad over 1 s, targets taken at SYNC0.
        for w in (0x06, 0x07, 0x0F):
            word[0] = w
            _cycle(m, time.monotonic() + 0.1, outputs)
        start = time.monotonic()
        while (t := time.monotonic() - start) < 1.5:
            ramp[0] = min(t, 1.0) * 0.01
            _cycle(m, time.monotonic() + 0.005, outputs)
        m.read_state()
        assert [s.state for s in m.slaves] == [pysoem.OP_STATE] * 8
        for s in m.slaves[:7]:
            assert struct.unpack_from("<H", bytes(s.input), 0)[0] & 0x6F == 0x27, "enabled"
        moved = struct.unpack_from("<i", bytes(m.slaves[3].input), 2)[0] - hold[3]
        assert abs(moved - round(0.01 * COUNTS_PER_RAD)) < 200, f"the elbow followed: {moved}"
        diffs = [_difference_ns(s._fprd(0x092C, 4)) for s in m.slaves]
        assert max(abs(d) for d in diffs) < MAX_DIFFERENCE_NS, diffs
        print(f"0x092C of the eight devices in OP, ns: {diffs}")
        m.state = pysoem.INIT_STATE
        m.write_state()
    finally:
        m.close()
    log = server.interrupt()
    assert "0 malformed, 0 lost" in log, log
