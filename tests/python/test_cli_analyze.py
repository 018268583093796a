"""Tests of ``iaac analyze``: exit statuses, JSON output, the table, input errors."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from iaac import _core, analysis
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
    assert set(data) == {
        "parameters",
        "routh_bound",
        "discrete_ki_bound",
        "discrete_ki_floor",
        "stable",
        "continuous",
        "discrete",
        "notes",
    }
    for loop in ("continuous", "discrete"):
        assert {"stable", "poles", "step", "margins"} <= set(data[loop])
        assert set(data[loop]["step"]) == {
            "rise_time",
            "overshoot",
            "settling_time",
            "steady_state_error",
        }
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
    for label in (
        "stable",
        "poles",
        "rise time",
        "overshoot",
        "settling time",
        "steady-state error",
        "gain margin",
        "phase margin",
    ):
        assert label in out
    assert "both loops are stable" in out
    assert "0.995017" in out  # the slow sampled pole


def test_table_output_names_the_unstable_loop(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *with_option(FIG5, "--ki", "160")]) == 1
    out = capsys.readouterr().out
    assert "unstable: sampled loop" in out and "NO" in out


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--m", "-1", "m = -1.0 is out of range"),
        ("--m", "0", "m = 0.0 is out of range"),
        ("--b", "-5", "b = -5.0 is out of range"),
        ("--k", "inf", "k = inf is out of range"),
        ("--ki", "-0.1", "ki = -0.1 is out of range"),
        ("--ke", "nan", "ke = nan is out of range"),
        ("--dt", "0", "dt = 0.0 is out of range"),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(
    capsys: pytest.CaptureFixture[str], option: str, value: str, expected: str
) -> None:
    assert main(["analyze", *with_option(FIG5, option, value), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("iaac analyze: error: ")
    assert expected in captured.err
    assert "allowed range" in captured.err


def test_bad_delay_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *FIG5, "--delay", "-1"]) == 2
    assert "delay = -1" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args",
    [
        ["analyze", *FIG5[:-2]],  # --dt missing
        ["analyze", *with_option(FIG5, "--m", "x")],  # not a number
        ["analyze", *FIG5, "--delay", "1.5"],  # not an integer
        [],  # no subcommand
        ["frobnicate"],  # unknown subcommand
    ],
)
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
    done = subprocess.run(
        [sys.executable, "-m", "iaac", "analyze", *FIG5, "--json"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["routh_bound"] == pytest.approx(207.4, abs=0.05)
    bad = subprocess.run(
        [sys.executable, "-m", "iaac", "analyze", *with_option(FIG5, "--ke", "0")],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert bad.returncode == 2
    assert "ke = 0.0" in bad.stderr


def test_console_script_when_installed() -> None:
    script = Path(sys.executable).with_name("iaac")
    if not script.exists():
        pytest.skip(f"no console script next to {sys.executable} (package not installed)")
    done = subprocess.run(
        [str(script), "analyze", *with_option(FIG5, "--ki", "160"), "--json"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 1, done.stderr
    assert json.loads(done.stdout)["discrete"]["stable"] is False


# --- the range the analysis is accurate for ------------------------------------------------------


@pytest.mark.parametrize(
    ("option", "value", "named"),
    [
        ("--m", "1e-300", "m = 1e-300"),  # once a LinAlgError traceback
        ("--ki", "1e308", "ki = 1e+308"),  # likewise
        ("--m", "1e-7", "m = 1e-07"),  # once "stable" with a sampled ki bound of 0
        ("--b", "1e9", "b = 1000000000.0"),  # likewise
        ("--ke", "1e20", "ke = 1e+20"),  # the contact number ke T²/m = 1e14
        ("--ke", "1e-12", "ke = 1e-12"),  # ke T²/m = 1e-18
    ],
)
def test_out_of_the_accurate_range_exits_2_in_one_line(
    capsys: pytest.CaptureFixture[str], option: str, value: str, named: str
) -> None:
    assert main(["analyze", *with_option(FIG5, option, value), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(
        f"iaac analyze: error: {named} is out of the range this analysis is accurate for; allowed: "
    )


def test_the_limit_is_given_at_the_callers_period(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", *with_option(FIG5, "--b", "2e4")]) == 2
    assert "here b <= 10000 N s/m" in capsys.readouterr().err


def test_ki_zero_is_the_plain_admittance(capsys: pytest.CaptureFixture[str]) -> None:
    # the pole at s = 0 cancels the zero at s = −ki: a stable admittance, not an unstable loop
    status, data = run_json(capsys, with_option(FIG5, "--ki", "0"))
    assert status == 0 and data["stable"] is True
    assert len(data["continuous"]["poles"]) == 2 and len(data["discrete"]["poles"]) == 3
    assert data["continuous"]["step"]["steady_state_error"] == pytest.approx(1000 / 28000)
    assert data["discrete_ki_bound"] == pytest.approx(152.998, abs=1e-3)
    assert "plain admittance" in data["notes"][0]


def test_an_admittance_the_integral_stabilizes_reports_its_interval(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # b T/m = 0.0026, k T²/m = 0.065, 11 samples of delay: unstable for small ki, stable at
    # ki T = 0.13. The verdict and the interval it reports agree.
    args = [
        "--m",
        "1",
        "--b",
        "0.0026",
        "--k",
        "0.065",
        "--ki",
        "0.13",
        "--ke",
        "0.003",
        "--dt",
        "1",
        "--delay",
        "11",
    ]
    status, data = run_json(capsys, args)
    assert status == 1  # the continuous loop is not stable there
    assert data["discrete"]["stable"] is True
    assert 0.0 < data["discrete_ki_floor"] < 0.13 <= data["discrete_ki_bound"]
    assert any("stable for ki from" in n for n in data["notes"])


log_uniform = st.floats(-12.0, 12.0).map(lambda e: 10.0**e)


@settings(max_examples=300, deadline=None)
@given(
    m=log_uniform,
    b=log_uniform,
    k=st.one_of(st.just(0.0), log_uniform),
    ki=st.one_of(st.just(0.0), log_uniform),
    ke=log_uniform,
    dt=log_uniform,
    delay=st.integers(0, 4),
)
def test_analyze_is_total_and_consistent(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> None:
    """Finite positive inputs of any magnitude: an answer whose verdicts agree with its bounds,
    or exit 2 naming the parameter out of the accurate range — never a traceback."""
    args = [
        "analyze",
        "--m",
        repr(m),
        "--b",
        repr(b),
        "--k",
        repr(k),
        "--ki",
        repr(ki),
        "--ke",
        repr(ke),
        "--dt",
        repr(dt),
        "--delay",
        str(delay),
        "--json",
    ]
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numerical warning is a failure too
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(args)
    if analysis.range_error(m, b, k, ki, ke, dt) is not None:
        assert status == 2 and out.getvalue() == ""
        assert "is out of the range this analysis is accurate for" in err.getvalue()
        assert len(err.getvalue().strip().splitlines()) == 1
        return
    assert _core.sampled_gain_error(m, b, k, ki, dt) is None
    assert err.getvalue() == ""
    data = json.loads(out.getvalue())
    assert status == (0 if data["stable"] else 1)
    assert data["stable"] == (data["continuous"]["stable"] and data["discrete"]["stable"])
    lo, hi = data["discrete_ki_floor"], data["discrete_ki_bound"]
    if ki > 0.0:
        # (21) and the sampled loop's own interval decide, never against their verdicts
        assert data["continuous"]["stable"] == (ki < data["routh_bound"])
        if data["discrete"]["stable"]:
            assert lo < ki <= hi * (1 + 1e-6)
        else:
            assert lo == 0.0 and not 0.0 < ki < hi * (1 - 1e-6)
    else:
        assert data["continuous"]["stable"] == (b > 0.0)
        assert data["discrete"]["stable"] == (hi > 0.0)
    radius = data["discrete"]["pole_radius"]
    assert (radius <= 1.0) if data["discrete"]["stable"] else (radius >= 1.0)


@settings(max_examples=200, deadline=None)
@given(
    m=st.floats(-6.0, 6.0).map(lambda e: 10.0**e),
    dt=log_uniform,
    beta=st.floats(-14.0, 1.0),
    kappa=st.one_of(st.just(None), st.floats(-26.0, 0.0)),
    iota=st.one_of(st.just(None), st.floats(-26.0, 0.0)),
    eps=st.floats(-12.0, 12.0),
    delay=st.integers(0, 20),
)
# Loops whose continuous step python-control cannot simulate: it never rises, or it overflows.
@example(m=1.0, dt=1.0, beta=-6.375, kappa=-11.0, iota=-12.0, eps=-12.0, delay=0)
@example(m=55.31613391835108, dt=1.0, beta=-6.0, kappa=None, iota=-12.5, eps=-9.5, delay=0)
def test_inside_the_range_every_loop_gets_a_consistent_answer(
    m: float,
    dt: float,
    beta: float,
    kappa: float | None,
    iota: float | None,
    eps: float,
    delay: int,
) -> None:
    """The same, drawn inside the range (b T/m, k T²/m, ki T, ke T²/m log-uniform over it)."""
    b, ke = 10.0**beta * m / dt, 10.0**eps * m / dt**2
    k = 0.0 if kappa is None else 10.0**kappa * m / dt**2
    ki = 0.0 if iota is None else 10.0**iota / dt
    if analysis.range_error(m, b, k, ki, ke, dt) is not None:  # rounding at the edges
        return
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = analysis.analyze(m, b, k, ki, ke, dt, delay)
    json.dumps(r.to_dict(), allow_nan=False)
    if ki > 0.0:
        assert r.continuous_stable == (ki < r.routh_bound)
        if r.discrete_stable:
            assert r.discrete_ki_floor < ki <= r.discrete_ki_bound * (1 + 1e-6)
        else:
            assert not r.discrete_ki_floor < ki < r.discrete_ki_bound * (1 - 1e-6)
    else:
        assert r.discrete_stable == (r.discrete_ki_bound > 0.0)
    # the radius (resolved to ~2e-13) stays on its verdict's side of the unit circle
    assert (r.discrete_pole_radius <= 1.0) if r.discrete_stable else (r.discrete_pole_radius >= 1.0)
