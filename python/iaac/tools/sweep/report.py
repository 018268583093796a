"""Outputs of a finished sweep: CSV export, summary, heatmaps, Pareto front, best gain set."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
from numpy.typing import NDArray

from iaac.tools.sweep.best import choose as choose_best
from iaac.tools.sweep.spec import MapSpec, Spec


def _col(table: pa.Table, name: str) -> NDArray[Any]:
    column: NDArray[Any] = table.column(name).to_numpy(zero_copy_only=False)
    return column


def write_csv(table: pa.Table, path: Path) -> None:
    """The results table as CSV."""
    pacsv.write_csv(table, path)


def summary(spec: Spec, table: pa.Table) -> dict[str, Any]:
    """Counts: points, refused points, diverged, predicted stable, disagreements."""
    ok = np.array([e is None for e in table.column("error").to_pylist()])
    return {
        "name": spec.name,
        "points": table.num_rows,
        "refused": int((~ok).sum()),
        "simulated_stable": int(_col(table, "simulated_stable").sum()),
        "diverged": int((ok & ~_col(table, "simulated_stable")).sum()),
        "routh_stable": int(_col(table, "routh_stable").sum()),
        "discrete_stable": int(_col(table, "discrete_stable").sum()),
        "disagree_routh": int(_col(table, "disagree_routh").sum()),
        "disagree_discrete": int(_col(table, "disagree_discrete").sum()),
    }


def pareto_front(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices of the points not dominated in (a, b), both minimized, NaN excluded; by a."""
    idx = np.flatnonzero(np.isfinite(a) & np.isfinite(b))
    order = idx[np.lexsort((b[idx], a[idx]))]
    front = []
    best_b = math.inf
    for i in order:
        if b[i] < best_b:
            front.append(i)
            best_b = b[i]
    return np.array(front, dtype=np.int64)


def _unique(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.unique(x[np.isfinite(x)])


def heatmap(spec: Spec, table: pa.Table, m: MapSpec, path: Path) -> bool:
    """Draw ``m.value`` over ``m.x`` × ``m.y`` (mean over the other dimensions) as a PNG; on a
    ki-axis map with fixed m, b, k, dt, draw the Routh bound (21) and the discrete delayed
    boundary (iaac.analysis.discrete_ki_bound) over it. False when an axis has < 2 values."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y = _col(table, m.x).astype(float), _col(table, m.y).astype(float)
    xs, ys = _unique(x), _unique(y)
    if len(xs) < 2 or len(ys) < 2 or len(xs) * len(ys) > 250_000:
        return False
    v = _col(table, m.value).astype(float)
    if m.value != "simulated_stable":
        # A performance map is over the stable points; cells with none stay blank (grey).
        v = np.where(_col(table, "simulated_stable"), v, np.nan)
    xi, yi = np.searchsorted(xs, x), np.searchsorted(ys, y)
    good = np.isfinite(x) & np.isfinite(y) & np.isfinite(v)
    total = np.zeros((len(ys), len(xs)))
    count = np.zeros_like(total)
    np.add.at(total, (yi[good], xi[good]), v[good])
    np.add.at(count, (yi[good], xi[good]), 1.0)
    with np.errstate(invalid="ignore"):
        grid = total / count
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.set_facecolor("0.85")
    norm = None
    finite = grid[np.isfinite(grid)]
    if (
        m.value != "simulated_stable"
        and finite.size
        and finite.min() > 0
        and finite.max() / finite.min() > 100
    ):
        from matplotlib.colors import LogNorm

        norm = LogNorm(finite.min(), finite.max())
    mesh = ax.pcolormesh(
        _edges(xs),
        _edges(ys),
        np.ma.masked_invalid(grid),
        shading="flat",
        norm=norm,
        cmap="RdYlGn" if m.value == "simulated_stable" else "viridis",
    )
    fig.colorbar(
        mesh,
        ax=ax,
        label=(
            "fraction stable (simulated)"
            if m.value == "simulated_stable"
            else f"{m.value} (stable points; grey: none)"
        ),
    )
    for setter, values in ((ax.set_xscale, xs), (ax.set_yscale, ys)):
        if values[0] > 0 and values[-1] / values[0] > 20:
            setter("log")
    _boundaries(spec, ax, m, xs, ys)
    ax.set_xlabel(m.x)
    ax.set_ylabel(m.y)
    ax.set_title(f"{spec.name}: {m.value}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _edges(v: NDArray[np.float64]) -> NDArray[np.float64]:
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    if v[0] > 0 and v[-1] / v[0] > 20:
        lv = np.log(v)
        mid = np.exp(0.5 * (lv[1:] + lv[:-1]))
        return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _boundaries(
    spec: Spec, ax: Any, m: MapSpec, xs: NDArray[np.float64], ys: NDArray[np.float64]
) -> None:
    if "ki" not in (m.x, m.y):
        return
    other = m.x if m.y == "ki" else m.y
    fixed = {}
    for name in ("m", "b", "k", "ke", "dt"):
        axis = spec.axis(name)
        if name == other:
            continue
        if axis.random or axis.size != 1:
            return  # the boundary depends on a parameter that varies within a cell
        assert axis.values is not None
        fixed[name] = float(axis.values[0])
    from iaac import analysis

    if other not in ("m", "b", "k", "ke", "dt"):
        return
    lo, hi = (xs[0], xs[-1]) if m.x == other else (ys[0], ys[-1])
    grid = np.geomspace(lo, hi, 40) if lo > 0 else np.linspace(lo, hi, 40)
    routh, discrete = [], []
    for g in grid:
        p = {**fixed, other: float(g)}
        args = (p["m"], p["b"], p["k"], p["ke"])
        routh.append(analysis.routh_bound(*args))
        discrete.append(_ki_bound(*args, p["dt"]))
    for values, style, label in (
        (routh, "C1--", "Routh bound (21)"),
        (discrete, "k-", "sampled loop, 1-sample delay"),
    ):
        if m.y == "ki":
            ax.plot(grid, values, style, lw=1.6, label=label)
        else:
            ax.plot(values, grid, style, lw=1.6, label=label)
    ax.set_xlim(_edges(xs)[[0, -1]])
    ax.set_ylim(_edges(ys)[[0, -1]])
    ax.legend(loc="best", fontsize=8)


@functools.lru_cache(maxsize=4096)
def _ki_bound(m: float, b: float, k: float, ke: float, dt: float) -> float:
    """The sampled loop's ki bound with one sample of delay (cached: every map draws it)."""
    from iaac import analysis

    return analysis.discrete_ki_bound(m, b, k, ke, dt, delay=1, rtol=1e-6)


def default_maps(spec: Spec) -> list[MapSpec]:
    """ki × ke stability and objective maps when both are swept, else none."""
    swept = [a.name for a in spec.axes if a.random or a.size > 1]
    if "ki" in swept and "ke" in swept:
        return [MapSpec("ke", "ki", "simulated_stable"), MapSpec("ke", "ki", spec.objective)]
    if len(swept) >= 2:
        return [
            MapSpec(swept[0], swept[1], "simulated_stable"),
            MapSpec(swept[0], swept[1], spec.objective),
        ]
    return []


def pareto_plot(spec: Spec, table: pa.Table, front: NDArray[np.int64], path: Path) -> None:
    """Scatter of the two Pareto objectives with the front highlighted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = (_col(table, n).astype(float) for n in spec.pareto)
    stable = _col(table, "simulated_stable")
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.scatter(a[stable], b[stable], s=6, c="0.6", label="stable points")
    ax.plot(a[front], b[front], "o-", c="C3", ms=4, label="Pareto front")
    ax.set_xlabel(spec.pareto[0])
    ax.set_ylabel(spec.pareto[1])
    ax.set_title(f"{spec.name}: Pareto front")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(spec: Spec, table: pa.Table, out: Path) -> dict[str, Any]:
    """Write the CSV, maps, Pareto front, best gain set and summary.json; return the summary."""
    write_csv(table, out / "results.csv")
    info = summary(spec, table)
    maps = []
    for i, m in enumerate(spec.maps or default_maps(spec)):
        path = out / f"map-{i}-{m.y}-{m.x}-{m.value}.png"
        if heatmap(spec, table, m, path):
            maps.append(path.name)
    info["maps"] = maps
    stable = _col(table, "simulated_stable")
    a, b = (np.where(stable, _col(table, n).astype(float), np.nan) for n in spec.pareto)
    front = pareto_front(a, b)
    pacsv.write_csv(table.take(pa.array(front, type=pa.int64())), out / "pareto.csv")
    if len(front):
        pareto_plot(spec, table, front, out / "pareto.png")
    info["pareto_points"] = len(front)
    best, text, skipped = choose_best(spec, table)
    if best is not None and text is not None:
        (out / "best.toml").write_text(text)
        info["best"] = {
            "point": int(table.column("point")[best].as_py()),
            spec.objective: float(table.column(spec.objective)[best].as_py()),
            "skipped_refused_by_run": skipped,
        }
    else:
        info["best"] = None
    (out / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
    return info
