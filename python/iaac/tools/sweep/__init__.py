"""Gain sweeps and robustness maps: many closed-loop runs of the section 4 loop, on dask.

A sweep is described by a TOML specification (:data:`EXAMPLE`, ``docs/sweep.md``):

>>> from iaac.tools import sweep
>>> spec = sweep.parse_spec(sweep.EXAMPLE)  # doctest: +SKIP
>>> info = sweep.run_sweep(spec, "out", scheduler=None)  # doctest: +SKIP

Modules: :mod:`~iaac.tools.sweep.spec` (parsing and validation),
:mod:`~iaac.tools.sweep.points` (deterministic point generation), :mod:`~iaac.tools.sweep.predict`
(Routh and sampled-loop stability), :mod:`~iaac.tools.sweep.execute` (batches, dask, Parquet
parts, resume), :mod:`~iaac.tools.sweep.report` (CSV, maps, Pareto front, best gain set).
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from iaac.tools.sweep.execute import ResumeError, RunStats, collect, prepare, run
from iaac.tools.sweep.spec import MAX_POINTS, Spec, SpecError, load, parse

__all__ = [
    "EXAMPLE",
    "MAX_POINTS",
    "ResumeError",
    "RunStats",
    "Spec",
    "SpecError",
    "load",
    "parse",
    "parse_spec",
    "run_sweep",
]

#: The commented example printed by ``iaac sweep --example``.
EXAMPLE = """\
# iaac sweep specification (TOML). Run: iaac sweep THIS_FILE --out DIR
# Every key is optional; unknown keys are refused. Units SI (kg, N/s/m, N/m, 1/s, s, N, m, Hz).

[sweep]
name = "ki-ke"             # used in titles and the best-gain comment
scenario = "section4"      # "section4" (paper Fig. 7: 30 s, 10 N step, surface moves at 10 s),
                           # "force_step" (5 s on a still surface) or "profile" (a task profile:
                           # fd, xd, surface and phases in [scenario], docs/sweep.md)
seed = 1                   # base seed; point i's noise seed is derived from (seed, i)
samples = 1                # random draws per grid point (for parameters given as low/high)
batch_size = "auto"        # points per task (each runs them all in Rust, GIL released); "auto":
                           # chosen from the points and the workers
objective = "hold_rms_error"                 # ranks points, minimized; the best goes to best.toml
pareto = ["settling_time", "track_rms_error"] # two metrics, both minimized

[scenario]                 # overrides of the scenario's template
duration = 30.0            # s
force = 10.0               # N, the target (compression)
surface_start = 10.0       # s: the surface starts to move; end of the step and hold windows
hold_start = 5.0           # s: start of the hold window (error band on the still surface)
gap = 0.0                  # m: start this far off the surface (measures the impact peak)
contact = "unilateral"     # or "bilateral" (the paper's linear spring)
divergence_force = 5.0     # N: |f - fd| over the last tenth of the run above this = diverged

[filter]
kind = "first_order"       # "none", "first_order" or "fir" (cutoff per point: filter_cutoff);
                           # a list, e.g. ["none", "first_order", "fir"], sweeps the kind
taps = 31                  # fir only; a list sweeps it
window = "hamming"         # fir only: rectangular, hann, hamming, blackman, kaiser

# Each parameter: a number (fixed), a list (grid values), a grid table
# {start, stop, num, scale = "linear" | "log"}, or a random range {low, high, scale}.
[parameters]
m = 1.0
b = 300.0
k = 0.0
ki = { start = 2.0, stop = 600.0, num = 12, scale = "log" }
u_max = "none"             # or a number > 0 (saturation of eq. 10), or a list
dt = 0.001
ke = { start = 5000.0, stop = 200000.0, num = 8, scale = "log" }
noise = 0.2                # N, half-width of the uniform measurement noise
surface_amplitude = 0.01   # m
surface_frequency = 0.2    # Hz
filter_cutoff = 30.0       # Hz

# Heatmaps (PNG); with ki on an axis the Routh bound (21) and the sampled-loop boundary are drawn.
[[maps]]
x = "ke"
y = "ki"
value = "simulated_stable"

[[maps]]
x = "ke"
y = "ki"
value = "hold_rms_error"
"""


def parse_spec(text: str, *, force: bool = False) -> Spec:
    """Parse and validate a specification given as TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"not valid TOML: {exc}") from exc
    return parse(data, force=force)


def run_sweep(
    spec: Spec,
    out: str | Path,
    *,
    spec_text: str = "",
    client: Any = None,
    restart: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) ``spec`` into ``out`` and write every output; return the summary.

    ``client``: a ``dask.distributed.Client``, or None to run serially in this process.
    """
    out = Path(out)
    prepare(spec, spec_text, out, restart=restart)
    stats = run(spec, out, client=client, progress=progress)
    table = collect(out)
    import pyarrow.parquet as pq

    from iaac.tools.sweep.report import write_outputs

    pq.write_table(table, out / "results.parquet")
    info = write_outputs(spec, table, out)
    info.update(
        computed=stats.computed_points, reused=stats.reused_points, seconds=round(stats.seconds, 3)
    )
    import json

    (out / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
    return info
