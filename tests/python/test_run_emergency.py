"""A device's CoE emergency reaches what ``iaac run`` leaves behind: the engine's mailbox poll
reads it, the summary (printed and ``--summary``) carries it with its CiA 301 meaning, and the
MCAP telemetry has it among its events at its bus time (read back with the mcap library). The
emulated elbow drive faults with a following error 1.5 s of bus time in, on the virtual clock;
the stop itself comes from its statusword."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
from mcap.reader import make_reader

from iaac.run import config, telemetry

FAULT = """
[[bus.emulator.faults.event]]
kind = "drive_fault"
at = 1.5
device = 3
code = 0x8611
"""


def test_a_following_error_emergency_is_in_the_summary_and_the_telemetry(tmp_path: Path) -> None:
    cfg, tele, summ = tmp_path / "fault.toml", tmp_path / "run.mcap", tmp_path / "summary.json"
    cfg.write_text(config.DEFAULT_TOML + FAULT)
    args = ["--config", str(cfg), "--clock", "virtual", "--duration", "0"]
    files = ["--telemetry", str(tele), "--summary", str(summ), "--socket", ""]
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "run", *args, *files],
        capture_output=True,
        text=True,
        timeout=240,
        env={**os.environ, "COLUMNS": "160"},
        check=False,
    )
    assert r.returncode == 3, r.stdout + r.stderr
    s = json.loads(summ.read_text())
    assert s["stop"]["kind"] == "safety" and "drive of joint 4 in fault" in s["stop"]["message"]
    assert s["emergencies"]["count"] >= 1
    e = s["emergencies"]["events"][0]
    assert (e["position"], e["device"]) == (3, "drive of joint 4")
    assert (e["code"], e["register"], e["meaning"]) == (0x8611, 0x01, "following error")
    assert len(e["data"]) == 5 and e["data"][4] == 3, "the joint number"
    # The stop's bus time and the emergency's are the same clock, one poll interval apart.
    assert abs(e["at_ns"] - s["stop"]["at_ns"]) <= 20_000_000
    assert "emergency:" in r.stdout and "0x8611 following error" in r.stdout
    assert "drive of joint 4 (position 3)" in r.stdout
    rec = telemetry.load(tele)
    assert rec.complete
    events = [x for x in rec.events if x["kind"] == "emergency"]
    assert events and events[0]["at_ns"] == e["at_ns"]
    assert {k: events[0][k] for k in ("position", "code", "register", "data", "meaning")} == {
        k: e[k] for k in ("position", "code", "register", "data", "meaning")
    }
    assert rec.stop is not None and rec.stop["summary"]["emergencies"] == s["emergencies"]
    # Each emergency event is valid against the event channel's schema in the file.
    with open(tele, "rb") as f:
        checked = 0
        for schema, _, m in make_reader(f).iter_messages(topics=[telemetry.CHANNELS["event"]]):
            assert schema is not None
            jsonschema.Draft202012Validator(json.loads(schema.data)).validate(json.loads(m.data))
            checked += 1
    assert checked == len(events)
