"""The CAN sensor's frame layout: the codec against the shipped DBC file read by cantools (the
reference reader), round trips, and every kind of bad frame."""

from __future__ import annotations

import math
from pathlib import Path

import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st

from iaac.can import (
    FrameError,
    FrameLayout,
    codec,
    dbc_path,
    dbc_text,
    decode,
    encode,
    encode_sample,
)
from iaac.can.layout import (
    FORCE,
    FORCE_RESOLUTION,
    STATUS_OVERRANGE,
    TORQUE,
    TORQUE_RESOLUTION,
)
from iaac.cli import main

LAYOUT = FrameLayout()
DB = cantools.database.load_file(dbc_path())
NAMES = {FORCE: ("Fx", "Fy", "Fz"), TORQUE: ("Tx", "Ty", "Tz")}


def with_crc(arbitration_id: int, body: bytes) -> bytes:
    return body + bytes((codec.crc(arbitration_id, body),))


def test_the_dbc_file_describes_the_two_frames_of_the_layout() -> None:
    force, torque = DB.get_message_by_frame_id(0x1A0), DB.get_message_by_frame_id(0x1A1)
    assert (force.name, torque.name) == ("FT_FORCE", "FT_TORQUE")
    assert force.length == torque.length == 8
    for msg, res in ((force, FORCE_RESOLUTION), (torque, TORQUE_RESOLUTION)):
        sigs = {s.name: s for s in msg.signals}
        for name in NAMES[FORCE if msg is force else TORQUE]:
            s = sigs[name]
            assert s.length == 16 and s.is_signed and s.byte_order == "little_endian"
            assert s.scale == res and s.offset == 0
        assert (sigs["Counter"].start, sigs["Counter"].length) == (48, 4)
        assert (sigs["Status"].start, sigs["Status"].length) == (52, 4)
        assert (sigs["Crc"].start, sigs["Crc"].length) == (56, 8)


@given(frame=st.sampled_from((FORCE, TORQUE)), body=st.binary(min_size=7, max_size=7))
def test_cantools_decodes_any_valid_frame_exactly_as_the_codec(frame: int, body: bytes) -> None:
    arbitration_id = LAYOUT.ids[frame]
    data = with_crc(arbitration_id, body)
    ours = decode(LAYOUT, arbitration_id, data)
    ref = DB.decode_message(arbitration_id, data, decode_choices=False)
    assert ours.frame == frame
    assert list(ours.values) == [ref[n] for n in NAMES[frame]]  # exactly, not approximately
    assert (ours.counter, ours.status) == (ref["Counter"], ref["Status"])
    assert data[7] == ref["Crc"]


@given(
    base_id=st.integers(0, 0x7FE),
    frame=st.sampled_from((FORCE, TORQUE)),
    body=st.binary(min_size=7, max_size=7),
)
def test_the_dbc_for_another_base_id_decodes_its_frames_as_the_codec(
    base_id: int, frame: int, body: bytes
) -> None:
    layout = FrameLayout(base_id)
    db = cantools.database.load_string(dbc_text(base_id), "dbc")
    assert sorted(m.frame_id for m in db.messages) == list(layout.ids)
    arbitration_id = layout.ids[frame]
    data = with_crc(arbitration_id, body)
    ours = decode(layout, arbitration_id, data)
    ref = db.decode_message(arbitration_id, data, decode_choices=False)
    assert list(ours.values) == [ref[n] for n in NAMES[frame]]
    assert (ours.counter, ours.status, data[7]) == (ref["Counter"], ref["Status"], ref["Crc"])


def test_the_dbc_text_for_the_default_is_the_shipped_layout_with_its_comments() -> None:
    db = cantools.database.load_string(dbc_text(), "dbc")
    for ours, shipped in zip(db.messages, DB.messages, strict=True):
        assert (ours.frame_id, ours.name, ours.comment) == (
            shipped.frame_id,
            shipped.name,
            shipped.comment,
        )
        assert [(g.name, g.start, g.length, g.scale, g.comment) for g in ours.signals] == [
            (g.name, g.start, g.length, g.scale, g.comment) for g in shipped.signals
        ]
    # The file's own comment (how the CRC is computed: DBC cannot say it otherwise) is kept.
    shipped_comment = next(
        ln for ln in Path(dbc_path()).read_text().splitlines() if ln.startswith('CM_ "')
    )
    assert shipped_comment in dbc_text().splitlines()


def test_iaac_config_prints_the_dbc_for_a_base_id_and_refuses_bad_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["config", "--dbc", "--base-id", "0x1B0"]) == 0
    db = cantools.database.load_string(capsys.readouterr().out, "dbc")
    assert {m.name: m.frame_id for m in db.messages} == {"FT_FORCE": 0x1B0, "FT_TORQUE": 0x1B1}
    for bad, part in (
        ("0x7FF", "base_id = 2047 is out of range; allowed: an 11-bit identifier"),
        ("abc", "--base-id = 'abc' is not an integer; allowed: an 11-bit"),
    ):
        assert main(["config", "--dbc", "--base-id", bad]) == 2
        assert part in capsys.readouterr().err
    assert main(["config", "--default", "--base-id", "0x1B0"]) == 2
    assert "--base-id is only allowed with --dbc" in capsys.readouterr().err


finite = st.floats(min_value=-700.0, max_value=700.0, allow_nan=False)


@given(
    wrench=st.lists(finite, min_size=6, max_size=6),
    counter=st.integers(0, 15),
    status=st.integers(0, 3),
)
def test_an_encoded_sample_decodes_to_the_nearest_count(
    wrench: list[float], counter: int, status: int
) -> None:
    frames = encode_sample(LAYOUT, wrench, counter, status)
    for frame, data in zip((FORCE, TORQUE), frames, strict=True):
        got = decode(LAYOUT, LAYOUT.ids[frame], data)
        res = LAYOUT.resolution(frame)
        values = wrench[3 * frame : 3 * frame + 3]
        clipped = any(abs(round(v / res)) > 32767 for v in values)
        assert got.counter == counter
        assert got.status == status | (STATUS_OVERRANGE if clipped else 0)
        for v, g in zip(values, got.values, strict=True):
            assert abs(g) <= 32767 * res + 1e-9
            if abs(v) <= 32767 * res:
                assert abs(g - v) <= res / 2 + 1e-9
            else:
                assert g == math.copysign(32767, v) * res
        # cantools agrees with the codec on what was sent, too.
        ref = DB.decode_message(LAYOUT.ids[frame], data, decode_choices=False)
        assert list(got.values) == [ref[n] for n in NAMES[frame]]


def test_a_single_bit_flip_anywhere_in_the_payload_is_a_bad_crc() -> None:
    data = encode(LAYOUT, FORCE, (1.0, -2.0, 5.0), 7)
    for bit in range(64):
        bad = bytearray(data)
        bad[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(FrameError) as err:
            decode(LAYOUT, 0x1A0, bytes(bad))
        assert err.value.kind == "bad_crc"


def test_a_frame_on_the_other_identifier_fails_its_crc() -> None:
    # The identifier is in the CRC: the force frame's bytes sent on the torque identifier.
    data = encode(LAYOUT, FORCE, (1.0, 2.0, 3.0), 1)
    with pytest.raises(FrameError) as err:
        decode(LAYOUT, 0x1A1, data)
    assert err.value.kind == "bad_crc"


@pytest.mark.parametrize(
    ("kwargs", "kind", "text"),
    [
        ({"arbitration_id": 0x1A0, "data": b"\x00" * 7}, "wrong_length", "7 data bytes"),
        ({"arbitration_id": 0x1A1, "data": b"\x00" * 9}, "wrong_length", "allowed: 8"),
        ({"arbitration_id": 0x123, "data": b"\x00" * 8}, "unknown_id", "0x123"),
        (
            {"arbitration_id": 0x1A0, "data": b"\x00" * 8, "is_extended_id": True},
            "unknown_id",
            "extended",
        ),
        ({"arbitration_id": 0x1A0, "data": b"", "is_remote_frame": True}, "not_data", "remote"),
        ({"arbitration_id": 0, "data": b"", "is_error_frame": True}, "not_data", "error frame"),
    ],
)
def test_bad_frames_are_refused_by_kind_with_a_message(kwargs: dict, kind: str, text: str) -> None:
    with pytest.raises(FrameError) as err:
        decode(LAYOUT, **kwargs)
    assert err.value.kind == kind and text in str(err.value)


def test_the_base_identifier_moves_both_frames() -> None:
    layout = FrameLayout(0x300)
    data = encode(layout, TORQUE, (0.5, 0.0, -0.25), 3)
    assert decode(layout, 0x301, data).values == (0.5, 0.0, -0.25)
    with pytest.raises(FrameError):
        decode(LAYOUT, 0x301, data)
    with pytest.raises(ValueError, match=r"base_id = 2047 .*0x7FE"):
        FrameLayout(0x7FF)


def test_values_that_cannot_be_sent_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"fy = nan"):
        encode(LAYOUT, FORCE, (0.0, math.nan, 0.0), 0)
    with pytest.raises(ValueError, match=r"tz = inf"):
        encode(LAYOUT, TORQUE, (0.0, 0.0, math.inf), 0)
    with pytest.raises(ValueError, match=r"counter = 16 .*0 to 15"):
        encode(LAYOUT, FORCE, (0.0, 0.0, 0.0), 16)
    with pytest.raises(ValueError, match=r"status = 16"):
        encode(LAYOUT, FORCE, (0.0, 0.0, 0.0), 0, 16)
    with pytest.raises(ValueError, match=r"wrench must have 6"):
        encode_sample(LAYOUT, [0.0] * 5, 0)
