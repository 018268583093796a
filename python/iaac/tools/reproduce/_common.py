"""Helpers shared by the parts of ``iaac reproduce``: the paper, claim rows and their verdicts,
step metrics read without rounding, figures, JSON-ready numbers."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

#: The paper reproduced, as the report cites it.
PAPER = {
    "authors": "Zhiwei Wu, Yongting Chen, Wenfu Xu",
    "title": "A Light Space Manipulator with High Load-to-Weight Ratio: System Development and "
    "Compliance Control",
    "journal": "Space: Science & Technology",
    "volume": "2021",
    "article": "9760520",
    "year": 2021,
    "doi": "10.34133/2021/9760520",
}

#: Control period of every sampled loop in the report unless stated otherwise (1 kHz, the
#: engine's default cycle; the paper gives none for its section 4).
DT = 1e-3

#: Called by a part after each unit of work, with a short description of what it is doing.
Advance = Callable[[str], None]


class Gains(TypedDict):
    """One axis's gains of the law, as the bindings take them by keyword."""

    m: float
    b: float
    k: float
    ki: float


def no_progress(_: str) -> None:
    """An :data:`Advance` that does nothing (for direct calls and tests)."""


def number(x: float) -> float | None:
    """A JSON-ready float: NaN and infinities (not representable in JSON) become None."""
    x = float(x)
    return x if math.isfinite(x) else None


def numbers(xs: Sequence[float] | np.ndarray) -> list[float | None]:
    """:func:`number` over a sequence."""
    return [number(x) for x in xs]


def fmt(x: float | None, spec: str = ".3g", unit: str = "") -> str:
    """A number for the report's tables; None/NaN print as an em dash."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x:{spec}}{unit}"


def citation() -> str:
    """The paper's full reference, one line of Markdown."""
    p = PAPER
    return (
        f'{p["authors"]}, "{p["title"]}", *{p["journal"]}*, vol. {p["volume"]}, article '
        f"{p['article']} ({p['year']}), doi:[{p['doi']}](https://doi.org/{p['doi']})"
    )


# --------------------------------------------------------------------------------------------------
# Claim rows
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One row of the report's claims table: a statement of the paper and its verdict.

    The verdict is computed from ``models`` alone — one yes/no per model or column the row names
    (the paper's continuous loop (17), the sampled loop, a simulation, …) — so that a row holds
    only when it holds in every one of them, and a row that holds in one and not in another says
    so.

    Attributes:
        id: stable identifier (tests and results.json refer to it).
        section: the report section that holds the row's measurement.
        ref: where the paper states it (equation, figure or section).
        claim: the paper's statement, quoted.
        reading: how the statement is read (and where another reading has its own row).
        measurement: what was measured, with numbers.
        tolerance: how close counts as agreeing, as applied by the verdict.
        models: the verdict in each model or column the row names.
        why: why it comes out as it does.
    """

    id: str
    section: int
    ref: str
    claim: str
    reading: str
    measurement: str
    tolerance: str
    models: Mapping[str, bool] = field(default_factory=dict)
    why: str = ""

    def __post_init__(self) -> None:
        if not self.models:
            raise ValueError(f"claim {self.id}: a verdict needs at least one model")

    @property
    def holds(self) -> bool:
        """Whether the claim holds in every model the row names."""
        return all(self.models.values())

    def verdict(self) -> str:
        """The verdict in words: holds / does not hold / does not hold, with where it does."""
        if self.holds:
            return "holds"
        yes = [m for m, ok in self.models.items() if ok]
        if not yes:
            return "does not hold"
        no = [m for m, ok in self.models.items() if not ok]
        return f"does not hold: holds in {', '.join(yes)}, not in {', '.join(no)}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "id": self.id,
            "section": self.section,
            "ref": self.ref,
            "claim": self.claim,
            "reading": self.reading,
            "measurement": self.measurement,
            "tolerance": self.tolerance,
            "models": {k: bool(v) for k, v in self.models.items()},
            "holds": self.holds,
            "verdict": self.verdict(),
            "why": self.why,
        }


def trend(values: Sequence[float | None], increasing: bool, rtol: float) -> bool:
    """Whether ``values`` move in the stated direction at every step.

    A step against the direction no larger than ``rtol`` of the largest magnitude counts as no
    reversal, and the whole change must exceed that much; a missing value fails.
    """
    if len(values) < 2 or any(v is None or not math.isfinite(v) for v in values):
        return False
    v = np.asarray(values, dtype=float)
    d = np.diff(v) if increasing else -np.diff(v)
    tol = rtol * float(np.max(np.abs(v)))
    return bool(np.all(d >= -tol) and np.sum(d) > tol)


def within(measured: float | None, predicted: float | None, rtol: float) -> bool:
    """Whether ``measured`` lies within ``rtol`` (relative) of ``predicted``."""
    if measured is None or predicted is None:
        return False
    return abs(measured - predicted) <= rtol * abs(predicted)


def at_most(x: float | None, limit: float) -> bool:
    """Whether ``x`` was measured and is at most ``limit``."""
    return x is not None and math.isfinite(x) and x <= limit


# --------------------------------------------------------------------------------------------------
# Step metrics read from a response, without rounding to its samples
# --------------------------------------------------------------------------------------------------


def crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """The first time ``y`` reaches ``level``, linearly interpolated between samples; NaN if
    never."""
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (t[i] - t[i - 1]) * (level - y[i - 1]) / (y[i] - y[i - 1]))


def settling(t: np.ndarray, y: np.ndarray, final: float, band: float) -> float:
    """When ``|y − final|`` last leaves ``band · |final|``, interpolated; NaN if it never settles
    within the record."""
    width = band * abs(final)
    out = np.flatnonzero(np.abs(y - final) > width)
    if out.size == 0:
        return float(t[0])
    i = int(out[-1])
    if i == y.size - 1:
        return math.nan
    edge = final + math.copysign(width, y[i] - final)
    return float(t[i] + (t[i + 1] - t[i]) * (edge - y[i]) / (y[i + 1] - y[i]))


def step_shape(
    t: np.ndarray, y: np.ndarray, final: float = 1.0, band: float = 0.02
) -> dict[str, float]:
    """Rise time (10–90 %), half time (to 50 %), overshoot (%) and settling time (``band``) of
    a step response sampled at ``t``; crossings interpolated linearly between samples, so that
    a metric is not rounded to the sampling period."""
    return {
        "rise_time": crossing(t, y, 0.9 * final) - crossing(t, y, 0.1 * final),
        "half_time": crossing(t, y, 0.5 * final),
        "overshoot": max(0.0, 100.0 * (float(np.max(y)) - final) / final),
        "settling_time": settling(t, y, final, band),
    }


def continuous_step(num: Sequence[float], den: Sequence[float], t: np.ndarray) -> np.ndarray:
    """The unit step response of ``num/den`` (continuous, proper, stable) at the times ``t``,
    exactly, from its residues: ``y(t) = G(0) + Σ r_i e^(p_i t)``, ``r_i = N(p_i)/(p_i D'(p_i))``.

    Vectorized over ``t`` (python-control steps responses in a Python loop). The poles must be
    distinct and nonzero; nearly repeated ones make the residues cancel.

    Raises:
        ValueError: two poles closer than 1e-6 of their size.
    """
    n, d = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    p = np.roots(d)
    gap = min(
        (abs(a - b) / max(abs(a), abs(b)) for i, a in enumerate(p) for b in p[i + 1 :]), default=1.0
    )
    if gap < 1e-6 or np.any(p == 0):
        raise ValueError("continuous_step: repeated or zero poles")
    r = np.polyval(n, p) / (p * np.polyval(np.polyder(d), p))
    # Re(r e^(p t)) in real arithmetic (a complex exponential costs twice as much)
    decay = np.exp(np.multiply.outer(t, p.real))
    phase = np.multiply.outer(t, p.imag)
    y = n[-1] / d[-1] + (decay * np.cos(phase)) @ r.real - (decay * np.sin(phase)) @ r.imag
    return np.asarray(y, dtype=float)


# --------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------

#: Distinguishable traces: colour and line style together (readable without colour too).
STYLES: tuple[dict[str, Any], ...] = (
    {"color": "C0", "ls": "-"},
    {"color": "C1", "ls": "--"},
    {"color": "C2", "ls": "-."},
    {"color": "C3", "ls": ":"},
    {"color": "C4", "ls": (0, (5, 1, 1, 1, 1, 1))},
    {"color": "C5", "ls": (0, (8, 2))},
)


def legend_outside(ax: Any, **kw: Any) -> None:
    """The axis' legend to the right of its data, never over it."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8, **kw)


def figure(
    path: Path,
    draw: Callable[[Any], None],
    *,
    nrows: int = 1,
    ncols: int = 1,
    size: tuple[float, float] = (8.0, 4.5),
    sharex: bool = False,
) -> str:
    """Draw a figure with ``draw(axes)`` and save it as PNG (Agg backend); returns the file name.

    Saved with a tight bounding box, so that legends placed outside the axes are kept.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False, sharex=sharex)
    try:
        draw(axes)
        fig.tight_layout()
        fig.savefig(path, dpi=100, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path.name
