"""Tests of ``iaac analyze``: exit statuses, JSON output, the table, input errors."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from iaac.cli import SUBCOMMANDS, build_parser, main

FIG5 = ["--m", "1", "--b", "200", "--k", "1000", "--ki", "5", "--ke", "27000", "--dt", "0.001"]


def with_option(args: list[str], option: str, value: str) -> list[str]:
    out = list(args)
    out[out.index(option) + 1] = value
    return out


def run_json(capsys: pytest.CaptureFixture[str], args: list[str]) -> tuple[int, dict[str, Any]]:
    status = main(["analyze", *args, "--json"])
    captured = capsys.readouterr()
    assert captured.err == ""
    return status, json.loads(captured.out)


def test_fig5_baseline_is_stable_with_the_routh_bound(capsys: pytest.CaptureFixture[str]) -> None:
    status, data = run_json(capsys, FIG5)
    assert status == 0
    assert data["routh_bound"] == pytest.approx(207.4, abs=0.05)
    assert data["stable"] is True
    assert data["continuous"]["stable"] is True and data["discrete"]["stable"] is True
    assert data["discrete_ki_bound"] == pytest.approx(152.998, abs=1e-3)


def test_json_keys(capsys: pytest.CaptureFixture[str]) -> None:
    _, data = run_json(capsys, FIG5)
    assert set(data) == {"parameters", "routh_bound", "discrete_ki_bound", "stable",
                         "continuous", "discrete", "notes"}
    for loop in ("continuous", "discrete"):
        assert {"stable", "poles", "step", "margins"} <= set(data[loop])
        assert set(data[loop]["step"]) == {"rise_time", "overshoot", "settling_time",
                                           "steady_state_error"}
        assert {"gain_margin", "phase_margin"} <= set(data[loop]["margins"])
    assert data["discrete"]["pole_radius"] < 1.0
    assert len(data["continuous"]["poles"]) == 3 and len(data["discrete"]["poles"]) == 4
    assert data["parameters"]["delay"] == 1


def test_delay_option_changes_the_sampled_loop(capsys: pytest.CaptureFixture[str]) -> None:
    _, zero = run_json(capsys, [*FIG5, "--delay", "0"])
    _, two = run_json(capsys, [*FIG5, "--delay", "2"])
    assert len(zero["discrete"]["poles"]) == 3 and len(two["discrete"]["poles"]) == 5
    assert zero["discrete_ki_bound"] > two["discrete_ki_bound"]


def test_unstable_sampled_loop_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    # ki = 160: below the Routh bound (207.4), above the sampled loop's bound (153.0)
    status, data = run_json(capsys, with_option(FIG5, "--ki", "160"))
    assert status == 1
    assert data["continuous"]["stable"] is True
    assert data["discrete"]["stable"] is False
    assert data["stable"] is False
    assert data["discrete"]["step"]["overshoot"] is None


def test_unstable_continuous_loop_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    status, data = run_json(capsys, with_option(FIG5, "--ki", "300"))
    assert status == 1
    assert data["continuous"]["stable"] is False and data["discrete"]["stable"] is False


def test_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *FIG5]) == 0
    out = capsys.readouterr().out
    assert "207.407" in out and "152.998" in out
    for label in ("stable", "poles", "rise time", "overshoot", "settling time",
                  "steady-state error", "gain margin", "phase margin"):
        assert label in out
    assert "both loops are stable" in out
    assert "0.995017" in out  # the slow sampled pole


def test_table_output_names_the_unstable_loop(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *with_option(FIG5, "--ki", "160")]) == 1
    out = capsys.readouterr().out
    assert "unstable: sampled loop" in out and "NO" in out


@pytest.mark.parametrize(("option", "value", "expected"), [
    ("--m", "-1", "m = -1.0 is out of range"),
    ("--m", "0", "m = 0.0 is out of range"),
    ("--b", "-5", "b = -5.0 is out of range"),
    ("--k", "inf", "k = inf is out of range"),
    ("--ki", "-0.1", "ki = -0.1 is out of range"),
    ("--ke", "nan", "ke = nan is out of range"),
    ("--dt", "0", "dt = 0.0 is out of range"),
])
def test_bad_input_exits_2_naming_the_parameter(capsys: pytest.CaptureFixture[str], option: str,
                                                value: str, expected: str) -> None:
    assert main(["analyze", *with_option(FIG5, option, value), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("iaac analyze: error: ")
    assert expected in captured.err
    assert "allowed range" in captured.err


def test_bad_delay_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *FIG5, "--delay", "-1"]) == 2
    assert "delay = -1" in capsys.readouterr().err


@pytest.mark.parametrize("args", [
    ["analyze", *FIG5[:-2]],                      # --dt missing
    ["analyze", *with_option(FIG5, "--m", "x")],  # not a number
    ["analyze", *FIG5, "--delay", "1.5"],         # not an integer
    [],                                           # no subcommand
    ["frobnicate"],                               # unknown subcommand
])
def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str], args: list[str]) -> None:
    assert main(args) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "usage: iaac" in captured.err


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--ki" in out and "Exit status" in out


def test_parser_registers_every_subcommand() -> None:
    parser = build_parser()
    (subparsers,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(SUBCOMMANDS) <= set(subparsers.choices)
    assert parser.parse_args(["analyze", *FIG5]).command == "analyze"


def test_python_dash_m_entry_point() -> None:
    done = subprocess.run([sys.executable, "-m", "iaac", "analyze", *FIG5, "--json"],
                          capture_output=True, text=True, check=False, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["routh_bound"] == pytest.approx(207.4, abs=0.05)
    bad = subprocess.run([sys.executable, "-m", "iaac", "analyze", *with_option(FIG5, "--ke", "0")],
                         capture_output=True, text=True, check=False, timeout=120)
    assert bad.returncode == 2
    assert "ke = 0.0" in bad.stderr


def test_console_script_when_installed() -> None:
    script = Path(sys.executable).with_name("iaac")
    if not script.exists():
        pytest.skip(f"no console script next to {sys.executable} (package not installed)")
    done = subprocess.run([str(script), "analyze", *with_option(FIG5, "--ki", "160"), "--json"],
                          capture_output=True, text=True, check=False, timeout=120)
    assert done.returncode == 1, done.stderr
    assert json.loads(done.stdout)["discrete"]["stable"] is False
