"""``iaac reproduce``: the paper's claims rerun with iaac, written up as a report.

One module per part: :mod:`~iaac.reproduce.fig5` (item 3, the parameter study),
:mod:`~iaac.reproduce.stability` (item 4), :mod:`~iaac.reproduce.section4` (item 5, the
simulation), :mod:`~iaac.reproduce.section5` (item 6, the experiments on the full stack: the
engine against the emulated arm), :mod:`~iaac.reproduce.accuracy` (item 7) and
:mod:`~iaac.reproduce.report` (the writer).

:func:`reproduce` runs them all and writes ``report.md``, PNG figures and ``results.json``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from iaac import __version__
from iaac.reproduce import accuracy, fig5, report, section4, section5, stability
from iaac.reproduce._common import Claim, no_progress

__all__ = ["PARTS", "reproduce", "total_steps"]

#: The parts in report order: (results key, module).
PARTS = (("fig5", fig5), ("stability", stability), ("section4", section4),
         ("section5", section5), ("accuracy", accuracy))


def total_steps(quick: bool) -> int:
    """Progress steps of a whole run (each part's ``steps`` plus one for writing the report)."""
    return sum(mod.steps(quick) for _, mod in PARTS) + 1


def reproduce(out: Path, quick: bool = False,
              advance: Callable[[str], None] = no_progress) -> dict[str, Any]:
    """Run every part, write ``out/report.md``, ``out/results.json`` and the figures.

    Args:
        out: output directory (created if missing).
        quick: shorter runs where length matters (accuracy over 120 s instead of an hour, a
            coarser ke grid, fewer bisection steps, 3 periods of the fixed-point cosine instead
            of 10) — for the test suite.
        advance: called once per step with what is being done (see :func:`total_steps`).

    Returns:
        The results, as written to results.json (before JSON conversion).
    """
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    claims: list[Claim] = []
    for key, mod in PARTS:
        results[key] = mod.run(out, quick, advance)
    claims += fig5.claims(results["fig5"])
    claims += stability.claims(results["stability"])
    claims += section4.claims(results["section4"])
    claims += section5.claims(results["section5"])
    claims += accuracy.claims(results["accuracy"])
    claims.sort(key=lambda c: c.item)
    advance("writing report")
    full = {
        "schema_version": report.SCHEMA_VERSION,
        "generator": "iaac reproduce",
        "iaac_version": __version__,
        "quick": quick,
        "elapsed_s": time.perf_counter() - start,
        "claims": [c.to_dict() for c in claims],
        **{key: results[key] for key, _ in PARTS},
        # one figure per part, or a part's list of them
        "figures": [name for key, _ in PARTS
                    for name in results[key].get("figures") or [results[key]["figure"]]],
    }
    report.write(out, full, claims)
    return full
