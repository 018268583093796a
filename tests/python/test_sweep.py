"""Tests of ``iaac sweep``: specification validation, metrics against python-control, stability
against the analysis, distributed = serial, and resume after a kill."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import control
import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import iaac
from iaac import _core, analysis
from iaac.cli import main
from iaac.tools import sweep
from iaac.tools.sweep import points, predict
from sweep_cases import assert_same_table, serial_and_two_workers

# A small, fast sweep: 3 s runs (surface moves from 2 s), ki × ke grid, random noise level.
SMALL = """
[sweep]
name = "small"
seed = 11
batch_size = 5
[scenario]
duration = 3.0
surface_start = 2.0
[parameters]
ki = { start = 5.0, stop = 400.0, num = 6, scale = "log" }
ke = [10000.0, 50000.0]
noise = { low = 0.0, high = 0.3 }
"""


def _columns(n: int, **over: object) -> dict[str, np.ndarray]:
    base = dict(
        m=1.0,
        b=300.0,
        k=0.0,
        ki=20.0,
        u_max=math.nan,
        dt=1e-3,
        ke=27000.0,
        noise=0.2,
        surface_amplitude=0.01,
        surface_frequency=0.2,
        filter_cutoff=30.0,
    )
    base.update(over)  # type: ignore[arg-type]
    cols = {
        k: np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)).copy() for k, v in base.items()
    }
    cols["seed"] = np.arange(n, dtype=np.uint64) + 3
    return cols


# --- specification -------------------------------------------------------------------------


def test_example_is_valid_and_documented_defaults_hold() -> None:
    spec = sweep.parse_spec(sweep.EXAMPLE)
    assert spec.n_points == 12 * 8
    assert spec.axis("ki").values[0] == pytest.approx(2.0)
    assert spec.axis("ki").values[-1] == pytest.approx(600.0)
    assert spec.template["duration"] == 30.0 and spec.filter_kinds == ("first_order",)


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("[parameters]\nkii = 1.0", "parameters.kii", "unknown key"),
        ("[sweeep]\nname = 'x'", "sweeep", "unknown key"),
        ("[sweep]\nseeed = 1", "sweep.seeed", "unknown key"),
        (
            "[parameters]\nki = { start = 1, stop = 2, num = 3, step = 1 }",
            "parameters.ki.step",
            "unknown key",
        ),
        ("[parameters]\nki = []", "parameters.ki", "empty list"),
        ("[parameters]\nki = { start = 10, stop = 1, num = 4 }", "parameters.ki", "inverted"),
        (
            "[parameters]\nki = { start = 1, stop = 1, num = 4 }",
            "parameters.ki",
            "empty or inverted",
        ),
        ("[parameters]\nki = { start = 1, stop = 10, num = 0 }", "parameters.ki.num", ">= 1"),
        ("[parameters]\nke = { low = 5e4, high = 1e4 }", "parameters.ke", "inverted"),
        ("[parameters]\nki = nan", "parameters.ki", "finite"),
        ("[parameters]\nke = [1e4, inf]", "parameters.ke[1]", "finite"),
        ("[scenario]\nduration = inf", "scenario.duration", "finite"),
        ("[parameters]\nm = 0.0", "parameters.m", "> 0"),
        ("[parameters]\nki = -1.0", "parameters.ki", ">= 0"),
        ("[parameters]\nu_max = 'nope'", "parameters.u_max", "number"),
        ("[sweep]\nobjective = 'speed'", "sweep.objective", "allowed"),
        ("[sweep]\npareto = ['overshoot']", "sweep.pareto", "two different"),
        ("[scenario]\nsurface_start = 40.0", "scenario.surface_start", "duration"),
        ("[filter]\nkind = 'kalman'", "filter.kind", "allowed"),
        ("[[maps]]\nx = 'ke'\ny = 'kj'\nvalue = 'overshoot'", "maps[0].y", "allowed"),
    ],
)
def test_bad_specifications_are_refused_naming_the_key(text: str, key: str, words: str) -> None:
    with pytest.raises(sweep.SpecError) as info:
        sweep.parse_spec(text)
    assert f"`{key}`" in str(info.value)
    assert words in str(info.value)


def test_more_than_1e8_points_needs_force() -> None:
    text = (
        "[parameters]\nki = { start = 1, stop = 100, num = 1000 }\n"
        "ke = { start = 1e3, stop = 1e5, num = 1000 }\nb = [100.0, 200.0, 300.0]\n"
        "[sweep]\nsamples = 34\n"
    )
    with pytest.raises(sweep.SpecError, match=r"`parameters`.*more than 1e\+08.*--force"):
        sweep.parse_spec(text)
    assert sweep.parse_spec(text, force=True).n_points == 1000 * 1000 * 3 * 34


def test_cli_refuses_a_bad_spec_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text("[parameters]\nki = { start = 9, stop = 3, num = 2 }\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "0"]) == 2
    assert "`parameters.ki`" in capsys.readouterr().err
    assert not out.exists()


def test_cli_refuses_a_huge_sweep_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "huge.toml"
    spec.write_text(
        "[parameters]\nki = { start = 1, stop = 100, num = 20000 }\n"
        "ke = { start = 1e3, stop = 1e5, num = 20000 }\n"
    )
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "`parameters`" in err and "4e+08 points" in err and "--force" in err
    assert not (tmp_path / "o").exists()


def test_cli_example_prints_a_spec_that_parses(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--example"]) == 0
    text = capsys.readouterr().out
    assert text.count("#") > 20  # commented
    sweep.parse(tomllib.loads(text))


# --- points --------------------------------------------------------------------------------


def test_points_depend_on_the_index_only() -> None:
    spec = sweep.parse_spec(SMALL)
    whole = points.generate(spec, 0, spec.n_points)
    for start, stop in ((0, 5), (3, 9), (7, 12)):
        part = points.generate(spec, start, stop)
        for name, col in part.items():
            np.testing.assert_array_equal(col, whole[name][start:stop])
    assert len(np.unique(whole["seed"])) == spec.n_points
    assert np.all((whole["noise"] >= 0.0) & (whole["noise"] < 0.3))
    assert len(np.unique(whole["noise"])) == spec.n_points  # drawn per point
    assert set(whole["ki"]) == set(spec.axis("ki").values)
    other = sweep.parse_spec(SMALL.replace("seed = 11", "seed = 12"))
    assert not np.array_equal(points.generate(other, 0, 12)["seed"], whole["seed"])


# --- metrics against python-control ---------------------------------------------------------


@pytest.mark.parametrize("ki", [5.0, 20.0, 120.0])
def test_step_metrics_equal_python_controls_step_info_on_the_same_trace(ki: float) -> None:
    kw = dict(
        duration=2.0,
        force=10.0,
        hold_start=1.0,
        surface_start=2.0,
        contact="bilateral",
        filter="none",
    )
    cols = _columns(1, ki=ki, noise=0.1, b=250.0, m=1.5, k=200.0)
    got = _core.sweep_batch(cols, **kw)
    assert got["error"] == [None]
    law = iaac.IntegralAdmittance(m=1.5, b=250.0, k=200.0, ki=ki, dt=1e-3)
    surface = iaac.Profile.piecewise(
        [(0.0, iaac.Profile.constant(0.0)), (2.0, iaac.Profile.sinusoid(0.0, 0.01, 0.2))]
    )
    r = iaac.simulate(
        law,
        dt=1e-3,
        duration=2.0,
        ke=27000.0,
        contact="bilateral",
        surface=surface,
        desired_force=10.0,
        noise=0.1,
        seed=3,
        axis=0,
    )
    info = control.step_info(r.f, timepts=r.t, final_output=10.0, SettlingTimeThreshold=0.02)
    assert got["rise_time"][0] == pytest.approx(info["RiseTime"], abs=1e-12)
    assert got["settling_time"][0] == pytest.approx(info["SettlingTime"], abs=1e-12)
    assert got["overshoot"][0] == pytest.approx(info["Overshoot"], rel=1e-12, abs=1e-12)
    assert got["peak_force"][0] == pytest.approx(info["Peak"], rel=1e-15)
    tail = r.f[1800:]
    assert got["steady_state_error"][0] == pytest.approx(1 - tail.mean() / 10.0, abs=1e-12)
    e = (r.f - r.fd)[1000:2000]
    assert got["hold_max_error"][0] == pytest.approx(np.abs(e).max(), rel=1e-12)
    assert got["hold_rms_error"][0] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)


def test_refused_points_carry_their_message_and_nan_metrics() -> None:
    cols = _columns(3, filter_cutoff=[30.0, 700.0, 30.0])
    got = _core.sweep_batch(cols)
    assert got["error"][0] is None and got["error"][2] is None
    assert "cutoff" in got["error"][1]
    assert math.isnan(got["rise_time"][1]) and bool(got["diverged"][1])
    with pytest.raises(ValueError, match="seed"):
        _core.sweep_batch({k: v for k, v in cols.items() if k != "seed"})
    with pytest.raises(ValueError, match="filter"):
        _core.sweep_batch(cols, filter="kalman")


# --- predictions -----------------------------------------------------------------------------


def test_vectorized_poles_equal_the_analysis() -> None:
    rng = np.random.default_rng(5)
    n = 60
    m, b, k = rng.uniform(0.2, 3, n), rng.uniform(10, 500, n), rng.uniform(0, 2000, n)
    ki, ke = rng.uniform(0, 600, n), np.exp(rng.uniform(np.log(1e3), np.log(1e6), n))
    dt = rng.choice([1e-3, 5e-4, 2e-3], n)
    ki[0] = 0.0
    radius = predict.discrete_pole_radius(m, b, k, ki, ke, dt)
    for i in range(n):
        args = (m[i], b[i], k[i], ki[i], ke[i], dt[i])
        ref = np.max(np.abs(analysis.discrete_poles(*args)))
        assert radius[i] == pytest.approx(ref, rel=1e-12)
        assert (radius[i] < 1.0) == analysis.discrete_stable(*args)
        assert predict.routh_bound(m[i], b[i], k[i], ke[i]) == pytest.approx(
            analysis.routh_bound(m[i], b[i], k[i], ke[i])
        )


def test_simulated_stability_agrees_with_the_analysis_away_from_the_boundary(
    tmp_path: Path,
) -> None:
    # The linear loop the analysis models: bilateral spring, no filter, no noise, a force step.
    text = """
[sweep]
scenario = "force_step"
batch_size = 40
[scenario]
duration = 4.0
contact = "bilateral"
[filter]
kind = "none"
[parameters]
noise = 0.0
m = [0.5, 2.0]
b = [60.0, 300.0]
ki = { start = 2.0, stop = 3000.0, num = 14, scale = "log" }
ke = { start = 3000.0, stop = 300000.0, num = 5, scale = "log" }
"""
    spec = sweep.parse_spec(text)
    info = sweep.run_sweep(spec, tmp_path / "out")
    t = pq.read_table(tmp_path / "out" / "results.parquet")
    radius = t.column("pole_radius").to_numpy()
    sim = t.column("simulated_stable").to_numpy()
    pred = t.column("discrete_stable").to_numpy()
    steps = 4000
    # Away from the boundary: the stable modes decay by 100 within half the run, the unstable
    # grow by at least 10 % per 100 samples.
    clear = ((steps / 2) * np.log(radius) < np.log(1e-2)) | (radius > 1.001)
    assert clear.sum() > 0.6 * len(radius)
    assert np.array_equal(sim[clear], pred[clear])
    assert pred[clear].any() and (~pred[clear]).any()  # both verdicts are exercised
    assert info["disagree_discrete"] == int((sim != pred).sum())
    # Routh alone misjudges some: the delayed loop destabilizes below (21) at high ke.
    assert (t.column("routh_stable").to_numpy() & ~pred).any()


# --- execution -------------------------------------------------------------------------------


def test_two_worker_local_cluster_gives_exactly_the_serial_table(tmp_path: Path) -> None:
    serial_and_two_workers(sweep.parse_spec(SMALL), tmp_path)


def test_outputs_are_written_and_best_is_a_controller_fragment(tmp_path: Path) -> None:
    spec = sweep.parse_spec(SMALL)
    info = sweep.run_sweep(spec, tmp_path / "o")
    out = tmp_path / "o"
    for name in ("results.parquet", "results.csv", "pareto.csv", "summary.json", "spec.digest"):
        assert (out / name).is_file(), name
    assert len(info["maps"]) == 2 and all((out / m).is_file() for m in info["maps"])
    best = tomllib.loads((out / "best.toml").read_text())["controller"]
    assert set(best) == {"law", "axes", "m", "b", "k", "ki", "u_max", "realization", "ke", "filter"}
    assert best["law"] == "iaac" and best["filter"] == {"kind": "first_order", "cutoff_hz": 30.0}
    t = pq.read_table(out / "results.parquet")
    stable = t.column("simulated_stable").to_numpy()
    obj = t.column("hold_rms_error").to_numpy()
    # The best point is the stable one of smallest objective that `iaac run` accepts.
    ranked = t.column("ki").to_numpy()[stable][np.argsort(obj[stable], kind="stable")]
    assert best["ki"] == ranked[info["best"]["skipped_refused_by_run"]]
    # The Pareto front is not dominated by any stable point.
    front = pacsv.read_csv(out / "pareto.csv")
    fa, fb = (front.column(n).to_numpy() for n in spec.pareto)
    a, b = (t.column(n).to_numpy()[stable] for n in spec.pareto)
    for x, y in zip(fa, fb, strict=True):
        assert not np.any((a <= x) & (b <= y) & ((a < x) | (b < y)))


def test_a_different_spec_in_the_same_directory_is_refused(tmp_path: Path) -> None:
    sweep.run_sweep(sweep.parse_spec(SMALL), tmp_path / "o")
    other = sweep.parse_spec(SMALL.replace("seed = 11", "seed = 99"))
    with pytest.raises(sweep.ResumeError, match="different specification"):
        sweep.run_sweep(other, tmp_path / "o")


def test_interrupted_sweep_resumes_without_recomputing(tmp_path: Path) -> None:
    spec = sweep.parse_spec(SMALL.replace("batch_size = 5", "batch_size = 2"))
    calls = []

    def stop_after_three(done: int, total: int) -> None:
        calls.append(done)
        if len(calls) == 4:  # the initial call, then three batches
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec, tmp_path / "o", progress=stop_after_three)
    assert len(list((tmp_path / "o" / "parts").glob("*.parquet"))) == 3
    info = sweep.run_sweep(spec, tmp_path / "o")
    assert (info["reused"], info["computed"]) == (6, 6)
    again = sweep.run_sweep(spec, tmp_path / "o")
    assert (again["reused"], again["computed"]) == (12, 0)
    sweep.run_sweep(spec, tmp_path / "clean")
    assert_same_table(
        pq.read_table(tmp_path / "o" / "results.parquet"),
        pq.read_table(tmp_path / "clean" / "results.parquet"),
    )


def test_a_killed_cli_sweep_resumes_without_recomputing_finished_points(tmp_path: Path) -> None:
    # 400 points of 10 000 samples, 4 per batch: long enough to be killed midway.
    text = (
        SMALL.replace("batch_size = 5", "batch_size = 4")
        .replace("num = 6", "num = 100")
        .replace("[parameters]", "[parameters]\ndt = 0.0003")
    )
    spec_path = tmp_path / "s.toml"
    spec_path.write_text(text)
    out = tmp_path / "o"
    log = tmp_path / "stderr.txt"
    with open(log, "wb") as err:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "iaac",
                "sweep",
                str(spec_path),
                "--out",
                str(out),
                "--workers",
                "0",
                "--quiet",
            ],
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if len(list((out / "parts").glob("*.parquet"))) >= 5:
                break
            assert proc.poll() is None, log.read_text()
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    finished = len(list((out / "parts").glob("*.parquet")))
    spec = sweep.parse_spec(text)
    assert 5 <= finished < spec.n_points // 4
    info = sweep.run_sweep(spec, out, spec_text=text)
    assert info["reused"] == 4 * finished
    assert info["computed"] == spec.n_points - 4 * finished
    t = pq.read_table(out / "results.parquet")
    assert t.column("point").to_pylist() == list(range(spec.n_points))
