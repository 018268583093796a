"""Tests of iaac.config: the default file, key-path errors, unknown keys, the stability check,
and ``iaac config``."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest
from iaac import analysis, config
from iaac.cli import main
from iaac.config import ConfigError


def default_dict() -> dict[str, Any]:
    return tomllib.loads(config.DEFAULT_TOML)


def with_key(path: str, value: object) -> dict[str, Any]:
    """The default file with one key (dotted path, [i] for an array item) set."""
    data = default_dict()
    node: Any = data
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    for part in parts[:-1]:
        node = node[int(part[1:-1])] if part.startswith("[") else node.setdefault(part, {})
    last = parts[-1]
    if last.startswith("["):
        node[int(last[1:-1])] = value
    else:
        node[last] = value
    return data


def refused(data: dict[str, Any]) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        config.from_dict(data)
    return info.value


def test_default_is_the_papers_unknown_surface_task() -> None:
    cfg = config.default()
    assert cfg.bus.emulated and cfg.cycle.rate_hz == 1000.0
    c = cfg.controller
    assert c.law == "iaac" and c.axes == (2,)
    assert (c.m[2], c.b[2], c.k[2], c.ki[2]) == (1.0, 300.0, 0.0, 5.0)
    assert [p.kind for p in cfg.task.phases] == ["approach", "hold", "move"]
    hold, move = cfg.task.phases[1], cfg.task.phases[2]
    assert hold.fd.eval(hold.duration) == pytest.approx(5.0)
    assert move.fd.eval(0.0) == 5.0 and move.fd.eval(5.0) == 5.0
    assert move.displacement == (-0.1, 0.0, 0.0) and move.duration == pytest.approx(10.0)
    assert cfg.bus.world.amplitude > 0.0, "the surface is curved"
    assert cfg.arm.initial_deg == (0.0, 60.0, 0.0, 60.0, 0.0, 60.0, 0.0)
    # The FIR's 7 samples of delay are in the stability check: 1 + 7.
    (s,) = config.check_stability(c, 1000.0)
    assert s.stable and s.delay == 8
    assert s.ki_bound == pytest.approx(analysis.discrete_ki_bound(1, 300, 0, 27000, 1e-3, 8))


def test_defaults_fill_missing_sections() -> None:
    cfg = config.from_dict({"task": default_dict()["task"]})
    # The emulated world's defaults are noise-free, so the stuck-sensor check is off there.
    assert cfg.bus.world.noise == 0.0
    assert cfg.safety == config.SafetyConfig(stuck_samples=0)
    assert cfg.telemetry == config.TelemetryConfig()


@pytest.mark.parametrize(("path", "value", "key", "allowed"), [
    ("controller.m", 0.0, "controller.m", "(0, inf)"),
    ("controller.ki", [5, 5, -1, 5, 5, 5], "controller.ki[2]", "[0, inf)"),
    ("controller.b", True, "controller.b", "a number"),
    ("controller.u_max", -3.0, "controller.u_max", "(0, inf)"),
    ("controller.axes", ["z", "w"], "controller.axes[1]", "'x'"),
    ("controller.law", "iacc", "controller.law", "did you mean 'iaac'"),
    ("controller.filter.cutoff_hz", 600.0, "controller.filter.cutoff_hz", "(0, 500)"),
    ("controller.filter.taps", 2, "controller.filter.taps", "[3, 1023]"),
    ("controller.filter.window", "hamm", "controller.filter.window", "'hamming'"),
    ("cycle.rate_hz", 9000.0, "cycle.rate_hz", "[1, 8000]"),
    ("cycle.rate_hz", 0.5, "cycle.rate_hz", "[1, 8000]"),
    ("cycle.rate_hz", 3000.0, "cycle.rate_hz", "whole number of ns"),
    ("cycle.clock", "wall", "cycle.clock", "'realtime'"),
    ("arm.initial_deg", [0, 60, 0, 130, 0, 60, 0], "arm.initial_deg[3]", "[-120, 120]"),
    ("arm.lower_deg", [0, 0, 0, 0, 0, 0], "arm.lower_deg", "a list of 7 numbers"),
    ("bus.world.encoder_counts_per_rev", 1000, "bus.world.encoder_counts_per_rev",
     "[1024, 268435456]"),
    ("sensor.sign", 2, "sensor.sign", "1 or -1"),
    ("sensor.rotation", [[1, 0, 0], [0, 1, 0], [0, 0, -1]], "sensor.rotation", "det = +1"),
    ("sensor.rotation", [[1, 0, 0], [0, 2, 0], [0, 0, 1]], "sensor.rotation", "orthonormal"),
    ("safety.sensor_range", 10.0, "safety.sensor_range[0]", ">= force_limit[0] = 50"),
    ("safety.max_lost_frames", -1, "safety.max_lost_frames", "[0, 1000]"),
    ("safety.watchdog_timeout", 0.05, "api.heartbeat_period", "half of safety.watchdog"),
    ("telemetry.flush_period", 0.95, "telemetry.flush_period", "[0.01, 0.9]"),
    ("task.phases[0].speed", 0.0, "task.phases[0].speed", "(0, 0.25]"),
    ("task.phases[1].fd", {"kind": "quintic", "t0": 1, "t1": 1, "v0": 0, "v1": 5},
     "task.phases[1].fd.t1", "a time > t0 = 1"),
    ("task.phases[1].fd", {"kind": "sine"}, "task.phases[1].fd.kind", "'sinusoid'"),
    ("task.phases[2].line", {"from": [0, 0, 0], "to": [0, 0, 0]}, "task.phases[2].line.to",
     "other than"),
    ("task.phases[2].kind", "slide", "task.phases[2].kind", "'approach'"),
    ("api.socket", "/tmp/" + "s" * 120, "api.socket", "107 bytes"),
])
def test_bad_values_are_refused_naming_key_value_and_range(
        path: str, value: object, key: str, allowed: str) -> None:
    e = refused(with_key(path, value))
    assert e.key == key
    assert key in str(e) and allowed in str(e), str(e)


def test_missing_required_key_is_named() -> None:
    data = default_dict()
    del data["task"]["phases"][1]["duration"]
    e = refused(data)
    assert e.key == "task.phases[1].duration" and "missing" in str(e)


@pytest.mark.parametrize(("path", "key", "suggestion"), [
    ("controller.kii", "controller.kii", "ki"),
    ("safety.watchdog", "safety.watchdog", "watchdog_timeout"),
    ("telemetry.flush", "telemetry.flush", "flush_period"),
    ("controler", "controler", "controller"),
    ("task.phases[0].contact", "task.phases[0].contact", "contact_force"),
])
def test_unknown_keys_are_refused_with_a_suggestion(path: str, key: str, suggestion: str) -> None:
    e = refused(with_key(path, 1.0))
    assert e.key == key
    assert f"did you mean {suggestion!r}" in str(e), str(e)


def test_unknown_key_without_a_near_one_lists_the_known() -> None:
    e = refused(with_key("safety.zzzz", 1))
    assert "did you mean" not in str(e) and "watchdog_timeout" in str(e)


def test_unstable_gains_are_refused_with_the_bound_unless_overridden() -> None:
    bound = analysis.discrete_ki_bound(1.0, 300.0, 0.0, 27000.0, 1e-3, delay=8)
    e = refused(with_key("controller.ki", 60.0))
    assert e.key == "controller.ki[2]"
    assert f"{bound:.6g}" in str(e) and "allow_unstable" in str(e)
    # Just under and just over the bound.
    assert config.from_dict(with_key("controller.ki", bound * 0.999)).controller.ki[2] < bound
    refused(with_key("controller.ki", bound * 1.001))
    data = with_key("controller.ki", 60.0)
    data["controller"]["allow_unstable"] = True
    cfg = config.from_dict(data)
    (s,) = config.check_stability(cfg.controller, cfg.cycle.rate_hz)
    assert not s.stable


def test_the_filter_delay_is_in_the_stability_check() -> None:
    # ki = 100 is stable with the one-sample delay alone but not with the FIR's 7 more.
    assert analysis.discrete_stable(1, 300, 0, 100, 27000, 1e-3, delay=1)
    refused(with_key("controller.ki", 100.0))
    data = with_key("controller.ki", 100.0)
    data["controller"]["filter"] = {"kind": "none"}
    assert config.from_dict(data).controller.loop_delay_samples(1000.0) == 1
    # A first-order filter's DC group delay, rounded up.
    f = config.FilterConfig("first_order", 20.0)
    alpha = 1 - math.exp(-2 * math.pi * 20 / 1000)
    assert f.group_delay_samples(1000.0) == pytest.approx((1 - alpha) / alpha)
    assert config.ControllerConfig(filter=f).loop_delay_samples(1000.0) == 1 + math.ceil(
        (1 - alpha) / alpha)


def test_the_stiffness_estimate_matters() -> None:
    # Stable at 27 kN/m, unstable at 10x that.
    e = refused(with_key("controller.ke", 270_000.0))
    assert e.key == "controller.ki[2]"


def test_a_filter_too_long_for_the_check_is_refused() -> None:
    data = with_key("controller.filter.taps", 101)
    e = refused(data)
    assert e.key == "controller.filter.taps" and "group delay" in e.allowed


def test_classical_law_has_no_ki_and_its_own_check() -> None:
    data = default_dict()
    data["controller"]["law"] = "classical"
    e = refused(data)
    assert e.key == "controller.ki"
    del data["controller"]["ki"]
    cfg = config.from_dict(data)
    assert cfg.controller.ki == (0.0,) * 6
    (s,) = config.check_stability(cfg.controller, 1000.0)
    assert s.stable
    # b = 5: the delayed loop of 1/(m s² + b s) against 27 kN/m oscillates.
    data["controller"]["b"] = 5.0
    assert refused(data).key == "controller.b[2]"


def test_classical_check_agrees_with_the_analysis_module() -> None:
    # With ki → 0+ the IAAC loop tends to the classical one: compare verdicts on a grid.
    for b in (5.0, 30.0, 100.0, 300.0):
        for delay in (1, 4, 10):
            ours = config._classical_stable(1.0, b, 0.0, 27000.0, 1e-3, delay)
            theirs = analysis.discrete_stable(1.0, b, 0.0, 1e-6, 27000.0, 1e-3, delay)
            assert ours == theirs, (b, delay)


def test_adaptive_laws_are_refused_as_not_in_the_engine() -> None:
    e = refused(with_key("controller.law", "adaptive_velocity"))
    assert "not run by the engine" in str(e)


def test_direct_realization_cannot_saturate() -> None:
    e = refused(with_key("controller.realization", "direct"))
    assert e.key == "controller.u_max"
    data = with_key("controller.realization", "direct")
    data["controller"]["u_max"] = "inf"
    assert config.from_dict(data).controller.u_max == (math.inf,) * 6


def test_profiles_build_core_profiles() -> None:
    spec = config.parse_profile("fd", {"kind": "piecewise", "pieces": [
        {"start": 0.0, "profile": 0.0},
        {"start": 1.0, "profile": {"kind": "sinusoid", "offset": -10, "amplitude": 10,
                                   "frequency_hz": 0.2}}]})
    assert spec.eval(0.5) == 0.0
    assert spec.eval(1.0) == pytest.approx(-10.0 + 10.0 * math.sin(0.0), abs=1e-12)
    assert config.parse_profile("fd", spec.to_dict()) == spec
    with pytest.raises(ConfigError, match=r"fd.pieces\[1\].start"):
        config.parse_profile("fd", {"kind": "piecewise", "pieces": [
            {"start": 0.0, "profile": 0.0}, {"start": 0.0, "profile": 1.0}]})


def test_to_dict_round_trips_through_json_and_is_frozen() -> None:
    import dataclasses
    import json

    cfg = config.default()
    json.dumps(cfg.to_dict(), allow_nan=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.cycle.rate_hz = 10.0  # type: ignore[misc]


def test_syntax_errors_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="invalid TOML"):
        config.loads("[controller\nm = 1")
    with pytest.raises(ConfigError, match="cannot read"):
        config.load(tmp_path / "absent.toml")


def test_cli_prints_the_default_and_checks_files(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--default"]) == 0
    out = capsys.readouterr().out
    assert out == config.DEFAULT_TOML
    good = tmp_path / "good.toml"
    good.write_text(out)
    assert main(["config", "--check", str(good)]) == 0
    assert "valid" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(out.replace("ki = 5.0", "ki = 500.0"))
    assert main(["config", "--check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "controller.ki[2] = 500" in err and "allow_unstable" in err
    assert main(["config"]) == 2  # one of --default / --check is required


def test_cli_check_applies_the_engines_refusals_too(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 6400 Hz: 156 250 ns, a whole number of ns (the TOML check passes) but not of µs, which the
    # drives' interpolation period needs: only the engine's RunConfig check refuses it.
    text = config.DEFAULT_TOML.replace("rate_hz = 1000.0", "rate_hz = 6400.0")
    assert config.loads(text).cycle.rate_hz == 6400.0
    odd = tmp_path / "odd.toml"
    odd.write_text(text)
    assert main(["config", "--check", str(odd)]) == 2
    err = capsys.readouterr().err
    assert "refused by the engine" in err and "rate_hz" in err and "6400" in err, err
    assert "microseconds" in err and "Traceback" not in err
    # A real-time option the engine checks, not the TOML reader: pinned to CPUs is fine, and so
    # is the priority range; the RunConfig carries them.
    fifo = tmp_path / "fifo.toml"
    fifo.write_text(config.DEFAULT_TOML.replace("fifo_priority = 0", "fifo_priority = 80")
                    .replace("cpus = []", "cpus = [1]"))
    assert main(["config", "--check", str(fifo)]) == 0
    from iaac.run_config import to_run_config

    rt = to_run_config(config.load(fifo))["rt"]
    assert rt == {"fifo_priority": 80, "cpus": [1], "lock_memory": False, "timer_slack_ns": 1}
    capsys.readouterr()
    # The timer slack is 1 ns unless asked otherwise (0: the kernel's 50 µs default).
    kernel = config.loads(config.DEFAULT_TOML.replace("timer_slack_ns = 1", "timer_slack_ns = 0"))
    assert to_run_config(kernel)["rt"]["timer_slack_ns"] is None
    with pytest.raises(ConfigError, match=r"cycle\.timer_slack_ns"):
        config.loads(config.DEFAULT_TOML.replace("timer_slack_ns = 1", "timer_slack_ns = -1"))
    bad = tmp_path / "cpus.toml"
    bad.write_text(config.DEFAULT_TOML.replace("cpus = []", "cpus = [1, -1]"))
    assert main(["config", "--check", str(bad)]) == 2
    assert "cycle.cpus[1] = -1" in capsys.readouterr().err
