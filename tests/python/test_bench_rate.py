"""The rate benchmark's own logic (benches/python/bench_rate.py needs root, minutes and a quiet
machine, so it runs by hand; what it concludes is tested here): the Python baseline does the
daemon's work — its law and inverse kinematics are the daemon's, its cycle holds the pose and
its safety checks hold the outputs on a fault — and the verdicts it prints fail when they
should."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches" / "python"))

import bench_rate
import python_cycle
from rate_result import Result, late_events

CPR = 2**19 / (2 * np.pi)
POSE = np.radians([0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0])


def test_the_python_baselines_law_and_inverse_kinematics_are_the_daemons():
    law, ik = python_cycle.check_against_core()
    assert law < 1e-12 and ik < 1e-12


def test_the_baseline_check_fails_when_its_inverse_kinematics_is_off(monkeypatch):
    right = python_cycle.Arm.inverse
    monkeypatch.setattr(python_cycle.Arm, "inverse", lambda self, *a: right(self, *a) + 1e-6)
    with pytest.raises(AssertionError, match="inverse kinematics"):
        python_cycle.check_against_core(samples=5)


def _inputs(counts: list[int], status: int = 0x0027) -> list[bytes]:
    # statusword, position, velocity, torque, mode display, error code (the drive's TxPDO)
    return [struct.pack("<HiihbH", status, c, 0, 0, 8, 0) for c in counts]


def test_the_python_cycle_holds_the_pose_and_holds_its_outputs_on_a_drive_fault():
    cycle = python_cycle.PythonCycle(1000.0, CPR)
    counts = [round(v * CPR) for v in POSE]
    cycle.start(counts)
    sensor = struct.pack("<6iHH", 0, 0, 0, 0, 0, 0, 0, 0)
    for _ in range(50):
        out = cycle.step(_inputs(counts), sensor, True)
    targets = [struct.unpack("<Hib", o)[1] for o in out]
    assert targets == counts and cycle.faults == 0
    # 5 N on the sensor's z: the law moves the command (the reference follows the force).
    pressed = struct.pack("<6iHH", 0, 0, 5000, 0, 0, 0, 0, 0)
    for _ in range(50):
        out = cycle.step(_inputs(counts), pressed, True)
    moved = [struct.unpack("<Hib", o)[1] for o in out]
    assert moved != counts and cycle.faults == 0
    # A drive in fault: the outputs stay where they were.
    held = cycle.step(_inputs(counts, status=0x0008), pressed, True)
    assert held == cycle.step(_inputs(counts, status=0x0008), pressed, True)
    assert cycle.faults == 2


def _result(what: str, rate: float, cycles: int, late: int, stop: str = "completed") -> Result:
    nan = float("nan")
    return Result(what, rate, cycles, late, 0, 10.0, 20.0, 30.0, nan, nan, nan, nan, nan, stop)


def test_late_wake_ups_in_a_row_count_as_one_event():
    assert late_events(np.array([False, True, True, False, True])) == 2
    assert late_events(np.array([True, False])) == 1
    assert late_events(np.array([], bool)) == 0


def test_a_master_sustains_a_rate_only_within_the_floor_ratio():
    floor = _result("cyclictest (the machine)", 10_000, 100_000, 0)
    # A clean floor counts as one event: one late wake-up in as many cycles is ratio 1.
    assert bench_rate.verdict(_result("daemon, veth", 10_000, 100_000, 1), floor)["sustained"]
    two = bench_rate.verdict(_result("daemon, veth", 10_000, 100_000, 2), floor)
    assert two["floor_ratio"] == pytest.approx(2.0) and not two["sustained"]
    # Above 10 kHz the target is 1.5.
    fast_floor = _result("cyclictest (the machine)", 20_000, 100_000, 10)
    assert bench_rate.verdict(_result("daemon, veth", 20_000, 100_000, 14), fast_floor)["sustained"]
    assert not bench_rate.verdict(_result("daemon, veth", 20_000, 100_000, 16), fast_floor)[
        "sustained"
    ]
    # A run that stopped sustains nothing, whatever its count.
    stopped = _result("daemon, veth", 10_000, 100_000, 0, stop="safety: drive fault")
    assert not bench_rate.verdict(stopped, floor)["sustained"]


@pytest.mark.parametrize(
    ("rate_ratio", "work_ratio", "word"),
    [(12.0, 3.0, "holds"), (4.0, 11.0, "holds"), (4.0, 9.0, "does not hold")],
)
def test_the_ten_times_verdict(rate_ratio: float, work_ratio: float, word: str):
    summary = {
        "daemon_in_process_sustained_hz": 20_000.0,
        "daemon_veth_sustained_hz": 10_000.0,
        "python_sustained_hz": 1000.0,
        "rate_ratio": rate_ratio,
        "work_ratio": work_ratio,
    }
    last = list(bench_rate._verdict_lines(summary))[-1]
    assert last.endswith(f"the 10× target {word}"), last


def test_the_highest_sustained_rate_stops_at_the_first_rung_that_failed():
    rows = [
        {"what": "daemon, veth", "rate_hz": 1000, "sustained": True},
        {"what": "daemon, veth", "rate_hz": 4000, "sustained": False},
        {"what": "daemon, veth", "rate_hz": 10000, "sustained": True},
        {"what": "other", "rate_hz": 20000, "sustained": True},
    ]
    assert bench_rate._highest(rows, "daemon, veth") == 1000
    assert bench_rate._highest(rows, "nobody") == 0.0
