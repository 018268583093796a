"""``iaac sim`` and :class:`iaac.emulator.Emulator`: the emulated arm served over UDP in process
and from the command line, configuration errors naming the key, faults over time, clean stops
on SIGINT and SIGTERM. No root needed (the raw-interface path is proven by
test_ecat_sim_arm_soem.py)."""

from __future__ import annotations

import os
import resource
import shutil
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from iaac import cli
from iaac.emulate.ethercat import Emulator, Stats

BRD, AL_STATUS = 0x07, 0x0130


def _brd(register: int, index: int = 1, length: int = 2) -> bytes:
    """One BRD datagram in an EtherCAT-over-UDP payload."""
    datagram = (
        struct.pack("<BBIHH", BRD, index, register << 16, length, 0) + bytes(length) + b"\0\0"
    )
    return struct.pack("<H", len(datagram) | 0x1000) + datagram


def _exchange(addr: str, payload: bytes) -> tuple[int, bytes]:
    """Send a payload, return (working counter, data) of the reply's first datagram."""
    host, port = addr.rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(5)
        s.sendto(payload, (host, int(port)))
        reply, _ = s.recvfrom(1600)
    length = struct.unpack_from("<H", reply, 8)[0] & 0x7FF
    data = reply[12 : 12 + length]
    return struct.unpack_from("<H", reply, 12 + length)[0], data


def _send(addr: str, payload: bytes) -> None:
    host, port = addr.rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(payload, (host, int(port)))


def test_the_in_process_handle_serves_the_arm_and_counts_frames():
    with Emulator(udp="127.0.0.1:0") as emu:
        assert emu.running and emu.devices == 8
        addr = emu.udp_address
        assert addr is not None and addr.startswith("127.0.0.1:")
        for _ in range(5):
            # Eight devices, all in INIT: AL status 1 from each, OR-ed; working counter 8.
            assert _exchange(addr, _brd(AL_STATUS)) == (8, b"\x01\x00")
        _send(addr, b"\x01\x10\xff")  # malformed: no reply
        assert _exchange(addr, _brd(AL_STATUS)) == (8, b"\x01\x00")
        assert emu.stats() == Stats(frames_in=7, frames_out=6, malformed=1, lost=0)
    assert not emu.running
    assert emu.stop() == Stats(7, 6, 1, 0), "stop is idempotent and keeps the last counters"
    assert emu.wait(0.0) is True


def test_configuration_errors_are_value_errors_naming_the_key(tmp_path: Path):
    with pytest.raises(ValueError, match=r"world\.ke"):
        Emulator(udp="127.0.0.1:0", config_text="[world]\nke = -1.0\n")
    with pytest.raises(ValueError, match=r"faults\.event\[0\]\.device"):
        Emulator(
            udp="127.0.0.1:0",
            config_text='[[faults.event]]\nkind = "drive_fault"\nat = 1.0\ndevice = 7\n',
        )
    with pytest.raises(ValueError, match="bogus"):
        Emulator(udp="127.0.0.1:0", config_text="bogus = 1\n")
    with pytest.raises(ValueError, match="iface"):
        Emulator()
    with pytest.raises(ValueError, match="clock"):
        Emulator(udp="127.0.0.1:0", config_text='clock = "virtual"\n').start()
    with pytest.raises(OSError):
        Emulator(iface="no-such-if0").start()
    with pytest.raises(OSError):
        Emulator(udp="127.0.0.1:0", pcap=str(tmp_path / "missing" / "x.pcap")).start()


def test_a_scheduled_link_down_loses_frames_then_the_line_answers(tmp_path: Path):
    config = tmp_path / "faults.toml"
    config.write_text('[[faults.event]]\nkind = "link_down"\nat = 0.0\nduration = 0.3\n')
    with Emulator(udp="127.0.0.1:0", config=str(config)) as emu:
        addr = emu.udp_address
        assert addr is not None
        _send(addr, _brd(AL_STATUS))
        while emu.stats().frames_in < 1:
            emu.wait(0.01)
        assert emu.stats().lost == 1
        emu.wait(0.35)  # the link comes back after 0.3 s of bus time
        assert _exchange(addr, _brd(AL_STATUS)) == (8, b"\x01\x00")
        assert emu.stats() == Stats(2, 1, 0, 1)


def test_cli_exits_2_on_bad_arguments_and_configs_naming_the_key(tmp_path: Path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sensor]\nforce_noise = -1.0\n")
    assert cli.main(["sim", "--udp", "127.0.0.1:0", "--config", str(bad)]) == 2
    assert "sensor.force_noise" in capsys.readouterr().err
    assert cli.main(["sim", "--udp", "127.0.0.1:0", "--config", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err
    assert cli.main(["sim"]) == 2
    assert cli.main(["sim", "--udp", "127.0.0.1:0", "--iface", "lo"]) == 2
    capsys.readouterr()
    assert cli.main(["sim", "--iface", "no-such-if0"]) == 1
    assert "no-such-if0" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_serves_udp_until_a_signal_and_exits_0(tmp_path: Path, sig: int):
    pcap = tmp_path / "sim.pcap"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "iaac", "sim", "--udp", "127.0.0.1:0", "--pcap", str(pcap)],
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()
        assert "8 SubDevices on UDP 127.0.0.1:" in first, first
        addr = first.split()[-1]
        for _ in range(3):
            assert _exchange(addr, _brd(AL_STATUS)) == (8, b"\x01\x00")
        proc.send_signal(sig)
        _, rest = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, rest
    assert "3 frames in, 3 out, 0 malformed, 0 lost" in rest, rest
    # pcap: 24-byte global header, then per frame 16 + 14 (synthetic Ethernet header) + payload.
    assert pcap.stat().st_size == 24 + 6 * (16 + 14 + len(_brd(AL_STATUS)))


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("--fifo", "0", "--fifo '0': a SCHED_FIFO priority is an integer from 1 to 99"),
        ("--fifo", "100", "--fifo '100': a SCHED_FIFO priority is an integer from 1 to 99"),
        ("--fifo", "fast", "--fifo 'fast': a SCHED_FIFO priority is an integer from 1 to 99"),
        ("--cpu", "4096", "--cpu '4096': allowed: a CPU this process may run on ("),
        ("--cpu", "one", "--cpu 'one': allowed: a CPU this process may run on ("),
    ],
)
def test_cli_refuses_bad_real_time_options_in_one_line(option, value, says, capsys):
    assert cli.main(["sim", "--udp", "127.0.0.1:0", option, value]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"iaac sim: error: {says}"), err
    assert len(err.splitlines()) == 1, err


def test_the_handle_refuses_an_out_of_range_priority_naming_it():
    from iaac import _core

    assert (_core.MIN_FIFO_PRIORITY, _core.MAX_FIFO_PRIORITY) == (1, 99)
    with pytest.raises(ValueError, match=r"`fifo_priority` = 0 .*allowed: 1 to 99"):
        Emulator(udp="127.0.0.1:0", fifo_priority=0)
    with pytest.raises(ValueError, match=r"`cpus` = 5000"):
        Emulator(udp="127.0.0.1:0", cpu=5000)


def _without_sys_nice() -> list[str]:
    """A command prefix under which SCHED_FIFO is refused: root drops CAP_SYS_NICE from its
    bounding set (setpriv); anyone else has no such capability to begin with."""
    if os.geteuid() != 0:
        return []
    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) is not installed")
    return ["setpriv", "--bounding-set=-sys_nice"]


def test_cli_without_the_privilege_exits_2_before_serving_naming_the_option():
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 50:
        pytest.skip("RLIMIT_RTPRIO grants SCHED_FIFO 50 here")
    cmd = [*_without_sys_nice(), sys.executable, "-m", "iaac", "sim", "--udp", "127.0.0.1:0"]
    r = subprocess.run([*cmd, "--fifo", "50"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("iaac sim: error: --fifo 50: pthread_setschedparam not permitted"), (
        r.stderr
    )
    assert "CAP_SYS_NICE" in lines[0] and "RLIMIT_RTPRIO" in lines[0], r.stderr
