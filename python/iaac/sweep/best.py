"""The best gain set of a sweep as a configuration that ``iaac run --config`` accepts.

``best.toml`` starts with the point's ``[controller]`` and ``[controller.filter]`` tables in
:mod:`iaac.config`'s schema — the part to copy into one's own configuration — followed by the
other sections of iaac's default configuration (``iaac config --default``, the paper's
unknown-surface task on the emulated arm) with the cycle rate set to the point's 1/dt and the
emulated surface's stiffness and noise to the point's, so the file runs as it is. ``iaac run
--config`` needs a whole file (the ``task`` section is required), hence the rest.

The run refuses gains its sampled-loop check finds unstable, and that check is more cautious
than the sweep's simulation (it counts the filter's group delay as whole samples of pure delay),
so the best point is the one with the smallest objective among the simulated-stable points whose
file :mod:`iaac.config` accepts; the points it skips are counted in the summary.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pyarrow as pa

from iaac.sweep.spec import Spec

#: The default configuration's sections replaced by the sweep's (the controller and its filter).
_OWN_SECTIONS = re.compile(r"^\[controller(\.[^\]]*)?\]")
_HEADER = re.compile(r"^\[\[?([^\]]+)\]\]?")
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
            lines.append(f"# swept with a Kaiser attenuation of {spec.filter['attenuation_db']:g} "
                         f"dB, which is not a configuration key")
    return "\n".join(lines) + "\n"


def _set(section_text: str, key: str, value: float) -> str:
    """``section_text`` with ``key = ...`` set to ``value`` (its comment kept)."""
    pattern = re.compile(rf"^({re.escape(key)}\s*=\s*)[^#\n]*?(\s*(#.*)?)$", re.M)
    text, n = pattern.subn(lambda m: f"{m.group(1)}{value!r}{m.group(2)}", section_text, count=1)
    if n != 1:
        raise RuntimeError(f"the default configuration has no {key} to set")
    return text


def _rest_of_default(r: dict[str, Any]) -> str:
    """The default configuration without its controller sections, at the point's period,
    stiffness and noise."""
    from iaac import config

    out = []
    # Split the file into (header, lines) sections; the preamble has no header.
    sections: list[tuple[str, list[str]]] = [("", [])]
    for line in config.DEFAULT_TOML.splitlines(keepends=True):
        m = _HEADER.match(line)
        if m:
            sections.append((m.group(1).strip(), [line]))
        else:
            sections[-1][1].append(line)
    for name, lines in sections:
        if name and _OWN_SECTIONS.match(f"[{name}]"):
            continue
        text = "".join(lines)
        if name == "cycle":
            text = _set(text, "rate_hz", 1.0 / r["dt"])
        elif name == "bus.world":
            text = _set(_set(text, "ke", r["ke"]), "noise", r["noise"])
        out.append(text)
    return "".join(out)


def best_file(spec: Spec, r: dict[str, Any]) -> str:
    """The whole ``best.toml`` of point ``r`` (a row of the results table as a dict)."""
    head = (f"# Best point of sweep {spec.name!r}: point {r['point']}, "
            f"{spec.objective} = {r[spec.objective]:.6g}\n"
            f"# tuned at dt = {r['dt']:g} s, ke = {r['ke']:g} N/m, noise = {r['noise']:g} N; "
            f"predicted pole radius {r['pole_radius']:.6f} (one sample of delay)\n"
            "# The gains are per axis and apply to the force axis that was swept.\n\n")
    rest = ("\n# ---- The rest is iaac's default configuration (`iaac config --default`) at the "
            "point's\n# period, stiffness and noise, so that `iaac run --config` runs this file "
            "as it is;\n# replace it with your own sections. ----\n")
    return head + controller_tables(spec, r) + rest + _rest_of_default(r)


def refusal(text: str) -> str | None:
    """Why ``iaac run --config`` refuses ``text`` (the configuration error), or None."""
    from iaac import config
    from iaac.run_config import to_run_config

    try:
        to_run_config(config.loads(text))
    except config.ConfigError as exc:
        return str(exc)
    return None


def choose(spec: Spec, table: pa.Table) -> tuple[int | None, str | None, int]:
    """The best row (None: no simulated-stable point), its ``best.toml``, and how many better
    simulated-stable points ``iaac run`` would refuse (skipped).

    When none of the first :data:`MAX_CANDIDATES` is accepted, the best one is returned with
    the refusal written in its file's header.
    """
    value = table.column(spec.objective).to_numpy(zero_copy_only=False).astype(np.float64)
    usable = (table.column("simulated_stable").to_numpy(zero_copy_only=False)
              & np.isfinite(value))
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
    note = (f"# NOTE: `iaac run` refuses this file, and the next {MAX_CANDIDATES - 1} best "
            f"points too:\n# {first_reason}\n")
    return int(order[0]), note + first_text, len(order[:MAX_CANDIDATES])
