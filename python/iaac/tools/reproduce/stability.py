"""Stability: the Routh bound (21)/(22) against the sampled loop, and the η bounds (3)/(6).

* Routh vs sampled: over a grid of contact stiffnesses ke, the continuous bound
  ``ki < b (k + ke) / (m ke)`` (21) against the largest stable ki of the Tustin loop with the
  one-sample measurement delay (:func:`iaac.analysis.discrete_ki_bound`), at T = 1 ms and
  0.25 ms, for the Fig. 5 gains (m 1, b 200, k 1000) and the section 4 gains (m 1, b 300, k 0).
* η bounds: the traditional laws run literally (eqs. (2) and (5), Ω updated once per sample
  without T: an integral gain of η/T), closed through the spring with the one-sample delay. The
  stable limit of η depends on how the admittance m ẍ + b ẋ (+ k x) = u is discretized, so it is
  found for two: the Tustin section the project runs (the same as IAAC's), and semi-implicit
  Euler (v += T (u − b v − k x)/m, then x += T v), the plain iteration of such laws — each by
  bisection on the pole radius of the loop's z-polynomial, for both update orders of Ω (before
  or after its use in the sample). The Tustin limits are checked against a bisection on the
  simulated law (:func:`diverges`).
* "0 < ki < b/m, so IAAC is more stable than 0 < η < 1": the stated ranges, and the stable
  ranges of the same sampled loop as integral gains (IAAC's ki against η/T literal, η in the
  continuous reading (7)).

Divergence criterion of the simulation: a 1 N force step from rest for ``_ETA_SECONDS``; the
run diverges when its force error is not finite or its peak over the last tenth exceeds its
peak over the tenth before the middle (an envelope that grows).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np

import iaac
from iaac import analysis
from iaac.tools.reproduce._common import (
    STYLES,
    Advance,
    Claim,
    figure,
    fmt,
    legend_outside,
    no_progress,
    within,
)

#: Gain sets whose ki bound is mapped over ke: (label, m, b, k).
GAIN_SETS: tuple[tuple[str, float, float, float], ...] = (
    ("Fig. 5 (m 1, b 200, k 1000)", 1.0, 200.0, 1000.0),
    ("section 4 (m 1, b 300, k 0)", 1.0, 300.0, 0.0),
)
PERIODS: tuple[float, ...] = (1e-3, 2.5e-4)
KE_PAPER = 27_000.0
#: The paper's own gain sets and their ki: (label, m, b, k, ki).
PAPER_GAINS: tuple[tuple[str, float, float, float, float], ...] = (
    ("Fig. 5", 1.0, 200.0, 1000.0, 5.0),
    ("section 4 (Fig. 9)", 1.0, 300.0, 0.0, 20.0),
    ("section 5 (Figs. 10, 13)", 1.0, 300.0, 0.0, 5.0),
)

#: η tests: (label, form, m, b, k). The velocity form at the paper's Fig. 8 gains; the
#: position form (k > 0 needed, eq. (2) divides by k) at the Fig. 5 gains.
ETA_CASES: tuple[tuple[str, str, float, float, float], ...] = (
    ("velocity (4)–(6), m 0.4, b 60", "velocity", 0.4, 60.0, 0.0),
    ("position (1)–(3), m 1, b 200, k 1000", "position", 1.0, 200.0, 1000.0),
)
ETA_KE: tuple[float, ...] = (1_000.0, 27_000.0)
DISCRETIZATIONS = {"tustin": "Tustin admittance", "euler": "semi-implicit Euler admittance"}
Update = Literal["before", "after"]
UPDATES: tuple[Update, ...] = ("before", "after")
_ETA_SECONDS = 8.0
_ETA_DT = 1e-3
#: "More stable": a stable range wider by more than this fraction.
WIDER_RTOL = 0.10
#: The Routh bound and the undelayed Tustin loop's agree to this (relative).
ROUTH_RTOL = 1e-6


# --------------------------------------------------------------------------------------------------
# The traditional laws' loops, linear
# --------------------------------------------------------------------------------------------------


def admittance_z(
    m: float, b: float, k: float, dt: float, disc: str
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of the admittance u → x, m ẍ + b ẋ + k x = u, discretized by ``disc``.

    ``"tustin"``: the trapezoidal section; ``"euler"``: v(n) = v(n−1) + T (u(n) − b v(n−1) −
    k x(n−1))/m, x(n) = x(n−1) + T v(n), i.e. ``(T²/m) z² / ((z − 1)(z − 1 + T b/m) + (T² k/m) z)``.
    """
    if disc == "tustin":
        num, den = analysis._tustin(np.array([1.0]), np.array([m, b, k]), dt)
        return num, den
    den = np.polyadd(np.polymul([1.0, -1.0], [1.0, dt * b / m - 1.0]), [0.0, dt * dt * k / m, 0.0])
    return np.array([dt * dt / m, 0.0, 0.0]), den


def compensation_z(
    eta: float, update: str, per_sample: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) in z of ef → u of (2)/(5): u = ef + η g Σ ef, g = 1 (literal) or T (7).

    Ω updated before its use: ``((1 + η g) z − 1)/(z − 1)``; after: ``(z − 1 + η g)/(z − 1)``.
    The position and velocity forms share it (Ω is weighted by k or b and divided by the same).
    """
    g = eta * per_sample
    num = np.array([1.0 + g, -1.0]) if update == "before" else np.array([1.0, g - 1.0])
    return num, np.array([1.0, -1.0])


def _char_in_eta(
    m: float, b: float, k: float, ke: float, dt: float, disc: str, update: str, per_sample: float
) -> tuple[np.ndarray, np.ndarray]:
    """The characteristic polynomial ``z Ds Dc + ke Ns Nc`` of the traditional law closed
    through ``ke`` with one sample of delay, as ``p0 + η p1`` (it is affine in η)."""
    ns, ds = admittance_z(m, b, k, dt, disc)
    n0, dc = compensation_z(0.0, update)
    n1 = compensation_z(1.0, update, per_sample)[0] - n0
    base = np.convolve([1.0, 0.0], np.convolve(ds, dc))
    p0 = np.polyadd(base, ke * np.convolve(ns, n0))
    p1 = np.polyadd(np.zeros(base.size), ke * np.convolve(ns, n1))
    return p0, p1


def traditional_radius(
    m: float,
    b: float,
    k: float,
    ke: float,
    dt: float,
    eta: float,
    disc: str,
    update: str,
    per_sample: float = 1.0,
) -> float:
    """Largest pole modulus of the traditional law closed through ``ke`` with one sample of delay:
    the roots of ``z Ds Dc + ke Ns Nc``."""
    p0, p1 = _char_in_eta(m, b, k, ke, dt, disc, update, per_sample)
    return float(np.max(np.abs(np.roots(p0 + eta * p1))))


def eta_limit(
    m: float,
    b: float,
    k: float,
    ke: float,
    dt: float,
    disc: str,
    update: str,
    per_sample: float = 1.0,
) -> float:
    """The largest stable η from 0+ (geometric scan from 1e-4, then 50 bisection steps); inf
    when none up to 1e3 destabilizes the loop."""
    p0, p1 = _char_in_eta(m, b, k, ke, dt, disc, update, per_sample)

    def stable(x: float) -> bool:
        return bool(np.max(np.abs(np.roots(p0 + x * p1))) < 1.0)

    lo, x = 0.0, 1e-4
    while stable(x):
        lo, x = x, x * 2.0**0.125
        if x > 1e3:
            return math.inf
    hi = x
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


# --------------------------------------------------------------------------------------------------
# The traditional laws, simulated
# --------------------------------------------------------------------------------------------------


def _law(form: str, m: float, b: float, k: float, eta: float, update: Update) -> Any:
    if form == "velocity":
        return iaac.AdaptiveVelocity(m, b, eta, _ETA_DT, reading="literal", update=update)
    return iaac.AdaptivePosition(m, b, k, eta, _ETA_DT, reading="literal", update=update)


def diverges(law: Any, ke: float, seconds: float = _ETA_SECONDS, dt: float = _ETA_DT) -> bool:
    """The divergence criterion of the module docstring, on one simulated force step."""
    r = iaac.simulate(
        law,
        dt=dt,
        duration=seconds,
        ke=ke,
        contact="bilateral",
        desired_force=iaac.Profile.step(0.0, 0.0, 1.0),
        axis=2,
    )
    e = r.f - r.fd
    if not np.all(np.isfinite(e)):
        return True
    n = e.size
    late = np.max(np.abs(e[-n // 10 :]))
    mid = np.max(np.abs(e[4 * n // 10 : n // 2]))
    return bool(late > mid and late > 1e-9)


def largest_stable_eta(
    form: str, m: float, b: float, k: float, ke: float, update: Update, iterations: int
) -> tuple[float, float]:
    """Bisection bracket (stable, diverging) of η in (0, 1) on :func:`diverges`."""
    lo, hi = 0.0, 1.0
    if not diverges(_law(form, m, b, k, hi, update), ke):
        return hi, hi
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if diverges(_law(form, m, b, k, mid, update), ke):
            hi = mid
        else:
            lo = mid
    return lo, hi


# --------------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------------


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return len(GAIN_SETS) * len(PERIODS) + len(ETA_CASES) * len(ETA_KE) * len(UPDATES) + 2


def _eta_rows(iterations: int, advance: Advance) -> list[dict[str, Any]]:
    rows = []
    for label, form, m, b, k in ETA_CASES:
        stated = _ETA_DT * b / (_ETA_DT * b + m)
        for ke in ETA_KE:
            for update in UPDATES:
                advance(f"stability: η limits, {form}, ke = {ke:g}, update {update}")
                lo, hi = largest_stable_eta(form, m, b, k, ke, update, iterations)
                rows.append(
                    {
                        "label": label,
                        "form": form,
                        "m": m,
                        "b": b,
                        "k": k,
                        "ke": ke,
                        "update": update,
                        "stated_bound": stated,
                        "limit": {
                            d: eta_limit(m, b, k, ke, _ETA_DT, d, update) for d in DISCRETIZATIONS
                        },
                        "simulated_bracket": [lo, hi],
                    }
                )
    return rows


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Map the ki bounds, find the η limits, draw ``stability.png`` and ``eta.png``."""
    ke_grid = np.geomspace(1e3, 1e6, 7 if quick else 25)
    curves = []
    for label, m, b, k in GAIN_SETS:
        per_dt = {}
        for dt in PERIODS:
            advance(f"stability: ki bound, {label}, T = {dt * 1e3:g} ms")
            per_dt[f"{dt:g}"] = [analysis.discrete_ki_bound(m, b, k, ke, dt, 1) for ke in ke_grid]
        curves.append(
            {
                "label": label,
                "m": m,
                "b": b,
                "k": k,
                "routh": [analysis.routh_bound(m, b, k, ke) for ke in ke_grid],
                "discrete": per_dt,
                # with no delay Tustin maps the left half plane onto the unit disc
                "delay0_at_27000": analysis.discrete_ki_bound(m, b, k, KE_PAPER, 1e-3, 0),
                "routh_at_27000": analysis.routh_bound(m, b, k, KE_PAPER),
            }
        )
    paper = [
        {
            "label": label,
            "m": m,
            "b": b,
            "k": k,
            "ki": ki,
            "routh": analysis.routh_bound(m, b, k, KE_PAPER),
            "sampled": analysis.discrete_ki_bound(m, b, k, KE_PAPER, 1e-3, 1),
        }
        for label, m, b, k, ki in PAPER_GAINS
    ]
    eta = _eta_rows(6 if quick else 10, advance)
    advance("stability: IAAC against the traditional range, η = 0.5 literal (Fig. 8)")
    m8, b8 = 0.4, 60.0
    wider = {
        "m": m8,
        "b": b8,
        "ke": KE_PAPER,
        "stated_ki": b8 / m8,
        "stated_eta": 1.0,
        "iaac_ki": analysis.discrete_ki_bound(m8, b8, 0.0, KE_PAPER, _ETA_DT, 1),
        "literal_eta": {u: eta_limit(m8, b8, 0.0, KE_PAPER, _ETA_DT, "tustin", u) for u in UPDATES},
        "continuous_eta": {
            u: eta_limit(m8, b8, 0.0, KE_PAPER, _ETA_DT, "tustin", u, _ETA_DT) for u in UPDATES
        },
    }
    fig8_literal = {u: diverges(_law("velocity", m8, b8, 0.0, 0.5, u), KE_PAPER) for u in UPDATES}
    eta_grid = np.geomspace(1e2, 1e6, 9 if quick else 17)
    eta_curves = {
        f"{form}.{d}.{u}": [eta_limit(m, b, k, ke, _ETA_DT, d, u) for ke in eta_grid]
        for _, form, m, b, k in ETA_CASES
        for d in DISCRETIZATIONS
        for u in UPDATES
    }
    advance("stability: figures")
    figs = [
        figure(
            out / "stability.png",
            lambda axes: _draw(axes, ke_grid, curves),
            ncols=2,
            size=(13.0, 4.5),
        ),
        figure(
            out / "eta.png",
            lambda axes: _draw_eta(axes, eta_grid, eta_curves),
            ncols=2,
            size=(13.0, 4.5),
        ),
    ]
    return {
        "ke": list(map(float, ke_grid)),
        "curves": curves,
        "paper_gains": paper,
        "eta": eta,
        "eta_ke": list(map(float, eta_grid)),
        "eta_curves": eta_curves,
        "eta_criterion_seconds": _ETA_SECONDS,
        "wider": wider,
        "fig8_eta_0_5_literal_diverges": fig8_literal,
        "figures": figs,
    }


def _draw(axes: Any, ke: np.ndarray, curves: list[dict[str, Any]]) -> None:
    for ax, c in zip(axes.flat, curves, strict=True):
        ax.loglog(ke, c["routh"], "k-", lw=2, label="Routh (21), continuous")
        for (dt, ys), style in zip(c["discrete"].items(), STYLES[1:], strict=False):
            y = np.array([np.nan if v == 0.0 else v for v in ys], dtype=float)
            ax.loglog(
                ke,
                y,
                marker="o",
                ms=3,
                **style,
                label=f"sampled loop, one-sample delay, T = {float(dt) * 1e3:g} ms",
            )
        ax.axvline(KE_PAPER, color="grey", ls=":", lw=1.2, label="ke = 27 kN/m (the paper's)")
        ax.set_title(c["label"], fontsize=10)
        ax.set_xlabel("contact stiffness ke (N/m)")
        ax.set_ylabel("largest stable ki (1/s)")
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[0, 1])


def _draw_eta(axes: Any, ke: np.ndarray, curves: dict[str, list[float]]) -> None:
    for ax, (label, form, m, b, _) in zip(axes.flat, ETA_CASES, strict=True):
        i = 0
        for d, dname in DISCRETIZATIONS.items():
            for u in UPDATES:
                ax.loglog(
                    ke,
                    curves[f"{form}.{d}.{u}"],
                    marker=".",
                    **STYLES[i],
                    label=f"{dname}, Ω updated {u} use",
                )
                i += 1
        ax.axhline(
            _ETA_DT * b / (_ETA_DT * b + m), color="k", lw=1.5, label="stated bound T b/(T b + m)"
        )
        ax.axvline(KE_PAPER, color="grey", ls=":", lw=1.2, label="ke = 27 kN/m")
        ax.set_title(f"{label}, read literally, T = 1 ms", fontsize=10)
        ax.set_xlabel("contact stiffness ke (N/m)")
        ax.set_ylabel("largest stable η (per sample, 1)")
        ax.grid(alpha=0.3, which="both")
    legend_outside(axes[0, 1])


# --------------------------------------------------------------------------------------------------
# Claims: pure functions of the measured results
# --------------------------------------------------------------------------------------------------


def _routh_claims(r: dict[str, Any]) -> list[Claim]:
    c0 = r["curves"][0]
    rows = [
        Claim(
            id="stability.routh",
            section=4,
            ref="(20)–(22)",
            claim="“0 < ki < b(k + ke)/(m ke)” (21); “0 < ki < b/m” for a rigid contact (22)",
            reading="the exact stability condition of the continuous loop (17); its sampled image "
            "without delay (Tustin maps the left half plane onto the unit disc) must agree",
            measurement=f"Fig. 5 gains, ke = 27000 N/m: (21) {c0['routh_at_27000']:.6g} 1/s "
            f"(b/m = {c0['b'] / c0['m']:g}); Tustin loop without delay: "
            f"{c0['delay0_at_27000']:.6g} 1/s",
            tolerance=f"relative {ROUTH_RTOL:g} (the bisection's resolution)",
            models={
                "the Tustin loop without delay": within(
                    c0["delay0_at_27000"], c0["routh_at_27000"], ROUTH_RTOL
                )
            },
            why="Routh on D(s) (19) is exact; the bilinear map preserves it",
        )
    ]
    parts, models = [], {}
    for dt in r["curves"][0]["discrete"]:
        ratios = [
            y / x for c in r["curves"] for y, x in zip(c["discrete"][dt], c["routh"], strict=True)
        ]
        models[f"the sampled loop, T = {float(dt) * 1e3:g} ms"] = min(ratios) >= 1.0 - ROUTH_RTOL
        parts.append(
            f"T = {float(dt) * 1e3:g} ms: the sampled bound is {min(ratios):.2f}–"
            f"{max(ratios):.2f} × (21)"
        )
    lost = [
        ke
        for c in r["curves"]
        for ke, y in zip(r["ke"], c["discrete"]["0.001"], strict=True)
        if y == 0.0
    ]
    rows.append(
        Claim(
            id="stability.routh_sampled",
            section=4,
            ref="(21)–(22)",
            claim="“as long as the appropriate value of ki is selected, the integral adaptive "
            "admittance control system can remain stable”",
            reading="every ki inside (21) is stable in the sampled loop (1 kHz and 4 kHz, "
            "one-sample delay), over ke from 1 to 1000 kN/m",
            measurement="; ".join(parts)
            + (f"; at 1 ms no ki is stable from ke = {min(lost):.3g} N/m" if lost else ""),
            tolerance=f"the sampled bound at least (21) (1 − {ROUTH_RTOL:g}) at every ke",
            models=models,
            why="(21) is necessary, not sufficient, for a sampled loop with a measurement delay: "
            "the delay costs phase, most at a stiff contact",
        )
    )
    paper = r["paper_gains"]
    rows.append(
        Claim(
            id="stability.paper_gains",
            section=4,
            ref="(21), §3–5",
            claim="“as long as the appropriate value of ki is selected, … stable”",
            reading="the ki the paper selects (Fig. 5: 5, section 4: 20, section 5: 5 1/s) are "
            "inside (21) and inside the sampled loop's bound, at ke = 27 kN/m, 1 kHz",
            measurement="; ".join(
                f"{p['label']}: ki {p['ki']:g} vs (21) {p['routh']:.4g}, sampled {p['sampled']:.4g}"
                for p in paper
            ),
            tolerance="strictly inside",
            models={
                "(21)": all(p["ki"] < p["routh"] for p in paper),
                "the sampled loop": all(p["ki"] < p["sampled"] for p in paper),
            },
            why="the paper's gains sit well inside both bounds",
        )
    )
    return rows


def _eta_claims(r: dict[str, Any]) -> list[Claim]:
    rows = []
    for form, eq in (("velocity", "(6)"), ("position", "(3)")):
        cases = [e for e in r["eta"] if e["form"] == form]
        stated = cases[0]["stated_bound"]
        models = {
            name: all(e["limit"][d] > stated for e in cases) for d, name in DISCRETIZATIONS.items()
        }
        meas = "; ".join(
            f"ke {e['ke']:g}, {e['update']}: Tustin {e['limit']['tustin']:.4g} "
            f"(simulated [{e['simulated_bracket'][0]:.4g}, "
            f"{e['simulated_bracket'][1]:.4g}]), Euler {e['limit']['euler']:.4g}"
            for e in cases
        )
        rows.append(
            Claim(
                id=f"stability.eta_{form}",
                section=4,
                ref=eq,
                claim=f"“0 < η < Tb/(Tb + m)” {eq} = {stated:.4g} for the {cases[0]['label']} form",
                reading="η just below the stated bound is stable, the law read literally (Ω once "
                "per sample, no T), closed through ke = 1 and 27 kN/m with the one-sample delay, "
                "Ω updated before or after its use — for each discretization of the "
                "admittance",
                measurement=f"largest stable η: {meas}",
                tolerance="the limit above the stated bound in every case (limits bisected to "
                "1e-15; the simulated brackets check the Tustin ones)",
                models=models,
                why="the stated bound has no ke in it; the true limit falls with ke and depends on "
                "the update order and on how the admittance is discretized: the semi-implicit "
                "Euler iteration tolerates more η than the Tustin section",
            )
        )
    lit = r["fig8_eta_0_5_literal_diverges"]
    rows.append(
        Claim(
            id="stability.fig8_literal",
            section=4,
            ref="§4, Fig. 8",
            claim="“m = 0.4, b = 60, k = 0, and η = 0.5” (the traditional law of Fig. 8)",
            reading="η = 0.5 is a working gain of (5) read literally (Ω once per sample, no T)",
            measurement=f"ke 27 kN/m, Tustin admittance, simulated: diverges with Ω updated before "
            f"its use: {'yes' if lit['before'] else 'no'}, after: "
            f"{'yes' if lit['after'] else 'no'}",
            tolerance="a force error envelope that grows over the run counts as diverging",
            models={"the simulation": not (lit["before"] or lit["after"])},
            why="0.5 is above the stated bound 0.13 and every limit found; only the continuous "
            "reading (7), an integral gain of η, is stable: this report's section 6 runs that "
            "reading",
        )
    )
    w = r["wider"]
    lit_gain = {u: v / _ETA_DT for u, v in w["literal_eta"].items()}
    rows += [
        Claim(
            id="stability.wider_stated",
            section=4,
            ref="§3, (22)",
            claim="“the value range of the integral parameter is 0 < ki < b/m, so the stability "
            "of integral adaptive admittance control is better” (than “0 < η < 1”)",
            reading="the stated ranges, with ki = η as the paper identifies them ((7)–(9)): "
            "b/m against 1, at the Fig. 8 gains",
            measurement=f"b/m = {w['stated_ki']:g} 1/s against η < {w['stated_eta']:g}",
            tolerance=f"wider by more than {WIDER_RTOL:.0%}",
            models={"the stated bounds": w["stated_ki"] > (1 + WIDER_RTOL) * w["stated_eta"]},
            why="true of the numbers; but η per sample is an integral gain η/T in (5) as "
            "printed, so the stated traditional range is 1000 1/s at 1 kHz (next row)",
        ),
        Claim(
            id="stability.wider_sampled",
            section=4,
            ref="§3",
            claim="“… so the stability of integral adaptive admittance control is better”",
            reading="the stable range of the integral gain is wider for IAAC than for the "
            "traditional velocity form in the same sampled loop (Fig. 8 gains m 0.4, "
            "b 60, ke 27 kN/m, 1 kHz, one-sample delay, Tustin admittance), the "
            "traditional gain taken as η/T (literal (5)) and as η (continuous "
            "reading (7))",
            measurement=f"IAAC ki* {w['iaac_ki']:.4g} 1/s; literal η*/T "
            + ", ".join(f"{v:.4g} ({u})" for u, v in lit_gain.items())
            + "; continuous η* "
            + ", ".join(f"{v:.4g} ({u})" for u, v in w["continuous_eta"].items())
            + " 1/s",
            tolerance=f"IAAC's limit more than {WIDER_RTOL:.0%} above the other's, both "
            "update orders",
            models={
                "against (5) literal": all(
                    w["iaac_ki"] > (1 + WIDER_RTOL) * v for v in lit_gain.values()
                ),
                "against the reading (7)": all(
                    w["iaac_ki"] > (1 + WIDER_RTOL) * v for v in w["continuous_eta"].values()
                ),
            },
            why="the loops differ only in how the integral is summed (trapezoid against "
            "rectangle): their stable integral gains agree within a few per cent",
        ),
    ]
    return rows


def claims(r: dict[str, Any]) -> list[Claim]:
    """Every row of the stability part."""
    return _routh_claims(r) + _eta_claims(r)


def _bound(ki: float) -> str:
    return "none stable" if ki == 0.0 else f"{ki:.4g}"


def table(r: dict[str, Any]) -> str:
    """Markdown tables: ki bounds at a few ke, η limits."""
    lines = [
        "| gains | ke (N/m) | Routh (21) (1/s) | sampled, T = 1 ms | sampled, T = 0.25 ms |",
        "|---|---|---|---|---|",
    ]
    idx = sorted({0, len(r["ke"]) // 3, 2 * len(r["ke"]) // 3, len(r["ke"]) - 1})
    for c in r["curves"]:
        for i in idx:
            d1, d2 = (c["discrete"][dt][i] for dt in ("0.001", "0.00025"))
            lines.append(
                f"| {c['label']} | {r['ke'][i]:.3g} | {c['routh'][i]:.4g} | "
                f"{_bound(d1)} | {_bound(d2)} |"
            )
    lines += [
        "",
        "| law | ke (N/m) | Ω updated | stated bound | largest stable η, Tustin "
        "(simulated bracket) | largest stable η, semi-implicit Euler |",
        "|---|---|---|---|---|---|",
    ]
    for e in r["eta"]:
        lo, hi = e["simulated_bracket"]
        lines.append(
            f"| {e['label']} | {e['ke']:g} | {e['update']} use | "
            f"{e['stated_bound']:.4g} | {e['limit']['tustin']:.4g} ([{fmt(lo, '.4g')}, "
            f"{fmt(hi, '.4g')}]) | {e['limit']['euler']:.4g} |"
        )
    return "\n".join(lines)
