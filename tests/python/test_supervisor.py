"""Tests of iaac.supervisor and ``iaac run``: the default task on the fake engine in virtual
clock, faults, a build without the engine binding, the duration, SIGTERM in a subprocess, the
live status (the real engine: test_run_native.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from fake_engine import FakeEngine, Inject
from iaac._cli.exits import Exit, for_stop
from iaac.cli import main
from iaac.errors import RunFailed
from iaac.run import api, engine, telemetry
from iaac.run.supervisor import RunOptions, Supervisor
from supervised import paper_config, wait_for


def options(tmp_path: Path, **kw: object) -> RunOptions:
    base = dict(
        telemetry=str(tmp_path / "run.mcap"),
        summary=str(tmp_path / "summary.json"),
        socket="",
        live=False,
        signals=False,
        exit_status=for_stop,
    )
    base.update(kw)
    return RunOptions(**base)  # type: ignore[arg-type]


def quiet() -> Console:
    return Console(record=True, width=120)


def status_of(sup: Supervisor) -> int:
    """The exit status ``iaac run`` gives for how the supervised run ended."""
    return int(for_stop(sup.run().stop))


def test_default_task_in_virtual_clock_completes_with_telemetry_summary_and_plot(
    tmp_path: Path,
) -> None:
    cfg = paper_config("virtual")
    fake = FakeEngine(cfg)
    console = quiet()
    started = time.monotonic()
    status = status_of(Supervisor(cfg, fake, options(tmp_path), console))
    wall = time.monotonic() - started
    assert status == Exit.OK
    rec = telemetry.load(tmp_path / "run.mcap")
    assert rec.complete
    assert rec.samples.size == fake.status()["cycles"], "every cycle recorded"
    np.testing.assert_array_equal(rec["cycle"], np.arange(rec.samples.size))
    assert [p["name"] for p in rec.phases] == ["approach", "hold", "move"]
    assert rec.stop is not None and rec.stop["exit_status"] == 0
    assert rec.stop["stop"]["kind"] == "completed"
    summary = json.loads((tmp_path / "summary.json").read_text())
    names = [p["name"] for p in summary["phases"]]
    assert names == ["approach", "hold", "move"]
    move = summary["phases"][2]
    assert move["axis"] == "fz" and move["samples"] > 9000
    assert move["max_abs"] < 0.8 and abs(move["mean"]) < 0.05
    assert summary["cycles"]["count"] == rec.samples.size
    assert summary["cycles"]["overruns"] == 0 and summary["stop"]["kind"] == "completed"
    assert set(summary["files"]) == {"telemetry", "plot", "summary"}
    assert Path(summary["files"]["plot"]).read_bytes()[:4] == b"\x89PNG"
    # Heartbeats went to the engine, in order — at least one whenever the run outlasted a
    # heartbeat period of wall time (a virtual run can finish before the first one is due).
    beats = [c.seq for c in fake.commands_seen if isinstance(c, engine.Heartbeat)]
    assert beats == sorted(beats)
    if wall > 2 * cfg.api.heartbeat_period:
        assert beats
    text = console.export_text()
    assert "force error per phase" in text and "task completed" in text


def test_a_fault_stop_exits_3_and_is_recorded(tmp_path: Path) -> None:
    cfg = paper_config("virtual")
    fake = FakeEngine(cfg, inject=Inject(force_spike_at=5.0, force_spike=80.0))
    status = status_of(Supervisor(cfg, fake, options(tmp_path), quiet()))
    assert status == Exit.FAULT
    rec = telemetry.load(tmp_path / "run.mcap")
    assert rec.complete and rec.stop is not None
    assert rec.stop["stop"]["kind"] == "safety" and rec.stop["exit_status"] == 3
    assert "over its limit" in rec.stop["stop"]["message"]
    assert (rec["faults"] & (1 << 7)).any()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["exit_status"] == 3 and summary["stop"]["reaction"] == "retract"


def test_lost_frames_and_overruns_reach_the_summary(tmp_path: Path) -> None:
    cfg = paper_config("virtual")
    fake = FakeEngine(
        cfg, inject=Inject(lost_frames=(100, 101, 5000), late_at=8.0, late_ns=1_500_000)
    )
    assert status_of(Supervisor(cfg, fake, options(tmp_path), quiet())) == 0
    c = json.loads((tmp_path / "summary.json").read_text())["cycles"]
    assert c["lost_frames"] == 3 and c["overruns"] > 0
    assert c["jitter_max_us"] == pytest.approx(1500.0)


@pytest.mark.parametrize(("late_cycles", "warned"), [(5, False), (40, True)])
def test_the_summary_warns_when_more_than_a_thousandth_of_the_deadlines_were_missed(
    tmp_path: Path, late_cycles: int, warned: bool
) -> None:
    # 1.5 ms late at 1 kHz: one deadline missed per late cycle, in a run of ~13 000 cycles —
    # 5 missed is 0.04 %, 40 is 0.3 %.
    cfg = paper_config("virtual")
    fake = FakeEngine(cfg, inject=Inject(late_at=8.0, late_ns=1_500_000, late_cycles=late_cycles))
    console = quiet()
    assert status_of(Supervisor(cfg, fake, options(tmp_path), console)) == Exit.OK
    summary = json.loads((tmp_path / "summary.json").read_text())
    c = summary["cycles"]
    assert c["missed_deadlines"] == late_cycles and c["count"] > 10_000
    text = " ".join(console.export_text().split())
    if warned:
        [w] = summary["warnings"]
        assert w.startswith(f"missed {late_cycles} of {c['count'] + late_cycles} deadlines (")
        assert "isolate a CPU" in w and "SCHED_FIFO" in w and "cyclictest" in w
        assert 'see README, "On a real network card"' in w
        assert "warning: missed" in text and "On a real network card" in text
    else:
        assert summary["warnings"] == []
        assert "warning" not in text and "On a real network card" not in text


def test_the_live_status_warns_above_a_thousandth_of_the_deadlines_missed() -> None:
    from iaac.run.status import status_table

    def shown(missed: int) -> str:
        c = Console(record=True, width=300)
        c.print(
            status_table(
                {
                    "mode": "running",
                    "phase": 0,
                    "time_ns": 1,
                    "cycles": 10_000,
                    "missed_deadlines": missed,
                    "late_replies": 2,
                },
                None,
                [2],
                ["hold"],
            )
        )
        return c.export_text()

    assert "late replies 2" in shown(0)
    assert "warning" not in shown(10), "0.1 % is not more than 0.1 %"
    text = shown(11)
    assert "warning" in text and "missed 11 of 10011 deadlines" in text
    assert "On a real network card" in text


def test_an_engine_that_does_not_start_exits_3_with_a_stop_record(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = paper_config("virtual")
    fake = FakeEngine(cfg, start_error="bring-up: no SubDevice answered on eth9")
    with pytest.raises(RunFailed, match="no SubDevice answered"):
        Supervisor(cfg, fake, options(tmp_path), quiet()).run()
    rec = telemetry.load(tmp_path / "run.mcap")
    assert rec.complete and rec.stop["stop"]["kind"] == "error"  # type: ignore[index]


def test_a_build_without_the_engine_binding_fails_clearly_and_starts_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # The real runs are in test_run_native.py; this is the path of a native module without
    # the binding (exit 2, nothing opened).
    from iaac import _core

    monkeypatch.delattr(_core, "Engine")
    tele = tmp_path / "t.mcap"
    status = main(
        [
            "run",
            "--telemetry",
            str(tele),
            "--socket",
            str(tmp_path / "s.sock"),
            "--clock",
            "virtual",
        ]
    )
    assert status == Exit.USAGE
    err = capsys.readouterr().err
    assert "engine binding is missing" in err
    assert not tele.exists() and not (tmp_path / "s.sock").exists()


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--rate", "0.5"], "--rate"),
        (["--rate", "25000"], "--rate"),
        (["--iface", "a b"], "--iface"),
        (["--duration", "-2"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--config", "/nonexistent.toml"], "--config"),
        (["--socket", "/" + "x" * 200], "--socket"),
    ],
)
def test_run_refuses_bad_options_with_exit_2_naming_them(
    argv: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", *argv]) == 2
    assert named in capsys.readouterr().err


def test_run_refuses_a_bad_config_file_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from iaac.run import config

    bad = tmp_path / "bad.toml"
    bad.write_text(config.DEFAULT_TOML.replace("ki = 5.0", "ki = 400.0"))
    assert main(["run", "--config", str(bad)]) == 2
    assert "controller.ki[2] = 400" in capsys.readouterr().err
    assert main(["run", "--clock", "sometimes"]) == 2  # argparse's own


def test_run_options_override_the_file(tmp_path: Path) -> None:
    import argparse

    from iaac._cli.run import load_config

    args = argparse.Namespace(
        config=None,
        iface="eth1",
        duration=3.0,
        rate=4000.0,
        telemetry="",
        socket="",
        clock="virtual",
    )
    cfg = load_config(args)
    assert (cfg.bus.interface, cfg.cycle.duration, cfg.cycle.rate_hz) == ("eth1", 3.0, 4000.0)
    assert cfg.telemetry.file == "" and cfg.api.socket == ""
    assert cfg.cycle.clock == "virtual"


def test_the_duration_stops_a_realtime_run(tmp_path: Path) -> None:
    cfg = paper_config("realtime", duration=0.3)
    fake = FakeEngine(cfg)
    assert status_of(Supervisor(cfg, fake, options(tmp_path), quiet())) == Exit.STOPPED
    rec = telemetry.load(tmp_path / "run.mcap")
    assert rec.stop["stop"]["kind"] == "duration"  # type: ignore[index]
    assert any(e["kind"] == "stop" and e["source"] == "duration" for e in rec.events)
    # Stopped at 0.3 s of bus time, then the ramp and the retract.
    assert rec.stop["stop"]["at_ns"] == pytest.approx(0.3e9, abs=0.1e9)  # type: ignore[index]


def test_heartbeats_keep_the_watchdog_fed(tmp_path: Path) -> None:
    # 1.2 s of real time with a 0.5 s watchdog: only the heartbeats keep it from tripping.
    cfg = paper_config("realtime", duration=1.2)
    fake = FakeEngine(cfg, watchdog=True)
    assert status_of(Supervisor(cfg, fake, options(tmp_path), quiet())) == Exit.STOPPED
    assert fake.stop_reason()["kind"] == "commanded"  # type: ignore[index]


def test_the_fake_watchdog_trips_without_a_supervisor() -> None:
    # The counterpart of the test above: the fake's watchdog is real.
    cfg = paper_config("realtime")
    fake = FakeEngine(cfg)
    fake.start()
    assert fake.join(timeout=30)
    assert "heartbeat" in fake.stop_reason()["message"]  # type: ignore[index]


SIGTERM_SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from fake_engine import FakeEngine
    from supervised import paper_config
    from iaac._cli.exits import for_stop
    from iaac.run import supervisor
    cfg = paper_config("realtime")
    opts = supervisor.RunOptions(telemetry={tele!r}, summary={summ!r}, socket={sock!r},
                                 live=False, signals=True, exit_status=for_stop)
    sys.exit(for_stop(supervisor.Supervisor(cfg, FakeEngine(cfg), opts).run().stop))
""")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_cleanly_with_complete_telemetry(tmp_path: Path, signum: int) -> None:
    tele, summ, sock = tmp_path / "run.mcap", tmp_path / "s.json", str(tmp_path / "api.sock")
    script = SIGTERM_SCRIPT.format(
        tests=str(Path(__file__).parent), tele=str(tele), summ=str(summ), sock=sock
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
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
        os.kill(proc.pid, signum)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == Exit.STOPPED, err
    assert signal.Signals(signum).name in out
    rec = telemetry.load(tele)
    assert rec.complete, "flushed and closed"
    assert rec.stop["stop"]["kind"] == "signal"  # type: ignore[index]
    assert rec.stop["exit_status"] == Exit.STOPPED  # type: ignore[index]
    assert any(e["kind"] == "signal" for e in rec.events)
    np.testing.assert_array_equal(rec["cycle"], np.arange(rec.samples.size))
    # The force was ramped down and the tool retracted: the last samples press with nothing.
    assert abs(rec["fd"][-1, 2]) < 1e-9 and rec["wrench_filtered"][-1, 2] < 0.5
    assert rec["faults"][-1] & (1 << 31), "the stop is latched in the last sample"
    assert not Path(sock).exists(), "the API socket is removed"
    assert json.loads(summ.read_text())["stop"]["kind"] == "signal"


def test_live_status_draws_on_a_terminal_and_stays_off_otherwise(tmp_path: Path) -> None:
    from iaac.run.status import LiveStatus

    cfg = paper_config("virtual")
    term = Console(record=True, width=100, force_terminal=True)
    # The display is under test, not the watchdog: a loaded machine may starve the heartbeat.
    sup = Supervisor(cfg, FakeEngine(cfg, watchdog=False), options(tmp_path, live=None), term)
    assert status_of(sup) == Exit.OK
    text = term.export_text()
    assert "phase" in text and "fz" in text and "overruns" in text
    pipe = Console(record=True, width=100, force_terminal=False)
    with LiveStatus([2], ["hold"], pipe) as live:
        live.update({"mode": "running", "phase": 0, "time_ns": 1}, None)
        assert not live.enabled and live.updates == 0
    assert pipe.export_text() == ""


def test_status_table_shows_forces_errors_and_faults() -> None:
    from fake_engine import SAMPLE_DTYPE
    from iaac.run.status import status_table

    s = np.zeros(1, dtype=SAMPLE_DTYPE)[0]
    s["wrench_filtered"][2] = 5.25
    s["fd"][2] = 5.0
    c = Console(record=True, width=100)
    c.print(
        status_table(
            {
                "mode": "running",
                "phase": 2,
                "time_ns": 3_500_000_000,
                "cycles": 3500,
                "overruns": 1,
                "faults": (1 << 0) | (1 << 7),
            },
            s,
            [2],
            ["approach", "hold", "move"],
        )
    )
    text = c.export_text()
    assert "2 move" in text and "3.500 s" in text and "+0.2500" in text
    assert "frame_lost, force_limit" in text


def test_a_supervisor_killed_with_sigkill_loses_at_most_its_last_second(tmp_path: Path) -> None:
    import time

    tele, summ, sock = tmp_path / "run.mcap", tmp_path / "s.json", str(tmp_path / "api.sock")
    script = SIGTERM_SCRIPT.format(
        tests=str(Path(__file__).parent), tele=str(tele), summ=str(summ), sock=sock
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        last: dict[str, object] = {}

        def long_enough() -> bool:
            if proc.poll() is not None:
                raise AssertionError(proc.communicate())
            try:
                last.update(api.request(sock, {"cmd": "status"}, timeout=2)["status"])
            except OSError:
                return False
            return int(last.get("time_ns") or 0) >= 2_500_000_000

        wait_for(long_enough, 60, "2.5 s of run")
        asked = time.monotonic()
        st = api.request(sock, {"cmd": "status"}, timeout=2)["status"]
        os.kill(proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    rec = telemetry.load(tele)
    assert not rec.complete and rec.samples.size > 0
    np.testing.assert_array_equal(rec["cycle"], np.arange(rec.samples.size))
    # The engine paces bus time no faster than wall time: by the kill it had produced at most
    # the status' time plus the wall time since that status was asked for.
    produced_ns = int(st["time_ns"]) + (killed - asked) * 1e9
    lost_s = (produced_ns - int(rec["time_ns"][-1])) * 1e-9
    assert lost_s <= 1.0, lost_s
    assert [p["name"] for p in rec.phases][:2] == ["approach", "hold"]
