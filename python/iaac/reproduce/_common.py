"""Helpers shared by the parts of ``iaac reproduce``: figures, JSON-ready numbers, claim rows."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Control period of every sampled loop in the report unless stated otherwise (1 kHz, the
#: engine's default cycle; the paper gives none for section 4, DESIGN §2.9).
DT = 1e-3

#: Called by a part after each unit of work, with a short description of what it is doing.
Advance = Callable[[str], None]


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


@dataclass(frozen=True)
class Claim:
    """One row of the report's top table.

    Attributes:
        id: stable identifier (tests and results.json refer to it).
        item: the issue's item number (3–7) the claim belongs to.
        claim: what the paper states.
        measurement: what iaac measured, with numbers.
        holds: True/False, or None when the row is not a yes/no question.
        why: the reason it holds or not, or what the measurement depends on.
    """

    id: str
    item: int
    claim: str
    measurement: str
    holds: bool | None
    why: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"id": self.id, "item": self.item, "claim": self.claim,
                "measurement": self.measurement, "holds": self.holds, "why": self.why}


def figure(path: Path, draw: Callable[[Any], None], *, nrows: int = 1, ncols: int = 1,
           size: tuple[float, float] = (8.0, 4.5)) -> str:
    """Draw a figure with ``draw(axes)`` and save it as PNG (Agg backend); returns the file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    try:
        draw(axes)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path.name


def monotone(values: Sequence[float], increasing: bool, rtol: float = 1e-6) -> bool:
    """Whether ``values`` move in one direction overall (first to last) and never clearly back.

    A step back smaller than ``rtol`` of the spread (rounding, a metric resolved to one sample)
    is not counted as a reversal.
    """
    v = np.asarray(values, dtype=float)
    if v.size < 2 or not np.all(np.isfinite(v)):
        return False
    d = np.diff(v) if increasing else -np.diff(v)
    tol = rtol * max(float(np.ptp(v)), 1e-300)
    return bool(np.all(d >= -tol) and np.sum(d) > tol)
