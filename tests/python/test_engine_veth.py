"""The engine on a real wire through the product path: ``iaac._core.Engine`` on a raw socket against
the arm served by ``iaac sim --iface`` (ecat-sim's default line: the paper's pose, a level surface
1 mm under the probe, real time) at the other end of a veth pair inside a network namespace.

Both run at 250 Hz, 20 lost frames tolerated in a row: the binding test with a 50 ms reply
time-out (bring-up; in the cycle a reply is awaited until ¾ period after the cycle's deadline
whatever the time-out), the ``iaac run`` test with the engine's defaults. Both allow up to a
tenth of the frames lost in all. Real time on a shared 2-core VM whose host stalls either end
past the reply window (BENCHMARKS.md, "The machine's floor"): at 500 Hz, 1.5 ms after the
deadline, six local runs of the binding test lost 6 to 56 frames of about 1000 and a CI run 52,
and at 1 kHz the ``iaac run`` test once lost 444 of 2872 while cyclictest saw 114 µs mean
wake-up latency; 250 Hz gives the reply 3 ms. Needs root; skipped only outside CI (with CI=true
it must run).
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iaac import _core
from iaac.run import config, telemetry
from netns import namespaced_veth, served_arm


@pytest.fixture
def served():
    """``iaac sim --iface PEER`` in a namespace; yields (host interface, process)."""
    with (
        namespaced_veth("iaeng", "ieh", "iep") as (ns, host, peer),
        served_arm(ns, peer) as proc,
    ):
        yield host, proc


def test_the_engine_runs_the_served_arm_over_a_veth_pair(served):
    host, proc = served
    config = _core.RunConfig.default().with_changes(
        json.dumps(
            {
                "bus": {"interface": host, "pdu_timeout": 0.05},
                "cycle": {"rate_hz": 250},
                # The default FIR delays a 250 Hz loop 28 ms, which no ki survives: a first-order
                # filter.
                "controller": {"filter": {"kind": "first_order", "cutoff_hz": 30.0}},
                "safety": {"max_lost_frames": 20, "watchdog_timeout": 60.0},
                "task": {
                    "phases": [
                        {
                            "kind": "approach",
                            "direction": [0, 0, -1],
                            "speed": 0.02,
                            "contact_force": 1,
                            "timeout": 1,
                        },
                        {"kind": "hold", "duration": 1.0, "fd": 3},
                    ]
                },
            }
        )
    )
    engine = _core.Engine(config)
    engine.start()
    report = engine.join()
    samples = engine.drain()
    assert report["stop"]["kind"] == "completed", report["stop"]
    assert report["bus_final"]["state"] == "init"
    assert report["bus_final"]["emulator"] is None  # a network card, not the in-process arm
    assert report["contact_ns"] is not None
    cycles = report["stats"]["cycles"]
    # Never 20 in a row (the run completed), at most a tenth in all (see the module's note).
    assert report["stats"]["lost_frames"] * 10 < cycles, report["stats"]
    hold = report["phases"][1]
    assert hold["cycles"] >= 249  # 1 s at 250 Hz
    # The step from the 1 N contact to 3 N overshoots (the FIR's 28 ms delay at 250 Hz; more
    # when frames are lost at the step; DC-synchronous drives add up to a period: targets wait
    # for SYNC0, inputs are sampled at it): bounded far below the 50 N force limit.
    assert 2.0 < hold["max_force"] < 10.0, hold
    # The telemetry saw the drives enabled (statusword "operation enabled") and the contact.
    assert len(samples) == cycles
    assert any((s & 0x6F) == 0x27 for s in samples["statuswords"][:, 0])
    assert samples["wrench_filtered"][:, 2].max() > 2.0
    # The server is still healthy and stops cleanly.
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err


def _short_task_toml() -> str:
    """The default file at 250 Hz with a short task: approach the served line's surface (1 mm
    under the probe), load 3 N smoothly, hold it; no move, no PNG; no force filter: the
    stability check refuses the default gains with the default FIR at 250 Hz (15 taps, 28 ms),
    and an FIR short enough (5 taps) has no stop band below 125 Hz, which the engine refuses."""
    text = config.DEFAULT_TOML.replace("max_lost_frames = 3 ", "max_lost_frames = 20 ")
    text = text.replace("rate_hz = 1000.0 ", "rate_hz = 250.0 ")
    text = re.sub(
        r"(\[controller\.filter\][^\n]*\n)kind = \"fir\"\n(?:cutoff_hz|taps|window)"
        r"[^\n]*\n(?:(?:taps|window|attenuation_db)[^\n]*\n)*",
        r'\1kind = "none"\n',
        text,
    )
    text = text.replace("png = true", "png = false")
    phases = """
[[task.phases]]
kind = "approach"
direction = [0.0, 0.0, -1.0]
speed = 0.01
contact_force = 1.0
timeout = 1.0

[[task.phases]]
kind = "hold"
duration = 1.5
fd = { kind = "quintic", t0 = 0.0, t1 = 0.5, v0 = 1.0, v1 = 3.0 }
"""
    text = re.sub(
        r"\[\[task\.phases\]\].*?(?=\n\[safety\])", phases.strip() + "\n", text, flags=re.S
    )
    config.loads(text)  # valid before it is used
    return text


def test_iaac_run_runs_a_task_over_a_veth_pair(served, tmp_path: Path):
    host, proc = served
    cfg, tele, summ = tmp_path / "veth.toml", tmp_path / "veth.mcap", tmp_path / "veth.json"
    cfg.write_text(_short_task_toml())  # the bus comes from --iface
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--config",
            str(cfg),
            "--iface",
            host,
            "--clock",
            "realtime",
            "--telemetry",
            str(tele),
            "--summary",
            str(summ),
            "--socket",
            "",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    s = json.loads(summ.read_text()) if summ.exists() else None
    assert r.returncode == 0, (s or {}).get("stop", r.stdout + r.stderr)
    assert s["exit_status"] == 0 and s["stop"]["kind"] == "completed", s["stop"]
    assert [p["name"] for p in s["phases"]] == ["approach", "hold"]
    hold = s["phases"][1]
    assert hold["axis"] == "fz" and hold["samples"] >= 375, hold  # 1.5 s at 250 Hz
    # The hold's error: the loading transient from the contact, then 3 N within a band.
    assert abs(hold["mean"]) < 0.2 and hold["rms"] < 0.6, hold
    cycles = s["cycles"]
    # DC-synchronous, the default: the lock's deviation was measured.
    assert cycles["sync"] == "dc" and cycles["dc_offset_max_us"] is not None, cycles
    # Lost frames: never 20 in a row (the run completed), few in all (real time, shared host).
    assert cycles["count"] > 375 and cycles["lost_frames"] * 10 < cycles["count"], cycles
    # The telemetry, read back: every cycle, the drives enabled, 3 N reached on the sensor.
    rec = telemetry.load(tele)
    assert rec.complete and rec.samples.size == cycles["count"]
    assert rec.stop is not None and rec.stop["exit_status"] == 0
    assert any((w & 0x6F) == 0x27 for w in rec["statuswords"][:, 0])
    hold_samples = rec.phase_index() == 1
    t = rec["time_ns"][hold_samples]
    settled = t > t[0] + 700_000_000  # 0.2 s after fd reached 3 N
    error = (rec["wrench_filtered"][:, 2] - rec["fd"][:, 2])[hold_samples][settled]
    assert rec["fd"][hold_samples][settled][:, 2] == pytest.approx(3.0)
    assert float(np.abs(error).max()) < 0.8, float(np.abs(error).max())
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err


def _hold_config(host: str, rate: float) -> _core.RunConfig:
    """A 0.2 s hold of 0 N in free space at ``rate`` (a spring, no integral: nothing moves)."""
    return _core.RunConfig.default().with_changes(
        json.dumps(
            {
                "bus": {"interface": host},
                "cycle": {"rate_hz": rate},
                "controller": {"law": "classical", "k": 1000.0, "filter": {"kind": "none"}},
                "safety": {"max_lost_frames": 20, "watchdog_timeout": 60.0},
                "task": {"phases": [{"kind": "hold", "fd": 0.0, "duration": 0.2}]},
            }
        )
    )


def test_masters_at_other_rates_bring_the_arm_up_and_a_refusal_names_the_drive_and_its_code(
    served,
):
    """A drive keeps what a MainDevice wrote into 0x1C32 (a real drive does too), but its own
    settling of the cycle time at SAFE-OP binds no later MainDevice: the arm comes up DC at
    250 Hz, then at 500 Hz. A cycle time a MainDevice did write (here pysoem, 4 ms, as a
    configuration tool might leave it) makes the drive refuse another SYNC0 cycle with AL
    status 0x0035, and the engine's error names the drive and the code rather than a time-out."""
    import pysoem

    host, proc = served
    for rate in (250.0, 500.0):
        engine = _core.Engine(_hold_config(host, rate))
        engine.start()
        report = engine.join()
        assert report["stop"]["kind"] in ("completed", "duration"), (rate, report["stop"])
    master = pysoem.Master()
    master.open(host)
    try:
        assert master.config_init() == 8
        master.slaves[0].sdo_write(0x1C32, 2, (4_000_000).to_bytes(4, "little"))
    finally:
        master.close()
    engine = _core.Engine(_hold_config(host, 500.0))
    engine.start()
    with pytest.raises(_core.EngineError) as refused:
        engine.join()
    message = str(refused.value)
    assert "SAFE-OP" in message and "drive of joint 1" in message, message
    assert "AL status code 0x0035 (DC invalid sync cycle time)" in message, message
    assert "drive of joint 2" not in message, message
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
