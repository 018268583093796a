"""The best gain set of a sweep as a configuration that ``iaac run --config`` accepts.

``best.toml`` holds the point's ``[controller]`` and ``[controller.filter]`` tables — the part to
copy into one's own configuration — and the point's cycle rate (1/dt), the emulated surface's
stiffness and the emulated sensor's noise; everything else is iaac's default (``iaac config
--default``, the paper's unknown-surface task on the emulated arm), since a run file gives only
what differs from it. So the file runs as it is.

The run refuses gains its sampled-loop check finds unstable or outside the range the sampled
analysis describes, so the best point is the one with the smallest objective among the
simulated-stable points whose file the run configuration accepts; the points it skips are
counted in the summary.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pyarrow as pa

from iaac.tools.sweep.spec import Spec

#: Candidates tried, best first, before giving up on finding one ``iaac run`` accepts.
MAX_CANDIDATES = 200


def controller_tables(spec: Spec, r: dict[str, Any]) -> str:
    """Point ``r``'s gains and filter as ``[controller]`` and ``[controller.filter]`` tables."""
    lines = [
        "[controller]",
        'law = "iaac"                  # integral adaptive admittance (eq. 9-14)',
        'axes = ["z"]                  # the swept force axis: set yours',
        f"m = {r['m']!r}",
        f"b = {r['b']!r}",
        f"k = {r['k']!r}",
        f"ki = {r['ki']!r}",
    ]
    u_max = r["u_max"]
    if u_max is None or math.isnan(u_max):
        lines.append('u_max = "inf"                 # the sweep did not saturate u')
    else:
        lines.append(f"u_max = {u_max!r}  # N, eq. (10)")
    lines += [
        'realization = "cascade"       # the realization the sweep simulated',
        f"ke = {r['ke']!r}  # N/m, the swept stiffness (the stability check's estimate)",
        "",
        "[controller.filter]",
        f'kind = "{r["filter_kind"]}"',
    ]
    if r["filter_kind"] != "none":
        lines.append(f"cutoff_hz = {r['filter_cutoff']!r}")
    if r["filter_kind"] == "fir":
        lines.append(f"taps = {int(r['fir_taps'])}")
        lines.append(f'window = "{spec.filter["window"]}"')
        if spec.filter["window"] == "kaiser":
            lines.append(f"attenuation_db = {float(spec.filter['attenuation_db'])!r}")
    return "\n".join(lines) + "\n"


def _point_tables(r: dict[str, Any]) -> str:
    """The point's period, stiffness and noise over the default's."""
    return (
        f"[cycle]\nrate_hz = {1.0 / r['dt']!r}\n\n"
        f"[bus.emulator.world]\nke = {r['ke']!r}  # N/m\n\n"
        f"[bus.emulator.sensor]\nforce_noise = {r['noise']!r}  # +/- N\n"
    )


def best_file(spec: Spec, r: dict[str, Any]) -> str:
    """The whole ``best.toml`` of point ``r`` (a row of the results table as a dict)."""
    head = (
        f"# Best point of sweep {spec.name!r}: point {r['point']}, "
        f"{spec.objective} = {r[spec.objective]:.6g}\n"
        f"# tuned at dt = {r['dt']:g} s, ke = {r['ke']:g} N/m, noise = {r['noise']:g} N; "
        f"predicted pole radius {r['pole_radius']:.6f} (one sample of delay)\n"
        "# The gains are per axis and apply to the force axis that was swept; every key not\n"
        "# given here is iaac's default (`iaac config --default`).\n\n"
    )
    return head + controller_tables(spec, r) + "\n" + _point_tables(r)


def refusal(text: str) -> str | None:
    """Why ``iaac run --config`` refuses ``text`` (the configuration error), or None."""
    from iaac.errors import ConfigError
    from iaac.run import config

    try:
        config.loads(text)
    except ConfigError as exc:
        return str(exc)
    return None


def choose(spec: Spec, table: pa.Table) -> tuple[int | None, str | None, int]:
    """The best row (None: no simulated-stable point), its ``best.toml``, and how many better
    simulated-stable points ``iaac run`` would refuse (skipped).

    When none of the first :data:`MAX_CANDIDATES` is accepted, the best one is returned with
    the refusal written in its file's header.
    """
    value = table.column(spec.objective).to_numpy(zero_copy_only=False).astype(np.float64)
    usable = table.column("simulated_stable").to_numpy(zero_copy_only=False) & np.isfinite(value)
    rows = np.flatnonzero(usable)
    if not len(rows):
        return None, None, 0
    order = rows[np.argsort(value[rows], kind="stable")]
    first_text = ""
    first_reason = None
    for n, row in enumerate(order[:MAX_CANDIDATES]):
        r = {name: table.column(name)[int(row)].as_py() for name in table.column_names}
        text = best_file(spec, r)
        reason = refusal(text)
        if reason is None:
            return int(row), text, n
        if n == 0:
            first_text, first_reason = text, reason
    note = (
        f"# NOTE: `iaac run` refuses this file, and the next {MAX_CANDIDATES - 1} best "
        f"points too:\n# {first_reason}\n"
    )
    return int(order[0]), note + first_text, len(order[:MAX_CANDIDATES])
