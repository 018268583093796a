"""The CAN force source of a run (iaac.can.source): a bus shared with other nodes, read through
acceptance filters for the sensor's two identifiers, or a bus to itself, where a foreign frame
is a bad frame."""

from __future__ import annotations

import can
import pytest

from iaac.can import CanForceSource, FrameLayout, encode_sample
from iaac.run import config
from supervised import wait_for


def can_config(shared_bus: bool, channel: str) -> config.ForceSensorConfig:
    text = (
        config.DEFAULT_TOML.replace('source = "ethercat"', 'source = "can"')
        .replace('channel = "iaac-ft"', f'channel = "{channel}"')
        .replace("shared_bus = false", f"shared_bus = {str(shared_bus).lower()}")
    )
    return config.loads(text).force_sensor


@pytest.mark.parametrize("shared_bus", [False, True])
def test_a_shared_bus_reads_only_the_sensors_identifiers(shared_bus: bool) -> None:
    channel = f"test-source-shared-{shared_bus}"
    fs = can_config(shared_bus, channel)
    published: list = []
    source = CanForceSource(fs, lambda *sample: published.append(sample)).start()
    node = can.Bus(interface="virtual", channel=channel)
    try:
        layout = FrameLayout(fs.base_id)
        # Another node's traffic around one sample: a standard frame on another identifier
        # and an extended one on the sensor's own number.
        node.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
        node.send(can.Message(arbitration_id=fs.base_id, data=bytes(8), is_extended_id=True))
        for i, data in zip(layout.ids, encode_sample(layout, (0, 0, 5, 0, 0, 0), 1), strict=True):
            node.send(can.Message(arbitration_id=i, data=data, is_extended_id=False))
        wait_for(lambda: len(published) == 1, what="the sample")
        if not shared_bus:
            wait_for(lambda: source.reader.stats().bad_total == 2, what="two bad frames")
    finally:
        node.shutdown()
        source.stop()
    stats = source.reader.stats()
    summary = source.summary()
    assert summary["shared_bus"] is shared_bus
    assert published[0][0][2] == pytest.approx(5.0)
    if shared_bus:
        # The filters kept the foreign frames from the reader: nothing bad, only the pair.
        assert stats.frames == 2 and stats.bad_total == 0, stats
    else:
        assert stats.frames == 4 and stats.bad["unknown_id"] == 2, stats


def test_shared_bus_must_be_a_boolean() -> None:
    text = config.DEFAULT_TOML.replace("shared_bus = false", 'shared_bus = "yes"')
    with pytest.raises(config.ConfigError, match=r"force_sensor.shared_bus.*a boolean"):
        config.loads(text)
