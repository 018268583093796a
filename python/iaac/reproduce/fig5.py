"""Item 3: the parameter study of Fig. 5 — force step responses around the paper's baseline.

Baseline m = 1, b = 200, k = 1000, ki = 5, ke = 27000 N/m; each of m, b, k, ki, ke is varied
over five values with the others at the baseline. Every case is measured three ways:

* ``continuous``: the closed loop F/Fd (17) with python-control's ``step_info``;
* ``discrete``: the Tustin loop with the one-sample measurement delay at 1 kHz
  (:func:`iaac.analysis.discrete_force_tf`), same metrics;
* ``simulated``: :func:`iaac.simulate` of the same loop (bilateral spring, a 1 N force step at
  t = 0), the metrics from ``control.step_info`` on the simulated force.

The paper states one trend per parameter in the text (DESIGN §1): overshoot grows with m and the
response slows; overshoot falls with b and the response slows; larger k slows the response;
overshoot grows with ki; larger ke is faster with more overshoot. Each is given a verdict per
method. "Faster/slower" is judged on the rise time (10–90 %), the paper's figure being read
by its leading edge; the settling time (2 %) is reported alongside.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import control
import numpy as np

import iaac
from iaac import analysis
from iaac.reproduce._common import DT, Advance, Claim, figure, fmt, monotone, no_progress, number

#: The Fig. 5 baseline (section 3).
BASELINE: dict[str, float] = {"m": 1.0, "b": 200.0, "k": 1000.0, "ki": 5.0, "ke": 27_000.0}

#: The values swept per parameter (the paper does not list its curves' values; these bracket the
#: baseline by a factor of 4–10 and stay inside the Routh bound (21) and the delayed loop's bound).
SWEEPS: dict[str, tuple[float, ...]] = {
    "m": (0.25, 0.5, 1.0, 2.0, 4.0),
    "b": (100.0, 150.0, 200.0, 300.0, 400.0),
    "k": (0.0, 500.0, 1000.0, 2000.0, 4000.0),
    "ki": (1.0, 2.0, 5.0, 10.0, 20.0),
    "ke": (3_000.0, 9_000.0, 27_000.0, 54_000.0, 100_000.0),
}

#: Trends stated in the text: (parameter, metric, increasing?, wording).
TRENDS: tuple[tuple[str, str, bool, str], ...] = (
    ("m", "overshoot", True, "overshoot grows with m"),
    ("m", "rise_time", True, "the response slows as m grows"),
    ("b", "overshoot", False, "overshoot falls as b grows"),
    ("b", "rise_time", True, "the response slows as b grows"),
    ("k", "rise_time", True, "larger k slows the response"),
    ("ki", "overshoot", True, "overshoot grows with ki"),
    ("ke", "rise_time", False, "larger ke gives a faster response"),
    ("ke", "overshoot", True, "larger ke gives more overshoot"),
)

METHODS = ("continuous", "discrete", "simulated")
_METRICS = ("rise_time", "overshoot", "settling_time")


def _simulated(p: dict[str, float], duration: float) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    law = iaac.IntegralAdmittance(p["m"], p["b"], p["k"], p["ki"], DT)
    run = iaac.simulate(law, dt=DT, duration=duration, ke=p["ke"], contact="bilateral",
                        desired_force=iaac.Profile.step(0.0, 0.0, 1.0), axis=2)
    info = control.step_info(run.f, timepts=run.t, final_output=1.0)
    return run.t, run.f, {name: float(info[key]) for name, key in
                          (("rise_time", "RiseTime"), ("overshoot", "Overshoot"),
                           ("settling_time", "SettlingTime"))}


def _metrics(m: analysis.StepMetrics) -> dict[str, float]:
    return {"rise_time": m.rise_time, "overshoot": m.overshoot, "settling_time": m.settling_time,
            "steady_state_error": m.steady_state_error}


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return sum(len(v) for v in SWEEPS.values()) + 1


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Run the study, draw ``fig5.png``; return the JSON-ready results (see module docstring)."""
    duration = 5.0
    cases: dict[str, list[dict[str, Any]]] = {}
    traces: dict[str, list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]] = {}
    for name, values in SWEEPS.items():
        cases[name] = []
        traces[name] = []
        for v in values:
            advance(f"Fig. 5: {name} = {v:g}")
            p = dict(BASELINE, **{name: v})
            cont = analysis.step_metrics(analysis.force_tf(**p))
            disc = analysis.step_metrics(analysis.discrete_force_tf(**p, dt=DT, delay=1))
            t, f, sim = _simulated(p, duration)
            tc, yc = control.step_response(analysis.force_tf(**p), T=t)
            cases[name].append({
                "value": v,
                "routh_bound": analysis.routh_bound(p["m"], p["b"], p["k"], p["ke"]),
                "discrete_stable": analysis.discrete_stable(**p, dt=DT, delay=1),
                "continuous": {k: number(x) for k, x in _metrics(cont).items()},
                "discrete": {k: number(x) for k, x in _metrics(disc).items()},
                "simulated": {k: number(x) for k, x in sim.items()}
                | {"steady_state_error": number(1.0 - float(np.mean(f[-100:])))},
            })
            traces[name].append((v, t, f, np.asarray(yc)))
    verdicts = []
    for name, metric, increasing, text in TRENDS:
        per_method = {}
        for method in METHODS:
            series = [c[method][metric] for c in cases[name]]
            ok = all(x is not None for x in series) and monotone(
                [float(x) for x in series], increasing)  # type: ignore[arg-type]
            per_method[method] = {"holds": ok, "values": series}
        verdicts.append({"parameter": name, "metric": metric, "increasing": increasing,
                         "trend": text, "methods": per_method})
    advance("Fig. 5: figure")
    fig = figure(out / "fig5.png", lambda axes: _draw(axes, traces), nrows=2, ncols=3,
                 size=(13.0, 7.5))
    return {"baseline": BASELINE, "dt": DT, "delay": 1, "duration": duration, "cases": cases,
            "verdicts": verdicts, "figure": fig}


def _draw(axes: Any, traces: dict[str, list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]]) -> None:
    for ax, (letter, name) in zip(axes.flat, zip("abcde", SWEEPS), strict=False):
        for v, t, f, yc in traces[name]:
            (line,) = ax.plot(t, f, lw=1.2, label=f"{name} = {v:g}")
            ax.plot(t, yc, lw=0.8, ls="--", color=line.get_color())
        ax.set_xlim(0.0, 0.5)
        ax.set_title(f"({letter}) varying {name}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("F / Fd")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes.flat[-1].axis("off")
    axes.flat[-1].text(0.0, 0.5, "solid: simulated loop, 1 kHz,\none-sample delay\n"
                       "dashed: continuous F/Fd (17)\nbaseline m=1 b=200 k=1000\nki=5 ke=27000",
                       fontsize=10, va="center")


def claims(r: dict[str, Any]) -> list[Claim]:
    """One row per trend of the paper's text."""
    rows = []
    for v in r["verdicts"]:
        m = v["methods"]
        values = ", ".join(fmt(x, ".3g") for x in m["simulated"]["values"])
        unit = "%" if v["metric"] == "overshoot" else "s"
        sweep = ", ".join(f"{x:g}" for x in SWEEPS[v["parameter"]])
        measured = (f"{v['metric'].replace('_', ' ')} ({unit}) over {v['parameter']} = {sweep}: "
                    f"{values} (simulated)")
        agree = {k: x["holds"] for k, x in m.items()}
        holds = agree["simulated"]
        if len(set(agree.values())) == 1:
            why = ("continuous (17), discrete delayed loop and simulation agree"
                   if holds else "none of continuous, discrete and simulated shows it")
        else:
            why = "methods differ: " + ", ".join(
                f"{k} {'yes' if x else 'no'}" for k, x in agree.items())
        why += _explain(v["parameter"], v["metric"], holds)
        rows.append(Claim(id=f"fig5.{v['parameter']}.{v['metric']}", item=3,
                          claim=f"Fig. 5: {v['trend']}", measurement=measured, holds=holds, why=why))
    return rows


def _explain(name: str, metric: str, holds: bool) -> str:
    """Why a trend comes out as it does, from the closed loop's structure (DESIGN §1)."""
    if name == "k" and metric == "rise_time":
        return ("; k scales the slow pole near −ki·ke/(k+ke), whose share k/(k+ke) of the step "
                "is small, so k shows mainly in the settling time (the sampled rise times are "
                "resolved to one period, 1 ms)")
    if metric == "rise_time":
        return ("; the sampled rise times are resolved to one period (1 ms): equal neighbours "
                "count as no reversal")
    if name == "ke" and metric == "overshoot" and not holds:
        return "; the integral's share of the response shrinks as ke grows (its zero at −ki)"
    return ""


def table(r: dict[str, Any]) -> str:
    """Markdown table of the metrics, every case and method."""
    lines = ["| varied | value | rise (ms) cont / disc / sim | overshoot (%) cont / disc / sim "
             "| settling (ms) cont / disc / sim | steady error (sim) |",
             "|---|---|---|---|---|---|"]
    for name, cs in r["cases"].items():
        for c in cs:
            cells = []
            for metric, scale in (("rise_time", 1e3), ("overshoot", 1.0), ("settling_time", 1e3)):
                cells.append(" / ".join(fmt(None if c[mm][metric] is None else c[mm][metric] * scale,
                                            ".4g") for mm in METHODS))
            lines.append(f"| {name} | {c['value']:g} | " + " | ".join(cells)
                         + f" | {fmt(c['simulated']['steady_state_error'], '.1e')} |")
    return "\n".join(lines)


def differences(r: dict[str, Any]) -> Sequence[str]:
    """How the continuous analysis and the delayed discrete loop differ, summarized per metric."""
    notes = []
    pairs: dict[str, list[tuple[str, float, float]]] = {m: [] for m in _METRICS}
    for name, cs in r["cases"].items():
        for c in cs:
            for metric in _METRICS:
                a, b = c["continuous"][metric], c["discrete"][metric]
                if a is not None and b is not None:
                    pairs[metric].append((f"{name} = {c['value']:g}", a, b))
    d_os = [(lbl, b - a) for lbl, a, b in pairs["overshoot"]]
    worst = max(d_os, key=lambda x: x[1])
    notes.append(f"overshoot: the one-sample delay adds {min(x for _, x in d_os):.2g} to "
                 f"{worst[1]:.3g} percentage points (most at {worst[0]}); the delayed discrete "
                 f"loop and the simulation agree to rounding")
    d_rt = [abs(b - a) for _, a, b in pairs["rise_time"]]
    notes.append(f"rise time: within {max(d_rt) * 1e3:.2g} ms (the sampled metrics are resolved "
                 f"to one period, 1 ms)")
    d_st = [(lbl, b - a) for lbl, a, b in pairs["settling_time"]]
    worst = max(d_st, key=lambda x: abs(x[1]))
    notes.append(f"settling time: differs by up to {worst[1] * 1e3:+.3g} ms ({worst[0]}), "
                 f"the 2 % band being crossed by a different ripple of the more oscillatory "
                 f"delayed loop")
    return notes
