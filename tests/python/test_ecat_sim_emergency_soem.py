"""SOEM (pysoem 1.1.13) receives the CoE emergencies of the arm served by ``iaac sim``.

``iaac sim --iface`` serves the arm with one scripted fault: the elbow drive (position 3) faults
with a following error (0x8611) 2 s after serving began. pysoem brings the line to PRE-OP (the
mailboxes run there), reads 0x603F by SDO (still 0: the fault is yet to come), then reads the
elbow's mailbox out until the emergency arrives: SOEM's mailbox read hands it to the slave's
emergency callback as a ``pysoem.Emergency`` with the code, the error register 0x1001 and the
five manufacturer bytes (the position actual value, then the joint number:
crates/ecat-sim/DEVICES.md). A fault reset
by SDO (0x6040: 0, then bit 7) gets its SDO reply first, then the "error reset" emergency
(0x0000, register 0). Needs root; skipped only outside CI.
"""

from __future__ import annotations

import struct
import time
from pathlib import Path

import pytest

from netns import namespaced_veth, served_arm

pysoem = pytest.importorskip("pysoem")

ELBOW = 3
CONFIG = """
[[faults.event]]
kind = "drive_fault"
at = 2.0
device = 3
code = 0x8611
"""


@pytest.fixture
def served(tmp_path: Path):
    """The arm with the scripted fault, served in a namespace; yields the host interface."""
    config = tmp_path / "fault.toml"
    config.write_text(CONFIG)
    with (
        namespaced_veth("ecemcy", "eem", "ees") as (ns, host, peer),
        served_arm(ns, peer, "--config", str(config)),
    ):
        yield host


def _next_emergency(slave, received: list, within_s: float):
    """Reads the slave's mailbox out until SOEM has handed an emergency to the slave's callback
    (bounded by a deadline on the emulator's real clock: the fault falls due on it)."""
    deadline = time.monotonic() + within_s
    while not received and time.monotonic() < deadline:
        slave.mbx_receive()
    if not received:
        pytest.fail(f"no emergency from {slave.name} within {within_s} s")
    return received.pop(0)


def test_soem_receives_the_following_error_emergency_and_its_reset(served):
    m = pysoem.Master()
    m.open(served)
    try:
        assert m.config_init() == 8
        elbow = m.slaves[ELBOW]
        received: list = []
        elbow.add_emergency_callback(received.append)
        assert struct.unpack("<H", elbow.sdo_read(0x603F, 0))[0] == 0, (
            "the fault fell due before PRE-OP: nothing could have been sent"
        )
        e = _next_emergency(elbow, received, within_s=10.0)
        assert (e.slave_pos, e.error_code, e.error_reg) == (ELBOW + 1, 0x8611, 0x01)
        # b1, w1, w2: the five manufacturer bytes; the last is the joint number.
        data = bytes([e.b1]) + struct.pack("<HH", e.w1, e.w2)
        assert data[4] == ELBOW
        assert struct.unpack("<H", elbow.sdo_read(0x603F, 0))[0] == 0x8611
        # The fault reset: each SDO write gets its own reply, the emergency comes behind.
        elbow.sdo_write(0x6040, 0, struct.pack("<H", 0))
        elbow.sdo_write(0x6040, 0, struct.pack("<H", 0x80))
        e = _next_emergency(elbow, received, within_s=5.0)
        assert (e.error_code, e.error_reg) == (0x0000, 0x00)
        assert struct.unpack("<H", elbow.sdo_read(0x603F, 0))[0] == 0
    finally:
        m.close()
