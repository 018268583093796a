"""Tests of ``iaac reproduce``: the results.json schema, the report, every claim row's verdict
(as measured, and fed a case where the claim is false, or true, to show it can turn), asserted on
one ``--quick`` run through the command line (module fixture)."""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import iaac
from iaac import analysis
from iaac.cli import SUBCOMMANDS, main
from iaac.errors import EngineError
from iaac.run import config
from iaac.tools.reproduce import (
    PARTS,
    accuracy,
    all_claims,
    fig5,
    report,
    saturation,
    section4,
    section5,
    stability,
    total_steps,
)
from iaac.tools.reproduce._common import PAPER, Claim, continuous_step, step_shape, trend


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

    return {
        "out": out,
        "status": status,
        "stderr": err.getvalue(),
        "stdout": std.getvalue(),
        "results": json.loads(text, parse_constant=no_constants),
    }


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
        f"iaac reproduce: error: --out = {str(out)!r} cannot be written"
    )
    assert "allowed: a directory" in lines[0]


EXPECTED_FIGURES = [
    "fig5.png",
    "fig5_k0.png",
    "fig5_ki.png",
    "stability.png",
    "eta.png",
    "saturation.png",
    "fig7.png",
    "fig8.png",
    "fig9.png",
    "section4_unstable.png",
    "section4_frequency.png",
    "fig10.png",
    "fig12.png",
    "fig13.png",
    "section5_path.png",
    "accuracy.png",
    "guard.png",
]


def test_figures_are_png_files(quick: dict[str, Any]) -> None:
    figures = quick["results"]["figures"]
    assert figures == EXPECTED_FIGURES
    for name in figures:
        assert (quick["out"] / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- results.json schema ------------------------------------------------------------------------


def test_results_top_level_keys(quick: dict[str, Any]) -> None:
    r = quick["results"]
    assert tuple(r) == report.RESULT_KEYS
    assert r["schema_version"] == report.SCHEMA_VERSION == 2
    assert r["quick"] is True
    assert r["iaac_version"] == iaac.__version__
    assert r["elapsed_s"] > 0
    assert r["paper"] == PAPER


def test_claim_rows(quick: dict[str, Any]) -> None:
    claims = quick["results"]["claims"]
    ids = [c["id"] for c in claims]
    assert len(ids) == len(set(ids))
    for c in claims:
        assert set(c) == {
            "id",
            "section",
            "ref",
            "claim",
            "reading",
            "measurement",
            "tolerance",
            "models",
            "holds",
            "verdict",
            "why",
        }
        assert c["claim"] and c["reading"] and c["measurement"] and c["tolerance"]
        assert c["models"] and all(isinstance(v, bool) for v in c["models"].values())
        # the verdict is computed from every model the row names
        assert c["holds"] is all(c["models"].values())
    sections = [c["section"] for c in claims]
    assert sorted(set(sections)) == [3, 4, 5, 6, 7, 8]
    assert sections == sorted(sections)
    assert {f"fig5.{p}.{m}" for p, m, *_ in fig5.TRENDS} <= set(ids)


def test_the_claims_are_recomputed_from_the_results_alone(quick: dict[str, Any]) -> None:
    # results.json holds every measured input: the verdicts come back from it unchanged
    again = [c.to_dict() for c in all_claims(quick["results"])]
    assert again == quick["results"]["claims"]


def test_verdict_words() -> None:
    def row(models: dict[str, bool]) -> Claim:
        return Claim(
            id="x",
            section=3,
            ref="(1)",
            claim="c",
            reading="r",
            measurement="m",
            tolerance="t",
            models=models,
        )

    assert row({"a": True, "b": True}).verdict() == "holds"
    assert row({"a": False, "b": False}).verdict() == "does not hold"
    assert row({"a": True, "b": False}).verdict() == "does not hold: holds in a, not in b"
    with pytest.raises(ValueError, match="at least one model"):
        row({})


def test_fig5_schema(quick: dict[str, Any]) -> None:
    f = quick["results"]["fig5"]
    assert f["baseline"] == fig5.BASELINE
    for name, values in fig5.SWEEPS.items():
        assert [c["value"] for c in f["cases"][name]] == list(values)
        for c in f["cases"][name]:
            for method in fig5.METHODS:
                assert set(c[method]) == {
                    "rise_time",
                    "half_time",
                    "overshoot",
                    "settling_time",
                    "steady_state_error",
                }


# --- the report -----------------------------------------------------------------------------------


def report_text(quick: dict[str, Any]) -> str:
    return (quick["out"] / "report.md").read_text(encoding="utf-8")


def test_report_cites_the_paper_and_has_the_claims_table_first(quick: dict[str, Any]) -> None:
    text = report_text(quick)
    for value in PAPER.values():
        assert str(value) in text
    table = text.index("| § | the paper | it says | read as | measured | tolerance | verdict |")
    assert table < text.index("## 2. Choices the paper leaves open")
    for c in quick["results"]["claims"]:
        assert c["claim"].replace("|", "\\|") in text
        assert f"**{c['verdict']}**" in text
    for name in quick["results"]["figures"]:
        assert f"]({name})" in text


def test_report_says_nothing_about_how_the_project_is_organised(quick: dict[str, Any]) -> None:
    text = report_text(quick).lower()
    for word in (
        "issue",
        "must-have",
        "must have",
        "design.md",
        "design §",
        "ecat-sim",
        "iaac-core",
        "iaac-py",
        "iaac-engine",
        "_core",
        "crate",
        "item ",
    ):
        assert word not in text, word


@pytest.mark.parametrize("number", [5, 7, 8, 9, 10, 12, 13])
def test_every_paper_figure_has_its_figure_and_caption(quick: dict[str, Any], number: int) -> None:
    text = report_text(quick)
    assert f"![fig{number}.png](fig{number}.png)" in text
    caption = text.split(f"![fig{number}.png](fig{number}.png)", 1)[1].split("\n\n")[1]
    assert caption.startswith(f"*Reproduces the paper's Fig. {number}")
    assert "What differs" in caption


# --- the verdicts as measured ---------------------------------------------------------------------

#: Every row's verdict on the quick run, per model (the claims table of the report).
EXPECTED = {
    "fig5.m.overshoot": True,
    "fig5.m.rise_time": False,
    "fig5.m.half_time": True,
    "fig5.b.overshoot": {"(17)": False, "the sampled loop": True, "the simulation": True},
    "fig5.b.rise_time": True,
    "fig5.b.half_time": True,
    "fig5.k.rise_time": True,
    "fig5.k.half_time": True,
    "fig5.ki.overshoot": True,
    "fig5.ke.rise_time": True,
    "fig5.ke.half_time": True,
    "fig5.ke.overshoot": True,
    "fig5.k0.rise_time": True,
    "fig5.k0.settling_time": False,
    "fig5.k0.ramp": True,
    "fig5.ki_range.iae.fig5": True,
    "fig5.ki_range.settling.fig5": True,
    "fig5.ki_range.iae.section45": False,
    "fig5.ki_range.settling.section45": {"(17)": True, "the sampled loop": False},
    "stability.routh": True,
    "stability.routh_sampled": False,
    "stability.paper_gains": True,
    "stability.eta_velocity": {"Tustin admittance": False, "semi-implicit Euler admittance": True},
    "stability.eta_position": {"Tustin admittance": False, "semi-implicit Euler admittance": True},
    "stability.fig8_literal": False,
    "stability.wider_stated": True,
    "stability.wider_sampled": False,
    "saturation.approach_speed": True,
    "section4.band": False,
    "section4.band_offline": False,
    "section4.band_clean": True,
    "section4.prediction": True,
    "section4.no_steady_error": True,
    "section4.recovery": True,
    "section4.traditional_slow": True,
    "section4.filter_restores": True,
    "section4.filter_improves": False,
    "section4.fir_in_loop": False,
    "section4.frequency_better": False,
    "section4.frequency_grows": False,
    "section5.fixed_point": True,
    "section5.fixed_point_offline": True,
    "section5.curved_surface": True,
    "section5.curved_surface_offline": True,
    "section5.curved_surface_hold": True,
    "section5.prediction": True,
    "accuracy.discretization": True,
    "accuracy.float64_drift.open_loop": False,
    "accuracy.float64_drift.closed_loop": True,
}


def claim(results: dict[str, Any], cid: str) -> dict[str, Any]:
    (row,) = [c for c in results["claims"] if c["id"] == cid]
    return row


def test_every_row_has_its_expected_verdict(quick: dict[str, Any]) -> None:
    got = {c["id"]: c for c in quick["results"]["claims"]}
    assert set(got) == set(EXPECTED)
    for cid, want in EXPECTED.items():
        if isinstance(want, dict):
            assert got[cid]["models"] == want, cid
            assert got[cid]["verdict"].startswith("does not hold: holds in "), cid
        else:
            assert got[cid]["holds"] is want, cid


# --- every verdict can turn: fed a case where the claim is false (or true) ----------------------

Mutation = Callable[[dict[str, Any]], None]


def _series(name: str, metric: str, values: list[float]) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        for case, v in zip(r["cases"][name], values, strict=True):
            for method in fig5.METHODS:
                case[method][metric] = v

    return mutate


def _k0(metric: str, fastest: bool) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        for case in r["cases"]["k"]:
            for method in fig5.METHODS:
                case[method][metric] = (1.0 if case["value"] == 0.0 else 2.0) * (
                    1.0 if fastest else -1.0
                ) + 10.0

    return mutate


def _ki_best(key: str, metric: str, ki: float) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        grid = r["ki_range"]["grid"]
        (s,) = [x for x in r["ki_range"]["sets"] if x["key"] == key]
        for model in ("continuous", "discrete"):
            s[f"{metric}_{model}"] = [abs(math.log(g / ki)) + 1.0 for g in grid]

    return mutate


def _set(path: str, value: Any) -> Mutation:
    """Set ``value`` at a dotted path (integers index lists)."""

    def mutate(r: dict[str, Any]) -> None:
        *keys, last = [int(k) if k.isdigit() else k for k in path.split(".")]
        node = r
        for k in keys:
            node = node[k]
        node[last] = value(node[last]) if callable(value) else value

    return mutate


def _each(path: str, key: str, value: Any) -> Mutation:
    """Set ``value`` at ``key`` of every dict in the list at ``path``."""

    def mutate(r: dict[str, Any]) -> None:
        node = r
        for k in path.split("."):
            node = node[k]
        for item in node:
            item[key] = value(item[key]) if callable(value) else value

    return mutate


def _eta_limits(form: str, tustin: float, euler: float) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        for e in r["eta"]:
            if e["form"] == form:
                e["limit"] = {
                    "tustin": tustin * e["stated_bound"],
                    "euler": euler * e["stated_bound"],
                }

    return mutate


def _sweep(factor: Callable[[int], float]) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        for i, s in enumerate(r["sweep"]):
            for m in ("predicted", "simulated"):
                s["traditional"][m] = s["iaac"][m] * factor(i)

    return mutate


def _both(*mutations: Mutation) -> Mutation:
    def mutate(r: dict[str, Any]) -> None:
        for m in mutations:
            m(r)

    return mutate


UP, DOWN = [1.0, 2.0, 3.0, 4.0, 5.0], [5.0, 4.0, 3.0, 2.0, 1.0]
BUMPY = [1.0, 3.0, 2.0, 4.0, 5.0]


def _trend_cases() -> dict[str, tuple[str, Mutation, Mutation]]:
    cases = {}
    for name, metric, increasing, *_ in fig5.TRENDS:
        good, bad = (UP, DOWN) if increasing else (DOWN, UP)
        cases[f"fig5.{name}.{metric}"] = (
            "fig5",
            _series(name, metric, bad),
            _series(name, metric, good),
        )
    return cases


#: Per row: (part, a mutation that makes the claim false, one that makes it true).
TURN: dict[str, tuple[str, Mutation, Mutation]] = {
    **_trend_cases(),
    "fig5.k0.rise_time": ("fig5", _k0("rise_time", False), _k0("rise_time", True)),
    "fig5.k0.settling_time": ("fig5", _k0("settling_time", False), _k0("settling_time", True)),
    "fig5.k0.ramp": (
        "fig5",
        _set("ramp.cases.0.simulated", 0.01),
        _set("ramp.cases.0.simulated", 0.0),
    ),
    **{
        f"fig5.ki_range.{metric}.{key}": (
            "fig5",
            _ki_best(key, metric, 40.0),
            _ki_best(key, metric, 4.0),
        )
        for metric in ("iae", "settling")
        for key in ("fig5", "section45")
    },
    "stability.routh": (
        "stability",
        _set("curves.0.delay0_at_27000", lambda x: 1.01 * x),
        _set("curves.0.delay0_at_27000", lambda x: x),
    ),
    "stability.routh_sampled": (
        "stability",
        lambda r: r["curves"][0]["discrete"]["0.001"].__setitem__(0, 1.0),
        lambda r: [
            c["discrete"].update({dt: list(c["routh"]) for dt in c["discrete"]})
            for c in r["curves"]
        ],
    ),
    "stability.paper_gains": (
        "stability",
        _set("paper_gains.1.sampled", 10.0),
        _set("paper_gains.1.sampled", 1e3),
    ),
    "stability.eta_velocity": (
        "stability",
        _eta_limits("velocity", 0.5, 0.5),
        _eta_limits("velocity", 1.5, 1.5),
    ),
    "stability.eta_position": (
        "stability",
        _eta_limits("position", 0.5, 0.5),
        _eta_limits("position", 1.5, 1.5),
    ),
    "stability.fig8_literal": (
        "stability",
        _set("fig8_eta_0_5_literal_diverges.after", True),
        _set("fig8_eta_0_5_literal_diverges", {"before": False, "after": False}),
    ),
    "stability.wider_stated": (
        "stability",
        _set("wider.stated_ki", 1.05),
        _set("wider.stated_ki", 150.0),
    ),
    "stability.wider_sampled": (
        "stability",
        _set("wider.iaac_ki", 78.0),
        _set("wider.iaac_ki", 1000.0),
    ),
    "saturation.approach_speed": (
        "saturation",
        _set("runs.saturated.max_approach_speed", lambda x: 2 * x),
        _set("runs.saturated.max_approach_speed", 0.01),
    ),
    "section4.band": (
        "section4",
        _set("runs.iaac_noise_filtered.true.sinusoid_band", 0.2),
        _set("runs.iaac_noise_filtered.true.sinusoid_band", 0.05),
    ),
    "section4.band_offline": (
        "section4",
        _set("offline_fir.phases.sinusoid_band", 0.2),
        _set("offline_fir.phases.sinusoid_band", 0.05),
    ),
    "section4.band_clean": (
        "section4",
        _set("runs.iaac_clean.true.sinusoid_band", 0.2),
        _set("runs.iaac_clean.true.sinusoid_band", 0.05),
    ),
    "section4.prediction": (
        "section4",
        _set("prediction.iaac", lambda x: 1.5 * x),
        _set("prediction.iaac", lambda x: x),
    ),
    "section4.no_steady_error": (
        "section4",
        _set("runs.iaac_clean.true.fixed_band", 0.01),
        _set("runs.iaac_clean.true.fixed_band", 1e-4),
    ),
    "section4.recovery": (
        "section4",
        _set("runs.iaac_clean.true.recovery_settling_to_paper_band", None),
        _set("runs.iaac_clean.true.recovery_settling_to_paper_band", 0.1),
    ),
    "section4.traditional_slow": (
        "section4",
        _set("runs.traditional_continuous_clean.true.sinusoid_band", 0.06),
        _set("runs.traditional_continuous_clean.true.sinusoid_band", 1.0),
    ),
    "section4.filter_restores": (
        "section4",
        _set("offline_fir.rms_estimate_vs_contact", 1.0),
        _set("offline_fir.rms_estimate_vs_contact", 0.01),
    ),
    "section4.filter_improves": (
        "section4",
        _set("runs.iaac_noise_filtered.true.sinusoid_band", 0.2),
        _set("runs.iaac_noise_filtered.true.sinusoid_band", 0.05),
    ),
    "section4.fir_in_loop": (
        "section4",
        _each("filters", "iaac_pole_radius", 1.01),
        _both(
            _each("filters", "iaac_pole_radius", 0.99),
            _set("runs.iaac_noise_fir31.true.sinusoid_band", 0.5),
        ),
    ),
    "section4.frequency_better": ("section4", _sweep(lambda i: 1.5), _sweep(lambda i: 3.0)),
    "section4.frequency_grows": ("section4", _sweep(lambda i: 6.0 - i), _sweep(lambda i: 2.0 + i)),
    **{
        f"section5.{name}": ("section5", _set(f"{path}.max_abs", 1.0), _set(f"{path}.max_abs", 0.1))
        for name, path in (
            ("fixed_point", "fixed_point.bands.tracking.filtered"),
            ("curved_surface", "curved_surface.bands.move.filtered"),
            ("curved_surface_hold", "curved_surface.bands.hold.filtered"),
            ("fixed_point_offline", "offline_fir.fixed_point.filtered"),
            ("curved_surface_offline", "offline_fir.curved_surface.filtered"),
        )
    },
    "section5.prediction": (
        "section5",
        _set("fine_encoder.fixed_point.contact.max_abs", lambda x: 2 * x),
        _set("fine_encoder.fixed_point.contact.max_abs", lambda x: x),
    ),
    "accuracy.discretization": (
        "accuracy",
        _each("discretization.rows", "euler", 1e-9),
        _each("discretization.rows", "euler", lambda x: x),
    ),
    "accuracy.float64_drift.open_loop": (
        "accuracy",
        _set("cases.open_loop.direct", [1e-6]),
        lambda r: r["cases"]["open_loop"].update(direct=list(r["cases"]["open_loop"]["cascade"])),
    ),
    "accuracy.float64_drift.closed_loop": (
        "accuracy",
        _set("cases.closed_loop.direct", [1e-6]),
        _set("cases.closed_loop.direct", [1e-13]),
    ),
}

PART_OF = dict(PARTS)


def test_every_row_has_its_turning_cases(quick: dict[str, Any]) -> None:
    assert set(TURN) == {c["id"] for c in quick["results"]["claims"]}


def _verdict_after(quick: dict[str, Any], cid: str, mutate: Mutation) -> bool:
    part, _, _ = TURN[cid]
    r = copy.deepcopy(quick["results"][part])
    mutate(r)
    (row,) = [c for c in PART_OF[part].claims(r) if c.id == cid]
    return row.holds


@pytest.mark.parametrize("cid", sorted(TURN))
def test_every_row_reports_does_not_hold_for_a_false_case(quick: dict[str, Any], cid: str) -> None:
    assert _verdict_after(quick, cid, TURN[cid][1]) is False


@pytest.mark.parametrize("cid", sorted(TURN))
def test_every_row_reports_holds_for_a_true_case(quick: dict[str, Any], cid: str) -> None:
    assert _verdict_after(quick, cid, TURN[cid][2]) is True


# --- the rows, as the paper means them ----------------------------------------------------------


def test_rise_times_are_not_rounded_and_m_does_not_slow_the_rise(quick: dict[str, Any]) -> None:
    cases = quick["results"]["fig5"]["cases"]["m"]
    rise = [c["continuous"]["rise_time"] * 1e3 for c in cases]
    # (17)'s rise times, to 0.01 ms: not monotone below m ≈ 1
    assert rise == pytest.approx([13.457, 11.480, 11.193, 12.724, 15.698], abs=0.01)
    # the sampled loop's are interpolated between samples, not whole milliseconds
    assert any(
        abs(c["discrete"]["rise_time"] * 1e3 - round(c["discrete"]["rise_time"] * 1e3)) > 0.05
        for c in cases
    )
    row = claim(quick["results"], "fig5.m.rise_time")
    assert row["models"] == {"(17)": False, "the sampled loop": False, "the simulation": False}
    assert claim(quick["results"], "fig5.m.half_time")["holds"] is True


def test_b_overshoot_fails_in_17_and_says_so(quick: dict[str, Any]) -> None:
    cases = quick["results"]["fig5"]["cases"]["b"]
    os17 = [c["continuous"]["overshoot"] for c in cases]
    assert os17[-2] == pytest.approx(1.724, abs=0.01) and os17[-1] == pytest.approx(2.725, abs=0.01)
    assert (
        "holds in the sampled loop, the simulation, not in (17)"
        in claim(quick["results"], "fig5.b.overshoot")["verdict"]
    )


def test_k_zero_rises_fastest_settles_slowest_and_rejects_a_ramp(quick: dict[str, Any]) -> None:
    f = quick["results"]["fig5"]
    k0, k1000 = f["cases"]["k"][0]["continuous"], f["cases"]["k"][2]["continuous"]
    assert k0["settling_time"] == pytest.approx(0.1357, abs=5e-4)
    assert k1000["settling_time"] == pytest.approx(0.0359, abs=5e-4)
    assert k0["rise_time"] < k1000["rise_time"]
    for c in f["ramp"]["cases"]:
        assert c["simulated"] == pytest.approx(c["predicted"], rel=0.02, abs=1e-4)


def test_the_ki_of_least_iae_is_the_papers_5_at_the_fig5_gains(quick: dict[str, Any]) -> None:
    kr = quick["results"]["fig5"]["ki_range"]
    (s,) = [x for x in kr["sets"] if x["key"] == "fig5"]
    best = kr["grid"][int(np.argmin(s["iae_continuous"]))]
    assert 4.0 < best < 6.0
    (s,) = [x for x in kr["sets"] if x["key"] == "section45"]
    assert kr["grid"][int(np.argmin(s["iae_continuous"]))] > 20.0


def test_the_fir_in_the_loop_allows_ki_up_to_about_4(quick: dict[str, Any]) -> None:
    s4 = quick["results"]["section4"]
    fir = next(f for f in s4["filters"] if f["filter"] == "FIR 31 taps 20 Hz")
    assert fir["ki_bound"] == pytest.approx(4.05, abs=0.01)
    assert fir["ki_bound_pure_delay"] == 0.0  # the pure-delay model: far too pessimistic
    taps = list(iaac.FirFilter(20.0, 1000.0, 31).taps)
    assert analysis.discrete_filtered_pole_radius(
        1.0, 300.0, 0.0, 1.0, 27_000.0, 1e-3, taps=taps
    ) == pytest.approx(0.99899, abs=1e-5)
    # with ki = 1 the FIR loop converges: its error is the surface's A b ω²/ki plus noise
    runs = s4["runs"]
    assert runs["iaac_fir31_ki1"]["true"]["sinusoid_band"] < 2.0
    assert runs["iaac_noise_fir31"]["true"]["sinusoid_band"] > 5.0
    text = report_text(quick)
    assert "leave no stable ki at all" not in text and "delay=16) = 0" not in text


def test_eta_limits_depend_on_the_discretization(quick: dict[str, Any]) -> None:
    eta = {(e["form"], e["ke"], e["update"]): e for e in quick["results"]["stability"]["eta"]}
    v = eta[("velocity", 27_000.0, "before")]
    assert v["limit"]["tustin"] == pytest.approx(0.078, abs=0.001)
    assert v["limit"]["euler"] == pytest.approx(0.176, abs=0.001)
    assert v["limit"]["tustin"] < v["stated_bound"] < v["limit"]["euler"]
    for e in eta.values():  # the linear Tustin limit lies in the simulated bracket
        lo, hi = e["simulated_bracket"]
        assert lo - 1e-3 <= e["limit"]["tustin"] <= hi + 1e-3


def test_eta_limit_of_the_euler_loop_by_hand() -> None:
    # The semi-implicit Euler admittance of the velocity form, simulated as a plain recursion
    # (one sample of measurement delay, Ω updated before its use): below its limit the force
    # error dies away, above it it grows, as its z-polynomial says.
    m, b, ke, dt = 0.4, 60.0, 27_000.0, 1e-3
    lim = stability.eta_limit(m, b, 0.0, ke, dt, "euler", "before")

    def late_error(eta: float) -> float:
        omega = v = x = 0.0
        errors = []
        for _ in range(20_000):
            ef = -ke * x - 1.0  # f − fd: f = ke (0 − x(n−1)), fd = 1 N
            omega -= eta * ef / b
            v += dt * (ef - b * omega - b * v) / m
            x += dt * v
            errors.append(abs(ef))
        return max(errors[-1000:])

    assert late_error(0.8 * lim) < 1e-6
    assert late_error(1.25 * lim) > 1.0


def test_the_filter_restores_the_signal_but_not_the_contact_force(quick: dict[str, Any]) -> None:
    runs = quick["results"]["section4"]["runs"]
    assert runs["iaac_noise_unfiltered"]["true"]["sinusoid_band"] == pytest.approx(0.131, abs=0.002)
    assert runs["iaac_noise_filtered"]["true"]["sinusoid_band"] == pytest.approx(0.152, abs=0.002)
    f = runs["iaac_noise_filtered"]
    assert f["rms_filtered_vs_contact"] < 0.5 * f["rms_measured_vs_contact"]


def test_the_surface_frequency_sweep_matches_18(quick: dict[str, Any]) -> None:
    for s in quick["results"]["section4"]["sweep"]:
        for law in ("iaac", "traditional"):
            assert s[law]["simulated"] == pytest.approx(s[law]["predicted"], rel=0.03)


def test_saturation_bounds_the_approach_speed(quick: dict[str, Any]) -> None:
    sa = quick["results"]["saturation"]
    bound = sa["u_max"] / sa["gains"]["b"]
    assert sa["runs"]["saturated"]["max_approach_speed"] == pytest.approx(bound, rel=1e-3)
    assert sa["runs"]["unsaturated"]["max_approach_speed"] > 2 * bound
    assert sa["runs"]["saturated"]["saturated_fraction"] > 0.3
    assert sa["runs"]["saturated"]["peak_force"] < sa["runs"]["unsaturated"]["peak_force"]


def test_tustin_is_second_order_and_the_iteration_first(quick: dict[str, Any]) -> None:
    rows = quick["results"]["accuracy"]["discretization"]["rows"]
    dts = [r["dt"] for r in rows]
    assert accuracy.order(dts, [r["direct"] for r in rows]) == pytest.approx(2.0, abs=0.1)
    assert accuracy.order(dts, [r["euler"] for r in rows]) == pytest.approx(1.0, abs=0.05)
    one_ms = rows[0]
    assert one_ms["dt"] == 1e-3
    assert 1e-5 < one_ms["direct"] < 2e-5 and 1.5e-3 < one_ms["euler"] < 3e-3


def test_the_exact_response_is_exact() -> None:
    # the ODE yardstick of the discretization row against the closed form from residues
    import scipy.signal

    w = 2 * math.pi * accuracy.INPUT_HZ
    t = np.linspace(0.0, 1.0, 1001)
    r, p, _ = scipy.signal.residue(
        np.polymul([1.0, 20.0], [w]), np.polymul([1.0, 300.0, 0.0, 0.0], [1.0, 0.0, w * w])
    )
    # poles: 0 (double), ±jω, −300
    order0 = [i for i, x in enumerate(p) if abs(x) < 1e-9]
    closed = np.zeros_like(t, dtype=complex)
    for i, pole in enumerate(p):
        power = order0.index(i) if i in order0 else 0
        closed += r[i] * t**power * np.exp(pole * t)
    np.testing.assert_allclose(accuracy.exact(t), closed.real, atol=1e-14)


def test_drift_of_14_stays_a_finding_of_its_own(quick: dict[str, Any]) -> None:
    acc = quick["results"]["accuracy"]
    direct = acc["cases"]["open_loop"]["direct"]
    assert direct[-1] > 1e-8 and direct == sorted(direct)
    for case in acc["cases"].values():
        assert max(case["cascade"]) <= 1e-10
        assert max(case["reference_cross"]) < 1e-15
    row = claim(quick["results"], "accuracy.float64_drift.open_loop")
    assert "rounding drift" in row["reading"]


def test_no_steady_state_error(quick: dict[str, Any]) -> None:
    for cases in quick["results"]["fig5"]["cases"].values():
        for c in cases:
            assert abs(c["simulated"]["steady_state_error"]) < 1e-3


def test_routh_bound_value(quick: dict[str, Any]) -> None:
    st = quick["results"]["stability"]
    for c in st["curves"]:
        assert c["delay0_at_27000"] == pytest.approx(c["routh_at_27000"], rel=1e-6)
        for ys in c["discrete"].values():
            assert all(y < r for y, r in zip(ys, c["routh"], strict=True))


def test_literal_eta_0_5_diverges(quick: dict[str, Any]) -> None:
    st = quick["results"]["stability"]
    assert st["fig8_eta_0_5_literal_diverges"] == {"before": True, "after": True}
    run = quick["results"]["section4"]["runs"]["traditional_literal_clean"]
    assert run["first_time_error_over_10x_force"] is not None


def test_eta_bisection_brackets_the_boundary() -> None:
    lo, hi = stability.largest_stable_eta("velocity", 0.4, 60.0, 0.0, 27_000.0, "before", 6)
    law = lambda eta: iaac.AdaptiveVelocity(0.4, 60.0, eta, 1e-3, reading="literal")  # noqa: E731
    assert not stability.diverges(law(lo), 27_000.0)
    assert stability.diverges(law(hi), 27_000.0)
    assert hi - lo == pytest.approx(2.0**-6)


def test_simulation_matches_the_delayed_discrete_analysis(quick: dict[str, Any]) -> None:
    for cases in quick["results"]["fig5"]["cases"].values():
        for c in cases:
            for metric in ("overshoot", "rise_time", "half_time"):
                assert c["simulated"][metric] == pytest.approx(c["discrete"][metric], abs=1e-6)


def test_section4_band_matches_the_analytic_prediction(quick: dict[str, Any]) -> None:
    s4 = quick["results"]["section4"]
    clean = s4["runs"]["iaac_clean"]["true"]["sinusoid_band"]
    w = 2 * math.pi * section4.FREQUENCY_HZ
    approx = section4.AMPLITUDE * section4.IAAC["b"] * w * w / section4.IAAC["ki"]
    assert clean == pytest.approx(s4["prediction"]["iaac"], rel=0.02)
    assert s4["prediction"]["iaac"] == pytest.approx(approx, rel=0.01)


# --- helpers -------------------------------------------------------------------------------------


def test_trend() -> None:
    assert trend([1.0, 2.0, 2.0, 3.0], increasing=True, rtol=1e-3)
    assert not trend([1.0, 3.0, 2.0], increasing=True, rtol=1e-3)
    assert trend([3.0, 2.0, 1.0], increasing=False, rtol=1e-3)
    assert not trend([1.0, 1.0], increasing=True, rtol=1e-3)
    assert not trend([1.0, math.nan, 2.0], increasing=True, rtol=1e-3)
    assert not trend([1.0, None, 2.0], increasing=True, rtol=1e-3)
    # a reversal within the tolerance is none, one beyond it is one
    assert trend([1.0, 2.0, 1.999, 3.0], increasing=True, rtol=1e-3)
    assert not trend([1.0, 2.0, 1.99, 3.0], increasing=True, rtol=1e-3)


def test_step_shape_interpolates_between_samples() -> None:
    # y = t on a 1 ms grid: 10 % at 0.1, 90 % at 0.9 — found between the samples
    t = np.arange(0.0, 2.0, 1e-3) + 0.25e-3
    y = np.clip(t, 0.0, 1.0)
    s = step_shape(t, y)
    assert s["rise_time"] == pytest.approx(0.8, abs=1e-12)
    assert s["half_time"] == pytest.approx(0.5, abs=1e-12)
    assert s["overshoot"] == 0.0
    assert s["settling_time"] == pytest.approx(0.98, abs=1e-12)


def test_continuous_step_from_residues_is_python_controls() -> None:
    import control

    g = analysis.force_tf(1.0, 200.0, 1000.0, 5.0, 27_000.0)
    t = np.linspace(0.0, 0.5, 5001)
    np.testing.assert_allclose(
        continuous_step(g.num[0][0], g.den[0][0], t),
        control.step_response(g, T=t).outputs,
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="repeated"):
        continuous_step([1.0], [1.0, 2.0, 1.0], t)


def test_jsonable() -> None:
    data = {
        "a": np.float64(math.nan),
        "b": (1, np.int64(2)),
        "c": np.array([1.5, math.inf]),
        "d": np.bool_(True),
    }
    assert report.jsonable(data) == {"a": None, "b": [1, 2], "c": [1.5, None], "d": True}


def test_part_steps_match_their_advance_calls(tmp_path: Path) -> None:
    # the cheap parts, run directly: each calls advance exactly steps(quick) times (the
    # others, and the sum, in test_progress_bar_reaches_its_total)
    for mod in (saturation, section4, accuracy):
        calls: list[str] = []
        mod.run(tmp_path, True, calls.append)
        assert len(calls) == mod.steps(True), mod.__name__
    assert [key for key, _ in PARTS] == [
        "fig5",
        "stability",
        "saturation",
        "section4",
        "section5",
        "accuracy",
        "guard",
    ]


def test_the_guard_rows_with_and_without(quick: dict[str, Any]) -> None:
    g = quick["results"]["guard"]
    assert g["figures"] == ["guard.png"]
    assert "force over its limit" in g["without"]["stop"]["message"]
    # With the guard: no force-limit stop, the peak force far below the limit.
    assert "force over its limit" not in g["with"]["stop"]["message"], g["with"]["stop"]
    assert g["with"]["peak_force_n"] < 25.0
    assert g["with"]["guard_events"] and g["with"]["final_ki"] < g["gains"]["ki"]
    assert abs(g["with"]["ke_estimate"] - g["surface_ke"]) <= 0.1 * g["surface_ke"]
    report_md = (quick["out"] / "report.md").read_text()
    assert "## 9. An unknown stiffness: the gain guard" in report_md
    assert "IAAC with the guard" in report_md and "IAAC without the guard" in report_md


BAND = {"max_abs", "rms", "mean", "samples"}


def test_section5_schema(quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    assert s5["gains"] == {
        "m": 1.0,
        "b": 300.0,
        "k": 0.0,
        "ki": 5.0,
        "u_max": 50.0,
        "realization": "cascade",
    }
    assert s5["fir"]["kind"] == "fir" and s5["fir"]["group_delay_samples"] == 7.0
    assert s5["fir"]["loop_delay_samples"] == 8
    assert s5["fixed_point"]["setup"]["periods"] == section5.PERIODS_QUICK
    for key, phases in (
        ("fixed_point", ("transient", "tracking")),
        ("curved_surface", ("loading", "hold", "move")),
    ):
        exp = s5[key]
        assert tuple(exp["bands"]) == phases
        for phase in phases:
            assert set(exp["bands"][phase]) == {"filtered", "unfiltered", "contact"}
            for sig in exp["bands"][phase].values():
                assert set(sig) == BAND and sig["samples"] > 500
                assert sig["max_abs"] > 0.0 and 0.0 < sig["rms"] <= sig["max_abs"]
        # both runs (noise on and off) ran the task to its end
        assert all(st["kind"] == "completed" for st in exp["stops"].values())
    assert s5["figures"] == ["fig10.png", "fig12.png", "fig13.png", "section5_path.png"]
    assert (s5["fixed_point"]["figure"], s5["curved_surface"]["figure"]) == (
        "fig10.png",
        "fig13.png",
    )


def test_section5_runs_the_paper_setups(quick: dict[str, Any]) -> None:
    s5 = quick["results"]["section5"]
    fx, cs = s5["fixed_point"], s5["curved_surface"]
    # the tracked part of the hold: the periods after the transient, at 1 kHz
    n = fx["bands"]["tracking"]["filtered"]["samples"]
    assert n == pytest.approx((section5.PERIODS_QUICK / 0.2 - section5.TRANSIENT_S) * 1e3, abs=2)
    assert cs["setup"]["phases"] == ["approach", "hold", "move"]
    assert cs["setup"]["move_mm"] == pytest.approx(100.0, abs=0.01)
    assert cs["bands"]["move"]["filtered"]["samples"] > 9000
    # the law follows the unknown dip: ex spans its 5 mm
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
    for cid in (
        "section5.fixed_point",
        "section5.curved_surface",
        "section5.curved_surface_hold",
        "section5.fixed_point_offline",
        "section5.curved_surface_offline",
    ):
        assert claim(quick["results"], cid)["holds"] is True
    # the initial transients (contact at 1 N meeting fd) are outside the band, and said so;
    # they are over well within the window left out of the fixed-point band
    assert fx["transient"]["filtered"]["max_abs"] > section5.PAPER_BAND
    assert cs["loading"]["filtered"]["max_abs"] > section5.PAPER_BAND
    assert 0.0 < s5["fixed_point"]["settling_s"] < section5.TRANSIENT_S
    assert 0.0 < s5["curved_surface"]["settling_s"] < section5.LOADING_S


def test_section5_noise_free_error_is_the_loop_plus_the_encoder_quantum(
    quick: dict[str, Any],
) -> None:
    s5 = quick["results"]["section5"]
    qu = s5["position_quantum"]
    # the drives' 2^19 counts per revolution, seen in the measured joints
    assert qu["counts_per_rev"] == pytest.approx(2.0**19, rel=1e-6)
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
    assert claim(quick["results"], "section5.prediction")["models"]["the drives' encoders"]
    # The law acts on the filtered force: the contact force leads fd by the FIR's delay, which
    # (17) leaves out; the sampled loop with the filter predicts about twice (17)'s error.
    assert 1.8 < pf / s5["fixed_point"]["prediction"]["continuous_17_max_abs"] < 2.6


def test_section5_on_fine_encoders_the_noise_free_error_is_the_predicted_one(
    quick: dict[str, Any],
) -> None:
    s5 = quick["results"]["section5"]
    fine = s5["fine_encoder"]
    # the engine read the emulated drives' 0x608F: the measured joints step by 2^-24 turns
    assert fine["counts_per_rev"] == pytest.approx(2.0**24, rel=1e-6)
    assert fine["force_quantum_n"] == pytest.approx(
        s5["position_quantum"]["force_n"] / 32, rel=0.05
    )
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
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # A force limit just above the fixed point's 20 N peak of fd (a lower one is refused by the
    # configuration): the measured force, noise and tracking error on top, crosses it and the
    # engine stops the run by a fault. The command says which run and why, writes no report and
    # exits 3.
    real = section5.fixed_point_config

    def limited(periods: int, noise: float, in_loop_filter: bool = True) -> config.Config:
        c = real(periods, noise, in_loop_filter)
        return c.with_changes({"safety": {"force_limit": [50.0, 50.0, 20.2, 5.0, 5.0, 5.0]}})

    monkeypatch.setattr(section5, "fixed_point_config", limited)
    with pytest.raises(EngineError, match=r"the fixed-point run stopped before its end \(safety"):
        section5.run(tmp_path, True)
    # the command, with only this part to run (the others are long and not concerned)
    monkeypatch.setattr(iaac.tools.reproduce, "PARTS", (("section5", section5),))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--out", str(tmp_path / "r"), "--quick"]) == 3
    assert "the fixed-point run stopped before its end" in err.getvalue()
    assert not (tmp_path / "r" / "report.md").exists()


def test_the_fixed_point_force_reads_as_the_paper_in_the_sensor_frame() -> None:
    # The paper's fd = −10 + 10 cos(0.4πt) is a sensor-frame value (pressing < 0): the emulated
    # sensor reads the negated task-frame force, so the raw z reading follows the paper's fd.
    r = section5.run_engine(section5.without_noise(section5.fixed_point_config(1, 0.2)), "test")
    assert r.config.bus.emulator.sensor.force_noise == 0.0
    a, b = r.phase(1)
    s = (r.t >= a + section5.TRANSIENT_S) & (r.t < b)
    tt = r.t[s] - a
    paper = -10.0 + 10.0 * np.cos(0.4 * math.pi * tt)
    raw = r.samples["wrench_raw"][s, 2] - r.bias[2]
    assert np.max(np.abs(raw - paper)) < section5.PAPER_BAND
    np.testing.assert_allclose(r.samples["fd"][s, 2], -paper, atol=1e-9)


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


@pytest.mark.parametrize(
    "bad",
    [
        {"checkpoints": []},
        {"checkpoints": [2.0, 1.0]},
        {"checkpoints": [math.nan]},
        {"checkpoints": [1.0], "noise": -1.0},
        {"checkpoints": [1.0], "ke": 0.0},
        {"checkpoints": [1.0], "fd": math.inf},
        {"checkpoints": [1.0], "m": 0.0},
    ],
)
def test_accuracy_drift_rejects_bad_input(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        iaac._core.accuracy_drift(**{**SECTION4, **bad})
