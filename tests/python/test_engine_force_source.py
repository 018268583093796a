"""The external force source from Python: ``Engine.publish_force`` refuses bad
arguments by name; ``world_wrench`` (engine and standalone emulator) gives the emulated world's
contact wrench, which the EtherCAT sensor reads plus its noise; samples published from a Python
thread drive a short real-time run, and a source that falls silent stops it.

The real-time runs are short (≈ 3 s): approach a flat surface 1 mm under the tip, hold 5 N."""

from __future__ import annotations

import json
import math
import re
import socket
import struct
import threading
import time
from typing import Any

import numpy as np
import pytest

from iaac import _core
from iaac.emulate.ethercat import Emulator

#: A hold of 1.5 s after contact: fd 1 → 5 N over 0.5 s, then 5 N.
TASK = [
    {
        "kind": "approach",
        "direction": [0, 0, -1],
        "speed": 0.01,
        "contact_force": 1.0,
        "timeout": 1.0,
    },
    {
        "kind": "hold",
        "duration": 1.5,
        "fd": {
            "kind": "piecewise",
            "pieces": [
                {
                    "start": 0.0,
                    "profile": {"kind": "quintic", "t0": 0, "t1": 0.5, "v0": 1, "v1": 5},
                },
                {"start": 0.5, "profile": 5.0},
            ],
        },
    },
]
#: The force from outside (the supervisor's CAN reader), judged by its age: 100 ms, a limit a
#: Python thread keeps on a loaded 2-core machine (a CAN sensor's real limit is a few of its
#: periods; the cycle's tests in Rust check the rule itself to the cycle).
EXTERNAL = {"source": "can", "max_age": 0.1}


def _config(force_sensor: dict[str, Any] | None = None, **changes: Any) -> _core.RunConfig:
    c: dict[str, Any] = {
        "cycle": {"clock": "realtime", "duration": 8.0},
        "bus": {"emulator": {"world": {"surface": {"kind": "plane", "height": -0.001}}}},
        "task": {"phases": TASK},
        # No supervisor feeds the watchdog here: a minute of silence is allowed.
        "safety": {"watchdog_timeout": 60.0},
        **changes,
    }
    if force_sensor is not None:
        c["force_sensor"] = force_sensor
    return _core.RunConfig.default().with_changes(json.dumps(c))


def _hold_tail(samples: np.ndarray, report: dict[str, Any]) -> np.ndarray:
    """Where the samples are the last 0.5 s of the hold."""
    contact = report["contact_ns"]
    assert contact is not None, report["stop"]
    t = samples["time_ns"].astype(np.int64)
    return (t >= contact + 1_000_000_000) & (t < contact + 1_500_000_000)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"wrench": [0.0] * 5}, "wrench"),
        ({"stamp": -1.0}, "stamp"),
        ({"stamp": math.nan}, "stamp"),
        ({"stamp": "now"}, "stamp"),
        ({"stamp": True}, "stamp"),
        ({"seq": -1}, "seq"),
        ({"seq": 1.5}, "seq"),
        ({"seq": 2**64}, "seq"),
        ({"status": -1}, "status"),
        ({"status": 2**32}, "status"),
        ({"status": False}, "status"),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs: dict[str, Any], name: str):
    engine = _core.Engine(_config(EXTERNAL))
    args = {"wrench": [0.0] * 6, "stamp": time.monotonic(), "seq": 1, **kwargs}
    with pytest.raises(ValueError, match=re.escape(f"parameter `{name}`")):
        engine.publish_force(**args)


def test_wrench_of_the_wrong_kind_is_a_type_error_and_non_finite_values_pass():
    engine = _core.Engine(_config(EXTERNAL))
    for wrong in ("abcdef", [[0.0] * 6], None):
        with pytest.raises(TypeError, match=re.escape("parameter `wrench`")):
            engine.publish_force(wrong, time.monotonic(), 1)
    # NaN and inf are the cycle's to judge (its NaN rule), not refused here.
    engine.publish_force([math.nan, math.inf, 0, 0, 0, 0], time.monotonic(), 2, 0)
    engine.publish_force(np.zeros(6), time.monotonic(), 2**64 - 1, status=2**32 - 1)
    # A counter and status taken out of a NumPy array are integers too.
    engine.publish_force(
        (0, 0, -1, 0, 0, 0), np.float64(time.monotonic()), np.uint8(255), np.int64(0)
    )


def test_an_engine_on_the_ethercat_sensor_refuses_published_samples():
    engine = _core.Engine(_config())
    with pytest.raises(ValueError, match=re.escape("parameter `force_source`")):
        engine.publish_force([0.0] * 6, time.monotonic(), 1)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"cycle": {"clock": "virtual"}, "force_sensor": EXTERNAL}, "force_sensor.source"),
        ({"force_sensor": {"source": "can", "max_age": 0}}, "force_sensor.max_age"),
        ({"force_sensor": {"source": "radio"}}, "force_sensor.source"),
    ],
)
def test_bad_force_sources_are_refused_by_key(changes: dict[str, Any], key: str):
    with pytest.raises(_core.ConfigError) as info:
        _core.RunConfig.default().with_changes(json.dumps(changes))
    assert info.value.key == key, str(info.value)


def test_world_wrench_is_the_contact_the_ethercat_sensor_reads_without_its_noise():
    engine = _core.Engine(_config())
    assert engine.world_wrench() is None, "no emulator before the start"
    engine.start()
    chunks, world = [], []
    pace = threading.Event()
    while not engine.finished:
        chunk = engine.drain()
        w = engine.world_wrench()
        if w is not None:
            stamp, wrench = w
            assert wrench.shape == (6,) and wrench.dtype == np.float64
            assert abs(stamp - time.monotonic()) < 0.5, "stamped on CLOCK_MONOTONIC"
            # Each drained sample with the world's force just after it (≤ a few ms later).
            chunks.append(chunk)
            world.append(np.full(len(chunk), wrench[2]))
        pace.wait(0.002)
    report = engine.join()
    assert report["stop"]["kind"] == "completed", report["stop"]
    assert engine.world_wrench() is None, "the emulator is gone after the join"
    s, z = np.concatenate(chunks), np.concatenate(world)
    tail = _hold_tail(s, report)
    assert tail.sum() > 250
    # Pressing with 5 N reads −5 N on the sensor's z (docs/design.md §2.6); the sensor adds ±0.2 N
    # of uniform noise (mean 0), the world has none.
    raw, true = s["wrench_raw"][tail, 2].mean(), z[tail].mean()
    assert true == pytest.approx(-5.0, abs=0.3)
    assert raw - true == pytest.approx(0.0, abs=0.05), (raw, true)
    assert np.ptp(s["wrench_raw"][tail, 2] - z[tail]) > 0.2, "the sensor's noise is there"
    assert (s["force_age_ns"] == 2**64 - 1).all(), "no external sample on the EtherCAT sensor"


class _Source(threading.Thread):
    """A CAN-sensor thread stand-in: publishes the world's wrench plus seeded noise every
    ≈ 1 ms with a running counter, until ``silent_when(fz)`` or the engine finishes."""

    def __init__(self, engine: Any, silent_when: Any = lambda fz: False) -> None:
        super().__init__(daemon=True)
        self.engine, self.silent_when = engine, silent_when
        self.rng = np.random.default_rng(7)
        self.published = 0
        self.error: BaseException | None = None

    def run(self) -> None:
        pace = threading.Event()
        try:
            seq = 0
            while not self.engine.finished:
                w = self.engine.world_wrench()
                wrench = np.zeros(6) if w is None else w[1]
                if self.silent_when(wrench[2]):
                    return
                seq = (seq + 1) % 256  # a one-byte frame counter that wraps
                noise = self.rng.uniform(-0.05, 0.05, 6)
                self.engine.publish_force(wrench + noise, time.monotonic(), seq)
                self.published += 1
                pace.wait(0.001)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            self.error = exc


def test_samples_published_from_a_python_thread_drive_a_real_time_run():
    engine = _core.Engine(_config(EXTERNAL))
    source = _Source(engine)
    source.start()  # publishing before the start is allowed (the slot exists already)
    engine.start()
    report = engine.join()
    source.join(timeout=5)
    assert source.error is None, source.error
    assert report["stop"]["kind"] == "completed", report["stop"]
    s = engine.drain()
    assert len(s) == report["stats"]["cycles"]
    assert source.published > 1000
    # Every cycle used a sample younger than the limit.
    assert int(s["force_age_ns"].max()) <= 100_000_000
    tail = _hold_tail(s, report)
    assert s["wrench_filtered"][tail, 2].mean() == pytest.approx(5.0, abs=0.25)


def test_a_source_that_falls_silent_in_contact_retracts_and_stops():
    engine = _core.Engine(_config(EXTERNAL))
    source = _Source(engine, silent_when=lambda fz: fz < -3.0)
    source.start()
    engine.start()
    report = engine.join()
    source.join(timeout=5)
    assert source.error is None, source.error
    stop = report["stop"]
    assert (stop["kind"], stop["reaction"], stop["phase"]) == ("safety", "retract", 1), stop
    assert "second force source stale" in stop["message"] and "limit 100.0 ms" in stop["message"]
    s = engine.drain()
    assert int(s["force_age_ns"][-1]) > 100_000_000


def _brd_al_status() -> bytes:
    """One BRD of the AL status register in an EtherCAT-over-UDP payload."""
    datagram = struct.pack("<BBIHH", 0x07, 1, 0x0130 << 16, 2, 0) + bytes(2) + b"\0\0"
    return struct.pack("<H", len(datagram) | 0x1000) + datagram


def test_the_standalone_emulator_publishes_its_world_wrench():
    with Emulator(udp="127.0.0.1:0") as emu:
        assert emu.world_wrench() is None, "no frame yet"
        host, port = (emu.udp_address or "").rsplit(":", 1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(5)
            sock.sendto(_brd_al_status(), (host, int(port)))
            sock.recvfrom(1600)  # the reply: the frame was processed, the world published
        w = emu.world_wrench()
        assert w is not None
        stamp, wrench = w
        assert abs(stamp - time.monotonic()) < 5.0
        # The arm at its start pose, the tool in the air over the surface: no contact.
        np.testing.assert_array_equal(wrench, np.zeros(6))
    assert emu.world_wrench() is not None, "the last one after stop"
