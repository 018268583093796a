"""The calculation accuracy of (14): discretization error, and float64 rounding drift.

The paper: the traditional laws "can only be solved by the iterative method, which has poor
accuracy", while the hyperbolic (Tustin) transformation gives "higher-precision discrete
differential equations" (§1, §3, §6). Two things are measured, each its own row:

* **Discretization error** (the paper's claim). The law (9) — m ẍ + b ẋ + k x = ef + ki ∫ef, the
  continuous limit (8) of the traditional laws too — driven by a smooth force error
  ``ef = 1 N · sin(2π · 2 Hz · t)`` for 2 s from rest, computed three ways against its exact
  continuous response (an ODE solution to 1e-12): the Tustin difference equation (14) verbatim,
  the Tustin cascade (integrator, then the second-order section), and an Euler iteration as the
  traditional laws run (the integral summed once per sample, then v += T (u − b v − k x)/m,
  x += T v). Error ``max |ex − exact| / max |exact|`` at T = 1, 0.5 and 0.25 ms; the order of
  convergence from a log–log fit.
* **Rounding drift** (a finding of this reproduction, not a claim of the paper). The same law
  (section 4 gains, k = 0, which puts a double pole of (14) at z = 1) run in float64 as (14)
  verbatim and as the cascade, against (14) in double-double (~32 digits); the drift is
  ``max |ex − ref| / max |ref|`` up to each checkpoint. Open loop (white-noise force error
  ±1 N) and closed loop (each realization with a bilateral spring ke = 27 000 N/m and the
  one-sample delay, fd = 5 N, ±1 N noise on the measured force). One native call per case: an
  hour at 1 kHz, 3.6 million samples per realization, takes about two seconds.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.integrate

import iaac
from iaac import _core
from iaac.tools.reproduce._common import (
    DT,
    STYLES,
    Advance,
    Claim,
    Gains,
    figure,
    legend_outside,
    no_progress,
)

PARAMS: Gains = {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 20.0}
KE = 27_000.0
CHECKPOINTS_FULL = (4.0, 30.0, 300.0, 3600.0)
CHECKPOINTS_QUICK = (4.0, 30.0, 120.0)
#: The drift allowed of a realization over the run (what the cascade achieves with room to spare).
CASCADE_LIMIT = 1e-10

#: The discretization test: periods, the input's amplitude (N) and frequency (Hz), its length (s).
PERIODS = (1e-3, 5e-4, 2.5e-4)
INPUT_N, INPUT_HZ, INPUT_S = 1.0, 2.0, 2.0
#: "Higher precision": the Tustin law's convergence order above the iteration's by this much.
ORDER_MARGIN = 0.5


def _force_error(t: np.ndarray) -> np.ndarray:
    return INPUT_N * np.sin(2.0 * math.pi * INPUT_HZ * t)


def exact(t: np.ndarray) -> np.ndarray:
    """ex(t) of the law (9) driven by :func:`_force_error` from rest: the ODE with states
    (∫ef, ẋ, x), DOP853 to a relative 1e-12."""
    m, b, k, ki = PARAMS["m"], PARAMS["b"], PARAMS["k"], PARAMS["ki"]

    def rhs(tt: float, s: np.ndarray) -> list[float]:
        e = float(_force_error(np.array(tt)))
        return [e, (e + ki * s[0] - b * s[1] - k * s[2]) / m, s[1]]

    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, float(t[-1])), [0.0, 0.0, 0.0], method="DOP853", t_eval=t, rtol=1e-12, atol=1e-16
    )
    return np.asarray(sol.y[2])


def euler_iteration(ef: np.ndarray, dt: float) -> np.ndarray:
    """The law computed as the traditional laws are: the integral summed once per sample (the Ω
    of (2)/(5) with T), the admittance by semi-implicit Euler."""
    m, b, k, ki = PARAMS["m"], PARAMS["b"], PARAMS["k"], PARAMS["ki"]
    integral = v = x = 0.0
    out = np.empty(ef.size)
    for n, e in enumerate(ef):
        integral += dt * e
        v += dt * (e + ki * integral - b * v - k * x) / m
        x += dt * v
        out[n] = x
    return out


def tustin(ef: np.ndarray, dt: float, realization: Literal["cascade", "direct"]) -> np.ndarray:
    """The law by the Tustin transformation, ``"direct"`` (14) or ``"cascade"``."""
    law = iaac.IntegralAdmittance(**PARAMS, dt=dt, realization=realization)
    e6 = np.zeros((ef.size, 6))
    e6[:, 2] = ef
    return np.asarray(law.filter(e6))[:, 2]


def discretization_errors() -> dict[str, Any]:
    """Relative error of each computation against the exact response, per period."""
    rows = []
    finest = min(PERIODS)
    # one exact solution on the finest grid; every coarser grid is a subset of it
    reference = exact(np.arange(round(INPUT_S / finest) + 1) * finest)
    for dt in PERIODS:
        t = np.arange(round(INPUT_S / dt) + 1) * dt
        ref = reference[:: round(dt / finest)]
        ef = _force_error(t)
        scale = float(np.max(np.abs(ref)))
        rows.append(
            {
                "dt": dt,
                **{
                    name: float(np.max(np.abs(x - ref)) / scale)
                    for name, x in (
                        ("direct", tustin(ef, dt, "direct")),
                        ("cascade", tustin(ef, dt, "cascade")),
                        ("euler", euler_iteration(ef, dt)),
                    )
                },
            }
        )
    return {
        "input": f"{INPUT_N:g} N sin(2π {INPUT_HZ:g} Hz t), {INPUT_S:g} s from rest",
        "rows": rows,
    }


def order(dts: list[float], errors: list[float]) -> float:
    """The order of convergence: the slope of log(error) against log(T), least squares."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 3


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Both measurements; draws ``accuracy.png``."""
    advance("accuracy: Tustin (14) against an Euler iteration, against the exact response")
    disc = discretization_errors()
    checkpoints = list(CHECKPOINTS_QUICK if quick else CHECKPOINTS_FULL)
    cases = {}
    for name, ke in (("open_loop", None), ("closed_loop", KE)):
        advance(
            f"accuracy: float64 drift, {name.replace('_', ' ')}, {checkpoints[-1]:g} s at 1 kHz"
        )
        cases[name] = dict(_core.accuracy_drift(**PARAMS, dt=DT, checkpoints=checkpoints, ke=ke))
    fig = figure(
        out / "accuracy.png", lambda axes: _draw(axes, disc, cases), ncols=3, size=(16.0, 4.2)
    )
    return {
        "params": PARAMS,
        "discretization": disc,
        "order_margin": ORDER_MARGIN,
        "dt": DT,
        "ke_closed_loop": KE,
        "fd_closed_loop": 5.0,
        "noise_n": 1.0,
        "seed": 0x1AAC,
        "duration_s": checkpoints[-1],
        "cases": cases,
        "cascade_limit": CASCADE_LIMIT,
        "figures": [fig],
    }


def _draw(axes: Any, disc: dict[str, Any], cases: dict[str, Any]) -> None:
    ax = axes[0, 0]
    dts = [r["dt"] * 1e3 for r in disc["rows"]]
    for (key, label), style in zip(
        (
            ("direct", "Tustin, (14) verbatim"),
            ("cascade", "Tustin, cascade"),
            ("euler", "Euler iteration"),
        ),
        STYLES,
        strict=False,
    ):
        ax.loglog(dts, [r[key] for r in disc["rows"]], marker="o", **style, label=label)
    ax.set_title("(a) discretization: error against the exact response", fontsize=10)
    ax.set_xticks(dts, [f"{d:g}" for d in dts])
    ax.set_xticks([], minor=True)
    ax.set_xlabel("control period T (ms)")
    ax.set_ylabel("max |ex − exact| / max |exact| (1)")
    ax.grid(alpha=0.3, which="both")
    legend_outside(ax)
    for ax, (name, c), letter in zip(axes.flat[1:], cases.items(), "bc", strict=True):
        for (key, label), style in zip(
            (
                ("direct", "(14) verbatim"),
                ("cascade", "cascade"),
                ("reference_cross", "yardstick: double-double cascade vs (14)"),
            ),
            STYLES,
            strict=False,
        ):
            ax.loglog(c["t"], [max(v, 1e-30) for v in c[key]], marker="o", **style, label=label)
        ax.set_title(f"({letter}) float64 drift, {name.replace('_', ' ')}", fontsize=10)
        ax.set_xlabel("run length (s)")
        ax.set_ylabel("max |ex − ref| / max |ref| (1)")
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[0, 2])


def claims(r: dict[str, Any]) -> list[Claim]:
    """The discretization row and the two drift rows."""
    rows = r["discretization"]["rows"]
    dts = [x["dt"] for x in rows]
    orders = {k: order(dts, [x[k] for x in rows]) for k in ("direct", "cascade", "euler")}
    models = {
        f"T = {x['dt'] * 1e3:g} ms": max(x["direct"], x["cascade"]) < x["euler"] for x in rows
    }
    models["the order of convergence"] = (
        min(orders["direct"], orders["cascade"]) >= orders["euler"] + r["order_margin"]
    )
    out = [
        Claim(
            id="accuracy.discretization",
            section=8,
            ref="§1, §3, §6, (13)–(14)",
            claim="“Hyperbolic discretization can be used to obtain higher-precision discrete "
            "differential equations”; the traditional laws “can only be solved by the "
            "iterative method, which has poor accuracy”",
            reading="against the exact continuous response of the same law, the Tustin difference "
            "equation (14) (and its cascade form) is more accurate than an Euler iteration "
            "as the traditional laws are run, and converges faster as T falls",
            measurement=f"m 1, b 300, k 0, ki 20, ef = {r['discretization']['input']}: "
            + "; ".join(
                f"T = {x['dt'] * 1e3:g} ms: (14) {x['direct']:.2e}, cascade "
                f"{x['cascade']:.2e}, Euler {x['euler']:.2e}"
                for x in rows
            )
            + f"; order {orders['direct']:.2f} (14), {orders['cascade']:.2f} cascade, "
            f"{orders['euler']:.2f} Euler",
            tolerance=f"smaller at every period; order at least {r['order_margin']:g} above the "
            "iteration's (log–log fit)",
            models=models,
            why="the trapezoidal rule is second order (error ∝ T²), the Euler iteration first "
            "(∝ T)",
        )
    ]
    for name, c in r["cases"].items():
        d, k = c["direct"][-1], c["cascade"][-1]
        closed = name == "closed_loop"
        out.append(
            Claim(
                id=f"accuracy.float64_drift.{name}",
                section=8,
                ref="(14)",
                claim="“… can be converted to z-function by hyperbolic to obtain differential "
                "expression and improve calculation accuracy” (§6)",
                reading=f"(14) run verbatim in float64 keeps its accuracy over a long run "
                f"({'closed through the spring' if closed else 'open loop'}, k = 0): its "
                f"rounding drift against the same law in double-double stays below "
                f"{r['cascade_limit']:.0e} (not the discretization error: row above)",
                measurement=f"drift after {c['t'][-1]:g} s at 1 kHz: (14) {d:.2e}, cascade {k:.2e} "
                f"(yardstick exact to {max(c['reference_cross']):.0e})",
                tolerance=f"drift ≤ {r['cascade_limit']:.0e} at every checkpoint",
                models={"(14) in float64": max(c["direct"]) <= r["cascade_limit"]},
                why=(
                    "closed through the spring the double pole moves inside the unit circle and "
                    f"the rounding no longer accumulates ({d / k:.0f}× the cascade's drift)"
                    if closed
                    else "with k = 0, (14) has a double pole at z = 1: its rounding errors are "
                    "summed twice and grow without bound, while the cascade's integrator and "
                    "second-order section each keep them bounded"
                ),
            )
        )
    return out


def table(r: dict[str, Any]) -> str:
    """Markdown tables: the discretization errors, the drift at every checkpoint."""
    lines = ["| T (ms) | Tustin (14) | Tustin cascade | Euler iteration |", "|---|---|---|---|"]
    for x in r["discretization"]["rows"]:
        lines.append(
            f"| {x['dt'] * 1e3:g} | {x['direct']:.3e} | {x['cascade']:.3e} | {x['euler']:.3e} |"
        )
    lines += [
        "",
        "| case | t (s) | (14) verbatim | cascade | yardstick (dd cascade vs dd (14)) |",
        "|---|---|---|---|---|",
    ]
    for name, c in r["cases"].items():
        for i, t in enumerate(c["t"]):
            lines.append(
                f"| {name.replace('_', ' ')} | {t:g} | {c['direct'][i]:.3e} | "
                f"{c['cascade'][i]:.3e} | {c['reference_cross'][i]:.1e} |"
            )
    return "\n".join(lines)
