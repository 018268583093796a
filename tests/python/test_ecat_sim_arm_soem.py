"""SOEM (pysoem 1.1.13) against the arm served by the product path, ``iaac sim --iface``.

``iaac sim`` (the Python CLI over the native emulator thread) serves the default line — seven
CiA 402 drives and the F/T sensor at the paper's pose, a level surface 1 mm under the probe — on
one end of a veth pair inside a network namespace, recording a pcap; pysoem opens the other end,
finds the eight SubDevices with their SII names and identities, reads the PDO mapping by CoE
(0x1C00, 0x1C12/0x1C13, 0x16xx/0x1Axx), reads identity and CiA 402 objects by SDO, reaches OP,
runs 10,000 cycles with the expected working counter, enables every drive through the CiA 402
controlword sequence in CSP, moves the elbow into the surface and sees the F/T reading go
negative along the sensor z. Then ``iaac sim`` stops on SIGINT with exit 0 and tshark decodes
the whole pcap (bring-up and cycles) without one malformed frame. Needs root; skipped only
outside CI.
"""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from netns import local_veth, namespaced_veth, soem_into_op, tshark_lines

pysoem = pytest.importorskip("pysoem")

VENDOR, DRIVE, FT = 0x000A1AAC, 0x402, 0x6
COUNTS_PER_RAD = 2**19 / (2 * 3.141592653589793)
CYCLES = 10_000


class _Served:
    """``iaac sim --iface PEER --pcap FILE`` running in the namespace."""

    def __init__(self, ns: str, peer: str, pcap: Path) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.pcap = pcap
        self.proc = subprocess.Popen(
            [
                "ip",
                "netns",
                "exec",
                ns,
                sys.executable,
                "-m",
                "iaac",
                "sim",
                "--iface",
                peer,
                "--pcap",
                str(pcap),
            ],
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.proc.stderr is not None
        # Announced once the socket is bound: from here on no frame is missed.
        first = self.proc.stderr.readline()
        assert f"8 SubDevices on interface {peer}" in first, first + self.proc.stderr.read()

    def interrupt(self) -> str:
        """SIGINT, as Ctrl-C would; returns the rest of stderr after asserting exit 0."""
        self.proc.send_signal(signal.SIGINT)
        _, err = self.proc.communicate(timeout=10)
        assert self.proc.returncode == 0, err
        return err


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """The arm's bus served by ``iaac sim`` in a namespace; yields (host interface, server)."""
    with namespaced_veth("ecarm", "eam", "eas") as (ns, host, peer):
        server = None
        try:
            server = _Served(ns, peer, tmp_path_factory.mktemp("arm") / "arm.pcap")
            yield host, server
        finally:
            # Stop the server before the namespace and its interface go away.
            if server is not None and server.proc.poll() is None:
                server.proc.kill()
                server.proc.communicate(timeout=10)


def test_soem_brings_the_arm_to_op_cycles_enables_csp_reads_the_contact_and_the_pcap_decodes(
    served,
):
    host, server = served
    m = pysoem.Master()
    m.open(host)
    try:
        assert m.config_init() == 8
        for i, s in enumerate(m.slaves):
            want = (
                ("IAAC-JD7 joint drive", DRIVE) if i < 7 else ("IAAC-FT6 force/torque sensor", FT)
            )
            assert (s.name, s.man, s.id, s.rev) == (want[0], VENDOR, want[1], 1)
        # The mapping comes by CoE: 7 + 15 bytes per drive, 28 input bytes for the sensor.
        assert m.config_map() == 7 * (7 + 15) + 28
        assert [(len(s.output), len(s.input)) for s in m.slaves] == [(7, 15)] * 7 + [(0, 28)]
        # Identity and CiA 402 objects by SDO.
        u32 = lambda s, i, sub: struct.unpack("<I", s.sdo_read(i, sub))[0]  # noqa: E731
        assert (u32(m.slaves[0], 0x1018, 1), u32(m.slaves[0], 0x1018, 2)) == (VENDOR, DRIVE)
        assert u32(m.slaves[7], 0x1018, 2) == FT
        assert u32(m.slaves[0], 0x1000, 0) & 0xFFFF == 402, "device type: CiA 402"
        assert u32(m.slaves[3], 0x6091, 1) == 100, "elbow 100:1"
        assert u32(m.slaves[5], 0x6091, 1) == 50, "wrist 50:1"
        assert struct.unpack("<H", m.slaves[2].sdo_read(0x6041, 0))[0] & 0x4F == 0x40, (
            "switch on disabled"
        )
        assert m.slaves[7].sdo_read(0x1008, 0) == b"IAAC-FT6 force/torque sensor"
        with pytest.raises(pysoem.SdoError):
            m.slaves[0].sdo_read(0x1234, 0)
        soem_into_op(m, pysoem)
        m.read_state()
        assert [s.state for s in m.slaves] == [pysoem.OP_STATE] * 8

        hold = [struct.unpack_from("<i", bytes(s.input), 2)[0] for s in m.slaves[:7]]
        bad = []
        fz = []
        ramp_cycles = 5000
        for cycle in range(CYCLES):
            # shutdown → switch on → enable operation (CiA 402 power state machine).
            word = 0x06 if cycle < 10 else (0x07 if cycle < 20 else 0x0F)
            for k, s in enumerate(m.slaves[:7]):
                # The elbow turns 0.01 rad: the probe goes about 3 mm down, 2 mm into the surface.
                ramp = min(max(cycle - 100, 0), ramp_cycles) / ramp_cycles * 0.01 if k == 3 else 0.0
                s.output = struct.pack("<Hib", word, hold[k] + round(ramp * COUNTS_PER_RAD), 8)
            m.send_processdata()
            # A generous receive time-out: the emulator shares a loaded 2-core machine, and a
            # reply later than SOEM's default 2 ms would count as lost without being lost.
            wkc = m.receive_processdata(100_000)
            if wkc != m.expected_wkc:
                bad.append((cycle, wkc))
            fz.append(struct.unpack_from("<i", bytes(m.slaves[7].input), 8)[0])
        assert m.expected_wkc == 7 * 3 + 1
        assert bad == [], bad[:10]
        for s in m.slaves[:7]:
            assert struct.unpack_from("<H", bytes(s.input), 0)[0] & 0x6F == 0x27, (
                "operation enabled"
            )
        # The same by SDO, in OP beside the cyclic exchange.
        assert struct.unpack("<b", m.slaves[3].sdo_read(0x6061, 0))[0] == 8, "CSP displayed"
        assert struct.unpack("<H", m.slaves[3].sdo_read(0x6041, 0))[0] & 0x6F == 0x27
        moved = struct.unpack_from("<i", bytes(m.slaves[3].input), 2)[0] - hold[3]
        assert abs(moved - round(0.01 * COUNTS_PER_RAD)) < 200, (
            f"the elbow followed in CSP: {moved}"
        )
        assert abs(fz[50]) <= 200, "free space: noise only (±0.2 N = ±200 counts)"
        assert fz[-1] < -30_000, f"pressing reads negative along the sensor z: {fz[-1]}"
        m.state = pysoem.INIT_STATE
        m.write_state()
    finally:
        m.close()
    log = server.interrupt()
    assert "0 malformed, 0 lost" in log, log
    frames_in = int(log.split(" frames in")[0].split()[-1])
    assert frames_in > CYCLES
    protocols = tshark_lines(server.pcap, "-T", "fields", "-e", "frame.protocols")
    assert len(protocols) == 2 * frames_in, "every request and every reply is in the pcap"
    assert all(":ecat" in p for p in protocols), "tshark's EtherCAT dissector decodes every frame"
    assert tshark_lines(server.pcap, "-Y", "_ws.malformed || _ws.expert.severity >= error") == []


@pytest.fixture
def veth_pair():
    """Both ends of a veth pair in this namespace: (master end, emulator end)."""
    with local_veth("eim", "eis") as ends:
        yield ends


def test_the_in_process_handle_answers_soem_while_it_holds_the_gil(veth_pair):
    """pysoem holds the GIL through config_init and config_map: the emulator's native thread in
    the same process must answer anyway."""
    from iaac.emulate.ethercat import Emulator

    host, peer = veth_pair
    with Emulator(iface=peer) as emu:
        m = pysoem.Master()
        m.open(host)
        try:
            assert m.config_init() == 8
            assert m.config_map() == 7 * (7 + 15) + 28
            assert m.state_check(pysoem.SAFEOP_STATE, 50_000) == pysoem.SAFEOP_STATE
        finally:
            m.close()
        stats = emu.stats()
    assert stats.frames_in > 100 and stats.frames_out == stats.frames_in
    assert (stats.malformed, stats.lost) == (0, 0)
