"""The real-time engine from Python (iaac._core.Engine): the paper's default task on the
emulated arm in virtual clock, drained while it runs; refused configurations and commands; the
telemetry dtype against the engine's layout."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from iaac import _core

LAYOUT_FIELDS = (
    "cycle",
    "time_ns",
    "wake_ns",
    "busy_ns",
    "missed",
    "faults",
    "q",
    "q_cmd",
    "wrench_raw",
    "wrench_filtered",
    "fd",
    "ex",
    "xd",
    "xr",
    "statuswords",
    "force_age_ns",
    "phase",
    "ke_estimate",
    "ke_sigma",
    "gains_b",
    "gains_ki",
    "oscillation_rms",
    "guard_events",
    "ke_confident",
    "dc_offset_ns",
)


def _config(**cycle: object) -> _core.RunConfig:
    """The embedded default on the virtual clock, with ``cycle`` keys changed."""
    return _core.RunConfig.default().with_changes(
        json.dumps({"cycle": {"clock": "virtual", **cycle}})
    )


def test_the_default_task_runs_from_python_drained_while_it_runs():
    engine = _core.Engine(_config())
    assert not engine.finished
    engine.start()
    chunks = []
    # Drain from a second thread while the main thread waits in join (GIL released there).
    stop = threading.Event()

    def drainer() -> None:
        while not stop.is_set():
            chunk = engine.drain()
            if len(chunk):
                chunks.append(chunk)
            stop.wait(0.005)

    t = threading.Thread(target=drainer)
    t.start()
    report = engine.join()
    stop.set()
    t.join()
    assert engine.finished
    chunks.append(engine.drain())  # what was left after the drainer's last pass
    samples = np.concatenate(chunks)
    assert report["stop"]["kind"] == "completed", report["stop"]
    assert report["stop"]["message"] == "task completed"
    assert report["bus_final"]["state"] == "init"
    assert report["bus_final"]["emulator"]["al"] == ["init"] * 8
    assert report["telemetry_dropped"] == 0
    # Every cycle is there, once, in order.
    assert len(samples) == report["stats"]["cycles"]
    assert np.all(np.diff(samples["cycle"].astype(np.int64)) == 1)
    approach, _hold, move = report["phases"]
    # The engine's own test band for the 5 N phase over the curved surface.
    assert move["cycles"] >= 3999
    assert move["max_abs"] < 0.5, move
    assert move["rms"] < 0.2, move
    assert abs(move["mean"]) < 0.05, move
    assert approach["max_force"] < 2.0
    # The telemetry agrees: during the move fd = 5 N on z and the filtered force tracks it.
    pressing = samples[samples["fd"][:, 2] == 5.0]
    assert len(pressing) > 4000
    err = pressing["wrench_filtered"][:, 2] - 5.0  # task frame: positive when pressing
    assert np.sqrt(np.mean(err[-4000:] ** 2)) < 0.25
    assert report["stats"]["lost_frames"] == 0
    # Join again returns the same report; drain after the end is empty.
    assert engine.join()["stats"]["cycles"] == report["stats"]["cycles"]
    assert len(engine.drain()) == 0


def test_drain_honours_max_and_stats_count_cycles():
    engine = _core.Engine(_config(duration=1.5))
    engine.start()
    report = engine.join()
    assert report["stop"]["kind"] == "duration"
    first = engine.drain(max=100)
    assert len(first) == 100
    rest = engine.drain()
    assert len(first) + len(rest) == report["stats"]["cycles"]
    assert first["cycle"][-1] + 1 == rest["cycle"][0]
    assert engine.stats()["cycles"] == report["stats"]["cycles"]


def test_commands_reach_the_cycle_and_a_stop_is_commanded():
    # Without autostart the engine holds after the tare until "start"; "stop" then ends it.
    engine = _core.Engine(
        _core.RunConfig.default().with_changes(
            json.dumps(
                {"cycle": {"clock": "virtual", "duration": 200.0}, "task": {"autostart": False}}
            )
        )
    )
    engine.start()
    engine.send(_core.Heartbeat(1))
    engine.send(_core.SetGains(2, 1.0, 300.0, 0.0, 5.0))
    engine.send(_core.Stop())
    report = engine.join()
    assert report["stop"]["kind"] == "commanded", report["stop"]
    assert report["stats"]["cycles"] < 200_000


def test_the_telemetry_dtype_has_the_fields_of_the_layout():
    dt = _core.TELEMETRY_DTYPE
    assert dt.names == LAYOUT_FIELDS
    assert dt.itemsize == 728
    assert dt["dc_offset_ns"] == np.dtype("<i8")
    assert dt["force_age_ns"] == np.dtype("<u8") and dt["phase"] == np.dtype("<i8")
    assert dt["q"].shape == (7,) and dt["q"].base == np.dtype("<f8")
    assert dt["wrench_raw"].shape == (6,)
    assert dt["statuswords"].shape == (8,) and dt["statuswords"].base == np.dtype("<u2")
    assert dt["cycle"] == np.dtype("<u8") and dt["faults"] == np.dtype("<u4")
    engine = _core.Engine(_config())
    assert engine.drain().dtype == dt  # empty, before the start
    assert len(engine.drain()) == 0


def test_fault_bits_and_stop_kinds_are_the_engines_tables():
    from iaac.run import engine

    # The supervisor's numbering, written out: telemetry files on disk carry these bits.
    assert engine.FAULT_BITS == {
        0: "frame_lost",
        1: "wkc_error",
        2: "drive_fault",
        3: "drive_disabled",
        4: "sensor_status",
        5: "sensor_not_finite",
        6: "sensor_range",
        7: "force_limit",
        8: "sensor_stuck",
        9: "source_stale",
        10: "following_error",
        11: "joint_limit",
        12: "watchdog",
        13: "sensor_frozen",
        14: "reference_limited",
        15: "fd_clamped",
        16: "reply_late",
        17: "after_sync0",
        31: "stopped",
    }
    assert frozenset({14, 15}) == engine.WARNING_BITS
    assert isinstance(engine.WARNING_BITS, frozenset)
    assert engine.STOP_KINDS == (
        "completed",
        "commanded",
        "shutdown",
        "safety",
        "enable_timeout",
        "ik_failed",
        "task",
        "error",
        "signal",
        "duration",
    )
    assert {"commanded", "shutdown", "signal", "duration"} == _core.REQUESTED_STOP_KINDS
    assert engine.FAULT_BITS is _core.FAULT_BITS and engine.STOP_KINDS is _core.STOP_KINDS
    assert engine.fault_names((1 << 7) | (1 << 31)) == ["force_limit", "stopped"]
    assert not engine.is_fault({"kind": "shutdown"}) and engine.is_fault({"kind": "task"})
    assert engine.is_fault(None)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"rate": 1000}, "rate"),
        ({"controller": {"ki": [0, 0, -1, 0, 0, 0]}}, "controller.ki[2]"),
        (
            {
                "controller": {
                    "filter": {"kind": "fir", "cutoff_hz": 50, "taps": 14, "window": "hann"}
                }
            },
            "controller.filter.taps",
        ),
        (
            {"bus": {"emulator": {"world": {"surface": {"kind": "plane", "tilt": 1}}}}},
            "bus.emulator.world.surface.tilt",
        ),
        ({"task": {"phases": []}}, "task.phases"),
        ({"cycle": {"clock": "fast"}}, "cycle.clock"),
    ],
)
def test_bad_configs_are_refused_by_key(changes: dict, key: str):
    with pytest.raises(_core.ConfigError) as info:
        _core.RunConfig.default().with_changes(json.dumps(changes))
    assert info.value.key == key, str(info.value)
    with pytest.raises(_core.ConfigError) as info:
        _core.RunConfig.from_toml("not toml [")
    assert info.value.key == "(file)"


@pytest.mark.parametrize(
    ("build", "error", "needle"),
    [
        (lambda: _core.SetForce([0, 0, float("nan"), 0, 0, 0]), ValueError, "fd[2]"),
        (lambda: _core.SetForce([0, 0, 5]), ValueError, "parameter `fd`: must have shape (6,)"),
        (lambda: _core.SetForce("abcdef"), TypeError, "`fd`"),
        (lambda: _core.SetGains(True, 1, 1, 0, 0), TypeError, "`axis`"),
        (lambda: _core.SetGains(2, "x", 1, 0, 0), TypeError, "`m`"),
        (lambda: _core.SetGains(7, 1, 1, 0, 0), ValueError, "`axis`"),
        (lambda: _core.SetGains(2, -1, 1, 0, 0), ValueError, "`m`"),
        (lambda: _core.SetGains(2, 1, 1, 0, 0, 0.0), ValueError, "`u_max`"),
        (lambda: _core.SetGains(2, 1, 1, 0), TypeError, "ki"),
        (
            lambda: _core.SetForceProfile(
                2,
                _core.Profile.piecewise(
                    [(float(i), _core.Profile.constant(1.0)) for i in range(9)]
                ),
            ),
            ValueError,
            "8",
        ),
        (lambda: _core.Heartbeat(-1), ValueError, "parameter `seq`: = -1"),
    ],
)
def test_a_bad_command_cannot_be_built_so_none_is_sent(build, error, needle: str):
    with pytest.raises(error) as info:
        build()
    assert needle in str(info.value)


def test_commands_are_the_engines_own_kinds():
    commands = [
        _core.SetForce([0, 0, 5, 0, 0, 0]),
        _core.SetForceProfile(2, _core.Profile.constant(5.0)),
        _core.SetGains(2, 1.0, 300.0, 0.0, 5.0),
        _core.Start(),
        _core.Pause(),
        _core.Stop(),
        _core.Heartbeat(7),
        _core.Shutdown(),
    ]
    assert tuple(c.name for c in commands) == _core.COMMAND_NAMES
    assert all(isinstance(c, _core.Command) for c in commands)
    g = commands[2]
    assert (g.axis, g.m, g.b, g.k, g.ki, g.u_max) == (2, 1.0, 300.0, 0.0, 5.0, float("inf"))
    assert commands[0].fd == (0.0, 0.0, 5.0, 0.0, 0.0, 0.0) and commands[6].seq == 7
    assert _core.SetGains(2, 1.0, 300.0, 0.0, 5.0) == g and _core.Stop() != _core.Start()
    engine = _core.Engine(_config(duration=0.3))
    with pytest.raises(TypeError):
        engine.send({"command": "start"})  # only a built command goes to the ring


def test_send_before_start_and_double_start_are_errors():
    engine = _core.Engine(_config(duration=0.3))
    with pytest.raises(RuntimeError, match="not running"):
        engine.send(_core.Start())
    with pytest.raises(RuntimeError, match="not started"):
        engine.join()
    engine.start()
    with pytest.raises(RuntimeError, match="already started"):
        engine.start()
    engine.join()
