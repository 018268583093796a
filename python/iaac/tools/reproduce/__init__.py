"""``iaac reproduce``: the paper's claims rerun with iaac, written up as a report.

One module per part: :mod:`~iaac.tools.reproduce.fig5` (the parameter study of section 3),
:mod:`~iaac.tools.reproduce.stability` (the bounds (21), (22), (3), (6)),
:mod:`~iaac.tools.reproduce.saturation` ((10)), :mod:`~iaac.tools.reproduce.section4` (the
simulation),
:mod:`~iaac.tools.reproduce.section5` (the experiments on the full stack: the engine against the
emulated arm), :mod:`~iaac.tools.reproduce.accuracy` (the calculation accuracy of (14)),
:mod:`~iaac.tools.reproduce.guard` (beyond the paper: a surface stiffer than configured, with and
without the gain guard) and
:mod:`~iaac.tools.reproduce.report` (the writer).

Each part's ``claims(results)`` is a pure function of its measured results (the JSON-ready dict
written to results.json): a verdict is recomputed from them alone, so that a test can feed it a
perturbed result and see it fail. :func:`reproduce` runs every part and writes ``report.md``,
PNG figures and ``results.json``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from iaac import __version__
from iaac.tools.reproduce import (
    accuracy,
    fig5,
    guard,
    report,
    saturation,
    section4,
    section5,
    stability,
)
from iaac.tools.reproduce._common import PAPER, Claim, no_progress

__all__ = ["PARTS", "all_claims", "reproduce", "total_steps"]


class Part(Protocol):
    """What each part's module provides."""

    def steps(self, quick: bool) -> int: ...

    def run(
        self, out: Path, quick: bool, advance: Callable[[str], None] = ...
    ) -> dict[str, Any]: ...

    def claims(self, r: dict[str, Any]) -> list[Claim]: ...


#: The parts in report order: (results key, module).
PARTS: tuple[tuple[str, Part], ...] = (
    ("fig5", fig5),
    ("stability", stability),
    ("saturation", saturation),
    ("section4", section4),
    ("section5", section5),
    ("accuracy", accuracy),
    ("guard", guard),
)


def total_steps(quick: bool) -> int:
    """Progress steps of a whole run (each part's ``steps`` plus one for writing the report)."""
    return sum(mod.steps(quick) for _, mod in PARTS) + 1


def all_claims(results: dict[str, Any]) -> list[Claim]:
    """Every claim row, from the JSON-ready results of each part, in report-section order."""
    rows = [c for key, mod in PARTS if key in results for c in mod.claims(results[key])]
    return sorted(rows, key=lambda c: c.section)


def reproduce(
    out: Path, quick: bool = False, advance: Callable[[str], None] = no_progress
) -> dict[str, Any]:
    """Run every part, write ``out/report.md``, ``out/results.json`` and the figures.

    Args:
        out: output directory (created if missing).
        quick: shorter runs where length matters (accuracy over 120 s instead of an hour, a
            coarser ke grid, fewer bisection steps, 3 periods of the fixed-point cosine instead
            of 10) — for the test suite.
        advance: called once per step with what is being done (see :func:`total_steps`).

    Returns:
        The results, as written to results.json.
    """
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    # JSON-ready at once: the claims are computed from exactly what results.json holds
    results = {key: report.jsonable(mod.run(out, quick, advance)) for key, mod in PARTS}
    claims = all_claims(results)
    advance("writing report")
    full = {
        "schema_version": report.SCHEMA_VERSION,
        "generator": "iaac reproduce",
        "iaac_version": __version__,
        "paper": PAPER,
        "quick": quick,
        "elapsed_s": time.perf_counter() - start,
        "claims": [c.to_dict() for c in claims],
        **results,
        "figures": [name for key, _ in PARTS for name in results[key]["figures"]],
    }
    report.write(out, full, claims)
    return full
