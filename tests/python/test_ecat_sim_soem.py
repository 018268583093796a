"""SOEM (pysoem 1.1.13) as an independent MainDevice against the standalone emulator.

A network namespace holds one end of a veth pair and runs ``ecat-sim --iface``; pysoem opens the
other end. Needs root (network namespaces, raw sockets). Skipped only outside CI when namespaces
cannot be made; with ``CI=true`` a missing prerequisite fails the test.

The line here is made of the emulator's reference devices (``kind = "io"``, configured by the
binary's TOML file): they have no mailbox, so SOEM maps them from the SII PDO categories and
brings up distributed clocks — paths the arm (test_ecat_sim_arm_soem.py, CoE mapping) does not
take.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from netns import ecat_sim_binary, namespaced_veth, tshark_lines, unavailable

pysoem = pytest.importorskip("pysoem")


@pytest.fixture(scope="module")
def veth():
    """A namespace with one veth end (for the emulator); the other end stays here (for SOEM)."""
    with namespaced_veth("ecsim", "ecm", "ecs") as names:
        yield names


class Emulator:
    def __init__(self, ns: str, iface: str, config: Path, pcap: Path) -> None:
        self.proc = subprocess.Popen(
            [
                "ip",
                "netns",
                "exec",
                ns,
                str(ecat_sim_binary()),
                "--iface",
                iface,
                "--config",
                str(config),
                "--pcap",
                str(pcap),
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        # The binary announces itself once its socket is bound.
        line = self.proc.stderr.readline()
        assert "SubDevices on interface" in line, line

    def stop(self) -> str:
        self.proc.send_signal(signal.SIGTERM)
        _, err = self.proc.communicate(timeout=10)
        assert self.proc.returncode == 0, err
        return err


LINE = """
[[device]]
kind = "io"
name = "IO 2/2 DC"
product_code = 0x1002
outputs = 2
inputs = 2
dc = true
serial = 1

[[device]]
kind = "io"
name = "IO 2/2"
outputs = 2
inputs = 2
count = 3
serial = 2

[[device]]
kind = "io"
name = "IN 4"
product_code = 0x1003
inputs = 4
count = 3
serial = 10

[[device]]
kind = "io"
name = "OUT 1"
product_code = 0x1004
outputs = 1
serial = 20
"""


def test_soem_finds_maps_reaches_op_and_cycles(veth, tmp_path):
    ns, host, peer = veth
    cfg = tmp_path / "line.toml"
    cfg.write_text(LINE)
    pcap = tmp_path / "bringup.pcap"
    emu = Emulator(ns, peer, cfg, pcap)
    master = pysoem.Master()
    try:
        master.open(host)
        assert master.config_init() == 8
        names = [s.name for s in master.slaves]
        assert names == ["IO 2/2 DC"] + ["IO 2/2"] * 3 + ["IN 4"] * 3 + ["OUT 1"]
        assert [s.man for s in master.slaves] == [0xAAC] * 8
        # SOEM caches SII by identity: devices differing in SII need their own product code.
        assert [s.id for s in master.slaves] == [0x1002] + [0x1001] * 3 + [0x1003] * 3 + [0x1004]
        master.config_map()
        assert master.config_dc()
        assert master.state_check(pysoem.SAFEOP_STATE, 50_000) == pysoem.SAFEOP_STATE
        # 2 per device with outputs (5) + 1 per device with inputs (7).
        assert master.expected_wkc == 2 * 5 + 7
        master.send_processdata()
        master.receive_processdata(2000)
        master.state = pysoem.OP_STATE
        master.write_state()
        bad = []
        # A generous receive time-out: the emulator shares a loaded 2-core machine, and a reply
        # later than SOEM's default 2 ms would count as a lost frame without being one.
        for cycle in range(10_000):
            for k in range(4):
                master.slaves[k].output = bytes([(cycle + k) & 0xFF, (cycle * 3) & 0xFF])
            master.send_processdata()
            wkc = master.receive_processdata(100_000)
            if cycle == 200:
                assert master.state_check(pysoem.OP_STATE, 50_000) == pysoem.OP_STATE
            if cycle > 200 and wkc != master.expected_wkc:
                bad.append((cycle, wkc))
        assert bad == []
        # Inputs are the outputs + 1, within the same LRW.
        for k in range(4):
            want = bytes([(9_999 + k + 1) & 0xFF, (9_999 * 3 + 1) & 0xFF])
            assert master.slaves[k].input == want
        master.state = pysoem.INIT_STATE
        master.write_state()
    finally:
        master.close()
        log = emu.stop()
    assert "0 malformed, 0 lost" in log, log
    assert pcap.stat().st_size > 10_000 * 2 * 60


def test_soem_sdo_upload_and_abort_over_the_mailbox(veth, tmp_path):
    ns, host, peer = veth
    cfg = tmp_path / "mbx.toml"
    cfg.write_text(
        '[[device]]\nkind = "io"\nname = "IO MBX"\noutputs = 2\ninputs = 2\nmailbox = 128\n'
    )
    emu = Emulator(ns, peer, cfg, tmp_path / "mbx.pcap")
    master = pysoem.Master()
    try:
        master.open(host)
        assert master.config_init() == 1
        dev = master.slaves[0]
        assert dev.state_check(pysoem.PREOP_STATE, 50_000) == pysoem.PREOP_STATE
        assert int.from_bytes(dev.sdo_read(0x1000, 0), "little") == 0x1389
        with pytest.raises(pysoem.SdoError) as err:
            dev.sdo_read(0x1018, 1)
        assert err.value.abort_code == 0x06020000
        # The mailbox keeps working after an abort.
        for _ in range(20):
            assert int.from_bytes(dev.sdo_read(0x1000, 0), "little") == 0x1389
    finally:
        master.close()
        emu.stop()


def _tshark_problems(pcap: Path) -> tuple[int, int]:
    """(frames tshark decodes as EtherCAT, frames flagged malformed or with expert errors)."""

    def count(filt: str) -> int:
        return len(tshark_lines(pcap, "-Y", filt))

    return count("ecat"), count("_ws.malformed || _ws.expert.severity >= error")


def test_bring_up_pcap_decodes_in_tshark_without_malformed_frames(veth, tmp_path):
    if shutil.which("tshark") is None:
        unavailable("tshark is not installed (apt-get install tshark)")
    ns, host, peer = veth
    cfg = tmp_path / "line.toml"
    cfg.write_text(LINE)
    pcap = tmp_path / "bringup.pcap"
    emu = Emulator(ns, peer, cfg, pcap)
    master = pysoem.Master()
    try:
        master.open(host)
        assert master.config_init() == 8
        master.config_map()
        master.config_dc()
        master.state_check(pysoem.SAFEOP_STATE, 50_000)
        master.state = pysoem.OP_STATE
        master.write_state()
        for _ in range(200):
            master.send_processdata()
            master.receive_processdata(100_000)
        assert master.state_check(pysoem.OP_STATE, 50_000) == pysoem.OP_STATE
    finally:
        master.close()
        log = emu.stop()
    ecat, bad = _tshark_problems(pcap)
    frames = int(log.split("frames received")[0].split()[-1])
    assert ecat == 2 * frames, (ecat, frames)
    assert bad == 0
