"""The parameter study of the paper's section 3 (Fig. 5), its advice on k and ki.

Baseline m = 1, b = 200, k = 1000, ki = 5, ke = 27000 N/m; each of m, b, k, ki, ke is varied
over five values with the others at the baseline. Every unit force step is measured in three
models:

* ``continuous``: the paper's closed loop F/Fd (17), its step response exact (from its
  residues) on a 50 µs grid;
* ``discrete``: the Tustin loop with the one-sample measurement delay at 1 kHz
  (:func:`iaac.analysis.discrete_force_tf`);
* ``simulated``: :func:`iaac.simulate` of the same loop (bilateral spring, a 1 N step at 0).

Metrics are read off the responses with their crossings interpolated between samples
(:func:`~iaac.tools.reproduce._common.step_shape`): rise time 10–90 %, half time (to 50 %),
overshoot, settling time 2 %. None is rounded to the sampling period, so that a trend is not
made or broken by rounding.

The paper's trends (section 3, Fig. 5) are tested per model. "Slows down / speeds up" has two
readings, each its own row: the rise time and the half time (the leading edge of the curves).
The advice "k = 0 … the dynamic response performance will be better" is read three ways (the
fastest rise, the shortest settling, and no force error on a surface moving at constant
speed), "ki from 1 to 10 is more appropriate" two ways (the ki of least IAE, the ki of
shortest settling), each at the Fig. 5 gains and at those of sections 4–5.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal

import iaac
from iaac import analysis
from iaac.tools.reproduce._common import (
    DT,
    STYLES,
    Advance,
    Claim,
    continuous_step,
    figure,
    fmt,
    legend_outside,
    no_progress,
    number,
    step_shape,
    trend,
)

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
UNITS = {"m": "kg", "b": "N s/m", "k": "N/m", "ki": "1/s", "ke": "N/m"}

#: The paper's trends: (parameter, metric, increasing?, the paper's words, how it is read).
TRENDS: tuple[tuple[str, str, bool, str, str], ...] = (
    (
        "m",
        "overshoot",
        True,
        "as the inertia parameter m increases, the overshoot increases",
        "the overshoot of the unit force step grows with m",
    ),
    (
        "m",
        "rise_time",
        True,
        "as the inertia parameter m increases, … the response slows down",
        "the rise time (10–90 %) grows with m",
    ),
    (
        "m",
        "half_time",
        True,
        "as the inertia parameter m increases, … the response slows down",
        "the half time (to 50 %: the curves' leading edge) grows with m",
    ),
    (
        "b",
        "overshoot",
        False,
        "as the damping parameter b increases, the overshoot decreases",
        "the overshoot falls as b grows",
    ),
    (
        "b",
        "rise_time",
        True,
        "as the damping parameter b increases, … the response slows down",
        "the rise time grows with b",
    ),
    (
        "b",
        "half_time",
        True,
        "as the damping parameter b increases, … the response slows down",
        "the half time grows with b",
    ),
    (
        "k",
        "rise_time",
        True,
        "as the admittance stiffness parameter k increases, the response speed will be slowed down",
        "the rise time grows with k",
    ),
    (
        "k",
        "half_time",
        True,
        "as the admittance stiffness parameter k increases, the response speed will be slowed down",
        "the half time grows with k",
    ),
    (
        "ki",
        "overshoot",
        True,
        "as the integral parameter ki increases, the overshoot increases obviously",
        "the overshoot grows with ki",
    ),
    (
        "ke",
        "rise_time",
        False,
        "as the equivalent stiffness increases, the system response speeds up",
        "the rise time falls as ke grows",
    ),
    (
        "ke",
        "half_time",
        False,
        "as the equivalent stiffness increases, the system response speeds up",
        "the half time falls as ke grows",
    ),
    (
        "ke",
        "overshoot",
        True,
        "as the equivalent stiffness increases, … the overshoot increases",
        "the overshoot grows with ke",
    ),
)

METHODS = ("continuous", "discrete", "simulated")
MODEL_NAMES = {"continuous": "(17)", "discrete": "the sampled loop", "simulated": "the simulation"}
METRICS = ("rise_time", "half_time", "overshoot", "settling_time")
#: A step against a trend smaller than this (relative to the largest value) is not a reversal.
TREND_RTOL = 1e-3
#: Grid of the exact continuous responses over their first second, s, and their length.
FINE_DT, DURATION = 5e-5, 5.0

#: "k = 0" on a moving surface: the surface's speed, m/s, and the duration of each run, s.
RAMP_SPEED, RAMP_SECONDS = 1e-3, 4.0
#: A steady force error up to this is none, N; measured and predicted errors agree within
#: this fraction.
NO_ERROR_N, RAMP_RTOL = 1e-3, 0.02

#: "ki from 1 to 10": the gain sets and the ki grid (log-spaced) the optimum is sought on.
KI_GAIN_SETS: tuple[tuple[str, str, float, float, float], ...] = (
    ("fig5", "Fig. 5 (m 1, b 200, k 1000)", 1.0, 200.0, 1000.0),
    ("section45", "sections 4–5 (m 1, b 300, k 0)", 1.0, 300.0, 0.0),
)
KI_GRID = tuple(float(x) for x in np.geomspace(0.3, 100.0, 49))
KI_RANGE = (1.0, 10.0)
#: IAE horizon, s (ten time constants of the slowest mode at the smallest ki).
KI_HORIZON = 40.0


def _sampled_step(p: dict[str, float], n: int) -> tuple[np.ndarray, np.ndarray]:
    """The unit step of the delayed Tustin loop at its samples (lfilter of its z-polynomials)."""
    d = analysis.discrete_force_tf(**p, dt=DT, delay=1)
    num, den = np.asarray(d.num[0][0], float), np.asarray(d.den[0][0], float)
    num = np.concatenate([np.zeros(den.size - num.size), num])
    return np.arange(n) * DT, scipy.signal.lfilter(num, den, np.ones(n))


def _exact_step(p: dict[str, float], t: np.ndarray) -> np.ndarray:
    g = analysis.force_tf(**p)
    return continuous_step(g.num[0][0], g.den[0][0], t)


def _simulated_step(p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    law = iaac.IntegralAdmittance(p["m"], p["b"], p["k"], p["ki"], DT)
    r = iaac.simulate(
        law,
        dt=DT,
        duration=DURATION,
        ke=p["ke"],
        contact="bilateral",
        desired_force=iaac.Profile.step(0.0, 0.0, 1.0),
        axis=2,
    )
    return r.t, r.f


def _shape(t: np.ndarray, y: np.ndarray) -> dict[str, float | None]:
    s = step_shape(t, y)
    s["steady_state_error"] = 1.0 - float(np.mean(y[-100:]))
    return {k: number(v) for k, v in s.items()}


def _case(p: dict[str, float]) -> tuple[dict[str, Any], tuple[np.ndarray, ...]]:
    # fine over the first second, where every metric of the sweep falls; coarse to the end
    tc = np.concatenate([np.arange(0.0, 1.0, FINE_DT), np.arange(1.0, DURATION, 1e-3)])
    yc = _exact_step(p, tc)
    td, yd = _sampled_step(p, round(DURATION / DT))
    ts, ys = _simulated_step(p)
    case = {
        "routh_bound": analysis.routh_bound(p["m"], p["b"], p["k"], p["ke"]),
        "discrete_stable": analysis.discrete_stable(**p, dt=DT, delay=1),
        "continuous": _shape(tc, yc),
        "discrete": _shape(td, yd),
        "simulated": _shape(ts, ys),
    }
    return case, (tc, yc, td, yd)


def _ramp_errors() -> list[dict[str, float]]:
    """Steady force error on a surface moving at :data:`RAMP_SPEED`, per k of the sweep."""
    rows = []
    for k in SWEEPS["k"]:
        p = dict(BASELINE, k=k)
        law = iaac.IntegralAdmittance(p["m"], p["b"], k, p["ki"], DT)
        r = iaac.simulate(
            law,
            dt=DT,
            duration=RAMP_SECONDS,
            ke=p["ke"],
            contact="bilateral",
            surface=iaac.Profile.ramp(0.0, 0.0, RAMP_SPEED),
            desired_force=iaac.Profile.step(0.0, 0.0, 1.0),
            axis=2,
        )
        # the final value of (18) for N = v t: v k / ki, whatever m, b and ke
        rows.append(
            {
                "k": k,
                "predicted": RAMP_SPEED * k / p["ki"],
                "simulated": float(np.mean((r.f - r.fd)[-500:])),
            }
        )
    return rows


def _iae_and_settling(m: float, b: float, k: float, ki: float) -> dict[str, float | None]:
    p = {"m": m, "b": b, "k": k, "ki": ki, "ke": BASELINE["ke"]}
    # fine where the fast modes live, coarse on the slow integrator mode
    tc = np.concatenate([np.arange(0.0, 0.5, 5e-5), np.arange(0.5, KI_HORIZON, 2e-3)])
    yc = _exact_step(p, tc)
    td, yd = _sampled_step(p, round(KI_HORIZON / DT))
    out: dict[str, float | None] = {}
    for name, t, y in (("continuous", tc, yc), ("discrete", td, yd)):
        out[f"iae_{name}"] = number(np.trapezoid(np.abs(1.0 - y), t))
        out[f"settling_{name}"] = step_shape(t, y)["settling_time"]
    return out


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return sum(len(v) for v in SWEEPS.values()) + 3


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Run the study and its k and ki readings; draw the three figures."""
    cases: dict[str, list[dict[str, Any]]] = {}
    traces: dict[str, list[tuple[float, tuple[np.ndarray, ...]]]] = {}
    for name, values in SWEEPS.items():
        cases[name], traces[name] = [], []
        for v in values:
            advance(f"Fig. 5: {name} = {v:g}")
            case, trace = _case(dict(BASELINE, **{name: v}))
            cases[name].append({"value": v, **case})
            traces[name].append((v, trace))
    advance("Fig. 5: k = 0 on a moving surface")
    ramp = _ramp_errors()
    advance("Fig. 5: ki from 1 to 10")
    ki_sets = []
    for key, label, m, b, k in KI_GAIN_SETS:
        per_ki = [_iae_and_settling(m, b, k, ki) for ki in KI_GRID]
        ki_sets.append(
            {
                "key": key,
                "label": label,
                "m": m,
                "b": b,
                "k": k,
                **{f: [row[f] for row in per_ki] for f in per_ki[0]},
            }
        )
    advance("Fig. 5: figures")
    figs = [
        figure(
            out / "fig5.png", lambda axes: _draw(axes, traces), nrows=5, ncols=2, size=(11.0, 15.0)
        ),
        figure(
            out / "fig5_k0.png",
            lambda axes: _draw_k0(axes, traces, ramp),
            ncols=2,
            size=(12.0, 4.2),
        ),
        figure(
            out / "fig5_ki.png", lambda axes: _draw_ki(axes, ki_sets), ncols=2, size=(12.0, 4.2)
        ),
    ]
    return {
        "baseline": BASELINE,
        "dt": DT,
        "delay": 1,
        "duration": DURATION,
        "fine_dt": FINE_DT,
        "trend_rtol": TREND_RTOL,
        "cases": cases,
        "ramp": {"speed_m_s": RAMP_SPEED, "seconds": RAMP_SECONDS, "cases": ramp},
        "ki_range": {
            "grid": list(KI_GRID),
            "range": list(KI_RANGE),
            "horizon_s": KI_HORIZON,
            "sets": ki_sets,
        },
        "figures": figs,
    }


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------


def _label(name: str, v: float) -> str:
    return f"{name} = {v:g} {UNITS[name]}"


def _draw(axes: Any, traces: dict[str, list[tuple[float, tuple[np.ndarray, ...]]]]) -> None:
    for row, (letter, name) in enumerate(zip("abcde", SWEEPS, strict=True)):
        for v, (tc, yc, td, yd), style in (
            (v, tr, s) for (v, tr), s in zip(traces[name], STYLES, strict=False)
        ):
            shown = tc < 0.4
            axes[row, 0].plot(
                tc[shown][::5] * 1e3, yc[shown][::5], lw=1.2, **style, label=_label(name, v)
            )
            axes[row, 1].plot(td[:400] * 1e3, yd[:400], lw=1.2, **style, label=_label(name, v))
        for col, model in enumerate(("(17), continuous", "sampled loop, 1 kHz, one-sample delay")):
            ax = axes[row, col]
            ax.set_xlim(0.0, 300.0)
            ax.set_title(f"({letter}) varying {name}: {model}", fontsize=10)
            ax.set_xlabel("time after the force step (ms)")
            ax.set_ylabel("F / Fd (force over its 1 N step)")
            ax.grid(alpha=0.3)
        legend_outside(axes[row, 1])


def _draw_k0(
    axes: Any,
    traces: dict[str, list[tuple[float, tuple[np.ndarray, ...]]]],
    ramp: list[dict[str, float]],
) -> None:
    ax = axes[0, 0]
    for (v, (tc, yc, _, _)), style in zip(traces["k"], STYLES, strict=False):
        if v in (0.0, 1000.0, 4000.0):
            shown = tc < 0.5
            ax.plot(tc[shown][::5] * 1e3, yc[shown][::5], lw=1.2, **style, label=_label("k", v))
    ax.axhspan(0.98, 1.02, color="grey", alpha=0.2, label="±2 % settling band")
    ax.set_xlim(0.0, 400.0)
    ax.set_ylim(0.0, 1.2)
    ax.set_title("(a) unit force step, (17)", fontsize=10)
    ax.set_xlabel("time after the force step (ms)")
    ax.set_ylabel("F / Fd")
    legend_outside(ax)
    ax = axes[0, 1]
    ks = [r["k"] for r in ramp]
    ax.plot(ks, [r["predicted"] * 1e3 for r in ramp], "k-", lw=1.0, label="v k / ki, from (18)")
    ax.plot(
        ks, [r["simulated"] * 1e3 for r in ramp], "o", color="C1", label="sampled loop, simulated"
    )
    ax.set_title(
        f"(b) steady force error, surface moving at {RAMP_SPEED * 1e3:g} mm/s", fontsize=10
    )
    ax.set_xlabel("k (N/m)")
    ax.set_ylabel("steady force error f − fd (mN)")
    legend_outside(ax)
    for ax in axes.flat:
        ax.grid(alpha=0.3)


def _draw_ki(axes: Any, sets: list[dict[str, Any]]) -> None:
    for ax, (metric, unit, scale) in zip(
        axes.flat,
        (("iae", "IAE ∫|F/Fd − 1| dt (ms)", 1e3), ("settling", "settling time, 2 % (ms)", 1e3)),
        strict=True,
    ):
        ax.axvspan(*KI_RANGE, color="grey", alpha=0.2, label="the paper's 1 to 10")
        for s, style in zip(sets, STYLES, strict=False):
            for model, lw, marker in (("continuous", 1.4, None), ("discrete", 0.8, ".")):
                ys = [np.nan if y is None else y * scale for y in s[f"{metric}_{model}"]]
                ax.loglog(
                    KI_GRID,
                    ys,
                    lw=lw,
                    marker=marker,
                    ms=3,
                    color=style["color"],
                    ls=style["ls"] if model == "continuous" else ":",
                    label=f"{s['label']}, {MODEL_NAMES[model]}",
                )
        ax.set_xlabel("ki (1/s)")
        ax.set_ylabel(unit)
        ax.set_title(f"({'ab'[metric == 'settling']}) unit force step, over ki", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[0, 1])


# --------------------------------------------------------------------------------------------------
# Claims: pure functions of the measured results
# --------------------------------------------------------------------------------------------------


def _series(r: dict[str, Any], name: str, method: str, metric: str) -> list[float | None]:
    return [c[method][metric] for c in r["cases"][name]]


def _values(xs: list[float | None], metric: str) -> str:
    scale, unit = (1.0, " %") if metric == "overshoot" else (1e3, " ms")
    return ", ".join(fmt(None if x is None else x * scale, ".4g") for x in xs) + unit


def trend_claims(r: dict[str, Any]) -> list[Claim]:
    """One row per trend of :data:`TRENDS`, its verdict per model."""
    rows = []
    for name, metric, increasing, quote, reading in TRENDS:
        models = {
            MODEL_NAMES[m]: trend(_series(r, name, m, metric), increasing, r["trend_rtol"])
            for m in METHODS
        }
        sweep = ", ".join(f"{c['value']:g}" for c in r["cases"][name])
        meas = "; ".join(
            f"{MODEL_NAMES[m]}: {_values(_series(r, name, m, metric), metric)}"
            for m in ("continuous", "discrete")
        )
        rows.append(
            Claim(
                id=f"fig5.{name}.{metric}",
                section=3,
                ref="§3, Fig. 5",
                claim=f"“{quote}”",
                reading=reading
                + (
                    " (the alternative reading of “slows/speeds up” has its own row)"
                    if metric != "overshoot"
                    else ""
                ),
                measurement=f"{name} = {sweep} {UNITS[name]}: {meas} (the simulation equals the "
                "sampled loop to rounding)",
                tolerance=f"every step in the stated direction; a step back under "
                f"{r['trend_rtol']:.1%} of the largest value ignored; crossings "
                f"interpolated between samples, never rounded to them",
                models=models,
                why=_why_trend(name, metric, models),
            )
        )
    return rows


def _why_trend(name: str, metric: str, models: dict[str, bool]) -> str:
    if name == "m" and metric == "rise_time":
        return (
            "a light mass makes the loop overdamped (real poles at m = 0.25 kg): its rise "
            "is slowed by the damping, so the rise time falls from m = 0.25 to 1 before it "
            "grows; the leading edge (half time) moves right all along"
        )
    if name == "b" and metric == "overshoot":
        return (
            "at b = 400 the fast pair is overdamped and the overshoot is the slow "
            "integrator mode's (the zero at −ki), which grows again with b in (17)"
        )
    if name == "k":
        return (
            "k moves the slow pole near −ki ke/(k + ke), whose share k/(k + ke) of the step "
            "is small: a small but steady effect on the rise"
        )
    return "" if all(models.values()) else "the models differ"


def k0_claims(r: dict[str, Any]) -> list[Claim]:
    """The three readings of "k = 0 gives a better dynamic response"."""
    quote = (
        "“in the constant force control, if the admittance stiffness parameter is set to "
        "k = 0, the dynamic response performance will be better”"
    )
    k0 = next(c for c in r["cases"]["k"] if c["value"] == 0.0)
    others = [c for c in r["cases"]["k"] if c["value"] > 0.0]
    rows = []
    for metric, reading in (
        (
            "rise_time",
            "k = 0 gives the shortest rise time of the k sweep "
            "(what “k slows the response” implies)",
        ),
        ("settling_time", "k = 0 gives the shortest settling time (2 %)"),
    ):
        models = {
            MODEL_NAMES[m]: (
                k0[m][metric] is not None
                and all(c[m][metric] is not None and k0[m][metric] < c[m][metric] for c in others)
            )
            for m in METHODS
        }
        rows.append(
            Claim(
                id=f"fig5.k0.{metric}",
                section=3,
                ref="§3",
                claim=quote,
                reading=reading,
                measurement="k = "
                + ", ".join(f"{c['value']:g}" for c in r["cases"]["k"])
                + " N/m: "
                + "; ".join(
                    f"{MODEL_NAMES[m]}: {_values(_series(r, 'k', m, metric), metric)}"
                    for m in ("continuous", "discrete")
                ),
                tolerance="strictly shorter than at every k > 0 of the sweep",
                models=models,
                why=(
                    "the slow mode near −ki ke/(k + ke) keeps a share k/(k + ke) of the step: at "
                    "k = 0 its zero at −ki no longer cancels it, and its tail crosses the 2 % band "
                    "late"
                    if metric == "settling_time"
                    else "every step of k slows the rise a little (rows above)"
                ),
            )
        )
    ramp = r["ramp"]["cases"]
    zero = next(c for c in ramp if c["k"] == 0.0)
    rest = [c for c in ramp if c["k"] > 0.0]
    models = {
        "(18), final value": zero["predicted"] <= NO_ERROR_N
        and all(c["predicted"] > NO_ERROR_N for c in rest),
        "the simulation": abs(zero["simulated"]) <= NO_ERROR_N
        and all(abs(c["simulated"]) > NO_ERROR_N for c in rest)
        and all(abs(c["simulated"] - c["predicted"]) <= RAMP_RTOL * c["predicted"] for c in rest),
    }
    rows.append(
        Claim(
            id="fig5.k0.ramp",
            section=3,
            ref="§3, (18)",
            claim=quote,
            reading="in constant force control on a surface moving at constant speed v, k = 0 is "
            "the only stiffness that leaves no steady force error (what makes k = 0 the "
            "choice for an unknown surface)",
            measurement=f"v = {r['ramp']['speed_m_s'] * 1e3:g} mm/s, Fig. 5 gains: steady error "
            + ", ".join(f"{c['simulated'] * 1e3:.3g} mN (k = {c['k']:g})" for c in ramp)
            + "; predicted v k/ki = "
            + ", ".join(f"{c['predicted'] * 1e3:.3g}" for c in ramp)
            + " mN",
            tolerance=f"|error| ≤ {NO_ERROR_N * 1e3:g} mN counts as none; simulated errors within "
            f"{RAMP_RTOL:.0%} of v k/ki",
            models=models,
            why="F/N (18) has the zeros s (m s² + b s + k): with k = 0 a double zero at s = 0, "
            "which rejects a ramp; with k > 0 the ramp leaves v k/ki",
        )
    )
    return rows


def ki_range_claims(r: dict[str, Any]) -> list[Claim]:
    """ "ki from 1 to 10 is more appropriate": the optimal ki on the grid, two criteria."""
    kr = r["ki_range"]
    grid, (lo, hi) = kr["grid"], kr["range"]
    rows = []
    for s in kr["sets"]:
        for metric, reading in (
            (
                "iae",
                "the ki of least IAE (∫|F/Fd − 1| dt, which weighs "
                "speed against overshoot) lies in [1, 10]",
            ),
            ("settling", "the ki of shortest settling time (2 %) lies in [1, 10]"),
        ):
            best = {}
            for model in ("continuous", "discrete"):
                ys = [np.inf if y is None else y for y in s[f"{metric}_{model}"]]
                best[model] = grid[int(np.argmin(ys))]
            rows.append(
                Claim(
                    id=f"fig5.ki_range.{metric}.{s['key']}",
                    section=3,
                    ref="§3",
                    claim="“Generally, 1 to 10 are more appropriate” (for ki)",
                    reading=f"{reading}, at the {s['label']} gains, ke = {BASELINE['ke']:g} N/m",
                    measurement="best ki: "
                    + ", ".join(f"{MODEL_NAMES[m]} {best[m]:.3g} 1/s" for m in best),
                    tolerance=f"on {len(grid)} log-spaced ki from {grid[0]:g} to {grid[-1]:g} 1/s "
                    f"(neighbours {grid[1] / grid[0] - 1:.0%} apart)",
                    models={MODEL_NAMES[m]: lo <= best[m] <= hi for m in best},
                    why=(
                        "small ki leaves a slow integrator tail, large ki overshoots; where the "
                        "balance falls depends on the gains: with k = 0 and b = 300 the tail has "
                        "no share k/(k + ke) to close and a larger ki pays"
                    ),
                )
            )
    return rows


def claims(r: dict[str, Any]) -> list[Claim]:
    """Every row of the parameter study."""
    return trend_claims(r) + k0_claims(r) + ki_range_claims(r)


def table(r: dict[str, Any]) -> str:
    """Markdown table of the metrics, every case and model."""
    lines = [
        "| varied | value | rise (ms) (17) / sampled / sim | half time (ms) | "
        "overshoot (%) | settling (ms) | steady error (sim) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, cs in r["cases"].items():
        for c in cs:
            cells = []
            for metric in METRICS:
                scale = 1.0 if metric == "overshoot" else 1e3
                cells.append(
                    " / ".join(
                        fmt(None if c[m][metric] is None else c[m][metric] * scale, ".4g")
                        for m in METHODS
                    )
                )
            lines.append(
                f"| {name} | {c['value']:g} {UNITS[name]} | "
                + " | ".join(cells)
                + f" | {fmt(c['simulated']['steady_state_error'], '.1e')} |"
            )
    return "\n".join(lines)
