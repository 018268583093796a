"""The CAN source between two processes: ``iaac run --iface`` (the engine on a raw socket at one
end of a veth pair) reading the force over python-can's ``udp_multicast`` interface from ``iaac
sim-can --iface`` (the arm served over EtherCAT at the other end, and its contact force sent as
the sensor's CAN frames) — and the same task on the EtherCAT sensor of that arm, for comparison.

Both processes run in one new network namespace: EtherCAT goes over the veth pair, the multicast
over the namespace's loopback (a route sends 224.0.0.0/4 there), so no frame leaves the
namespace. The runs use a 50 ms reply time-out and 20 lost frames tolerated (real time on a
shared 2-core machine; crates/iaac-daemon/tests/veth.rs says why not the ¾-period default),
and a 0.2 s age limit: a stall of the whole machine (measured: the cycle 60 ms late) would
otherwise end the run that proves the transport (the age rule has its own tests,
test_can_run.py).
Needs root; skipped only outside CI.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from iaac.can import FRAME_ERRORS
from iaac.run import config
from netns import multicast_namespace

ENV = {**os.environ, "COLUMNS": "120", "PYTHONUNBUFFERED": "1"}
MOVE = (
    "line = { from = [0.0, 0.0, 0.0], to = [-0.1, 0.0, 0.0] }",
    "line = { from = [0.0, 0.0, 0.0], to = [-0.02, 0.0, 0.0] }",
)


def run_toml(source: str) -> str:
    text = (
        config.DEFAULT_TOML.replace(*MOVE)
        .replace("pdu_timeout = 0.0 ", "pdu_timeout = 0.05 ")
        .replace("max_lost_frames = 3 ", "max_lost_frames = 20 ")
        .replace("max_age = 0.05", "max_age = 0.2")
    )
    if source == "can":
        text = (
            text.replace('source = "ethercat"', 'source = "can"')
            .replace('interface = "virtual"', 'interface = "udp_multicast"')
            .replace('channel = "iaac-ft"', 'channel = "239.74.163.2"')
        )
    return text


def iaac_run(ns: str, iface: str, tmp: Path, source: str) -> dict:
    cfg, summ = tmp / f"{source}.toml", tmp / f"{source}.json"
    cfg.write_text(run_toml(source))
    r = subprocess.run(
        [
            "ip",
            "netns",
            "exec",
            ns,
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--iface",
            iface,
            "--config",
            str(cfg),
            "--telemetry",
            str(tmp / f"{source}.mcap"),
            "--summary",
            str(summ),
            "--socket",
            "",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=ENV,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(summ.read_text())


def move(summary: dict) -> dict:
    (m,) = [p for p in summary["phases"] if p["name"] == "move"]
    return m


def test_the_task_over_a_veth_pair_reads_the_force_over_udp_multicast(tmp_path: Path) -> None:
    with multicast_namespace("iacan", "ic") as (ns, engine_end, emulator_end):
        sim = subprocess.Popen(
            [
                "ip",
                "netns",
                "exec",
                ns,
                sys.executable,
                "-m",
                "iaac",
                "sim-can",
                "--iface",
                emulator_end,
                "--interface",
                "udp_multicast",
            ],
            stdin=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        try:
            assert sim.stderr is not None
            lines = [sim.stderr.readline(), sim.stderr.readline()]
            assert f"8 SubDevices on interface {emulator_end}" in lines[0], lines
            assert "sending 0x1A0/0x1A1 at 1000 Hz on udp_multicast 239.74.163.2" in lines[1]
            ecat = iaac_run(ns, engine_end, tmp_path, "ethercat")
            can_ = iaac_run(ns, engine_end, tmp_path, "can")
            sim.send_signal(signal.SIGINT)
            _, err = sim.communicate(timeout=30)
        finally:
            if sim.poll() is None:
                sim.kill()
                sim.communicate()
    assert sim.returncode == 0, err
    assert "iaac sim-can: stopped:" in err and "0 send errors" in err
    e, c = move(ecat), move(can_)
    assert e["samples"] >= 2000 and c["samples"] >= 2000
    # The 5 N phase's error (RMS and the 99th percentile of |error|) within 1.5 times the
    # EtherCAT source's. A single sample is not the phase's error: on a loaded machine one late
    # CAN sample made the max 1.57x the EtherCAT run's (0.332 vs 0.211 N) while its RMS held.
    assert c["rms"] <= 1.5 * e["rms"], (c, e)
    assert c["p99_abs"] <= 1.5 * e["p99_abs"], (c, e)
    assert c["max_abs"] <= 2.5 * e["max_abs"], (c, e)
    fs = can_["force_sensor"]
    assert fs["interface"] == "udp_multicast"
    assert "emulator" not in fs, "the sensor is the other process"
    reader = fs["reader"]
    assert reader["samples"] > 5000 and not reader["link_fault"], reader
    # Every frame arrived intact (the codec's checks) and none twice. UDP may drop a datagram
    # between two processes, which the reader counts as a gap or an unpaired frame: allowed, at
    # most one per thousand samples (a clean-clone CI run once counted one bad frame in ~6000).
    assert all(reader["bad"][k] == 0 for k in (*FRAME_ERRORS, "stale")), reader
    assert reader["bad"]["gap"] + reader["bad"]["unpaired"] <= reader["samples"] // 1000, reader
    assert fs["age_us"]["p50"] < 5000, fs["age_us"]
