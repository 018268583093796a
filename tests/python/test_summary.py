"""Tests of iaac.summary: per-phase force error, cycle statistics, JSON and the table."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from fake_engine import SAMPLE_DTYPE, FakeEngine
from iaac.run import config, summary, telemetry


def block(n: int, period_ns: int = 1_000_000) -> np.ndarray:
    s = np.zeros(n, dtype=SAMPLE_DTYPE)
    s["cycle"] = np.arange(n)
    s["time_ns"] = s["cycle"] * period_ns
    s["wake_ns"] = s["time_ns"] + 10_000  # 10 µs late
    return s


def test_phase_errors_match_direct_computation() -> None:
    s = block(3000)
    rng = np.random.default_rng(3)
    e = rng.normal(0.1, 0.3, 3000)
    s["fd"][:, 2] = 5.0
    s["wrench_filtered"][:, 2] = 5.0 + e
    phase = np.repeat([-1, 0, 1], 1000)
    acc = summary.SummaryAccumulator([2], ["hold", "move"])
    acc.add(s[:1700], phase[:1700])  # blocks need not align with phases
    acc.add(s[1700:], phase[1700:])
    r = acc.result(stop={"kind": "completed", "message": "task completed", "at_ns": 2_500_000_000})
    assert [(p.phase, p.name, p.axis) for p in r.phases] == [(0, "hold", "fz"), (1, "move", "fz")]
    hold, move = r.phases
    assert hold.samples == 1000
    assert hold.mean == pytest.approx(e[1000:2000].mean(), rel=1e-12)
    assert hold.rms == pytest.approx(math.sqrt(np.mean(e[1000:2000] ** 2)), rel=1e-12)
    assert hold.max_abs == pytest.approx(np.abs(e[1000:2000]).max())
    assert hold.p99_abs == pytest.approx(np.percentile(np.abs(e[1000:2000]), 99))
    assert hold.p99_abs <= hold.max_abs
    # The samples from the stop decision (2.5 s) on are not the move's tracking.
    assert move.samples == 500
    assert move.max_abs == pytest.approx(np.abs(e[2000:2500]).max())
    assert hold.duration == pytest.approx(0.999)


def test_cycle_statistics() -> None:
    s = block(1000)
    s["wake_ns"][500] += 2_500_000  # woke 2.5 ms late: an overrun, 2 deadlines missed
    s["missed"][500] = 2
    s["faults"][[10, 11, 12]] = 1  # no reply in time ...
    s["faults"][[11, 12]] |= 1 << 16  # ... of which the replies of two came late
    s["faults"][20] = 2  # a WKC error
    s = np.delete(s, [700, 701])  # two samples dropped
    acc = summary.SummaryAccumulator([2], ["hold"])
    acc.add(s, np.zeros(s.size, dtype=np.int64))
    c = acc.result().cycles
    assert (c.count, c.gaps, c.overruns, c.missed_deadlines) == (998, 2, 1, 2)
    assert (c.lost_frames, c.late_replies, c.wkc_errors) == (1, 2, 1)
    assert c.jitter_percentiles_us["p50"] == pytest.approx(10.0)
    assert c.jitter_max_us == pytest.approx(2510.0)
    assert c.period_percentiles_us["p50"] == pytest.approx(1000.0)
    assert c.period_max_us == pytest.approx(3500.0)  # across the late cycle
    assert set(c.period_percentiles_us) == {"p50", "p90", "p99", "p99.9"}


def test_empty_run_has_no_phases_and_nan_free_json(tmp_path: Path) -> None:
    r = summary.SummaryAccumulator([2], []).result(stop=None)
    d = r.to_dict()
    assert d["phases"] == [] and d["cycles"]["count"] == 0
    assert d["cycles"]["period_mean_us"] is None
    json.dumps(d, allow_nan=False)
    out = summary.write_json(r, tmp_path / "s.json")
    assert json.loads(out.read_text())["stop"] is None


def test_summarize_a_recorded_fake_run_and_render(tmp_path: Path) -> None:
    cfg = config.default().with_changes({"cycle": {"clock": "virtual"}})
    fake = FakeEngine(cfg, watchdog=False)
    path = tmp_path / "run.mcap"
    w = telemetry.TelemetryWriter(path, config=cfg.to_dict())
    fake.start()
    assert fake.join(timeout=120)
    s = fake.drain()
    w.write(s)
    stop = fake.stop_reason()
    w.finish(stop=stop, exit_status=0)
    rec = telemetry.load(path)
    # The phases are the samples' own index: the three of the task, each counted up to the
    # completion (after it the index is 3, no phase).
    r = summary.summarize(rec)
    assert [p.name for p in r.phases] == ["approach", "hold", "move"]
    assert [p.samples for p in r.phases] == [int((s["phase"] == k).sum()) for k in range(3)]
    assert (s["phase"][-1], s["phase"][0]) == (3, -1)
    move = r.phases[2]
    assert move.max_abs < 0.8, "the paper's ±0.8 N band on the curved surface"
    assert r.stop is not None and r.stop["kind"] == "completed" and r.exit_status == 0
    console = Console(record=True, width=120)
    summary.render(r, console)
    text = console.export_text()
    assert "force error per phase" in text and "2 move" in text and "task completed" in text
    assert "jitter" in text


def test_paths_and_messages_are_shown_as_written_not_read_as_markup() -> None:
    # A user's file name, a stop message and an OS error may hold "[...]": rich must print
    # them, not parse them (a stray "[/b]" raised MarkupError at the end of the run).
    r = summary.SummaryAccumulator([2], ["hold"]).result(
        stop={"kind": "error", "message": "a [bold]bus[/b] error", "at_ns": 0},
        files={"telemetry": "/data/[run 1]/x.mcap"},
        force_sensor={
            "source": "can",
            "interface": "socketcan",
            "channel": "can[0]",
            "base_id": "0x1A0",
            "reader": {},
            "age_us": {},
            "log_error": "the CAN log '/data/[/red]x.asc' stopped after 3 frames: "
            "[Errno 28] No space left on device",
            "log_frames": {"written": 3, "dropped": 5},
        },
    )
    console = Console(record=True, width=200)
    summary.render(r, console)
    text = console.export_text()
    assert "a [bold]bus[/b] error" in text
    assert "/data/[run 1]/x.mcap" in text
    assert "socketcan can[0]" in text
    assert (
        "CAN log: the CAN log '/data/[/red]x.asc' stopped after 3 frames: [Errno 28] No "
        "space left on device (5 frames not written)"
    ) in text


def test_a_dc_run_shows_its_sync_the_deviation_and_the_devices_left_in_error() -> None:
    acc = summary.SummaryAccumulator([2], ["hold"], sync="dc")
    n = 200
    dtype = np.dtype(
        [
            ("cycle", "<u8"),
            ("time_ns", "<u8"),
            ("wake_ns", "<u8"),
            ("missed", "<u4"),
            ("faults", "<u4"),
            ("wrench_filtered", "<f8", 6),
            ("fd", "<f8", 6),
            ("dc_offset_ns", "<i8"),
        ]
    )
    s = np.zeros(n, dtype=dtype)
    s["cycle"] = np.arange(n)
    s["time_ns"] = s["wake_ns"] = np.arange(n) * 1_000_000
    s["dc_offset_ns"][10] = 300_000  # the lock settling: left out
    s["dc_offset_ns"][150] = -2_500
    s["faults"][150] = 1 << 17  # after_sync0
    acc.add(s, np.zeros(n, dtype=np.int64))
    stop = {
        "kind": "safety",
        "message": "drive of joint 1 in fault",
        "at_ns": 0,
        "al_errors": [{"position": 0, "state": 4, "code": 0x2C, "text": "fatal sync error"}],
    }
    r = acc.result(stop=stop)
    c = r.cycles
    assert (c.sync, c.frames_after_sync0) == ("dc", 1)
    assert c.dc_offset_max_us == pytest.approx(2.5)
    console = Console(record=True, width=200)
    summary.render(r, console)
    text = console.export_text()
    assert "DC (SYNC0 every cycle)" in text and "2.50 µs / 1" in text
    assert "device 0 in SAFE-OP with AL status 0x002c (fatal sync error)" in text
    json.dumps(r.to_dict(), allow_nan=False)
    free = summary.SummaryAccumulator([2], ["hold"], sync="free_run")
    free.add(s, np.zeros(n, dtype=np.int64))
    assert math.isnan(free.result().cycles.dc_offset_max_us)
