"""Tests of ``iaac reproduce``: the results.json schema, the report, and the paper's claims that
must hold, asserted on one ``--quick`` run through the command line (module fixture)."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import iaac
from iaac import analysis, config
from iaac.cli import SUBCOMMANDS, main
from iaac.engine import EngineError
from iaac.reproduce import PARTS, total_steps
from iaac.reproduce import accuracy, fig5, report, section4, section5, stability
from iaac.reproduce._common import monotone


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One ``iaac reproduce --quick`` run: its directory, exit status, stderr and results."""
    out = tmp_path_factory.mktemp("reproduce")
    err, std = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        status = main(["reproduce", "--out", str(out), "--quick"])
    text = (out / "results.json").read_text(encoding="utf-8")

    def no_constants(name: str) -> None:
        raise AssertionError(f"results.json holds the non-JSON constant {name}")

    return {"out": out, "status": status, "stderr": err.getvalue(), "stdout": std.getvalue(),
            "results": json.loads(text, parse_constant=no_constants)}


def claim(results: dict[str, Any], cid: str) -> dict[str, Any]:
    (row,) = [c for c in results["claims"] if c["id"] == cid]
    return row


# --- the command and its files ----------------------------------------------------------------


def test_reproduce_is_a_subcommand() -> None:
    assert "reproduce" in SUBCOMMANDS


def test_quick_run_exits_0_and_names_the_report(quick: dict[str, Any]) -> None:
    assert quick["status"] == 0
    assert str(quick["out"] / "report.md") in quick["stdout"]


def test_progress_bar_reaches_its_total(quick: dict[str, Any]) -> None:
    n = total_steps(True)
    assert f"{n}/{n}" in quick["stderr"]


def test_out_must_be_a_directory(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--out", str(f), "--quick"]) == 2
    assert "--out" in err.getvalue()


@pytest.mark.parametrize("where", ["under_a_file", "read_only"])
def test_out_must_be_writable(tmp_path: Path, where: str) -> None:
    # A directory that cannot be made or written is refused before any work, in one line
    # naming --out (root ignores permission bits, so the read-only case uses a mode only where
    # it binds, and a path below a regular file everywhere).
    if where == "under_a_file":
        (tmp_path / "file").write_text("x")
        out = tmp_path / "file" / "report"
    else:
        if os.geteuid() == 0:
            pytest.skip("root writes into a read-only directory")
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        out = ro / "report"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--out", str(out), "--quick"]) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"iaac reproduce: error: --out = {str(out)!r} cannot be written")
    assert "allowed: a directory" in lines[0]


def test_figures_are_png_files(quick: dict[str, Any]) -> None:
    figures = quick["results"]["figures"]
    assert sorted(figures) == ["accuracy.png", "fig5.png", "section4.png",
                               "section5_curved_surface.png", "section5_fixed_point.png",
                               "stability.png"]
    for name in figures:
        assert (quick["out"] / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- results.json schema ------------------------------------------------------------------------


def test_results_top_level_keys(quick: dict[str, Any]) -> None:
    r = quick["results"]
    assert tuple(r) == report.RESULT_KEYS
    assert r["schema_version"] == report.SCHEMA_VERSION
    assert r["quick"] is True
    assert r["iaac_version"] == iaac.__version__
    assert r["elapsed_s"] > 0


def test_claim_rows(quick: dict[str, Any]) -> None:
    claims = quick["results"]["claims"]
    ids = [c["id"] for c in claims]
    assert len(ids) == len(set(ids))
    for c in claims:
        assert set(c) == {"id", "item", "claim", "measurement", "holds", "why"}
        assert c["holds"] in (True, False, None)
        assert c["claim"] and c["measurement"] and c["why"]
    # one or more rows for every numbered claim of the issue, in item order
    items = [c["item"] for c in claims]
    assert sorted(set(items)) == [3, 4, 5, 6, 7]
    assert items == sorted(items)
    # every trend of the paper's text has its row
    assert {f"fig5.{p}.{m}" for p, m, _, _ in fig5.TRENDS} <= set(ids)


def test_every_claim_has_a_measured_verdict(quick: dict[str, Any]) -> None:
    r = quick["results"]
    assert all(isinstance(c["holds"], bool) for c in r["claims"])
    rows = {c["id"] for c in r["claims"] if c["item"] == 6}
    assert rows == {"section5.fixed_point", "section5.curved_surface",
                    "section5.curved_surface_hold", "section5.prediction"}


BAND = {"max_abs", "rms", "mean", "samples"}


def test_section5_schema(quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    assert s5["gains"] == {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 5.0, "u_max": 50.0,
                           "realization": "cascade"}
    assert s5["fir"]["kind"] == "fir" and s5["fir"]["group_delay_samples"] == 7.0
    assert s5["fir"]["loop_delay_samples"] == 8
    assert s5["fixed_point"]["setup"]["periods"] == section5.PERIODS_QUICK
    for key, phases in (("fixed_point", ("transient", "tracking")),
                        ("curved_surface", ("loading", "hold", "move"))):
        exp = s5[key]
        assert tuple(exp["bands"]) == phases
        for phase in phases:
            assert set(exp["bands"][phase]) == {"filtered", "unfiltered", "contact"}
            for sig in exp["bands"][phase].values():
                assert set(sig) == BAND and sig["samples"] > 500
                assert sig["max_abs"] > 0.0 and 0.0 < sig["rms"] <= sig["max_abs"]
        # both runs (noise on and off) ran the task to its end
        assert all(st["kind"] == "completed" for st in exp["stops"].values())
    assert s5["figures"] == [s5["fixed_point"]["figure"], s5["curved_surface"]["figure"]]


def test_section5_runs_the_paper_setups(quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    fx, cs = s5["fixed_point"], s5["curved_surface"]
    # the tracked part of the hold: the periods after the transient, at 1 kHz
    n = fx["bands"]["tracking"]["filtered"]["samples"]
    assert n == pytest.approx((section5.PERIODS_QUICK / 0.2 - section5.TRANSIENT_S) * 1e3, abs=2)
    assert cs["setup"]["phases"] == ["approach", "hold", "move"]
    assert cs["setup"]["move_mm"] == pytest.approx(100.0, abs=0.01)
    assert cs["bands"]["move"]["filtered"]["samples"] > 9000
    # the law follows the unknown ridge: ex spans its 5 mm dip
    lo, hi = cs["ex_range_mm"]
    assert -5.5 < lo < -4.5 and hi < 0.5


def test_section5_bands_hold_the_papers_0_8_n(quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    fx, cs = s5["fixed_point"]["bands"], s5["curved_surface"]["bands"]
    for bands, phases in ((fx, ("tracking",)), (cs, ("hold", "move"))):
        for phase in phases:
            for sig in ("filtered", "contact"):
                assert bands[phase][sig]["max_abs"] <= section5.PAPER_BAND, (phase, sig)
    # the FIR removes part of the noise: the filtered band is narrower than the raw one
    for bands, phase in ((fx, "tracking"), (cs, "move")):
        assert bands[phase]["filtered"]["rms"] < 0.8 * bands[phase]["unfiltered"]["rms"]
    for cid in ("section5.fixed_point", "section5.curved_surface",
                "section5.curved_surface_hold"):
        assert claim(quick["results"], cid)["holds"] is True
    # the initial transients (contact at 1 N meeting fd) are outside the band, and said so;
    # they are over well within the window left out of the fixed-point band
    assert fx["transient"]["filtered"]["max_abs"] > section5.PAPER_BAND
    assert cs["loading"]["filtered"]["max_abs"] > section5.PAPER_BAND
    assert 0.0 < s5["fixed_point"]["settling_s"] < section5.TRANSIENT_S
    assert 0.0 < s5["curved_surface"]["settling_s"] < section5.LOADING_S


def test_section5_noise_free_error_is_the_loop_plus_the_encoder_quantum(
        quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    qu = s5["position_quantum"]
    # the drives' 2^19 counts per revolution, seen in the measured joints
    assert qu["counts_per_rev"] == pytest.approx(2.0 ** 19, rel=1e-6)
    assert 0.1 < qu["force_n"] < 0.25
    # the arm yields under load: it presents less than the surface's stiffness
    assert 0.7 * s5["ke"] < s5["ke_effective"] < s5["ke"]
    fixed = s5["fixed_point"]["bands"]["tracking"]["contact"]["max_abs"]
    ridge = s5["curved_surface"]["bands"]["move"]["contact"]["max_abs"]
    pf = s5["fixed_point"]["prediction"]["max_abs"]
    pr = s5["curved_surface"]["prediction"]["move_max_abs"]
    # the analytic loop's share is below the measured error, the quantum accounts for the rest
    assert pf < fixed <= pf + 2 * qu["force_n"]
    assert pr < ridge <= pr + 2 * qu["force_n"]
    assert s5["within_two_steps"] is True
    # The law acts on the filtered force: the contact force leads fd by the FIR's delay, which
    # (17) leaves out; the sampled loop with the filter predicts about twice (17)'s error.
    assert 1.8 < pf / s5["fixed_point"]["prediction"]["continuous_17_max_abs"] < 2.6


def test_section5_on_fine_encoders_the_noise_free_error_is_the_predicted_one(
        quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    fine = s5["fine_encoder"]
    # the engine read the emulated drives' 0x608F: the measured joints step by 2^-24 turns
    assert fine["counts_per_rev"] == pytest.approx(2.0 ** 24, rel=1e-6)
    assert fine["force_quantum_n"] == pytest.approx(s5["position_quantum"]["force_n"] / 32,
                                                    rel=0.05)
    fx, cs = fine["fixed_point"], fine["curved_surface"]
    # without the quantization the measurement is the linear loop's, to a few per cent
    assert fx["contact"]["max_abs"] == pytest.approx(fx["prediction_max_abs"], rel=0.1)
    assert cs["contact"]["max_abs"] == pytest.approx(cs["prediction_move_max_abs"], rel=0.1)
    # and smaller than on the drives' encoders, by about the counts' share
    coarse = s5["fixed_point"]["bands"]["tracking"]["contact"]["max_abs"]
    assert fx["contact"]["max_abs"] < 0.5 * coarse
    # the troughs, where the contact opens, are what the comparison leaves out
    assert fx["max_abs_with_troughs"] > fx["contact"]["max_abs"]
    assert 0.05 < fx["troughs_left_out"] < 0.25
    assert claim(quick["results"], "section5.prediction")["holds"] is True


def test_a_stack_run_that_stops_early_is_an_error_naming_it(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # A force limit below the fixed point's 20 N peak: the engine stops the run by a fault. The
    # command says which run and why, writes no report and exits 3.
    real = section5.fixed_point_config

    def limited(periods: int, noise: float) -> config.Config:
        c = real(periods, noise)
        return c.with_overrides(safety=dataclasses.replace(
            c.safety, force_limit=(50.0, 50.0, 12.0, 5.0, 5.0, 5.0)))

    monkeypatch.setattr(section5, "fixed_point_config", limited)
    with pytest.raises(EngineError, match=r"the fixed-point run stopped before its end \(safety"):
        section5.run(tmp_path, True)
    # the command, with only this part to run (the others are long and not concerned)
    monkeypatch.setattr(iaac.reproduce, "PARTS", (("section5", section5),))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--out", str(tmp_path / "r"), "--quick"]) == 3
    assert "the fixed-point run stopped before its end" in err.getvalue()
    assert not (tmp_path / "r" / "report.md").exists()


def test_the_fixed_point_force_reads_as_the_paper_in_the_sensor_frame() -> None:
    # The paper's fd = −10 + 10 cos(0.4πt) is a sensor-frame value (pressing < 0): the emulated
    # sensor reads the negated task-frame force, so the raw z reading follows the paper's fd.
    r = section5.run_engine(section5.without_noise(section5.fixed_point_config(1, 0.2)), "test")
    assert r.config.bus.world.noise == 0.0
    a, b = r.phase(1)
    s = (r.t >= a + section5.TRANSIENT_S) & (r.t < b)
    tt = r.t[s] - a
    paper = -10.0 + 10.0 * np.cos(0.4 * math.pi * tt)
    raw = r.samples["wrench_raw"][s, 2] - r.bias[2]
    assert np.max(np.abs(raw - paper)) < section5.PAPER_BAND
    np.testing.assert_allclose(r.samples["fd"][s, 2], -paper, atol=1e-9)


def test_fig5_schema(quick: dict[str, Any]) -> None:
    f = quick["results"]["fig5"]
    assert f["baseline"] == fig5.BASELINE
    for name, values in fig5.SWEEPS.items():
        assert len(values) >= 4
        assert [c["value"] for c in f["cases"][name]] == list(values)
        for c in f["cases"][name]:
            for method in fig5.METHODS:
                assert set(c[method]) == {"rise_time", "overshoot", "settling_time",
                                          "steady_state_error"}


def test_report_has_the_claims_table_first(quick: dict[str, Any]) -> None:
    text = (quick["out"] / "report.md").read_text(encoding="utf-8")
    table = text.index("| # | paper claim | our measurement | holds | why |")
    assert table < text.index("## 3. Parameter study")
    for c in quick["results"]["claims"]:
        assert c["claim"].replace("|", "\\|") in text
    for name in quick["results"]["figures"]:
        assert f"]({name})" in text
    assert "pending" not in text
    assert "## 6. Section 5 on the full stack" in text
    # every numbered must-have of the issue has its row, after the claims and before section 3
    cover = text[text.index("## The issue's must-haves"):text.index("## 3. Parameter study")]
    assert table < text.index("## The issue's must-haves")
    assert [int(line.split("|")[1]) for line in cover.splitlines()
            if line.startswith("| ") and line.split("|")[1].strip().isdigit()] == list(range(1, 9))
    assert "every one with a measured verdict" in cover


# --- claims that must hold ----------------------------------------------------------------------


def test_no_steady_state_error(quick: dict[str, Any]) -> None:
    f = quick["results"]["fig5"]
    for cases in f["cases"].values():
        for c in cases:
            assert abs(c["simulated"]["steady_state_error"]) < 1e-3
            assert abs(c["continuous"]["steady_state_error"]) < 1e-12
    s4 = quick["results"]["section4"]["runs"]["iaac_clean"]["true"]
    assert s4["fixed_band"] < 1e-3
    assert claim(quick["results"], "section4.no_steady_error")["holds"] is True


def test_routh_bound_value(quick: dict[str, Any]) -> None:
    st = quick["results"]["stability"]
    assert st["baseline"]["routh_bound"] == pytest.approx(200.0 * 28_000.0 / 27_000.0, rel=1e-12)
    # without the delay the sampled loop's bound is the Routh bound; with it, always below
    for c in st["curves"]:
        assert c["delay0_at_27000"] == pytest.approx(c["routh_at_27000"], rel=1e-6)
        for ys in c["discrete"].values():
            assert all(y < r for y, r in zip(ys, c["routh"], strict=True))
    assert claim(quick["results"], "stability.routh")["holds"] is True
    assert claim(quick["results"], "stability.routh_sampled")["holds"] is False


def test_literal_eta_0_5_diverges(quick: dict[str, Any]) -> None:
    st = quick["results"]["stability"]
    assert st["fig8_eta_0_5_literal_diverges"] == {"before": True, "after": True}
    run = quick["results"]["section4"]["runs"]["traditional_literal_clean"]
    assert run["first_time_error_over_10x_force"] is not None
    for e in st["eta"]:
        assert e["largest_stable"] < e["smallest_diverging"] < 0.5


def test_eta_bisection_brackets_the_boundary() -> None:
    lo, hi = stability.largest_stable_eta("velocity", 0.4, 60.0, 0.0, 27_000.0, "before", 6)
    law = lambda eta: iaac.AdaptiveVelocity(0.4, 60.0, eta, 1e-3, reading="literal")  # noqa: E731
    assert not stability.diverges(law(lo), 27_000.0)
    assert stability.diverges(law(hi), 27_000.0)
    assert hi - lo == pytest.approx(2.0 ** -6)


def test_cascade_accuracy(quick: dict[str, Any]) -> None:
    acc = quick["results"]["accuracy"]
    for case in acc["cases"].values():
        assert max(case["cascade"]) <= 1e-10
        assert max(case["reference_cross"]) < 1e-15
    # the direct form (14) drifts in open loop (double pole at z = 1), and keeps growing
    direct = acc["cases"]["open_loop"]["direct"]
    assert direct[-1] > 1e-8 and direct == sorted(direct)
    assert claim(quick["results"], "accuracy.open_loop")["holds"] is False


def test_trend_verdicts_that_hold(quick: dict[str, Any]) -> None:
    verdicts = {(v["parameter"], v["metric"]): v["methods"]
                for v in quick["results"]["fig5"]["verdicts"]}
    # every trend the paper states shows in the simulated delayed loop
    for key, methods in verdicts.items():
        assert methods["simulated"]["holds"], key
    # and in the delayed discrete analysis, which the simulation reproduces
    for p, m, _, _ in fig5.TRENDS:
        assert verdicts[(p, m)]["discrete"]["holds"]
    # the continuous analysis shows the overshoot trends of ki and ke
    assert verdicts[("ki", "overshoot")]["continuous"]["holds"]
    assert verdicts[("ke", "overshoot")]["continuous"]["holds"]


def test_simulation_matches_the_delayed_discrete_analysis(quick: dict[str, Any]) -> None:
    for cases in quick["results"]["fig5"]["cases"].values():
        for c in cases:
            assert c["simulated"]["overshoot"] == pytest.approx(c["discrete"]["overshoot"],
                                                                abs=1e-6)


def test_section4_band_matches_the_analytic_prediction(quick: dict[str, Any]) -> None:
    s4 = quick["results"]["section4"]
    clean = s4["runs"]["iaac_clean"]["true"]["sinusoid_band"]
    w = 2 * math.pi * section4.FREQUENCY_HZ
    approx = section4.AMPLITUDE * section4.IAAC["b"] * w * w / section4.IAAC["ki"]
    assert clean == pytest.approx(s4["prediction"]["iaac"], rel=0.02)
    assert s4["prediction"]["iaac"] == pytest.approx(approx, rel=0.01)
    assert clean < section4.PAPER_BAND
    trad = s4["runs"]["traditional_continuous_clean"]["true"]["sinusoid_band"]
    assert trad == pytest.approx(s4["prediction"]["traditional"], rel=0.02)
    assert trad > 2 * clean


def test_section4_recovery_is_fast_and_filters_behave(quick: dict[str, Any]) -> None:
    runs = quick["results"]["section4"]["runs"]
    assert runs["iaac_clean"]["true"]["recovery_settling_to_paper_band"] < 0.5
    # the 31-tap FIR destabilizes ki = 20, the 20 Hz first-order low-pass does not
    assert runs["iaac_noise_fir31"]["true"]["sinusoid_band"] > 1.0
    assert runs["iaac_noise_filtered"]["true"]["sinusoid_band"] < 0.3
    filters = {f["filter"]: f for f in quick["results"]["section4"]["filters"]}
    assert filters["FIR 31 taps 20 Hz"]["iaac_pole_radius"] > 1.0
    assert filters["FIR 31 taps 20 Hz"]["ki_bound_at_equivalent_delay"] == 0.0
    assert filters["first-order low-pass 20 Hz"]["iaac_pole_radius"] < 1.0


# --- helpers -------------------------------------------------------------------------------------


def test_pole_radius_without_filter_is_the_delayed_loop() -> None:
    r = section4.loop_pole_radius(1.0, 300.0, 0.0, 20.0, 27_000.0, 1e-3, None)
    poles = analysis.discrete_poles(1.0, 300.0, 0.0, 20.0, 27_000.0, 1e-3, 1)
    assert r == pytest.approx(float(np.max(np.abs(poles))), rel=1e-9)


def test_monotone() -> None:
    assert monotone([1.0, 2.0, 2.0, 3.0], increasing=True)
    assert not monotone([1.0, 3.0, 2.0], increasing=True)
    assert monotone([3.0, 2.0, 1.0], increasing=False)
    assert not monotone([1.0, 1.0], increasing=True)
    assert not monotone([1.0, math.nan, 2.0], increasing=True)


def test_jsonable() -> None:
    data = {"a": np.float64(math.nan), "b": (1, np.int64(2)), "c": np.array([1.5, math.inf]),
            "d": np.bool_(True)}
    assert report.jsonable(data) == {"a": None, "b": [1, 2], "c": [1.5, None], "d": True}


def test_part_steps_match_their_advance_calls(tmp_path: Path) -> None:
    # the cheap parts, run directly: each calls advance exactly steps(quick) times (the
    # others, and the sum, in test_progress_bar_reaches_its_total)
    for mod in (section4, accuracy):
        calls: list[str] = []
        mod.run(tmp_path, True, calls.append)
        assert len(calls) == mod.steps(True), mod.__name__
    assert {key for key, _ in PARTS} == {"fig5", "stability", "section4", "section5",
                                         "accuracy"}


# --- the accuracy binding ------------------------------------------------------------------------

SECTION4 = {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 20.0, "dt": 1e-3}


def test_accuracy_drift_open_loop_matches_the_core_example() -> None:
    # the same seed, input and yardstick as `cargo run -p iaac-core --example accuracy`
    r = iaac._core.accuracy_drift(**SECTION4, checkpoints=[4.0, 30.0])
    assert r["t"] == [4.0, 30.0]
    assert 1e-10 < r["direct"][0] < 1e-9 < r["direct"][1]
    assert max(r["cascade"]) < 1e-13
    assert r["scale"] > 0.1


def test_accuracy_drift_closed_loop_is_bounded() -> None:
    r = iaac._core.accuracy_drift(**SECTION4, checkpoints=[1.0, 8.0], ke=27_000.0)
    # x settles near −fd/ke = −1.9e-4 m; the loop keeps (14)'s rounding from accumulating
    assert r["scale"] == pytest.approx(5.0 / 27_000.0, rel=0.5)
    assert r["direct"][1] < 1e-11 and max(r["cascade"]) < 1e-14


@pytest.mark.parametrize("bad", [
    {"checkpoints": []},
    {"checkpoints": [2.0, 1.0]},
    {"checkpoints": [math.nan]},
    {"checkpoints": [1.0], "noise": -1.0},
    {"checkpoints": [1.0], "ke": 0.0},
    {"checkpoints": [1.0], "fd": math.inf},
    {"checkpoints": [1.0], "m": 0.0},
])
def test_accuracy_drift_rejects_bad_input(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        iaac._core.accuracy_drift(**{**SECTION4, **bad})
