"""Tests of iaac.run.telemetry: MCAP files written from engine samples through the Foxglove SDK
and read back with the mcap library (the indexed reader: summary, statistics, time ranges; the
stream reader), a writer killed with SIGKILL and its file recovered, the schemas, the plot."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from fake_engine import SAMPLE_DTYPE, FakeEngine
from iaac import _core
from iaac.run import config, schemas, telemetry
from iaac.run.plot import plot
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
    s["force_age_ns"] = 2**64 - 1  # the engine's "no external sample"
    s["force_age_ns"][1::2] = s["cycle"][1::2] * 1000
    return s


def summary_of(path: Path):  # type: ignore[no-untyped-def]
    with open(path, "rb") as f:
        return make_reader(f).get_summary()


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
        w.event("set_force", fd=[0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    rec = telemetry.load(path)
    assert rec.complete and rec.fields == SAMPLE_DTYPE.names
    for name in SAMPLE_DTYPE.names:
        if name == "force_age_ns":
            continue
        np.testing.assert_array_equal(rec[name], data[name], err_msg=name)
    assert np.signbit(rec["ex"][3, 1]), "-0.0 stays -0.0"
    # No sentinel: a cycle without an external force sample has no age (NaN when read back).
    age = rec["force_age_ns"]
    assert np.isnan(age[0::2]).all()
    np.testing.assert_array_equal(age[1::2], data["force_age_ns"][1::2].astype(float))
    assert rec.config == json.loads(json.dumps(cfg))
    assert rec.urdf is not None and rec.urdf.startswith("<?xml")
    assert [p["name"] for p in rec.phases] == ["approach", "hold"]
    assert rec.events[0]["fd"][2] == 3.0
    assert rec.stop is not None and rec.stop["samples"] == 2500
    np.testing.assert_array_equal(rec.phase_index(), data["phase"])
    arrays = rec.as_arrays()
    assert arrays["time"][1] == pytest.approx(1e-3) and arrays["q"].shape == (2500, 7)


def test_the_file_is_chunked_compressed_indexed_with_statistics(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    now = [0.0]
    t0 = 10**18
    with TelemetryWriter(
        path,
        config=config.default().to_dict(),
        start_unix_ns=t0,
        clock=lambda: now[0],
        flush_period=0.5,
    ) as w:
        for k in range(150):  # 3 s at 1 kHz in blocks of 20, the wall clock in step
            w.write(samples(20, 20 * k))
            now[0] += 0.02
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == set(CHANNELS.values()) - {CHANNELS["phase"], CHANNELS["event"]}
        tele = topics[CHANNELS["telemetry"]]
        assert tele.message_encoding == "protobuf"
        schema = summary.schemas[tele.schema_id]
        assert (schema.name, schema.encoding) == ("iaac.TelemetrySample", "protobuf")
        stats = summary.statistics
        assert stats.channel_message_counts[tele.id] == 3000
        assert stats.message_start_time == t0 and stats.message_end_time == t0 + 2_999_000_000
        assert stats.chunk_count == len(summary.chunk_indexes) >= 6
        for ci in summary.chunk_indexes:
            assert ci.compression == "zstd"
            assert ci.compressed_size < ci.uncompressed_size
            assert ci.message_end_time - ci.message_start_time < 500_000_000, "one flush period"
            assert ci.message_index_offsets, "message indexes follow every chunk"
        # A time-range read returns exactly the samples of that range.
        got = [
            json.loads(json.dumps(m.log_time))
            for _, _, m in reader.iter_messages(
                topics=[CHANNELS["telemetry"]],
                starting_at=t0 + 1_250_000_000,
                ending_before=t0 + 1_750_000_000,
            )
        ]
        assert got == list(range(t0 + 1_250_000_000, t0 + 1_750_000_000, 1_000_000))
        codec = schemas.SampleCodec()
        part = codec.decode(
            [
                m.data
                for _, _, m in reader.iter_messages(
                    topics=[CHANNELS["telemetry"]],
                    starting_at=t0 + 2_000_000_000,
                    ending_before=t0 + 2_010_000_000,
                )
            ]
        )
        np.testing.assert_array_equal(part["cycle"], np.arange(2000, 2010))
        tf = [m for _, _, m in reader.iter_messages(topics=[CHANNELS["tf"]])]
        assert 85 <= len(tf) <= 95, "30 Hz for 3 s"


def test_flushes_follow_the_flush_period(tmp_path: Path) -> None:
    now = [0.0]
    path = tmp_path / "run.mcap"
    w = TelemetryWriter(path, flush_period=0.5, clock=lambda: now[0])
    w.write(samples(10))
    assert telemetry.load(path).samples.size == 0, "not on disk before the period"
    assert (w.samples_written, w.samples_pending) == (0, 10)
    now[0] = 0.5
    w.write(samples(10, 10))
    assert telemetry.load(path).samples.size == 20, "on disk once the period passed"
    assert (w.samples_written, w.samples_pending) == (20, 0)
    now[0] = 1.0
    assert w.maybe_flush()
    # Bus time too: a block of 1.2 s of samples is cut into chunks of at most 0.5 s, each
    # handed to the OS as it closes.
    w.write(samples(1200, 20))
    assert (w.samples_written, w.samples_pending) == (20 + 1000, 200)
    assert telemetry.load(path).samples.size == 1020
    w.finish()
    assert (w.samples_written, w.samples_pending) == (1220, 0)
    with pytest.raises(ValueError, match="flush_period"):
        TelemetryWriter(tmp_path / "x.mcap", flush_period=1.5)
    with pytest.raises(ValueError, match="closed"):
        w.write(samples(1))
    with (
        TelemetryWriter(tmp_path / "y.mcap") as y,
        pytest.raises(ValueError, match="missing: wake_ns, busy_ns"),
    ):
        y.write(samples(3)[["cycle", "time_ns"]])


def test_a_write_error_is_raised_and_the_pending_samples_are_what_it_cost(tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    full = tmp_path / "full.mcap"
    full.symlink_to("/dev/full")
    with pytest.raises(OSError, match="No space left"):
        TelemetryWriter(full)
    # A disk that fills mid-run: what was flushed stays written, the chunk in progress is lost.
    now = [0.0]
    path = tmp_path / "run.mcap"
    w = TelemetryWriter(path, clock=lambda: now[0])
    w.write(samples(300))
    now[0] = 0.5
    w.write(samples(100, 300))
    assert (w.samples_written, w.samples_pending) == (400, 0)
    w.write(samples(50, 400))
    w._file._f.close()  # the file's descriptor from here on: a full disk
    w._file._f = open("/dev/full", "wb")  # noqa: SIM115 — closed by finish
    now[0] = 1.0
    with pytest.raises(OSError, match="No space left"):
        w.write(samples(50, 450))
    assert (w.samples_written, w.samples_pending) == (400, 100)
    with pytest.raises(OSError, match="No space left"):
        w.finish()
    assert w.closed and w.samples_written == 400
    assert telemetry.load(path).samples.size == 400, "the flushed chunks are kept"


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
        s["force_age_ns"] = 2**64 - 1
        w.write(s)
        n += 10
        if n == 2000:
            print("running", flush=True)
""")


@pytest.mark.parametrize("flush", [0.5, 1.0])
def test_a_writer_killed_with_sigkill_loses_at_most_its_last_flush_period_and_recovers(
    tmp_path: Path, flush: float
) -> None:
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
    # A killed writer leaves no summary (the indexed reader finds none, or the chunk the kill
    # cut in its place): `recover` below is what makes the file whole.
    with contextlib.suppress(McapError):
        assert summary_of(path) is None
    rec = telemetry.load(path)
    assert not rec.complete and rec.stop is None
    assert rec.config == {"kill": "test"}
    n = rec.samples.size
    assert n > 0
    np.testing.assert_array_equal(rec["cycle"], np.arange(n), "contiguous, none torn")
    assert (rec["fd"][:, 2] == 5.0).all()
    # The samples the child had produced by the kill vs what the file kept: at most one flush
    # period lost (plus the scheduling of a loaded machine: one block).
    produced_s = kill_at - t0
    kept_s = (rec["time_ns"][-1] + 1_000_000) * 1e-9
    assert produced_s - kept_s <= flush + 0.05, (produced_s, kept_s)

    # iaac telemetry recover: a valid indexed file with everything up to the last flush.
    out = tmp_path / "recovered.mcap"
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "telemetry", "recover", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    assert f"{n} samples" in r.stdout and "recovered" in r.stdout
    summary = summary_of(out)
    assert summary is not None and summary.statistics is not None
    tele = next(c for c in summary.channels.values() if c.topic == CHANNELS["telemetry"])
    assert summary.statistics.channel_message_counts[tele.id] == n
    assert all(
        ci.compression == "zstd" and ci.message_index_offsets for ci in summary.chunk_indexes
    )
    again = telemetry.load(out)
    assert again.recovered and again.samples.size == n
    np.testing.assert_array_equal(again["cycle"], rec["cycle"])
    assert again.config == {"kill": "test"}
    # In place, the default.
    r = subprocess.run(
        [sys.executable, "-m", "iaac", "telemetry", "recover", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0 and summary_of(path) is not None


def test_recover_refuses_what_is_not_a_telemetry_file(tmp_path: Path) -> None:
    from iaac.cli import main

    text = tmp_path / "notes.txt"
    text.write_text("not mcap\n")
    for argv in (
        ["telemetry", "recover", str(text)],
        ["telemetry", "recover", str(tmp_path / "missing.mcap")],
        ["telemetry", "recover", str(tmp_path)],
    ):
        assert main(argv) == 2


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
    png = plot(rec, tmp_path / "run.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 10_000
    with pytest.raises(ValueError, match="no samples"):
        empty = tmp_path / "empty.mcap"
        TelemetryWriter(empty).finish()
        plot(empty, tmp_path / "empty.png")


def test_every_message_of_a_default_run_is_valid_against_its_schema(tmp_path: Path) -> None:
    """A whole default run (the virtual clock): every JSON message validated against its
    channel's JSON Schema by jsonschema, every sample parsed by protobuf's runtime from the
    file's descriptor, and every field described with its units; the file holds at most
    150 B per sample."""
    import jsonschema
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    path = tmp_path / "run.mcap"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--clock",
            "virtual",
            "--socket",
            "",
            "--telemetry",
            str(path),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        validators: dict[int, jsonschema.protocols.Validator] = {}
        proto: dict[int, type] = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas[ch.schema_id]
            if schema.encoding == "jsonschema":
                js = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(js)
                validators[cid] = jsonschema.Draft202012Validator(js)
            else:
                assert (schema.encoding, ch.message_encoding) == ("protobuf", "protobuf")
                fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
                pool = descriptor_pool.DescriptorPool()
                for fd in fds.file:
                    pool.Add(fd)
                proto[cid] = message_factory.GetMessageClass(
                    pool.FindMessageTypeByName(schema.name)
                )
        for _, ch, m in reader.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
            if ch.id in validators:
                validators[ch.id].validate(json.loads(m.data))
            else:
                msg = proto[ch.id].FromString(m.data)
                assert m.log_time - summary.statistics.message_start_time == msg.time_ns
        assert set(counts) == set(CHANNELS.values()) - {CHANNELS["event"]}
        assert counts[CHANNELS["stop"]] == 1 and counts[CHANNELS["config"]] == 1
        n = counts[CHANNELS["telemetry"]]
        assert summary.statistics.channel_message_counts == {
            cid: counts[ch.topic] for cid, ch in summary.channels.items() if ch.topic in counts
        }
    # Units in the descriptions: every leaf of the sample and of the event/stop records.
    for fld in schemas.SAMPLE_FIELDS:
        assert re.search(r"\b(ns|rad|N|m|1/s|count|bit mask|16-bit|index)\b", fld.description), fld
    js = schemas.json_schemas(config.default().to_dict())
    for key in ("phase", "event", "stop", "config"):
        assert all("description" in p for p in js[key]["properties"].values()), key
    bytes_per_sample = path.stat().st_size / n
    assert bytes_per_sample <= 150, bytes_per_sample


def test_the_shipped_foxglove_layout_names_what_the_recording_has() -> None:
    """docs/foxglove-layout.json: every plotted message path is a field of the sample's
    schema (with its index in range), every 3D topic a recorded channel, the arm's URDF layer
    reads /robot_description."""
    layout = json.loads(
        (Path(__file__).parents[2] / "docs" / "foxglove-layout.json").read_text(encoding="utf-8")
    )
    panels = layout["configById"]

    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert isinstance(node, dict)
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    fields = {f.name: f.count for f in schemas.SAMPLE_FIELDS + schemas.DERIVED_FIELDS}
    plotted = set()
    for key, panel in panels.items():
        if key.startswith("Plot!"):
            for p in panel["paths"]:
                m = re.fullmatch(r"(/[\w/]+)\.(\w+)(?:\[(\d+)\])?", p["value"])
                assert m, p["value"]
                topic, name, index = m.groups()
                assert topic == CHANNELS["telemetry"] and name in fields, p["value"]
                assert (index is None) == (fields[name] == 0), p["value"]
                assert index is None or int(index) < fields[name], p["value"]
                plotted.add(name)
    assert {"wrench_filtered", "fd", "ex", "xr", "jitter_ns"} <= plotted
    three_d = panels["3D!arm"]
    assert set(three_d["topics"]) <= set(CHANNELS.values())
    urdf_layers = [la for la in three_d["layers"].values() if la["layerId"] == "foxglove.Urdf"]
    assert [la["topic"] for la in urdf_layers] == [CHANNELS["robot_description"]]


def test_the_sample_schema_is_the_engines_layout_field_for_field() -> None:
    """The schema's fields (their descriptions and protobuf types written beside them) name
    exactly the engine's sample fields, in its order, with its element types and counts."""
    engine = np.dtype(_core.TELEMETRY_DTYPE)
    names = engine.names or ()
    assert [f.name for f in schemas.SAMPLE_FIELDS] == list(names)
    for f in schemas.SAMPLE_FIELDS:
        base, shape = engine.fields[f.name][0].base, engine.fields[f.name][0].shape
        assert (base.str, shape[0] if shape else 0) == (f.dtype, f.count), f
