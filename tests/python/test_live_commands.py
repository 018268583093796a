"""Live commands on the native engine (crates/iaac-engine, the emulated arm, the virtual clock):
a `set_force` or `set_gains` during the default task's loading or its hold comes into force
along the cycle's own ramp (`api.command_ramp_time`, "auto" = the task's 1 s loading), never as
a step, whichever client sent it (the commands go straight to the engine here); a profile is
blended in; and the engine's state says when the task is paused and how far into its phase it
is (the API's `status`).

Each ramp case is also run with a ramp of 1 ms — a step — to show what the bound catches.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from iaac import _core
from iaac.run import config
from iaac.run.engine import NativeEngine

#: The quintic's steepest slope, ds/dτ (the engine's cycle::S_MAX).
S_MAX = 15 / 8


def _config(ramp: Any = "auto") -> config.Config:
    """The default task on the virtual clock, its hold 20 s instead of 2: the engine runs far
    ahead of the wall clock, and the test's polling must find the hold 1.3 s in on a loaded
    host (its loading, 1 s, and so the "auto" ramp are unchanged)."""
    # Free run: the bounds below (and the stability bound of the gains sent) are the loop's
    # without the period DC-synchronous drives add (targets at SYNC0).
    default = config.default()
    phases = [p.to_dict() for p in default.task.phases]
    phases[1]["duration"] = 20.0
    return default.with_changes(
        {
            "cycle": {"clock": "virtual"},
            "bus": {"sync": "free_run"},
            "api": {"command_ramp_time": ramp},
            "task": {"phases": phases},
        }
    )


def _run(
    rc: config.Config, command: _core.Command, phase: int, elapsed: float
) -> tuple[dict[str, Any], Any, int]:
    """The default task with ``command`` sent once the engine's state shows ``elapsed`` s into
    ``phase``; the report, every sample, and the bus time the command was sent at."""
    e = _core.Engine(rc.native)
    e.start()
    chunks = []
    sent = None
    while not e.finished:
        chunks.append(e.drain())
        st = e.state()
        if st["phase"] == phase and st["phase_elapsed_s"] >= elapsed:
            e.send(command)
            sent = int(st["time_ns"])
            break
    assert sent is not None, "the phase was reached"
    report = e.join()
    samples = np.concatenate([*chunks, e.drain()])
    return report, samples, sent


def _window(samples: Any, start_ns: int, report: dict[str, Any]) -> Any:
    """The samples from ``start_ns`` to the task's stop (its own fd ramp excluded)."""
    t = samples["time_ns"]
    return samples[(t >= start_ns) & (t < report["stop"]["at_ns"])]


@pytest.mark.parametrize(("phase", "elapsed", "what"), [(1, 0.3, "loading"), (1, 1.3, "hold")])
def test_set_force_ramps_fd_instead_of_stepping_it(phase: int, elapsed: float, what: str) -> None:
    rc = _config()
    ramp, dt = rc.command_ramp_time, rc.dt
    assert ramp == 1.0, "auto: the default task's loading time"
    report, samples, sent = _run(rc, _core.SetForce([0, 0, 6, 0, 0, 0]), phase, elapsed)
    assert report["stop"]["kind"] == "completed", report["stop"]
    w = _window(samples, sent, report)
    fd, f = w["fd"][:, 2], w["wrench_filtered"][:, 2]
    # From wherever fd was (0 to 5 N) to 6 N: at most S_MAX * 6 N * T / ramp per cycle; the
    # task's own loading moves by at most S_MAX * 5 N * T / 1 s.
    bound = S_MAX * 6.0 * dt / ramp
    step = np.abs(np.diff(fd)).max()
    assert step <= bound * (1 + 1e-9), (what, step, bound)
    assert fd[-1] == pytest.approx(6.0), "the new value is reached"
    error = np.abs(f - fd).max()
    print(
        f"\nset_force 6 N during the {what}: max |dfd| {step:.5f} N per cycle "
        f"(bound {bound:.5f}), max |f - fd| {error:.3f} N"
    )
    assert error < 0.6, (what, error)

    # The same command as a step (a 1 ms ramp): the bound and the error bound both catch it.
    report, samples, sent = _run(_config(0.001), _core.SetForce([0, 0, 6, 0, 0, 0]), phase, elapsed)
    w = _window(samples, sent, report)
    fd, f = w["fd"][:, 2], w["wrench_filtered"][:, 2]
    assert np.abs(np.diff(fd)).max() > 50 * bound
    assert np.abs(f - fd).max() > 0.8, "the step's force error, beyond the ramp's bound (0.6)"


def test_a_profile_is_blended_in_and_then_followed() -> None:
    rc = _config()
    ramp, dt = rc.command_ramp_time, rc.dt
    # Offset 10 N from a hold at 5 N: applied as is, a 5 N step.
    profile = _core.Profile.sinusoid(10.0, 1.0, 0.5)
    report, samples, sent = _run(rc, _core.SetForceProfile(2, profile), 1, 1.3)
    w = _window(samples, sent, report)
    fd = w["fd"][:, 2]
    bound = S_MAX * 6.0 * dt / ramp + 2 * np.pi * 0.5 * 1.0 * dt
    assert np.abs(np.diff(fd)).max() <= bound * (1 + 1e-9)
    # After the ramp, the profile itself: within offset ± amplitude, and varying.
    late = fd[int(1.5 / dt) :]
    assert late.size > 1000 and late.min() >= 9.0 - 1e-9 and late.max() <= 11.0 + 1e-9
    assert late.max() - late.min() > 1.5


@pytest.mark.parametrize(("phase", "elapsed", "what"), [(1, 0.3, "loading"), (1, 1.3, "hold")])
def test_set_gains_comes_in_along_a_transition_without_a_force_step(
    phase: int, elapsed: float, what: str
) -> None:
    # The gain guard off: ki 40 is above its margin (half the bound), which it would hold ki to
    # within a check period, ending the command's transition (tests/python/test_guard.py).
    rc = _config().with_changes({"guard": {"enabled": False}})
    ramp, dt = rc.command_ramp_time, rc.dt
    # ki 5 -> 40 (stable: the bound is 52 1/s at b = 300).
    command = _core.SetGains(2, 1.0, 300.0, 0.0, 40.0, 50.0)
    e = _core.Engine(rc.native)
    e.start()
    chunks, sent, remaining = [], None, []
    while not e.finished:
        chunks.append(e.drain())
        st = e.state()
        if sent is None and st["phase"] == phase and st["phase_elapsed_s"] >= elapsed:
            e.send(command)
            sent = int(st["time_ns"])
        elif sent is not None:
            remaining.append((int(st["time_ns"]), float(st["ramp_remaining_s"])))
            if st["time_ns"] > sent + 2e9:
                break
    report = e.join()
    samples = np.concatenate([*chunks, e.drain()])
    assert sent is not None and report["stop"]["kind"] == "completed", report["stop"]
    assert report["limits"]["gains_refused"] == 0
    # The transition is seen running, for the ramp time, and ends.
    running = [(t, r) for t, r in remaining if r > 0]
    assert running, "a transition in progress"
    t0, r0 = running[0]
    assert r0 <= ramp + 1e-9
    assert any(r == 0 for t, r in remaining if t > t0 + r0 * 1e9 + 5 * rc.period_ns)
    w = _window(samples, sent, report)
    fd, f = w["fd"][:, 2], w["wrench_filtered"][:, 2]
    # fd is the task's own (at most its loading's slope), and the force follows without a step.
    assert np.abs(np.diff(fd)).max() <= S_MAX * 5.0 * dt / 1.0 * (1 + 1e-9)
    df = np.abs(np.diff(f)).max()
    error = np.abs(f - fd).max()
    print(
        f"\nset_gains ki 5 -> 40 during the {what}: max |df| {df:.4f} N per cycle, "
        f"max |f - fd| {error:.3f} N"
    )
    assert df < 0.15 and error < 1.0, (what, df, error)


def test_status_says_paused_and_how_far_into_its_phase_the_task_is() -> None:
    rc = _config()
    engine = NativeEngine(rc)
    engine.start()

    def until(pred: Any, what: str) -> dict[str, Any]:
        while not engine.join(0):
            engine.drain()
            st = engine.status()
            if pred(st):
                return st
        raise AssertionError(f"the run ended before {what}")

    st = until(lambda s: s["phase"] == 1 and s["phase_elapsed"] >= 0.5, "the hold")
    assert st["mode"] == "running" and st["paused"] is False
    hold = rc.task.phases[1].duration
    assert st["phase_duration"] == hold
    assert st["phase_progress"] == pytest.approx(st["phase_elapsed"] / hold)
    engine.send(_core.Pause())
    st = until(lambda s: s["paused"], "the pause")
    assert st["mode"] == "paused" and st["phase"] == 1
    # The task's time stands still while the cycle goes on.
    later = until(lambda s: s["time_ns"] > st["time_ns"] + 200_000_000, "200 ms paused")
    assert later["mode"] == "paused"
    assert later["phase_elapsed"] == st["phase_elapsed"] and later["phase"] == 1
    assert 0.5 / hold <= later["phase_progress"] < 1.0
    engine.send(_core.Start())
    resumed = until(
        lambda s: not s["paused"] and s["phase_elapsed"] > later["phase_elapsed"],
        "the task going on",
    )
    assert resumed["mode"] == "running"
    approach = rc.task.phases[0]
    assert approach.kind == "approach"
    engine.send(_core.Shutdown())
    assert engine.join(60)
    assert engine.status()["mode"] == "finished"
