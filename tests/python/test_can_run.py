"""``iaac run`` on the CAN force source, in real time, each run a subprocess as a user
runs it: the embedded emulated CAN sensor on python-can's virtual bus in-process, the default
task (its move shortened to 20 mm), against the same task on the EtherCAT sensor; stale, missing
and garbled frames stopping the run; the CAN log replaying; configuration errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iaac.can import replay
from iaac.run import config, telemetry

ENV = {**os.environ, "COLUMNS": "120"}
SENSOR_STATUS, SOURCE_STALE = 1 << 4, 1 << 9
MOVE = (
    "line = { from = [0.0, 0.0, 0.0], to = [-0.1, 0.0, 0.0] }",
    "line = { from = [0.0, 0.0, 0.0], to = [-0.02, 0.0, 0.0] }",
)


def toml(source: str, extra: str = "") -> str:
    text = config.DEFAULT_TOML.replace(*MOVE).replace('source = "ethercat"', f'source = "{source}"')
    return text + extra


def iaac_run(
    tmp: Path, name: str, text: str, *argv: str, timeout: float = 120
) -> tuple[subprocess.CompletedProcess[str], Path, Path]:
    cfg, tele, summ = tmp / f"{name}.toml", tmp / f"{name}.mcap", tmp / f"{name}.json"
    cfg.write_text(text)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--config",
            str(cfg),
            "--telemetry",
            str(tele),
            "--summary",
            str(summ),
            "--socket",
            "",
            *argv,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
        check=False,
    )
    return r, tele, summ


def move_error(summary: dict) -> dict:
    (move,) = [p for p in summary["phases"] if p["name"] == "move"]
    return move


def test_the_default_task_on_the_can_source_tracks_5_n_as_well_as_on_ethercat(
    tmp_path: Path,
) -> None:
    r_e, _, s_e = iaac_run(tmp_path, "ethercat", toml("ethercat"))
    assert r_e.returncode == 0, r_e.stdout + r_e.stderr
    r_c, tele, s_c = iaac_run(tmp_path, "can", toml("can"))
    assert r_c.returncode == 0, r_c.stdout + r_c.stderr
    ecat, can_ = json.loads(s_e.read_text()), json.loads(s_c.read_text())
    assert "force_sensor" not in ecat
    e, c = move_error(ecat), move_error(can_)
    assert c["samples"] >= 2000 and e["samples"] >= 2000
    # The 5 N phase's error (RMS and the 99th percentile of |error|) within 1.5 times the
    # EtherCAT source's. A single sample is not the phase's error: on a loaded machine one late
    # CAN sample made the max 1.57x the EtherCAT run's (0.332 vs 0.211 N) while its RMS held.
    assert c["rms"] <= 1.5 * e["rms"], (c, e)
    assert c["p99_abs"] <= 1.5 * e["p99_abs"], (c, e)
    assert c["max_abs"] <= 2.5 * e["max_abs"], (c, e)
    # The CAN side of the run: clean traffic, young samples, the log beside the telemetry.
    fs = can_["force_sensor"]
    assert fs["source"] == "can" and fs["interface"] == "virtual" and fs["base_id"] == "0x1A0"
    reader = fs["reader"]
    assert reader["bad_total"] == 0 and not reader["link_fault"], fs
    # Every sample sent arrived (the last one or two may be in flight when the run stops).
    assert reader["frames"] == 2 * reader["samples"]
    assert 0 <= fs["emulator"]["samples"] - reader["samples"] <= 2, fs
    age = fs["age_us"]
    assert age["samples"] == can_["cycles"]["count"], "every cycle used a CAN sample"
    assert 0 < age["p50"] < 5000 and age["p99"] < 50_000, age
    assert "force sensor (can: virtual iaac-ft, 0x1A0)" in r_c.stdout
    rec = telemetry.load(tele)
    used = np.isfinite(rec["force_age_ns"])  # a cycle without one has none (NaN)
    assert used.all(), "every cycle used a CAN sample"
    assert float(np.median(rec["force_age_ns"])) * 1e-3 == pytest.approx(age["p50"], rel=0.05)
    log = Path(can_["files"]["can_log"])
    assert log == tele.with_suffix(".asc") and log.exists()
    # The log replays to what the reader made of the run (python-can's LogReader).
    replayed: list = []
    st = replay(log, lambda *a: replayed.append(a))
    assert st.samples == reader["samples"] and st.bad_total == 0
    assert len(replayed) == reader["samples"]
    assert fs["log_frames"] == {"written": reader["frames"], "dropped": 0}
    assert "log_error" not in fs


def test_a_can_log_that_cannot_be_written_is_reported_and_the_run_goes_on(tmp_path: Path) -> None:
    full = tmp_path / "full.asc"
    full.symlink_to("/dev/full")  # ENOSPC on every write, once the writer's buffer fills
    r, tele, summ = iaac_run(
        tmp_path, "full", toml("can").replace('log = "auto"', f'log = "{full}"')
    )
    assert r.returncode == 0, r.stdout + r.stderr
    fs = json.loads(summ.read_text())["force_sensor"]
    # The sensor kept arriving: the reader took every frame, only the log stopped.
    reader = fs["reader"]
    assert reader["bad_total"] == 0 and not reader["link_fault"], fs
    assert fs["age_us"]["p99"] < 50_000, fs
    assert "No space left on device" in fs["log_error"] and str(full) in fs["log_error"]
    frames = fs["log_frames"]
    assert frames["dropped"] > 0 and frames["written"] + frames["dropped"] == reader["frames"]
    assert "No space left on device" in " ".join(r.stdout.split())  # however rich wraps it
    assert telemetry.load(tele).stop is not None  # the telemetry is whole


@pytest.mark.parametrize(
    ("fault", "bit", "kind", "message"),
    [
        ("stale", SENSOR_STATUS, "stale", "force sensor reports an error (status 0x100)"),
        ("garble", SENSOR_STATUS, "bad_crc", "force sensor reports an error (status 0x100)"),
        ("drop", SOURCE_STALE, None, "second force source stale"),
    ],
)
def test_stale_missing_and_garbled_frames_stop_the_run_with_exit_3(
    tmp_path: Path, fault: str, bit: int, kind: str | None, message: str
) -> None:
    # During the hold (the load toward 5 N): 200 samples stale, 200 frames lost, 20 garbled.
    count = 20 if fault == "garble" else 200
    extra = f'\n[[force_sensor.faults]]\nkind = "{fault}"\nat = 1.5\ncount = {count}\n'
    r, tele, summ = iaac_run(tmp_path, fault, toml("can", extra))
    assert r.returncode == 3, r.stdout + r.stderr
    s = json.loads(summ.read_text())
    stop = s["stop"]
    assert stop["kind"] == "safety" and stop["reaction"] == "retract", stop
    assert message in stop["message"], stop
    rec = telemetry.load(tele)
    assert (rec["faults"] & bit).any()
    reader = s["force_sensor"]["reader"]
    if kind is not None:
        assert reader["link_fault"] and reader["link_fault_kind"] == kind
        assert reader["bad"][kind] > 3
        assert f"bad frames in a row (the last: {kind}): sensor fault" in r.stdout
        assert any(e["kind"] == "can_bad_frames" for e in rec.events)
    # It stopped before the move, and retracted. The fault's time counts from the emulated
    # sensor's start, before bring-up: on an unloaded machine that is in the hold, on a host that
    # stalls the VM (a clean-clone CI run) bring-up takes longer and it is still the approach.
    assert [p["name"] for p in rec.phases][-1] in ("approach", "hold")
    assert rec["wrench_filtered"][-1, 2] < 0.5


def test_a_can_source_on_the_virtual_clock_is_refused_by_key(tmp_path: Path) -> None:
    r, tele, _ = iaac_run(tmp_path, "virtual", toml("can"), "--clock", "virtual")
    assert r.returncode == 2
    assert 'force_sensor.source = "can" is invalid' in r.stderr and "realtime" in r.stderr
    assert not tele.exists()


def test_a_can_bus_that_cannot_be_opened_stops_before_anything_moves(tmp_path: Path) -> None:
    text = (
        toml("can")
        .replace('interface = "virtual"', 'interface = "socketcan"')
        .replace('channel = "iaac-ft"', 'channel = "nocan0"')
    )
    r, tele, _ = iaac_run(tmp_path, "nobus", text)
    assert r.returncode == 3, r.stdout + r.stderr
    assert "force_sensor.interface = 'socketcan', channel = 'nocan0'" in r.stderr
    rec = telemetry.load(tele)
    assert rec.samples.size == 0 and rec.stop is not None
    assert rec.stop["stop"]["kind"] == "error"


@pytest.mark.parametrize(
    ("replace", "key"),
    [
        (('interface = "virtual"', 'interface = "socketcann"'), "force_sensor.interface"),
        (("bitrate = 1000000", "bitrate = 250000"), "force_sensor.rate_hz"),
        (('log = "auto"', 'log = "traffic.txt"'), "force_sensor.log"),
        (("base_id = 0x1A0", "base_id = 0x7FF"), "force_sensor.base_id"),
        (("max_age = 0.05", "max_age = 0.001"), "force_sensor.max_age"),
    ],
)
def test_bad_force_sensor_keys_exit_2_naming_the_key(tmp_path: Path, replace, key: str) -> None:
    text = toml("can").replace(*replace)
    assert text != toml("can")
    r, tele, _ = iaac_run(tmp_path, "bad", text)
    assert r.returncode == 2 and key in r.stderr, r.stderr
    assert not tele.exists()
