"""What the real engine (crates/iaac-engine, on the emulated arm) does with commands and sensor
faults that would hurt the robot, whoever sends them: gains outside the range of the sampled
analysis are refused by the cycle itself, the reference never steps beyond its speed bound, fd
never beyond the force limit, and a frozen F/T sensor is a fault on the default configuration.

The engine runs on the virtual clock (lock-step, deterministic); commands go straight to it,
past the control API's own checks (test_api.py), as a client that found another way in would.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from iaac import _core
from iaac._cli.exits import Exit
from iaac.run import api, config
from iaac.run.engine import FAULT_BITS
from supervised import spawn_daemon, wait_for_hold

_BIT = {name: 1 << bit for bit, name in FAULT_BITS.items()}


def _default_run(**changes: Any) -> config.Config:
    """The embedded default task (iaac run with no arguments) on the virtual clock."""
    return config.default().with_changes({"cycle": {"clock": "virtual"}, **changes})


def _faults(*events: dict[str, Any]) -> config.Config:
    """The default run with scheduled faults of the emulated arm."""
    return _default_run(bus={"emulator": {"faults": {"event": list(events)}}})


def _run(rc: config.Config, commands: list[_core.Command]) -> tuple[dict[str, Any], Any]:
    engine = _core.Engine(rc.native)
    engine.start()
    for c in commands:
        engine.send(c)
    report = engine.join()
    return report, engine.drain()


def _gains(k: float) -> _core.SetGains:
    return _core.SetGains(2, 1.0, 300.0, k, 5.0, 50.0)


def test_the_cycle_refuses_a_stiffness_beyond_the_sampling_and_the_reference_stays_bounded():
    # The attack: k = 1e12, then k = 0. The cycle takes only the second.
    report, samples = _run(_default_run(), [_gains(1e12), _gains(0.0)])
    assert report["limits"]["gains_refused"] == 1, report["limits"]
    assert report["stop"]["kind"] == "completed", report["stop"]
    # From the cycle the reference is first set (at the pose the drives enabled at) on.
    xr = samples["xr"][:, :3]
    xr = xr[np.argmax(np.linalg.norm(xr, axis=1) > 0) :]
    step = np.linalg.norm(np.diff(xr, axis=0), axis=1)
    rc = _default_run()
    bound = rc.safety.reference_speed / rc.rate_hz
    assert step.max() <= bound * (1 + 1e-9), step.max()
    force = samples["wrench_filtered"][:, 2]
    assert force.max() < rc.safety.force_limit[2]


def test_a_profile_past_the_force_limit_is_clamped_by_the_cycle():
    # 5 + 100 sin(2 pi 100 t) on fz, sent to the engine directly: every fd the cycle commands
    # stays within the 50 N limit, and the clamp is counted and flagged.
    profile = _core.Profile.sinusoid(5.0, 100.0, 100.0)
    rc = _default_run()
    engine = _core.Engine(rc.native)
    engine.start()
    chunks = []
    # Wait for the hold phase, then attack.
    while not engine.finished:
        chunk = engine.drain()
        chunks.append(chunk)
        if len(chunk) and chunk["phase"][-1] >= 1:
            break
    engine.send(_core.SetForceProfile(2, profile))
    report = engine.join()
    samples = np.concatenate([*chunks, engine.drain()])
    limit = rc.safety.force_limit[2]
    assert np.abs(samples["fd"][:, 2]).max() <= limit
    clamped = samples["faults"] & _BIT["fd_clamped"] != 0
    assert clamped.any() and report["limits"]["fd_clamped_cycles"] == int(clamped.sum())
    # The clamped fd is where the profile is beyond the limit, so it sits at ±limit there.
    assert np.all(np.abs(samples["fd"][clamped, 2]) == limit)


def test_a_frozen_force_sensor_stops_the_default_configuration():
    # The F/T sensor hangs 5 s into the task: readings and sample counter freeze, its status
    # stays clean. The default configuration's counter timeout finds it within 20 ms.
    rc = _faults({"kind": "ft_stuck", "at": 5.0, "device": 7, "counter_frozen": True})
    report, samples = _run(rc, [])
    stop = report["stop"]
    assert stop["kind"] == "safety" and "force sensor frozen" in stop["message"], stop
    assert stop["reaction"] == "retract"
    # Found within the timeout (20 ms, 20 cycles) of the last reading that changed.
    raw = samples["wrench_raw"]
    changed = np.nonzero(np.any(np.diff(raw, axis=0) != 0, axis=1))[0]
    frozen_at = int(
        samples["time_ns"][
            changed[changed < np.searchsorted(samples["time_ns"], stop["at_ns"])][-1] + 1
        ]
    )
    assert 0 < stop["at_ns"] - frozen_at <= 21_000_000, stop["at_ns"] - frozen_at
    assert (samples["faults"] & _BIT["sensor_frozen"]).any()


def test_a_stuck_reading_with_a_live_counter_stops_the_default_configuration():
    # The insidious case: the counter runs on, the readings do not change. Stuck detection is on
    # by default (100 identical readings), which the emulator's noise never trips by chance.
    rc = _faults({"kind": "ft_stuck", "at": 5.0, "device": 7, "counter_frozen": False})
    report, _ = _run(rc, [])
    stop = report["stop"]
    assert stop["kind"] == "safety" and "stuck" in stop["message"], stop
    assert "identical readings for 100 samples" in stop["message"]


def test_the_default_run_trips_neither_sensor_check():
    report, samples = _run(_default_run(), [])
    assert report["stop"]["kind"] == "completed", report["stop"]
    assert not (samples["faults"] & (_BIT["sensor_stuck"] | _BIT["sensor_frozen"])).any()


def test_a_flood_of_valid_gain_changes_never_starves_the_watchdog(tmp_path: Path) -> None:
    # `iaac run` in real time with its 0.5 s watchdog, the task holding 5 N for long enough;
    # 1000 back-to-back set_gains over the control socket (each validated: ranges and the
    # sampled loop's stability), then a shutdown. Before, each request took 0.55-0.8 s in the
    # API thread and the heartbeat stalled behind it until the watchdog stopped the run.
    proc, sock, summary = spawn_daemon(tmp_path, 120.0)
    try:
        wait_for_hold(proc, sock)
        replies = [
            api.request(
                sock, {"cmd": "set_gains", "axis": "z", "ki": 4.0 + (n % 3), "b": 290.0 + (n % 5)}
            )
            for n in range(1000)
        ]
        assert all(r["ok"] for r in replies), next(r for r in replies if not r["ok"])
        status = api.request(sock, {"cmd": "status"})["status"]
        assert status["mode"] == "running", status
        assert api.request(sock, {"cmd": "shutdown"})["ok"]
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    stop = json.loads(summary.read_text())["stop"]
    assert stop["kind"] == "shutdown", (stop, err)
    assert proc.returncode == Exit.STOPPED, err  # stopped on request (iaac._cli.exits)
