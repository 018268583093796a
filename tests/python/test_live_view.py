"""The live view (``iaac run --live``): the Foxglove WebSocket protocol (foxglove.websocket.v1)
spoken by a real client (the ``websockets`` library with the subprotocol): it subscribes, gets
the schemas and the messages, decodes them with protobuf's own runtime and the JSON Schemas,
and their values equal the recording's. A client slower than the run loses its oldest messages,
counted; a bad address is a one-line refusal."""

from __future__ import annotations

import base64
import json
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import connect

from fake_engine import SAMPLE_DTYPE
from iaac.run import config, live, telemetry
from iaac.run.live import SUBPROTOCOL, LiveServer
from iaac.run.telemetry import CHANNELS, TelemetryWriter

T0 = 1_700_000_000_000_000_000


def samples(n: int, start: int = 0) -> np.ndarray:
    s = np.zeros(n, dtype=SAMPLE_DTYPE)
    s["cycle"] = np.arange(start, start + n)
    s["time_ns"] = s["cycle"] * 1_000_000
    s["wake_ns"] = s["time_ns"] + 1234
    s["q"] = np.random.default_rng(start).uniform(-1.0, 1.0, (n, 7))
    s["wrench_filtered"][:, 2] = 5.0 + np.sin(s["cycle"] * 1e-2)
    s["fd"][:, 2] = 5.0
    s["force_age_ns"] = 2**64 - 1
    s["force_age_ns"][::3] = 40_000
    return s


def _protobuf_class(schema_b64: str, name: str) -> Any:
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def test_a_foxglove_client_gets_the_recordings_channels_and_values(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    cfg = config.default().to_dict()
    server = LiveServer("127.0.0.1", 0).start()
    try:
        w = TelemetryWriter(path, config=cfg, start_unix_ns=T0, live=server)
        with connect(
            server.address,
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            open_timeout=10,
        ) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            info = json.loads(ws.recv(timeout=10))
            assert info["op"] == "serverInfo"
            adv = json.loads(ws.recv(timeout=10))
            assert adv["op"] == "advertise"
            by_topic = {c["topic"]: c for c in adv["channels"]}
            assert set(by_topic) == set(CHANNELS.values())
            subs = {i + 1: c for i, c in enumerate(adv["channels"])}
            ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": sid, "channelId": c["id"]} for sid, c in subs.items()
                        ],
                    }
                )
            )
            got: dict[str, list[tuple[int, bytes]]] = {c["topic"]: [] for c in subs.values()}

            def receive_until(done: Any) -> None:
                while not done():
                    frame = ws.recv(timeout=10)
                    if isinstance(frame, str):
                        continue  # a status message
                    op, sid, t = struct.unpack_from("<BIQ", frame)
                    assert op == 1
                    got[subs[sid]["topic"]].append((t, bytes(frame[13:])))

            # The configuration is latched: it reaches a subscriber who came after it, and
            # once it is here the subscription is in place.
            receive_until(lambda: got[CHANNELS["config"]])
            data = samples(2000)
            for k in range(0, 2000, 20):  # blocks as the supervisor drains them
                w.write(data[k : k + 20])
            w.finish(stop={"kind": "completed", "message": "the task completed"})
            # 2 s at the live rate of 100 Hz, /tf and /iaac/scene at 30 Hz; the stop record.
            receive_until(lambda: len(got[CHANNELS["telemetry"]]) == 200 and got[CHANNELS["stop"]])
    finally:
        server.close()
    assert server.stats()["dropped"] == 0
    rec = telemetry.load(path)

    # /iaac/telemetry, decoded by protobuf's runtime from the advertised descriptor.
    tele = by_topic[CHANNELS["telemetry"]]
    assert (tele["encoding"], tele["schemaEncoding"]) == ("protobuf", "protobuf")
    cls = _protobuf_class(tele["schema"], tele["schemaName"])
    index = {int(c): i for i, c in enumerate(rec["cycle"])}
    for t, payload in got[CHANNELS["telemetry"]]:
        msg = cls.FromString(payload)
        i = index[msg.cycle]
        assert t == T0 + int(rec["time_ns"][i])
        assert msg.time_ns == rec["time_ns"][i] and msg.wake_ns == rec["wake_ns"][i]
        assert msg.jitter_ns == 1234, "wake − deadline, for the layout's jitter plot"
        assert list(msg.q) == rec["q"][i].tolist()
        assert list(msg.wrench_filtered) == rec["wrench_filtered"][i].tolist()
        if np.isnan(rec["force_age_ns"][i]):
            assert not msg.HasField("force_age_ns")
        else:
            assert msg.force_age_ns == rec["force_age_ns"][i]
    cycles = [cls.FromString(p).cycle for _, p in got[CHANNELS["telemetry"]]]
    assert cycles == list(range(0, 2000, 10)), "decimated to 100 Hz: every 10th cycle"

    # Every JSON message valid against its advertised schema; the frames are the recording's.
    for topic, ch in by_topic.items():
        if ch["encoding"] != "json":
            continue
        schema = json.loads(ch["schema"])
        for _, payload in got[topic]:
            jsonschema.validate(json.loads(payload), schema)
    assert json.loads(got[CHANNELS["config"]][0][1])["config"] == rec.config
    assert json.loads(got[CHANNELS["robot_description"]][0][1])["data"] == rec.urdf
    tf = got[CHANNELS["tf"]]
    assert 55 <= len(tf) <= 65, "30 Hz for 2 s"
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        recorded_tf = {
            m.log_time: m.data for _, _, m in make_reader(f).iter_messages(topics=[CHANNELS["tf"]])
        }
    assert {t: p for t, p in tf} == recorded_tf


def test_a_slow_client_loses_its_oldest_messages_counted_and_publish_never_waits() -> None:
    server = LiveServer("127.0.0.1", 0, backlog=5)  # not started: the dispatch done by hand
    server.advertise(
        "telemetry", CHANNELS["telemetry"], "protobuf", "iaac.TelemetrySample", "protobuf", b""
    )
    client = live._Client(ws=None, backlog=5)
    client.subs = {1: 7}
    server._clients.add(client)
    server.publish("telemetry", [(k * 10_000_000, bytes([k])) for k in range(20)])
    server._dispatch()
    assert client.dropped == 15 and len(client.queue) == 5
    newest = [struct.unpack_from("<BIQ", f)[2] for f in client.queue]
    assert newest == [k * 10_000_000 for k in range(15, 20)], "the oldest went"
    assert server.stats()["dropped"] == 15


@pytest.mark.parametrize(
    "addr, said",
    [
        ("localhost:99999", "port '99999' is out of range"),
        ("[::1", "is not an address"),
        ("host:port", "port 'port' is out of range"),
    ],
)
def test_a_bad_live_address_is_a_one_line_refusal(addr: str, said: str) -> None:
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
            "",
            "--live",
            addr,
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0] and "--live" in lines[0], r.stderr


def test_iaac_run_live_serves_while_it_runs_and_counts_in_the_summary(tmp_path: Path) -> None:
    tele, summary = tmp_path / "t.mcap", tmp_path / "s.json"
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
            str(tele),
            "--summary",
            str(summary),
            "--live",
            "127.0.0.1:0",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "live view on ws://127.0.0.1:" in r.stdout
    s = json.loads(summary.read_text())
    lv = s["telemetry"]["live"]
    assert lv["address"].startswith("ws://127.0.0.1:") and not lv["address"].endswith(":0")
    assert lv["published"] > 0 and lv["dropped"] == 0 and lv["clients"] == 0
    # The recording is the same as without the live view.
    assert s["telemetry"]["samples_written"] == s["cycles"]["count"]
    assert telemetry.load(tele).complete
