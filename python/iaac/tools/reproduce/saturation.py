"""The saturation (10): the approach through free space, with and without it.

Eq. (10) saturates the PI stage's output ``u = ef + ki ∫ef`` at ``±uM`` before the admittance
``1/(m s² + b s + k)``. In free space (no contact yet, k = 0) the force error is ``−fd``, so
the integral winds up and ``u`` grows without bound: unsaturated, the probe accelerates all the
way to the surface and hits it at whatever speed the wind-up has reached. With (10) the
admittance sees at most ``uM``, and ``m ẍ + b ẋ = uM`` has the terminal speed ``uM / b``: the
approach speed is bounded.

The run: the sections 4–5 law (m 1, b 300, k 0, ki 5, the cascade realization, which can
saturate), fd = 5 N from t = 0, a rigid-enough surface (27 kN/m, unilateral) 30 mm below the
probe, ideal position tracking with the one-sample delay, 1 kHz — once with ``uM`` = 10 N and
once without saturation. The loop is stepped here sample by sample (the law's own ``u`` and
saturation flag read after each step).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import iaac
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

GAINS: Gains = {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 5.0}
U_MAX, FORCE, GAP, KE, DURATION = 10.0, 5.0, 0.03, 27_000.0, 1.5
#: The approach speed may exceed uM/b by this fraction (the Tustin section's one-sample lag).
SPEED_RTOL = 1e-3


def approach(u_max: float | None) -> dict[str, np.ndarray]:
    """One approach: per sample t, tool position x, speed, contact force f, u, saturated."""
    law = iaac.IntegralAdmittance(**GAINS, dt=DT, u_max=u_max)
    n = round(DURATION / DT)
    out = {key: np.zeros(n) for key in ("t", "x", "f", "u", "saturated")}
    x_cmd = 0.0
    for i in range(n):
        x = x_cmd  # ideal tracking, one sample late
        f = KE * max(0.0, -GAP - x)  # the surface at −GAP; compression > 0
        ex = law.step([0.0, 0.0, f - FORCE, 0.0, 0.0, 0.0])[2]
        x_cmd = ex  # xd = 0: the correction is the command
        out["t"][i], out["x"][i], out["f"][i] = i * DT, x, f
        u = law.u
        out["u"][i] = np.nan if u is None else u[2]
        out["saturated"][i] = law.saturated[2]
    out["speed"] = np.concatenate([[0.0], -np.diff(out["x"]) / DT])  # toward the surface > 0
    return out


def _summary(run: dict[str, np.ndarray]) -> dict[str, Any]:
    free = run["f"] <= 0.0
    contact = np.flatnonzero(~free)
    first = int(contact[0]) if contact.size else run["t"].size
    return {
        "max_approach_speed": float(np.max(run["speed"][:first])),
        "contact_at_s": float(run["t"][first]) if contact.size else None,
        "peak_force": float(np.max(run["f"])),
        "max_abs_u": float(np.nanmax(np.abs(run["u"]))),
        "saturated_fraction": float(np.mean(run["saturated"])),
    }


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance`` (for the progress bar)."""
    return 1


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Both approaches; draws ``saturation.png``."""
    advance("saturation (10): the approach with and without it")
    runs = {"saturated": approach(U_MAX), "unsaturated": approach(None)}
    fig = figure(
        out / "saturation.png",
        lambda axes: _draw(axes, runs),
        nrows=4,
        sharex=True,
        size=(10.0, 10.0),
    )
    return {
        "gains": GAINS,
        "u_max": U_MAX,
        "fd": FORCE,
        "gap_m": GAP,
        "ke": KE,
        "dt": DT,
        "speed_bound": U_MAX / GAINS["b"],
        "speed_rtol": SPEED_RTOL,
        "runs": {k: _summary(v) for k, v in runs.items()},
        "figures": [fig],
    }


def _draw(axes: Any, runs: dict[str, dict[str, np.ndarray]]) -> None:
    labels = {"saturated": f"with (10), uM = {U_MAX:g} N", "unsaturated": "without saturation"}
    for (key, r), style in zip(runs.items(), STYLES, strict=False):
        t = r["t"]
        axes[0, 0].plot(t, -r["x"] * 1e3, lw=1.2, **style, label=labels[key])
        axes[1, 0].plot(t, r["speed"] * 1e3, lw=1.2, **style, label=labels[key])
        axes[2, 0].plot(t, r["f"], lw=1.2, **style, label=labels[key])
        axes[3, 0].plot(t, r["u"], lw=1.2, **style, label=labels[key])
    axes[0, 0].axhline(GAP * 1e3, color="k", lw=1.0, label="surface, 30 mm below")
    axes[1, 0].axhline(
        U_MAX / GAINS["b"] * 1e3,
        color="k",
        lw=1.0,
        ls=":",
        label=f"uM / b = {U_MAX / GAINS['b'] * 1e3:.1f} mm/s",
    )
    axes[3, 0].axhline(-U_MAX, color="k", lw=1.0, ls=":", label="−uM")
    names = (
        "(a) probe travel toward the surface (mm)",
        "(b) approach speed (mm/s)",
        "(c) contact force (N)",
        "(d) admittance input u after (10) (N)",
    )
    for ax, name in zip(axes.flat, names, strict=True):
        ax.set_ylabel(name.split(") ", 1)[1])
        ax.set_title(name, fontsize=10)
        ax.grid(alpha=0.3)
        legend_outside(ax)
    axes[-1, 0].set_xlabel("time from the start of the approach (s)")


def claims(r: dict[str, Any]) -> list[Claim]:
    """The saturation row: the approach speed is bounded by uM/b."""
    sat, free = r["runs"]["saturated"], r["runs"]["unsaturated"]
    bound = r["speed_bound"]
    return [
        Claim(
            id="saturation.approach_speed",
            section=5,
            ref="(10), Fig. 3",
            claim="“we consider the impact of input saturation, and define the saturation "
            "function” (10): sat(u) = sign(u) uM for |u| ≥ uM, u for |u| ≤ uM",
            reading="saturating u bounds what the admittance is driven with: in free space, where "
            "the integral winds up on ef = −fd, the approach speed stays at most uM/b and "
            "|u| at most uM",
            measurement=(
                f"m 1, b 300, k 0, ki 5, fd {r['fd']:g} N, surface {r['gap_m'] * 1e3:g} mm "
                f"away: with uM = {r['u_max']:g} N the approach peaks at "
                f"{sat['max_approach_speed'] * 1e3:.2f} mm/s (uM/b = {bound * 1e3:.2f}), "
                f"|u| ≤ {sat['max_abs_u']:.3g} N, contact at {sat['contact_at_s']:.3g} s, "
                f"peak force {sat['peak_force']:.3g} N; without saturation "
                f"{free['max_approach_speed'] * 1e3:.1f} mm/s, contact at "
                f"{free['contact_at_s']:.3g} s, peak force {free['peak_force']:.3g} N"
            ),
            tolerance=f"speed within uM/b (1 + {r['speed_rtol']:g}); |u| within uM (1 + 1e-12)",
            models={
                "the approach speed": sat["max_approach_speed"] <= bound * (1 + r["speed_rtol"]),
                "the admittance input": sat["max_abs_u"] <= r["u_max"] * (1 + 1e-12),
            },
            why="m ẍ + b ẋ = uM settles at ẋ = uM/b within a few m/b = 3.3 ms; the cascade stops "
            "integrating while saturated (anti-windup), so u leaves the bound as soon as the "
            "contact force builds up",
        )
    ]
