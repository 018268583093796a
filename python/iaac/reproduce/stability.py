"""Item 4: stability — the Routh bound (21) against the sampled loop, and the η bound (3)/(6).

* Routh vs discrete: over a grid of contact stiffnesses ke, the continuous bound
  ``ki < b (k + ke) / (m ke)`` (21) against the largest stable ki of the Tustin loop with the
  one-sample measurement delay (:func:`iaac.analysis.discrete_ki_bound`), at T = 1 ms and
  0.25 ms, for the Fig. 5 gains (m 1, b 200, k 1000) and the section 4 gains (m 1, b 300, k 0).
* η bound: the traditional laws run literally (eqs. (2) and (5), Ω updated once per sample
  without T) in the simulated loop against a bilateral spring; the largest stable η is found by
  bisection on simulated divergence, for both update orders, and compared with the stated bound
  ``T b / (T b + m)``.

Divergence criterion: a 1 N force step from rest is simulated for ``_ETA_SECONDS``; the run
diverges when its force error is not finite or its peak over the last tenth exceeds its peak over
the tenth before the middle (an envelope that grows). A stable loop decays between the two
windows; near the boundary the decay or growth per window is slow, so the bisection's bracket
is reported as such, not as an exact boundary.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import iaac
from iaac import analysis
from iaac.reproduce._common import Advance, Claim, figure, fmt, no_progress

#: Gain sets whose ki bound is mapped over ke: (label, m, b, k).
GAIN_SETS: tuple[tuple[str, float, float, float], ...] = (
    ("Fig. 5 (m 1, b 200, k 1000)", 1.0, 200.0, 1000.0),
    ("section 4 (m 1, b 300, k 0)", 1.0, 300.0, 0.0),
)
PERIODS: tuple[float, ...] = (1e-3, 2.5e-4)

#: η tests: (label, form, m, b, k, ke). The velocity form at the paper's Fig. 8 gains; the
#: position form (k > 0 needed, eq. (2) divides by k) at the Fig. 5 gains.
ETA_CASES: tuple[tuple[str, str, float, float, float], ...] = (
    ("velocity (4)-(5), m 0.4 b 60", "velocity", 0.4, 60.0, 0.0),
    ("position (1)-(2), m 1 b 200 k 1000", "position", 1.0, 200.0, 1000.0),
)
ETA_KE: tuple[float, ...] = (1_000.0, 27_000.0)
_ETA_SECONDS = 8.0
_ETA_DT = 1e-3


def _law(form: str, m: float, b: float, k: float, eta: float, update: str) -> Any:
    if form == "velocity":
        return iaac.AdaptiveVelocity(m, b, eta, _ETA_DT, reading="literal", update=update)
    return iaac.AdaptivePosition(m, b, k, eta, _ETA_DT, reading="literal", update=update)


def diverges(law: Any, ke: float, seconds: float = _ETA_SECONDS, dt: float = _ETA_DT) -> bool:
    """The divergence criterion of the module docstring, on one simulated force step."""
    r = iaac.simulate(law, dt=dt, duration=seconds, ke=ke, contact="bilateral",
                      desired_force=iaac.Profile.step(0.0, 0.0, 1.0), axis=2)
    e = r.f - r.fd
    if not np.all(np.isfinite(e)):
        return True
    n = e.size
    late = np.max(np.abs(e[-n // 10:]))
    mid = np.max(np.abs(e[4 * n // 10: n // 2]))
    return bool(late > mid and late > 1e-9)


def largest_stable_eta(form: str, m: float, b: float, k: float, ke: float, update: str,
                       iterations: int) -> tuple[float, float]:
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


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return len(GAIN_SETS) * len(PERIODS) + len(ETA_CASES) * len(ETA_KE) * 2 + 1


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Map the ki bounds, bisect the η bounds, draw ``stability.png``."""
    ke_grid = np.geomspace(1e3, 1e6, 7 if quick else 25)
    curves = []
    for label, m, b, k in GAIN_SETS:
        routh = [analysis.routh_bound(m, b, k, ke) for ke in ke_grid]
        per_dt = {}
        for dt in PERIODS:
            advance(f"stability: ki bound, {label}, T = {dt * 1e3:g} ms")
            per_dt[f"{dt:g}"] = [analysis.discrete_ki_bound(m, b, k, ke, dt, 1) for ke in ke_grid]
        # With no delay Tustin maps the left half plane onto the unit disc: the bounds coincide.
        nodelay = analysis.discrete_ki_bound(m, b, k, 27_000.0, 1e-3, 0)
        curves.append({"label": label, "m": m, "b": b, "k": k, "routh": routh,
                       "discrete": per_dt,
                       "delay0_at_27000": nodelay,
                       "routh_at_27000": analysis.routh_bound(m, b, k, 27_000.0)})
    baseline = {
        "routh_bound": analysis.routh_bound(1.0, 200.0, 1000.0, 27_000.0),
        "discrete_ki_bound": analysis.discrete_ki_bound(1.0, 200.0, 1000.0, 27_000.0, 1e-3, 1),
        "section4_routh_bound": analysis.routh_bound(1.0, 300.0, 0.0, 27_000.0),
        "section4_discrete_ki_bound": analysis.discrete_ki_bound(1.0, 300.0, 0.0, 27_000.0,
                                                                 1e-3, 1),
    }
    iterations = 8 if quick else 14
    eta = []
    for label, form, m, b, k in ETA_CASES:
        stated = _ETA_DT * b / (_ETA_DT * b + m)
        for ke in ETA_KE:
            for update in ("before", "after"):
                advance(f"stability: η bisection, {form}, ke = {ke:g}, update {update}")
                lo, hi = largest_stable_eta(form, m, b, k, ke, update, iterations)
                eta.append({"label": label, "form": form, "m": m, "b": b, "k": k, "ke": ke,
                            "update": update, "stated_bound": stated,
                            "largest_stable": lo, "smallest_diverging": hi,
                            "stated_bound_stable": not diverges(
                                _law(form, m, b, k, 0.999 * stated, update), ke)})
    advance("stability: η = 0.5 literal (Fig. 8)")
    fig8_literal = {update: diverges(_law("velocity", 0.4, 60.0, 0.0, 0.5, update), 27_000.0)
                    for update in ("before", "after")}
    fig = figure(out / "stability.png", lambda axes: _draw(axes, ke_grid, curves),
                 ncols=2, size=(12.0, 4.5))
    return {"ke": list(map(float, ke_grid)), "curves": curves, "baseline": baseline,
            "eta": eta, "eta_criterion_seconds": _ETA_SECONDS, "eta_bisection_steps": iterations,
            "fig8_eta_0_5_literal_diverges": fig8_literal, "figure": fig}


def _draw(axes: Any, ke: np.ndarray, curves: list[dict[str, Any]]) -> None:
    for ax, c in zip(axes.flat, curves, strict=True):
        ax.loglog(ke, c["routh"], "k-", lw=2, label="Routh (21), continuous")
        for dt, ys in c["discrete"].items():
            y = np.array([np.nan if v == 0.0 else v for v in ys], dtype=float)
            ax.loglog(ke, y, "o-", ms=3, label=f"delayed discrete loop, T = {float(dt) * 1e3:g} ms")
        ax.axvline(27_000.0, color="grey", ls=":", lw=1)
        ax.set_title(c["label"])
        ax.set_xlabel("ke (N/m)")
        ax.set_ylabel("largest stable ki (1/s)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)


def claims(r: dict[str, Any]) -> list[Claim]:
    """Rows: the Routh bound value, its sufficiency for the sampled loop, the η bound."""
    base = r["baseline"]
    rows = [Claim(
        id="stability.routh", item=4,
        claim="Routh (21): stable iff 0 < ki < b(k+ke)/(m ke); ≈ b/m for a rigid contact (22)",
        measurement=(f"Fig. 5 gains: bound {base['routh_bound']:.6g} 1/s (b/m = 200); "
                     f"Tustin loop without delay: {r['curves'][0]['delay0_at_27000']:.6g}"),
        holds=bool(abs(r["curves"][0]["delay0_at_27000"] - base["routh_bound"])
                   < 1e-6 * base["routh_bound"]),
        why="exact for the continuous loop (17); Tustin without delay maps it exactly")]
    parts = []
    for c in r["curves"]:
        for dt, ys in c["discrete"].items():
            lost = [ke for ke, y in zip(r["ke"], ys, strict=True) if y == 0.0]
            parts.append(f"{c['label'].split(' (')[0]}, T = {float(dt) * 1e3:g} ms: "
                         f"{min(y / x for y, x in zip(ys, c['routh'], strict=True) if y > 0):.2f}"
                         f"–{max(y / x for y, x in zip(ys, c['routh'], strict=True)):.2f}× (21)"
                         + (f", no stable ki from ke = {min(lost):.3g}" if lost else ""))
    rows.append(Claim(
        id="stability.routh_sampled", item=4,
        claim="choosing ki inside (21) keeps the system stable",
        measurement=(f"largest stable ki of the loop with the one-sample delay, ke = "
                     f"{r['ke'][0]:.3g}–{r['ke'][-1]:.3g}: " + "; ".join(parts)
                     + f". At ke = 27000, T = 1 ms: {base['discrete_ki_bound']:.4g} vs "
                     f"{base['routh_bound']:.4g} (Fig. 5 gains), "
                     f"{base['section4_discrete_ki_bound']:.4g} vs "
                     f"{base['section4_routh_bound']:.4g} (section 4 gains)"),
        holds=False,
        why="(21) is necessary, not sufficient, for a sampled loop with measurement delay "
            "(DESIGN §2.4); the paper's own gains sit well inside both bounds"))
    for form in ("velocity", "position"):
        cases = [e for e in r["eta"] if e["form"] == form]
        stated = cases[0]["stated_bound"]
        meas = "; ".join(f"ke {e['ke']:g}, update {e['update']}: η* ∈ "
                         f"[{e['largest_stable']:.3g}, {e['smallest_diverging']:.3g}]"
                         for e in cases)
        holds = all(e["stated_bound_stable"] for e in cases)
        rows.append(Claim(
            id=f"stability.eta_{form}", item=4,
            claim=f"traditional {cases[0]['label'].split(',')[0]} form stable for "
                  f"0 < η < Tb/(Tb+m) = {stated:.4g} ({'(6)' if form == 'velocity' else '(3)'})",
            measurement=f"largest stable η by bisection on simulated divergence: {meas}",
            holds=holds,
            why=("the stated bound ignores the contact stiffness and the delay: the literal "
                 "update is an integral gain η/T, so the true limit falls with ke and depends "
                 "on the update order" if not holds else
                 "η just below the stated bound is stable in every tested case; the true "
                 "limit depends on ke and on the update order")))
    lit = r["fig8_eta_0_5_literal_diverges"]
    rows.append(Claim(
        id="stability.fig8_literal", item=4,
        claim="Fig. 8: η = 0.5 is a working gain of the velocity form (5) (m 0.4, b 60)",
        measurement=("run literally (Ω once per sample, no T) η = 0.5 diverges: update before "
                     f"{'yes' if lit['before'] else 'no'}, after {'yes' if lit['after'] else 'no'}"),
        holds=not (lit["before"] or lit["after"]),
        why="η = 0.5 is above the stated bound 0.13; only the continuous-limit reading (7), an "
            "integral gain of η, is stable — the report's section 4 uses that reading"))
    return rows


def _bound(ki: float) -> str:
    return "none stable" if ki == 0.0 else f"{ki:.4g}"


def table(r: dict[str, Any]) -> str:
    """Markdown tables: ki bounds at a few ke, η bisection results."""
    lines = ["| gains | ke (N/m) | Routh (21) | delayed, T = 1 ms | delayed, T = 0.25 ms |",
             "|---|---|---|---|---|"]
    idx = sorted({0, len(r["ke"]) // 3, 2 * len(r["ke"]) // 3, len(r["ke"]) - 1})
    for c in r["curves"]:
        for i in idx:
            d1, d2 = (c["discrete"][dt][i] for dt in ("0.001", "0.00025"))
            lines.append(f"| {c['label']} | {r['ke'][i]:.3g} | {c['routh'][i]:.4g} | "
                         f"{_bound(d1)} | {_bound(d2)} |")
    lines += ["", "| law | ke (N/m) | update | stated bound Tb/(Tb+m) | largest stable η | "
              "smallest diverging η | stated bound stable |", "|---|---|---|---|---|---|---|"]
    for e in r["eta"]:
        lines.append(f"| {e['label']} | {e['ke']:g} | {e['update']} | {e['stated_bound']:.4g} | "
                     f"{fmt(e['largest_stable'], '.4g')} | {fmt(e['smallest_diverging'], '.4g')} |"
                     f" {'yes' if e['stated_bound_stable'] else 'no'} |")
    return "\n".join(lines)

