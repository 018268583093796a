"""The gain guard through ``iaac run``: the summary's guard section, its switch, the telemetry's
estimate, and a refusal of its keys (docs/design.md §2.10)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from iaac.run import telemetry

ENV = {**os.environ, "COLUMNS": "120"}

#: The reproduction's stiff case: configured for 27 kN/m, run on 270 kN/m.
# ki: 0.9 × the sampled bound for the configured 27 kN/m (324.7 1/s: the DC-synchronous loop,
# two samples of delay), on a surface ten times stiffer.
STIFF = """
[bus.emulator.world]
ke = 270000.0
[bus.emulator.drives]
encoder_counts_per_rev = 16777216
[controller]
m = 1.0
b = 1000.0
ki = 292.0
filter = { kind = "none" }
[[task.phases]]
kind = "approach"
direction = [0.0, 0.0, -1.0]
speed = 0.005
contact_force = 1.0
timeout = 4.0
[[task.phases]]
kind = "hold"
duration = 2.0
fd = { kind = "quintic", t0 = 0.0, t1 = 1.0, v0 = 1.0, v1 = 5.0 }
"""


def iaac(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iaac", *argv],
        capture_output=True,
        text=True,
        timeout=240,
        env=ENV,
        check=False,
    )


def run(tmp_path: Path, config: str) -> tuple[dict[str, object], Path]:
    cfg = tmp_path / "run.toml"
    cfg.write_text(config, encoding="utf-8")
    tele, summary = tmp_path / "t.mcap", tmp_path / "s.json"
    r = iaac(
        "run",
        "--config",
        str(cfg),
        "--clock",
        "virtual",
        "--socket",
        "",
        "--telemetry",
        str(tele),
        "--summary",
        str(summary),
    )
    assert "Traceback" not in r.stdout + r.stderr, r.stdout + r.stderr
    return json.loads(summary.read_text()), tele


def test_the_default_run_makes_no_change_and_records_the_estimate(
    tmp_path: Path,
) -> None:
    s, tele = run(tmp_path, "")
    assert s["stop"]["kind"] == "completed"  # type: ignore[index]
    guard = s["guard"]
    assert guard["count"] == 0 and guard["events"] == [], guard  # type: ignore[index]
    ke = guard["ke_estimate"]["fz"]  # type: ignore[index]
    assert abs(ke - 27_000.0) <= 0.1 * 27_000.0, ke
    rec = telemetry.load(tele)
    assert {
        "ke_estimate",
        "ke_sigma",
        "ke_confident",
        "gains_b",
        "gains_ki",
        "oscillation_rms",
        "guard_events",
    } <= set(rec.samples.dtype.names or ())
    assert np.all(rec["gains_ki"][:, 2] == 5.0) and np.all(rec["gains_b"][:, 2] == 300.0)


def test_on_a_stiffer_surface_the_guard_acts_and_says_so(tmp_path: Path) -> None:
    s, _ = run(tmp_path, STIFF)
    events = s["guard"]["events"]  # type: ignore[index]
    assert events and {"time_s", "axis", "action", "ke", "b", "ki"} <= set(events[0])
    assert all(e["ki"] <= 292.0 and e["b"] >= 1000.0 for e in events)
    assert "force over its limit" not in s["stop"]["message"], s["stop"]  # type: ignore[index]
    # Switched off, the same run trips the force limit.
    off, _ = run(tmp_path, STIFF + "[guard]\nenabled = false\n")
    assert "force over its limit" in off["stop"]["message"], off["stop"]  # type: ignore[index]
    assert off["guard"]["events"] == []  # type: ignore[index]


def test_a_bad_guard_key_is_one_line_naming_key_value_and_range(tmp_path: Path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[guard]\nfraction = 1.5\n", encoding="utf-8")
    r = iaac("config", "--check", str(cfg))
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and "guard.fraction = 1.5" in line and "(0, 1]" in line, line


def test_a_live_set_gains_beyond_the_margin_is_held_to_it() -> None:
    from iaac import _core
    from iaac.run import config

    rc = config.default().with_changes({"cycle": {"clock": "virtual"}})
    e = _core.Engine(rc.native)
    e.start()
    sent = False
    chunks = []
    while not e.finished:
        chunks.append(e.drain())
        st = e.state()
        if not sent and st["phase"] == 2:
            # ki 5 -> 40: stable (the bound is 52 1/s at 27 kN/m) but beyond half of it.
            e.send(_core.SetGains(2, 1.0, 300.0, 0.0, 40.0, 50.0))
            sent = True
    report = e.join()
    samples = np.concatenate([*chunks, e.drain()])
    assert sent and report["stop"]["kind"] == "completed", report["stop"]
    actions = [g["action"] for g in report["guard_events"]]
    assert "lower_ki" in actions, report["guard_events"]
    # Half the bound at the estimate's upper confidence bound (the estimate near 27 kN/m).
    assert 20.0 < samples["gains_ki"][-1, 2] < 30.0, samples["gains_ki"][-1, 2]
