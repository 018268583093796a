"""``iaac run`` on the real engine (iaac._core.Engine through iaac.engine.NativeEngine): the
TOML → RunConfig mapping, the default task end to end in virtual clock, a fault stop, SIGTERM
during a real-time run. Each run is a subprocess, as a user runs it."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from iaac import _core
from iaac.run import api, config, engine, telemetry
from supervised import wait_for

ENV = {**os.environ, "COLUMNS": "120"}


def iaac_run(*argv: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iaac", "run", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
        check=False,
    )


# ---- the configuration the engine takes ----------------------------------------------------


def test_the_default_configuration_is_one_the_engine_accepts_as_it_is() -> None:
    from iaac import _core

    c = config.default()
    _core.Engine(c.native)  # the same validated object: nothing is translated
    assert c.force_axis == 2 and c.gains(2)["u_max"] == 50.0
    assert [p.kind for p in c.task.phases] == ["approach", "hold", "move"]


def test_a_piecewise_fd_and_per_axis_saturations_reach_the_engine() -> None:
    from iaac import _core

    toml = config.DEFAULT_TOML.replace(
        'fd = { kind = "quintic", t0 = 0.0, t1 = 1.0, v0 = 0.0, v1 = 5.0 }',
        'fd = { kind = "piecewise", pieces = [{ start = 0.0, profile = { kind = "quintic", '
        "t0 = 0.0, t1 = 1.0, v0 = 0.0, v1 = 5.0 } }, { start = 1.0, profile = 5.0 }] }",
    )
    toml = toml.replace('axes = ["z"]', 'axes = ["x", "z"]').replace(
        "u_max = 50.0", "u_max = [20.0, 50.0, 50.0, 50.0, 50.0, 50.0]"
    )
    c = config.loads(toml)
    assert c.task.phases[1].fd.pieces[1].profile.value == 5.0
    assert (c.gains(0)["u_max"], c.gains(2)["u_max"]) == (20.0, 50.0)
    _core.Engine(c.native)


def test_iaac_run_refuses_a_key_the_schema_does_not_have_with_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "scaled.toml"
    bad.write_text("[sensor]\nscale = 2.0\n")
    tele = tmp_path / "t.mcap"
    r = iaac_run("--config", str(bad), "--telemetry", str(tele), "--socket", "", timeout=60)
    assert r.returncode == 2, r.stderr
    assert "sensor.scale" in r.stderr and r.stderr.count("\n") == 1 and not tele.exists()


def test_a_bus_that_does_not_come_up_is_one_line_and_exit_3(tmp_path: Path) -> None:
    tele = tmp_path / "t.mcap"
    r = iaac_run(
        "--iface",
        "iaac-none0",
        "--clock",
        "realtime",
        "--telemetry",
        str(tele),
        "--socket",
        "",
        timeout=60,
    )
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr
    assert (
        "iaac run: engine: ethercat opening the network interface failed: iaac-none0: "
        "no such network interface"
    ) in r.stderr, r.stderr
    rec = telemetry.load(tele)  # closed, with the reason
    assert rec.complete and rec.samples.size == 0
    assert rec.stop is not None and "iaac-none0" in rec.stop["stop"]["message"]


def test_the_supervisors_commands_are_the_engines() -> None:
    # Re-exported, not re-typed: what the supervisor builds is what the ring carries.
    assert engine.SetGains is _core.SetGains and engine.Command is _core.Command
    assert engine.Shutdown().name == "shutdown"


# ---- real runs -----------------------------------------------------------------------------


def test_the_default_task_runs_end_to_end_in_virtual_clock(tmp_path: Path) -> None:
    tele, summ = tmp_path / "run.mcap", tmp_path / "summary.json"
    r = iaac_run(
        "--clock",
        "virtual",
        "--duration",
        "0",
        "--telemetry",
        str(tele),
        "--summary",
        str(summ),
        "--socket",
        "",
    )
    assert r.returncode == 0, r.stderr
    assert "task completed" in r.stdout
    rec = telemetry.load(tele)
    assert rec.complete and rec.stop is not None and rec.stop["exit_status"] == 0
    assert rec.stop["stop"]["kind"] == "completed"
    np.testing.assert_array_equal(np.diff(rec["cycle"].astype(np.int64)), 1)
    assert [p["name"] for p in rec.phases] == ["approach", "hold", "move"]
    s = json.loads(summ.read_text())
    assert [p["name"] for p in s["phases"]] == ["approach", "hold", "move"]
    move = s["phases"][2]  # 5 N while moving 100 mm over the ridge
    assert move["axis"] == "fz" and move["samples"] > 9000
    assert move["max_abs"] < 0.8, move
    assert s["cycles"]["count"] == rec.samples.size and s["stop"]["kind"] == "completed"
    # The 5 N phase in the raw samples: fd = 5, the filtered force within 0.8 N of it.
    t0 = next(p["start_ns"] for p in rec.phases if p["name"] == "move")
    in_move = (rec["time_ns"] >= t0) & (rec["fd"][:, 2] == 5.0)
    assert in_move.sum() > 9000
    assert np.max(np.abs(rec["wrench_filtered"][in_move, 2] - 5.0)) < 0.8


def test_a_task_force_above_the_force_limit_is_refused_before_anything_runs(tmp_path: Path) -> None:
    cfg = tmp_path / "limited.toml"
    cfg.write_text(
        config.DEFAULT_TOML.replace(
            "force_limit = [50.0, 50.0, 50.0, 5.0, 5.0, 5.0]",
            "force_limit = [50.0, 50.0, 3.0, 5.0, 5.0, 5.0]",
        )
    )
    tele = tmp_path / "run.mcap"
    r = iaac_run(
        "--config", str(cfg), "--clock", "virtual", "--telemetry", str(tele), "--socket", ""
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "task.phases[1].fd reaches |fd| = 5" in r.stderr
    assert "safety.force_limit[2]" in r.stderr
    assert not tele.exists()


def test_a_force_limit_the_contact_crosses_stops_with_exit_3(tmp_path: Path) -> None:
    # fd = 5 N is within the 5.25 N limit; the measured force, noise and tracking error on top,
    # is not always.
    cfg = tmp_path / "limited.toml"
    cfg.write_text(
        config.DEFAULT_TOML.replace(
            "force_limit = [50.0, 50.0, 50.0, 5.0, 5.0, 5.0]",
            "force_limit = [50.0, 50.0, 5.25, 5.0, 5.0, 5.0]",
        )
    )
    tele, summ = tmp_path / "run.mcap", tmp_path / "summary.json"
    r = iaac_run(
        "--config",
        str(cfg),
        "--clock",
        "virtual",
        "--telemetry",
        str(tele),
        "--summary",
        str(summ),
        "--socket",
        "",
    )
    assert r.returncode == 3, r.stderr
    rec = telemetry.load(tele)
    assert rec.complete and rec.stop is not None and rec.stop["exit_status"] == 3
    stop = rec.stop["stop"]
    assert stop["kind"] == "safety" and stop["reaction"] == "retract"
    assert "force over its limit on fz" in stop["message"]
    assert (rec["faults"] & (1 << 7)).any(), "the force_limit bit"
    s = json.loads(summ.read_text())
    assert s["exit_status"] == 3 and s["stop"]["kind"] == "safety"
    # It tripped near the limit, not far past it.
    assert float(np.max(rec["wrench_filtered"][:, 2])) < 5.25 + 1.0


def test_sigterm_during_a_realtime_run_exits_0_with_complete_telemetry(tmp_path: Path) -> None:
    tele, summ, sock = tmp_path / "run.mcap", tmp_path / "s.json", str(tmp_path / "api.sock")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--clock",
            "realtime",
            "--telemetry",
            str(tele),
            "--summary",
            str(summ),
            "--socket",
            sock,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    try:

        def in_contact() -> bool:
            if proc.poll() is not None:
                raise AssertionError(proc.communicate())
            try:
                st = api.request(sock, {"cmd": "status"}, timeout=2)["status"]
            except OSError:
                return False
            return (st.get("phase") or 0) >= 1

        wait_for(in_contact, 60, "contact")
        os.kill(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 4, err  # stopped on request before the task's end
    assert "SIGTERM" in out
    rec = telemetry.load(tele)
    assert rec.complete, "flushed and closed"
    assert rec.stop is not None and rec.stop["stop"]["kind"] == "signal"
    assert any(e["kind"] == "signal" for e in rec.events)
    # Every cycle recorded: the cycle index moves by one plus the deadlines skipped before it
    # (a 2-core machine in real time skips some), never by a dropped sample.
    np.testing.assert_array_equal(
        np.diff(rec["cycle"].astype(np.int64)), 1 + rec["missed"][1:].astype(np.int64)
    )
    # Ramped down and retracted: the last samples ask for nothing and press with nothing.
    assert abs(rec["fd"][-1, 2]) < 1e-9 and rec["wrench_filtered"][-1, 2] < 0.5
    assert rec["faults"][-1] & (1 << 31), "the stop is latched in the last sample"
    assert not Path(sock).exists()
    assert json.loads(summ.read_text())["stop"]["kind"] == "signal"


def test_the_adapter_finds_the_phase_boundaries_the_engine_counted() -> None:
    # The adapter reads the boundaries from the samples' phase index. They must split the run
    # exactly as the engine's own per-phase statistics do.
    c = config.loads(config.DEFAULT_TOML.replace('clock = "realtime"', 'clock = "virtual"'))
    e = engine.open_engine(c)
    assert isinstance(e, engine.NativeEngine) and isinstance(e, engine.EngineHandle)
    e.start()
    chunks = []
    while not e.join(0.05):
        chunks.append(e.drain())
    chunks.append(e.drain())
    samples = np.concatenate(chunks)
    st = e.status()
    assert st["finished"] and st["mode"] == "finished" and set(st) == set(engine.STATUS_KEYS)
    assert st["cycles"] == samples.size and st["telemetry_dropped"] == 0
    stop = e.stop_reason()
    # The report's stop record, its phase (3: after the last one) given as None, with the
    # devices left in an error state (none).
    assert stop == {**e.report["stop"], "phase": None, "al_errors": []}
    assert stop["kind"] == "completed"
    starts = st["phase_starts_ns"]
    counted = [p["cycles"] for p in e.report["phases"]]
    assert len(starts) == 3
    t = samples["time_ns"]
    assert [int(((t >= a) & (t < b)).sum()) for a, b in itertools.pairwise(starts)] == counted[:2]
    assert int((t >= starts[2]).sum()) >= counted[2]  # the move, then the stop's cycles
    assert int((samples["phase"] == 2).sum()) == counted[2]
    assert samples["phase"][0] == -1 and samples["phase"][-1] == 3, "after the task: 3"


def test_a_bus_with_nothing_on_it_ends_with_exit_3_and_a_stop_record(tmp_path: Path) -> None:
    # The bring-up fails inside the engine (discovery times out): a message and a stop record,
    # no traceback.
    from netns import multicast_namespace

    cfg = tmp_path / "short.toml"
    cfg.write_text(config.DEFAULT_TOML.replace("pdu_timeout = 0.0 ", "pdu_timeout = 0.005 "))
    tele = tmp_path / "run.mcap"
    with multicast_namespace("iaempty", "ie") as (ns, end, _):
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
                end,
                "--config",
                str(cfg),
                "--telemetry",
                str(tele),
                "--socket",
                "",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            env=ENV,
            check=False,
        )
    assert r.returncode == 3, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "discovery failed" in r.stderr
    rec = telemetry.load(tele)
    assert rec.stop is not None and rec.stop["stop"]["kind"] == "error"
    assert "discovery failed" in rec.stop["stop"]["message"]
