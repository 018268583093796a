"""The CAN reader and the sensor emulator on python-can's virtual bus: pairing, counter checks,
bad-frame counts, the latched link fault, the clock conversion, injected faults, the log."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from iaac.can import (
    FrameLayout,
    SensorReader,
    encode_sample,
    open_log,
    replay,
    to_monotonic,
)
from iaac.can.layout import STATUS_LINK_FAULT, STATUS_SENSOR_FAULT
from iaac.emulate.can import Fault, SensorEmulator, parse_fault
from supervised import wait_for

LAYOUT = FrameLayout()


class Published(list):
    """The sink: every (wrench, stamp, seq, status) handed to the cycle."""

    def __call__(self, wrench, stamp, seq, status) -> None:
        self.append((tuple(wrench), stamp, seq, status))


def frames(wrench, counter, status=0, t=None, base=LAYOUT) -> list[can.Message]:
    stamp = time.time() if t is None else t
    return [
        can.Message(timestamp=stamp, arbitration_id=i, data=d, is_extended_id=False)
        for i, d in zip(base.ids, encode_sample(base, wrench, counter, status), strict=True)
    ]


def feed(reader: SensorReader, msgs) -> None:
    for m in msgs:
        reader.on_message_received(m)


@pytest.fixture
def buses(request: pytest.FixtureRequest) -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """Two ends of one virtual channel, named after the test: (the sensor's, the reader's)."""
    channel = f"test:{request.node.nodeid}"
    tx = can.Bus(interface="virtual", channel=channel)
    rx = can.Bus(interface="virtual", channel=channel)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def test_a_sample_is_the_pair_of_frames_with_its_frame_time_on_the_monotonic_clock() -> None:
    out = Published()
    reader = SensorReader(out)
    sent_at = time.time() - 0.010  # the frames were stamped 10 ms ago
    feed(reader, frames((1.0, -2.0, 5.0, 0.1, 0.0, -0.2), 0, t=sent_at))
    now = time.monotonic()
    assert len(out) == 1
    wrench, stamp, seq, status = out[0]
    assert wrench == pytest.approx((1.0, -2.0, 5.0, 0.1, 0.0, -0.2), abs=0.01)
    assert seq == 1 and status == 0
    assert now - stamp == pytest.approx(0.010, abs=0.002)
    st = reader.stats()
    assert (st.frames, st.samples, st.bad_total) == (2, 1, 0)


def test_the_sequence_number_unwraps_the_4_bit_counter() -> None:
    out = Published()
    reader = SensorReader(out)
    for k in range(40):
        feed(reader, frames((0.0,) * 6, k % 16))
    assert [p[2] for p in out] == list(range(1, 41))
    assert reader.stats().bad_total == 0


def test_the_sensors_own_status_is_passed_on() -> None:
    out = Published()
    reader = SensorReader(out)
    feed(reader, frames((0.0,) * 6, 0, status=STATUS_SENSOR_FAULT))
    assert out[0][3] == STATUS_SENSOR_FAULT


def test_a_repeated_counter_is_stale_and_not_used_and_persisting_latches_the_fault() -> None:
    out = Published()
    reader = SensorReader(out, max_bad_frames=3)
    feed(reader, frames((0.0, 0.0, 5.0, 0, 0, 0), 0))
    for _ in range(3):  # three stale samples: tolerated, not published
        feed(reader, frames((0.0, 0.0, 5.0, 0, 0, 0), 0))
    assert len(out) == 1 and reader.stats().bad["stale"] == 3
    assert not reader.stats().link_fault
    feed(reader, frames((0.0, 0.0, 5.0, 0, 0, 0), 0))  # the fourth in a row: the fault, at once
    assert len(out) == 2
    wrench, _, seq, status = out[1]
    assert status & STATUS_LINK_FAULT and seq == 2, "a fresh sample so the cycle sees it"
    assert wrench == out[0][0], "the last good reading, flagged"
    st = reader.stats()
    assert st.link_fault and st.link_fault_kind == "stale"
    # Latched: good samples from now on still carry the fault.
    feed(reader, frames((0.0,) * 6, 1))
    assert out[-1][3] & STATUS_LINK_FAULT


def test_bad_frames_in_a_row_reset_on_a_good_sample() -> None:
    out = Published()
    reader = SensorReader(out, max_bad_frames=3)
    garbage = can.Message(arbitration_id=0x1A0, data=b"\x00" * 8, is_extended_id=False)
    for k in range(20):  # 3 bad frames then a good sample, over and over
        feed(reader, [garbage] * 3)
        feed(reader, frames((0.0,) * 6, k % 16))
    st = reader.stats()
    assert st.bad["bad_crc"] == 60 and not st.link_fault and st.samples == 20


@pytest.mark.parametrize(
    ("msgs", "kind"),
    [
        (
            [can.Message(arbitration_id=0x1A0, data=b"\x00" * 7, is_extended_id=False)],
            "wrong_length",
        ),
        ([can.Message(arbitration_id=0x555, data=b"\x00" * 8, is_extended_id=False)], "unknown_id"),
        ([can.Message(arbitration_id=0x1A0, data=b"\x01" * 8, is_extended_id=False)], "bad_crc"),
        (
            [can.Message(arbitration_id=0x1A0, is_remote_frame=True, is_extended_id=False)],
            "not_data",
        ),
        ([can.Message(is_error_frame=True)], "not_data"),
    ],
)
def test_each_kind_of_bad_frame_is_counted_and_persisting_trips(msgs, kind: str) -> None:
    out = Published()
    reader = SensorReader(out, max_bad_frames=2)
    feed(reader, frames((0.0,) * 6, 0))
    feed(reader, msgs * 2)
    assert reader.stats().bad[kind] == 2 and len(out) == 1
    feed(reader, msgs)
    assert reader.stats().bad[kind] == 3 and out[-1][3] & STATUS_LINK_FAULT


def test_a_lost_frame_leaves_its_partner_unpaired_and_a_gap() -> None:
    out = Published()
    reader = SensorReader(out, max_bad_frames=10)
    feed(reader, frames((0.0,) * 6, 0))
    feed(reader, frames((0.0,) * 6, 1)[:1])  # the torques of sample 1 lost
    feed(reader, frames((0.0,) * 6, 2)[1:])  # the forces of sample 2 lost
    feed(reader, frames((0.0,) * 6, 3))
    feed(reader, frames((0.0,) * 6, 9))  # five samples (4…8) missing
    st = reader.stats()
    assert st.bad["unpaired"] == 2  # the torques of 2 met the forces of 1: both unpaired
    assert st.bad["gap"] == 2 + 5
    assert [p[2] for p in out] == [1, 4, 10]


def test_the_reader_never_raises_into_the_notifier(buses) -> None:
    tx, rx = buses

    def broken_sink(*args) -> None:
        raise RuntimeError("the engine is gone")

    reader = SensorReader(broken_sink)
    notifier = can.Notifier(rx, [reader], timeout=0.05)
    try:
        for m in frames((0.0,) * 6, 0):
            tx.send(m)
        tx.send(can.Message(arbitration_id=0x1A0, data=b"\x00", is_extended_id=False))
        for m in frames((0.0,) * 6, 1):
            tx.send(m)
        wait_for(lambda: reader.stats().frames == 5, 10, "five frames")
    finally:
        notifier.stop()
    st = reader.stats()
    assert st.errors["sink"] == 2 and st.bad["wrong_length"] == 1
    assert notifier.exception is None
    assert reader.errors[-1] == "sink: RuntimeError: the engine is gone"
    # An object that is not a frame at all is counted too, not raised.
    reader.on_message_received(None)  # type: ignore[arg-type]
    assert reader.stats().errors["internal"] == 1


def test_to_monotonic_takes_the_frames_age_on_the_system_clock() -> None:
    before = time.monotonic()
    stamp = to_monotonic(time.time() - 0.5)
    assert before - 0.5 - 0.01 < stamp < time.monotonic() - 0.5 + 0.01
    assert to_monotonic(time.time() + 10.0) >= before, "a future stamp counts as now"


# ---- the emulator ----------------------------------------------------------------------------


def received(rx: can.BusABC, reader: SensorReader) -> None:
    """Everything queued on the reader's bus, into the reader."""
    while (m := rx.recv(0)) is not None:
        reader.on_message_received(m)


def world(wrench):
    return lambda: (time.monotonic(), wrench)


def test_the_emulator_sends_the_worlds_wrench_with_seeded_noise(buses) -> None:
    tx, rx = buses
    out = Published()
    reader = SensorReader(out)
    truth = (1.0, -3.0, 12.5, 0.2, -0.1, 0.05)
    emu = SensorEmulator(tx, world(truth), noise=0.2, seed=7)
    for _ in range(500):
        emu.step()
        received(rx, reader)
    assert len(out) == 500 and reader.stats().bad_total == 0
    forces = [[p[0][i] for p in out] for i in range(3)]
    for i in range(3):
        assert all(abs(f - truth[i]) <= 0.2 + 0.01 for f in forces[i])
        assert abs(sum(forces[i]) / 500 - truth[i]) < 0.03  # zero-mean noise
        assert max(forces[i]) - min(forces[i]) > 0.3  # and it is there
    assert all(p[0][3:] == pytest.approx(truth[3:], abs=0.0005) for p in out)
    # Seeded: the same seed gives the same readings.
    again = Published()
    reader2 = SensorReader(again)
    emu2 = SensorEmulator(tx, world(truth), noise=0.2, seed=7)
    for _ in range(10):
        emu2.step()
        received(rx, reader2)
    assert [p[0] for p in again] == [p[0] for p in out[:10]]


def test_before_the_world_exists_the_emulated_sensor_reads_zero(buses) -> None:
    tx, rx = buses
    out = Published()
    reader = SensorReader(out)
    emu = SensorEmulator(tx, lambda: None)
    emu.step()
    received(rx, reader)
    assert out[0][0] == (0.0,) * 6


@pytest.mark.parametrize(
    ("kind", "count", "bad"),
    [
        ("stale", 5, {"stale": 5}),
        ("garble", 4, {"bad_crc": 4, "gap": 2}),  # two whole samples lost to their CRCs
        ("drop", 1, {"unpaired": 1, "gap": 1}),  # the force frame gone: its torques unpaired
        ("drop", 6, {"gap": 3}),
    ],
)
def test_injected_faults_arrive_as_the_bad_frames_they_are(buses, kind, count, bad) -> None:
    tx, rx = buses
    out = Published()
    reader = SensorReader(out, max_bad_frames=100)
    emu = SensorEmulator(tx, world((0.0, 0.0, 5.0, 0.0, 0.0, 0.0)))
    for k in range(30):
        if k == 10:
            emu.inject(kind, count)
        emu.step()
        received(rx, reader)
    st = reader.stats()
    assert {k: v for k, v in st.bad.items() if v} == bad
    assert getattr(emu.stats, {"garble": "garbled", "drop": "dropped"}.get(kind, kind)) == count
    assert not st.link_fault


def test_bus_off_silences_the_sensor_until_it_recovers(buses) -> None:
    tx, rx = buses
    out = Published()
    reader = SensorReader(out, max_bad_frames=100)
    emu = SensorEmulator(tx, world((0.0,) * 6))
    emu.step()
    emu.inject("bus_off")
    for _ in range(5):
        emu.step()
    received(rx, reader)
    assert reader.stats().frames == 2 and emu.stats.bus_off
    emu.recover()
    emu.step()
    received(rx, reader)
    assert reader.stats().frames == 4 and reader.stats().bad["gap"] == 0  # the counter held


def test_scripted_faults_fire_at_their_time_on_the_emulators_thread(buses) -> None:
    tx, rx = buses
    out = Published()
    reader = SensorReader(out, max_bad_frames=1000)
    notifier = can.Notifier(rx, [reader], timeout=0.05)
    emu = SensorEmulator(
        tx,
        world((0.0,) * 6),
        rate_hz=500.0,
        faults=[Fault("stale", 0.1, 20), Fault("garble", 0.2, 6)],
    )
    try:
        emu.start()
        wait_for(
            lambda: reader.stats().bad["bad_crc"] == 6 and reader.stats().samples > 120,
            20,
            "both faults, then good samples again",
        )
    finally:
        emu.stop()
        notifier.stop()
    st = reader.stats()
    assert st.bad["stale"] == 20 and emu.stats.stale == 20 and emu.stats.garbled == 6


def test_fault_specs_are_checked_by_part() -> None:
    assert parse_fault("garble@2.5:20") == Fault("garble", 2.5, 20)
    assert parse_fault("bus_off@3") == Fault("bus_off", 3.0, 1)
    for text, part in (
        ("garble", "KIND@AT"),
        ("garbel@1", "kind = 'garbel'"),
        ("drop@x", "AT = 'x'"),
        ("drop@1:y", "COUNT = 'y'"),
        ("drop@-1", "at = -1"),
        ("drop@1:0", "count = 0"),
    ):
        with pytest.raises(ValueError, match=part.replace("(", r"\(")):
            parse_fault(text)


# ---- the log ---------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_the_log_replays_to_the_same_samples_and_bad_frames(
    tmp_path: Path, buses, suffix: str
) -> None:
    tx, rx = buses
    path = tmp_path / f"traffic{suffix}"
    live = Published()
    reader = SensorReader(live, max_bad_frames=100)
    log = open_log(path)
    emu = SensorEmulator(tx, world((0.5, 0.0, 5.0, 0.0, 0.01, 0.0)), noise=0.2, seed=3)
    for k in range(200):
        if k in (50, 120):
            emu.inject(("garble", "stale")[k == 120], 3)
        emu.step()
        while (m := rx.recv(0)) is not None:
            reader.on_message_received(m)
            log.on_message_received(m)
    log.stop()
    again = Published()
    st = replay(path, again, max_bad_frames=100)
    assert st.to_dict() == reader.stats().to_dict()
    assert [p[0] for p in again] == [p[0] for p in live]
    assert [p[2] for p in again] == [p[2] for p in live]
    # python-can's own player reads it back, frame by frame.
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "can.player",
            "-i",
            "virtual",
            "-c",
            "replay",
            "--ignore-timestamps",
            "-vvv",
            str(path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    shown = [ln for ln in r.stdout.splitlines() if "ID:" in ln]
    assert len(shown) == reader.stats().frames == 400  # stale samples are sent too


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_a_bus_whose_name_ends_in_a_large_number_is_logged_on_channel_1(
    tmp_path: Path, suffix: str
) -> None:
    # python-can numbers the channel from the name's trailing digits; BLF keeps 16 bits of it.
    path = tmp_path / f"traffic{suffix}"
    sent = frames((1.0, -2.0, 5.0, 0.1, 0.0, -0.2), 0, t=1000.0)
    log = open_log(path)
    for m in sent:
        m.channel = "ft-sensor-700000"
        log.on_message_received(m)
    log.stop()
    assert [m.channel for m in sent] == ["ft-sensor-700000"] * len(sent)  # the reader's untouched
    with can.LogReader(str(path)) as back:
        got = list(back)
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [
        (m.arbitration_id, bytes(m.data)) for m in sent
    ]
    # ASC and BLF count channels from 1; python-can reads them back from 0.
    assert {m.channel for m in got} == {0}


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_a_log_on_a_full_disk_reports_it_and_the_reader_goes_on(
    tmp_path: Path, suffix: str
) -> None:
    path = tmp_path / f"traffic{suffix}"
    path.symlink_to("/dev/full")  # every write: ENOSPC, once the writer's buffer fills
    reader = SensorReader(Published(), max_bad_frames=100)
    log = open_log(path)
    for k in range(3000):
        for m in frames((0.0, 0.0, 5.0, 0.0, 0.0, 0.0), k % 16, t=1000.0 + k * 1e-3):
            reader.on_message_received(m)
            log.on_message_received(m)  # never raises
    log.stop()
    assert reader.stats().samples == 3000
    assert log.error is not None and "No space left on device" in log.error
    assert str(path) in log.error
    assert log.written + log.dropped == 6000 and log.dropped > 0


def test_a_log_of_another_format_is_refused() -> None:
    with pytest.raises(ValueError, match=r"suffix '.txt'; allowed: .asc, .blf"):
        open_log("x.txt")


def test_the_can_threads_priority_is_raised_where_allowed() -> None:
    import os
    import threading

    from iaac.can.priority import NICE, favour_this_thread

    seen: list = []

    def body() -> None:
        ok = favour_this_thread()
        seen.append((ok, os.getpriority(os.PRIO_PROCESS, threading.get_native_id())))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    ok, nice = seen[0]
    assert ok == (os.geteuid() == 0)
    if ok:
        assert nice == NICE
    # Only that thread: this one keeps its own.
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) != NICE or not ok
