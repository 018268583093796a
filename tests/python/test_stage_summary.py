"""The cycle's stage timing in the run summary: a real ``iaac run`` (the engine on the emulated
arm, virtual clock, 20 kHz) prints the table and writes it to the JSON and the MCAP's stop
record, with every stage of :data:`iaac._core.CYCLE_STAGES` and the whole work. The times are
wall-clock measurements of real work, so this checks structure and consistency, not values."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from iaac import _core
from iaac.run import stages, telemetry
from iaac.run.summary import SummaryAccumulator, render

ENV = {**os.environ, "COLUMNS": "120"}


def test_a_run_prints_and_records_the_stage_table_with_every_stage(tmp_path: Path) -> None:
    tele, summ = tmp_path / "run.mcap", tmp_path / "summary.json"
    argv = ["--clock", "virtual", "--rate", "20000", "--duration", "0.5"]
    argv += ["--telemetry", str(tele), "--summary", str(summ), "--socket", ""]
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "run", *argv],
        capture_output=True,
        text=True,
        timeout=240,
        env=ENV,
        check=False,
    )
    assert r.returncode == 4, r.stderr  # stopped at the duration
    table = json.loads(summ.read_text())["stages"]
    rows = {row["stage"]: row for row in table["rows"]}
    assert [row["stage"] for row in table["rows"]] == [
        *_core.CYCLE_STAGES,
        stages.WORK,
        stages.COMPUTE,
    ]
    # 20 kHz: a 50 µs period, percentiles to a thousandth of it.
    assert (table["period_us"], table["resolution_us"]) == (50.0, 0.05)
    rec = telemetry.load(tele)
    cycles = rec.samples.size
    for name, row in rows.items():
        assert row["count"] == cycles, name  # once per cycle
        assert row["p50_us"] <= row["p99_us"] <= row["p999_us"] <= row["max_us"], row
        assert row["p999_of_period"] == pytest.approx(row["p999_us"] / 50.0), row
        assert row["max_us"] <= rows[stages.WORK]["max_us"], name
    # A cycle's stages fit in its work, so do their means.
    mean_sum = sum(rows[s]["mean_us"] for s in _core.CYCLE_STAGES)
    assert mean_sum <= rows[stages.WORK]["mean_us"] + 1e-3 * len(rows)  # rounded to the ns
    # The compute time is the work without the exchange, cycle by cycle: so are their means.
    compute = rows[stages.COMPUTE]
    assert compute["max_us"] <= rows[stages.WORK]["max_us"]
    assert compute["mean_us"] == pytest.approx(
        rows[stages.WORK]["mean_us"] - rows["exchange"]["mean_us"], abs=1e-2
    )
    # The work is the telemetry's busy_ns.
    assert rows[stages.WORK]["max_us"] == pytest.approx(rec["busy_ns"].max() * 1e-3, abs=1e-3)
    # The MCAP's stop record carries the same table.
    assert rec.stop is not None and rec.stop["summary"]["stages"] == table
    # Printed: the table's title and a row per stage, then the work.
    out = r.stdout
    assert "cycle stages (µs, percentiles to 0.05 µs; period 50 µs)" in out
    lines = [line for line in out.splitlines() if line.startswith("│")]
    printed = [line.split("│")[1].strip() for line in lines]
    at = printed.index(_core.CYCLE_STAGES[0])
    assert printed[at : at + len(rows)] == [*_core.CYCLE_STAGES, stages.WORK, stages.COMPUTE]
    assert all(line.rstrip(" │").endswith("%") for line in lines[at : at + len(rows)])


def test_a_summary_without_the_engines_report_has_no_stage_table() -> None:
    s = SummaryAccumulator([2], ["hold"]).result(engine_stats={"cycles": 0})
    assert s.stages == {} and "stages" not in s.to_dict()
    console = Console(record=True, width=120)
    render(s, console)
    assert "cycle stages" not in console.export_text()


def _timing(p50_ns: int, p999_ns: int, max_ns: int) -> dict[str, float]:
    return {
        "count": 1000,
        "min_ns": 100,
        "mean_ns": float(p50_ns),
        "p50_ns": p50_ns,
        "p99_ns": p50_ns,
        "p999_ns": p999_ns,
        "max_ns": max_ns,
    }


def test_a_percentile_beyond_the_period_is_printed_as_more_than_the_period() -> None:
    # 20 kHz: the histograms cover one 50 µs period; a p99.9 in the overflow bin comes as the
    # exact maximum (an upper bound), which the table prints as "> 50.00", not as 8 ms.
    stats = {
        "nominal_period_ns": 50_000,
        "stage_bin_ns": 50,
        "stages": {name: _timing(200, 1_200, 4_000) for name in _core.CYCLE_STAGES},
        "work": _timing(7_650, 8_094_700, 8_094_700),
    }
    s = SummaryAccumulator([2], ["hold"]).result(engine_stats=stats)
    rows = s.to_dict()["stages"]["rows"]
    assert [r["stage"] for r in rows] == [*_core.CYCLE_STAGES, stages.WORK]
    assert rows[-1]["p999_us"] == 8094.7 and rows[0]["p999_of_period"] == 0.024
    console = Console(record=True, width=120)
    render(s, console)
    text = console.export_text()
    work = next(line for line in text.splitlines() if line.startswith(f"│ {stages.WORK} "))
    assert [c.strip() for c in work.split("│")[1:-1]] == [
        "work",
        "7.65",
        "7.65",
        "> 50.00",
        "8094.70",
        "> 100 %",
    ]
    assert "│ law " in text and "2.4 %" in text
