"""Tests of iaac.telemetry: MCAP files written from engine samples and read back with the mcap
library (the seeking reader and the stream reader), a writer killed with SIGKILL, the plot."""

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
from fake_engine import SAMPLE_DTYPE, FakeEngine
from iaac.run import config, telemetry
from iaac.run.telemetry import CHANNELS, TelemetryWriter


def samples(n: int, start: int = 0, period_ns: int = 1_000_000) -> np.ndarray:
    s = np.zeros(n, dtype=SAMPLE_DTYPE)
    s["cycle"] = np.arange(start, start + n)
    s["time_ns"] = s["cycle"] * period_ns
    s["wake_ns"] = s["time_ns"] + 1234
    s["q"] = np.linspace(0, 1, 7)
    s["wrench_filtered"][:, 2] = np.sin(s["cycle"] * 1e-3)
    s["fd"][:, 2] = 5.0
    s["statuswords"] = 0x1237
    s["force_age_ns"] = 2**64 - 1  # no external sample: the largest integer round-trips
    s["force_age_ns"][1::2] = s["cycle"][1::2] * 1000
    return s


def test_round_trip_keeps_every_field_bit_exact(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    data = samples(2500)
    data["wrench_raw"][7, 1] = np.nan  # a faulty reading is recorded too
    data["ex"][3] = [1e-300, -0.0, 1.0 / 3.0, 2.0**-60, 1e300, 7.0]
    data["phase"] = np.where(data["time_ns"] < 1_200_000_000, 0, 1)
    cfg = config.default().to_dict()
    with TelemetryWriter(path, config=cfg) as w:
        w.phase(0, "approach", 0)
        w.write(data[:1000])
        w.phase(1, "hold", 1_200_000_000)
        w.write(data[1000:])
        w.event("api", command="set_force", value=3.0)
    rec = telemetry.load(path)
    assert rec.complete and rec.fields == SAMPLE_DTYPE.names
    assert rec.samples.dtype == SAMPLE_DTYPE
    for name in SAMPLE_DTYPE.names:
        np.testing.assert_array_equal(rec[name], data[name], err_msg=name)
    assert rec.config == json.loads(json.dumps(cfg))
    assert [p["name"] for p in rec.phases] == ["approach", "hold"]
    assert rec.events[0]["command"] == "set_force"
    assert rec.stop is not None and rec.stop["samples"] == 2500
    # The phase index is the samples' own field; a recording without it (an older file) gets it
    # from the phase records.
    np.testing.assert_array_equal(rec.phase_index(), data["phase"])
    rec.samples = rec.samples[[n for n in SAMPLE_DTYPE.names if n != "phase"]]
    ph = rec.phase_index()
    assert (ph[:1200] == 0).all() and (ph[1200:] == 1).all()
    arrays = rec.as_arrays()
    assert arrays["time"][1] == pytest.approx(1e-3) and arrays["q"].shape == (2500, 7)


def test_the_file_has_schemas_and_an_index_for_other_readers(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    with TelemetryWriter(path, config={"a": 1}, start_unix_ns=10**18) as w:
        w.write(samples(300))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == set(CHANNELS.values())
        tele = topics[CHANNELS["telemetry"]]
        assert tele.message_encoding == "json"
        schema = summary.schemas[tele.schema_id]
        assert schema.encoding == "jsonschema"
        js = json.loads(schema.data)
        assert js["properties"]["q"] == {"type": "array", "items": {"type": "number"},
                                         "minItems": 7, "maxItems": 7}
        assert js["properties"]["cycle"] == {"type": "integer"}
        assert summary.statistics.channel_message_counts[tele.id] == 300
        msgs = [(m.log_time, json.loads(m.data)) for _, ch, m in reader.iter_messages(
            topics=[CHANNELS["telemetry"]])]
    assert len(msgs) == 300
    assert msgs[5][0] == 10**18 + 5_000_000 and msgs[5][1]["time_ns"] == 5_000_000
    assert set(msgs[0][1]) == set(js["required"])


def test_flushes_follow_the_flush_period(tmp_path: Path) -> None:
    now = [0.0]
    path = tmp_path / "run.mcap"
    w = TelemetryWriter(path, flush_period=0.5, clock=lambda: now[0])
    size0 = path.stat().st_size
    w.write(samples(10))
    assert path.stat().st_size == size0, "not flushed before the period"
    now[0] = 0.5
    w.write(samples(10, 10))
    assert path.stat().st_size > size0
    # Nothing new to write, but time has passed: an empty block still flushes on schedule.
    w._file.write(b"")
    now[0] = 1.0
    assert w.maybe_flush()
    w.finish()
    with pytest.raises(ValueError):
        TelemetryWriter(tmp_path / "x.mcap", flush_period=1.5)
    with pytest.raises(ValueError, match="closed"):
        w.write(samples(1))


WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, {tests!r})
    from fake_engine import SAMPLE_DTYPE
    from iaac.run.telemetry import TelemetryWriter
    w = TelemetryWriter({path!r}, flush_period={flush!r}, config={{"kill": "test"}})
    t0 = time.monotonic()
    print("t0", t0, flush=True)
    n = 0
    while True:
        # 1 kHz in real time, handed over in blocks of 10 as the supervisor's drain does.
        target = t0 + (n + 10) * 1e-3
        ahead = target - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
        s = np.zeros(10, dtype=SAMPLE_DTYPE)
        s["cycle"] = np.arange(n, n + 10)
        s["time_ns"] = s["cycle"] * 1_000_000
        s["fd"][:, 2] = 5.0
        w.write(s)
        n += 10
        if n == 2000:
            print("running", flush=True)
""")


@pytest.mark.parametrize("flush", [0.5, 1.0])
def test_a_writer_killed_with_sigkill_loses_at_most_its_last_second(
        tmp_path: Path, flush: float) -> None:
    path = tmp_path / "killed.mcap"
    script = WRITER.format(tests=str(Path(__file__).parent), path=str(path), flush=flush)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        t0 = float(proc.stdout.readline().split()[1])
        assert proc.stdout.readline().strip() == "running"  # 2 s of samples handed over
        # Let it run a little further, then kill it without warning at a measured moment.
        deadline = time.monotonic() + 1.3
        while time.monotonic() < deadline:
            proc.poll()
        kill_at = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    rec = telemetry.load(path)
    assert not rec.complete and rec.stop is None
    assert rec.config == {"kill": "test"}
    n = rec.samples.size
    assert n > 0
    np.testing.assert_array_equal(rec["cycle"], np.arange(n), "contiguous, none torn")
    assert (rec["fd"][:, 2] == 5.0).all()
    # The samples the child had produced by the kill vs what the file kept: at most 1 s lost.
    produced_s = kill_at - t0
    kept_s = (rec["time_ns"][-1] + 1_000_000) * 1e-9
    assert produced_s - kept_s <= 1.0, (produced_s, kept_s)


def test_load_of_the_fake_engines_closed_loop_and_plot(tmp_path: Path) -> None:
    cfg = config.default().with_changes({"cycle": {"clock": "virtual"}})
    fake = FakeEngine(cfg, watchdog=False)
    path = tmp_path / "run.mcap"
    w = TelemetryWriter(path, config=cfg.to_dict())
    fake.start()
    assert fake.join(timeout=120)
    w.write(fake.drain())
    w.finish(stop=fake.stop_reason())
    rec = telemetry.load(path)
    assert rec.stop is not None and rec.stop["stop"]["kind"] == "completed"
    png = telemetry.plot(rec, tmp_path / "run.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 10_000
    with pytest.raises(ValueError, match="no samples"):
        empty = tmp_path / "empty.mcap"
        TelemetryWriter(empty).finish()
        telemetry.plot(empty, tmp_path / "empty.png")
