"""The run configuration as Python reads it: one schema (the Rust one, bound as
``iaac._core.RunConfig``), refusals by key, value and allowed range, the merge over the one
default, and the cases where the configuration check and the engine used to disagree."""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import pytest

from iaac import _core
from iaac.cli import main
from iaac.errors import ConfigError
from iaac.run import config


def refused(text: str) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        config.loads(text)
    return info.value


def test_default_is_the_papers_unknown_surface_task() -> None:
    c = config.default()
    assert c.emulated and c.rate_hz == 1000.0 and c.period_ns == 1_000_000
    assert c.force_axes == (2,) and c.force_axis == 2
    assert c.gains(2) == {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 5.0, "u_max": 50.0}
    assert [p.kind for p in c.task.phases] == ["approach", "hold", "move"]
    surface = c.bus.emulator.world.surface
    assert (surface.kind, surface.height, surface.amplitude) == ("ridge", -0.003, 0.005)
    assert c.stuck_samples == 100  # "auto" with the emulator's noise
    # An empty file is the default; a file gives only what differs.
    assert config.loads("") == c
    v = config.loads('[cycle]\nclock = "virtual"\n')
    assert v.cycle.clock == "virtual" and v.controller == c.controller


def test_the_printed_default_parses_to_the_built_in_one_and_holds_every_key() -> None:
    text = config.DEFAULT_TOML
    assert config.loads(text) == config.default()
    # Every key of the schema appears in the file a user prints (a key nobody can discover is
    # a defect): the whole validated document's keys are the file's.
    written = tomllib.loads(text)

    def keys(d: object, prefix: str = "") -> set[str]:
        if not isinstance(d, dict):
            return set()
        out = set()
        for k, v in d.items():
            out.add(prefix + k)
            if isinstance(v, dict):
                out |= keys(v, prefix + k + ".")
        return out

    full = config.default().to_dict()
    # Arrays of tables that are empty by default (the scripted faults) are shown in a comment,
    # so that a file can add tables to them.
    commented = {k for k in keys(full) - keys(written) if full_value(full, k) == []}
    assert all(f"[[{k}]]" in text for k in commented), commented
    assert keys(full) - commented == keys(written), keys(full) ^ keys(written)


def full_value(d: dict, dotted: str) -> object:
    for part in dotted.split("."):
        d = d[part]
    return d


@pytest.mark.parametrize(
    ("text", "key", "allowed"),
    [
        ("[cycle]\nrate_hz = 0.5", "cycle.rate_hz", "[3.92157, 20000]"),
        ("[controller]\nki = -1", "controller.ki[0]", "[0, inf)"),
        ("[controller]\nm = [1, 1]", "controller.m", "one number or six"),
        ("[controller]\nu_max = 0", "controller.u_max[0]", '"inf"'),
        ('[controller]\nlaw = "pid"', "controller.law", '"iaac", "classical"'),
        ('[controller]\naxes = ["q"]', "controller.axes[0]", '"x"'),
        ("[sensor]\nsign = 2", "sensor.sign", "1 or -1"),
        (
            "[sensor]\nrotation = [[2, 0, 0], [0, 1, 0], [0, 0, 1]]",
            "sensor.rotation",
            "orthonormal",
        ),
        ("[safety]\nsensor_range = [1, 1, 1, 1, 1, 1]", "safety.sensor_range[0]", "force_limit[0]"),
        ("[safety]\nstuck_samples = 1", "safety.stuck_samples", '"auto", 0 (off)'),
        ("[telemetry]\nflush_period = 5", "telemetry.flush_period", "[0.01, 0.9]"),
        (
            "[api]\nheartbeat_period = 0.4",
            "api.heartbeat_period",
            "half of safety.watchdog_timeout",
        ),
        (
            "[bus.emulator.world]\ninitial_deg = [0, 150, 0, 60, 0, 60, 0]",
            "bus.emulator.world.initial_deg[1]",
            "[-120, 120] deg",
        ),
    ],
)
def test_bad_values_are_refused_naming_key_value_and_range(
    text: str, key: str, allowed: str
) -> None:
    e = refused(text)
    assert e.key == key, str(e)
    assert allowed in e.allowed or allowed in str(e), str(e)
    assert "\n" not in str(e)


@pytest.mark.parametrize(
    ("text", "key", "suggestion"),
    [
        ("[controller]\nkI = 5", "controller.kI", "`ki`"),
        ("[cycle]\nrate = 1000", "cycle.rate", "`rate_hz`"),
        ("[controler]\nki = 5", "controler", "`controller`"),
    ],
)
def test_unknown_keys_are_refused_with_a_suggestion(text: str, key: str, suggestion: str) -> None:
    e = refused(text)
    assert e.key == key and f"did you mean {suggestion}" in str(e), str(e)


def test_a_key_of_an_earlier_file_says_where_it_is_now() -> None:
    e = refused("[arm]\ninitial_deg = [0, 60, 0, 60, 0, 60, 0]")
    assert "bus.emulator.world.initial_deg" in str(e), str(e)


# ---- what `iaac config --check` accepted and the engine refused, or the reverse --------------


def test_a_rate_needs_a_period_the_drives_interpolation_period_expresses() -> None:
    e = refused("[cycle]\nrate_hz = 3200")
    assert e.key == "cycle.rate_hz" and "0x60C2" in str(e) and "3125 Hz" in str(e), str(e)
    # A whole number of microseconds is not enough: 1001 of them are not 1 to 255 of one unit.
    e = refused("[cycle]\nrate_hz = 999.000999000999")
    assert e.key == "cycle.rate_hz" and "1001000 ns" in str(e), str(e)


def test_the_kaiser_window_takes_its_attenuation_and_a_window_unknown_is_refused() -> None:
    c = config.loads('[controller.filter]\nwindow = "kaiser"\nattenuation_db = 80.0')
    assert (c.controller.filter.window, c.controller.filter.attenuation_db) == ("kaiser", 80.0)
    assert refused('[controller.filter]\nwindow = "kaiser"\nattenuation_db = 300').key == (
        "controller.filter.attenuation_db"
    )
    assert refused('[controller.filter]\nwindow = "parzen"').key == "controller.filter.window"


def test_an_even_number_of_taps_is_refused() -> None:
    assert refused("[controller.filter]\ntaps = 16").key == "controller.filter.taps"


def test_an_interface_name_longer_than_linux_allows_is_refused() -> None:
    e = refused('[bus]\ninterface = "abcdefghijklmnopqrst"')
    assert e.key == "bus.interface" and "15 characters" in str(e)


def test_a_task_force_above_the_force_limit_is_refused() -> None:
    e = refused('[[task.phases]]\nkind = "hold"\nduration = 2.0\nfd = 80.0')
    assert e.key == "task.phases[0].fd" and "reaches |fd| = 80" in str(e), str(e)
    e = refused(
        '[[task.phases]]\nkind = "approach"\ndirection = [0, 0, -1]\nspeed = 0.01\n'
        "contact_force = 60.0\ntimeout = 1.0"
    )
    assert e.key == "task.phases[0].contact_force"


def test_a_long_filter_at_a_low_rate_names_the_knob() -> None:
    e = refused("[cycle]\nrate_hz = 250")
    assert "15-tap FIR's 28 ms" in str(e) and "use kind =" in str(e), str(e)


# ---- gains ------------------------------------------------------------------------------------


def test_unstable_gains_are_refused_with_the_bound_unless_overridden() -> None:
    e = refused("[controller]\nki = 400")
    assert e.key == "controller.ki[2]" and e.unstable and "ki <" in e.allowed, str(e)
    bound = config.default().ki_bound(2)
    assert 0 < bound < 400
    ok = config.loads("[controller]\nki = 400\nallow_unstable = true")
    assert ok.gains(2)["ki"] == 400.0
    # The bound is the exact filtered loop's: the check agrees with the analysis module.
    from iaac import analysis

    c = config.default()
    f = c.controller.filter
    import iaac

    taps = iaac.FirFilter(f.cutoff_hz, c.rate_hz, f.taps, f.window).taps
    # The measurement's sample, and one more with DC-synchronous drives (the default bus).
    delay = {"dc": 2, "free_run": 1}[c.bus.sync]
    assert bound == pytest.approx(
        _core.sampled_loop_ki_bound(1.0, 300.0, 0.0, 27000.0, 1e-3, delay=delay, taps=list(taps)),
        rel=1e-9,
    )
    assert analysis.discrete_stable(1.0, 300.0, 0.0, 5.0, 27000.0, 1e-3) is True


def test_gains_outside_the_sampled_range_are_refused_even_with_the_override() -> None:
    e = refused("[controller]\nk = 1e12\nallow_unstable = true")
    assert e.key == "controller.k[2]" and not e.unstable and "k <= m/T^2" in str(e)


def test_the_stiffness_estimate_matters() -> None:
    assert refused("[controller]\nke = 2.7e6").key == "controller.ki[2]"


def test_classical_law_ignores_ki_and_has_its_own_check() -> None:
    c = config.loads('[controller]\nlaw = "classical"\nk = 1000')
    assert c.gains(2)["ki"] == 0.0
    assert refused('[controller]\nlaw = "classical"\nb = 1').key == "controller.b[2]"


def test_direct_realization_cannot_saturate() -> None:
    e = refused('[controller]\nrealization = "direct"')
    assert e.key == "controller.u_max[0]" and "cannot saturate" in str(e)
    assert config.loads('[controller]\nrealization = "direct"\nu_max = "inf"')


# ---- the front ---------------------------------------------------------------------------------


def test_sections_read_as_attributes_and_the_document_round_trips() -> None:
    c = config.default()
    assert c.controller.m == (1.0,) * 6 and math.isinf(
        config.loads('[controller]\nu_max = "inf"').controller.u_max[2]
    )
    with pytest.raises(AttributeError, match="has no key 'nope'"):
        _ = c.controller.nope
    d = c.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert config.loads(c.to_toml()) == c
    assert c.with_changes({"cycle": {"clock": "virtual"}}).cycle.clock == "virtual"


def test_files_that_are_not_toml_or_not_utf8_or_missing(tmp_path: Path) -> None:
    assert refused("[cycle\nrate_hz = 1").key == "(file)"
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'[bus]\ninterface = "\xe9"\n')
    with pytest.raises(ConfigError, match="UTF-8"):
        config.load(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        config.load(tmp_path / "missing.toml")


def test_a_can_interface_python_can_does_not_know_is_refused() -> None:
    with pytest.raises(ConfigError) as info:
        config.loads('[force_sensor]\nsource = "can"\ninterface = "socketcann"\nchannel = "can0"')
    assert info.value.key == "force_sensor.interface" and "socketcan" in str(info.value)


def test_cli_prints_the_default_and_checks_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["config", "--default"]) == 0
    assert capsys.readouterr().out == config.DEFAULT_TOML
    good = tmp_path / "good.toml"
    good.write_text("[controller]\nki = 8.0\n")
    assert main(["config", "--check", str(good)]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "z: ki = 8 <" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller]\nkii = 8.0\n")
    assert main(["config", "--check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"controller\.kii .*did you mean `ki`", err), err
