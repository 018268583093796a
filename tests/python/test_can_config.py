"""``[force_sensor]``: defaults, the RunConfig mapping, every key's refusal naming key, value and
what is allowed; ``iaac sim-can``'s arguments and, in a network namespace, its profile mode with
faults injected from standard input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from iaac import _core, cli
from iaac.errors import ConfigError
from iaac.run import config
from netns import multicast_namespace

CAN = config.DEFAULT_TOML.replace('source = "ethercat"', 'source = "can"')


def edit(old: str, new: str) -> str:
    """CAN with ``old`` replaced by ``new`` in the [force_sensor] table, else where it is."""
    head, sep, rest = CAN.partition("[force_sensor]")
    table, nxt, tail = rest.partition("\n[")
    if old in table:
        return head + sep + table.replace(old, new, 1) + nxt + tail
    assert old in CAN, old
    return CAN.replace(old, new, 1)


def test_the_default_reads_the_ethercat_sensor_and_maps_onto_the_engine() -> None:
    c = config.default()
    fs = c.force_sensor
    assert fs.source == "ethercat" and not c.can
    assert (fs.interface, fs.channel, fs.bitrate, fs.base_id) == (
        "virtual",
        "iaac-ft",
        1_000_000,
        0x1A0,
    )
    assert (fs.max_age, fs.max_bad_frames, fs.log) == (0.05, 3, "auto")
    assert (fs.rate_hz, fs.noise, fs.seed, fs.faults) == (1000.0, 0.2, 1, ())
    assert not c.can
    with pytest.raises(ValueError, match="force_source"):
        _core.Engine(c.native).publish_force([0.0] * 6, 0.0, 1)


def test_the_can_source_maps_to_an_external_source_the_engine_accepts() -> None:
    c = config.loads(CAN.replace("max_age = 0.05", "max_age = 0.03"))
    assert c.can and c.force_sensor.max_age == 0.03
    e = _core.Engine(c.native)
    e.publish_force([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], 0.0, 1)  # it takes published samples


def test_the_log_goes_beside_the_telemetry_unless_named() -> None:
    from iaac.can import log_path

    fs = config.loads(CAN).force_sensor
    assert log_path(fs.log, "out/run.mcap") == "out/run.asc"
    assert log_path(fs.log, None) is None, "no telemetry file, no automatic log"
    named = config.loads(CAN.replace('log = "auto"', 'log = "traffic.blf"')).force_sensor
    assert log_path(named.log, "out/run.mcap") == "traffic.blf"
    assert (
        log_path(config.loads(CAN.replace('log = "auto"', 'log = ""')).force_sensor.log, "x")
        is None
    )


def test_scripted_faults_are_read() -> None:
    c = config.loads(
        CAN
        + textwrap.dedent("""
        [[force_sensor.faults]]
        kind = "garble"
        at = 2.5
        count = 20
        [[force_sensor.faults]]
        kind = "bus_off"
        at = 4
    """)
    )
    got = [(f.kind, f.at, f.count) for f in c.force_sensor.faults]
    assert got == [("garble", 2.5, 20), ("bus_off", 4.0, 1)]


def test_a_reply_timeout_maps_in_milliseconds() -> None:
    c = config.loads(config.DEFAULT_TOML.replace("pdu_timeout = 0.0 ", "pdu_timeout = 0.02 "))
    assert c.bus.pdu_timeout == pytest.approx(0.02)
    assert config.default().bus.pdu_timeout == 0.0


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        (
            'source = "can"',
            'source = "cann"',
            "force_sensor.source",
            '"cann" is unknown (did you mean "can"?); allowed: one of "ethercat", "can"',
        ),
        (
            'interface = "virtual"',
            'interface = "socketcann"',
            "force_sensor.interface",
            "did you mean 'socketcan'?",
        ),
        ('channel = "iaac-ft"', 'channel = ""', "force_sensor.channel", "a non-empty name"),
        ('channel = "iaac-ft"', "channel = -1", "force_sensor.channel", "= -1 is invalid"),
        (
            "bitrate = 1000000",
            "bitrate = 2000000",
            "force_sensor.bitrate",
            "an integer from 10000 to 1000000",
        ),
        (
            "bitrate = 1000000",
            "bitrate = 250000",
            "force_sensor.rate_hz",
            "(0, 741] Hz at bitrate = 250000",
        ),
        ("base_id = 0x1A0", "base_id = 0x7FF", "force_sensor.base_id", "from 0 to 2046"),
        ("max_age = 0.05", "max_age = 0", "force_sensor.max_age", "(0, 1]"),
        (
            "max_age = 0.05",
            "max_age = 0.001",
            "force_sensor.max_age",
            "[0.002, 1] s: at least two periods",
        ),
        ("max_bad_frames = 3", "max_bad_frames = -1", "force_sensor.max_bad_frames", "-1"),
        (
            'log = "auto"',
            'log = "run.csv"',
            "force_sensor.log",
            '"auto", "" (none) or a file ending in .asc or .blf',
        ),
        ("rate_hz = 1000.0", "rate_hz = 0.0", "force_sensor.rate_hz", "(0, 4000]"),
        ("noise = 0.2", "noise = -1", "force_sensor.noise", "[0, 100]"),
        ("seed = 1 ", "seed = 1.5 ", "force_sensor.seed", "1.5"),
        ("seed = 1 ", "sede = 1 ", "force_sensor.sede", "did you mean `seed`?"),
        ("seed = 1 ", 'faults = "garble"\nseed = 1 ', "force_sensor.faults", '"garble"'),
        (
            "seed = 1 ",
            'faults = [{kind = "garbel", at = 1}]\nseed = 1 ',
            "force_sensor.faults[0].kind",
            '(did you mean "garble"?)',
        ),
        (
            "seed = 1 ",
            'faults = [{kind = "drop"}]\nseed = 1 ',
            "force_sensor.faults[0].at",
            "is missing",
        ),
        (
            "seed = 1 ",
            'faults = [{kind = "drop", at = 1, count = 0}]\nseed = 1 ',
            "force_sensor.faults[0].count",
            "from 1 to",
        ),
        (
            'clock = "realtime"',
            'clock = "virtual"',
            "force_sensor.source",
            '"ethercat" with cycle.clock = "virtual"',
        ),
        (
            'interface = "emulated"',
            'interface = "eth0"',
            "force_sensor.interface",
            "an interface that reaches the sensor",
        ),
    ],
)
def test_bad_force_sensor_values_are_refused_by_key(
    old: str, new: str, key: str, words: str
) -> None:
    with pytest.raises(ConfigError) as err:
        config.loads(edit(old, new))
    assert err.value.key == key, str(err.value)
    assert words in str(err.value), str(err.value)


def test_the_can_keys_are_checked_loosely_while_the_source_is_ethercat() -> None:
    # An EtherCAT run does not import python-can: any interface name is kept, unchecked.
    c = config.loads(config.DEFAULT_TOML.replace('interface = "virtual"', 'interface = "pcan"'))
    assert c.force_sensor.interface == "pcan" and not c.can


# ---- iaac sim-can ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--interface", "virtual"], "--interface = 'virtual' is invalid here"),
        (["--interface", "nosuch"], "--interface = 'nosuch' is invalid; allowed: one of"),
        (["--interface", "socketcan"], "--channel is required with --interface socketcan"),
        (["--interface", "udp_multicast", "--bitrate", "5"], "--bitrate = 5 is out of range"),
        (
            ["--interface", "udp_multicast", "--bitrate", "250000", "--rate", "1000"],
            "--rate = 1000 is out of range; allowed: (0, 741] Hz at --bitrate 250000",
        ),
        (["--interface", "udp_multicast", "--base-id", "0x800"], "--base-id: base_id = 2048"),
        (["--interface", "udp_multicast", "--noise", "-1"], "--noise = -1 is out of range"),
        (["--interface", "udp_multicast", "--fault", "garbel@1"], "--fault: kind = 'garbel'"),
        (["--interface", "udp_multicast", "--profile", "{"], "--profile = '{' is not JSON"),
        (
            ["--interface", "udp_multicast", "--profile", '{"kind": "ramp"}'],
            "profile.t0 is missing",
        ),
        (
            ["--interface", "udp_multicast", "--config", "x.toml"],
            "--config is the EtherCAT line's: allowed only with --iface",
        ),
    ],
)
def test_sim_can_refuses_bad_arguments_with_exit_2(argv, message, capsys) -> None:
    assert cli.main(["sim-can", *argv]) == 2
    assert message in capsys.readouterr().err


READER = """
import json, sys, time
import can
from iaac.can import SensorReader
got = []
bus = can.Bus(interface="udp_multicast", channel="239.74.163.2")
reader = SensorReader(lambda w, s, q, st: got.append((w[2], q, st)), max_bad_frames=1000)
notifier = can.Notifier(bus, [reader], timeout=0.05)
print("ready", flush=True)
while reader.stats().bad["bad_crc"] < 5 or len(got) < 300:
    time.sleep(0.01)
notifier.stop(); bus.shutdown()
print(json.dumps({"stats": reader.stats().to_dict(), "fz": [g[0] for g in got]}), flush=True)
"""


def test_sim_can_sends_a_profile_and_takes_faults_from_stdin() -> None:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with multicast_namespace("iacsc", "isc") as (ns, _, _):
        reader = subprocess.Popen(
            ["ip", "netns", "exec", ns, sys.executable, "-c", READER],
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        sim = None
        try:
            assert reader.stdout is not None and reader.stdout.readline().strip() == "ready"
            sim = subprocess.Popen(
                [
                    "ip",
                    "netns",
                    "exec",
                    ns,
                    sys.executable,
                    "-m",
                    "iaac",
                    "sim-can",
                    "--interface",
                    "udp_multicast",
                    "--noise",
                    "0",
                    "--profile",
                    '{"kind": "constant", "value": 7.5}',
                ],
                stdin=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            assert sim.stdin is not None and sim.stderr is not None
            assert "sending 0x1A0/0x1A1 at 1000 Hz" in sim.stderr.readline()
            sim.stdin.write("garbel 3\ngarble 5\n")
            sim.stdin.flush()
            assert "'garbel 3': kind = 'garbel' is invalid" in sim.stderr.readline()
            assert sim.stderr.readline().strip() == "iaac sim-can: garble 5"
            out, _ = reader.communicate(timeout=60)
            sim.terminate()
            _, err = sim.communicate(timeout=30)
        finally:
            for p in (reader, sim):
                if p is not None and p.poll() is None:
                    p.kill()
                    p.communicate()
    assert sim.returncode == 0, err
    assert "5 garbled" in err
    result = json.loads(out.splitlines()[-1])
    assert result["stats"]["bad"]["bad_crc"] == 5
    assert set(result["fz"]) == {7.5}
