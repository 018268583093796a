"""The plot of a run (``iaac plot FILE``; the PNG ``iaac run`` writes beside its telemetry).

Panels, on one time axis (bus time, s), the task phases shaded and named in a strip above:

1. force tracking on the force axis: the filtered task-frame force f and the desired fd (N);
2. the force error f − fd (N);
3. the admittance offset ex on the force axis (mm);
4. the position along the force axis (mm): the reference xr, the desired xd, the tool tip
   from the measured joints, and the surface under the tip where the run knows it (the emulated
   world);
5. cycle timing (µs): the cycle's lateness (wake − deadline) and its work, overruns marked.

Legends stand outside the data, right of each panel. The raw sensor-frame reading is not drawn:
it is another frame and another signal than the filtered task-frame f.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from iaac.run.telemetry import Recording

__all__ = ["figure", "phase_spans", "plot"]

_AXES = ("x", "y", "z", "rx", "ry", "rz")
_FORCES = ("fx", "fy", "fz", "tx", "ty", "tz")
_SHADES = ("#dbe9f6", "#fde8d0", "#dcefd9", "#efe0f3", "#f6f2c8", "#e4e4e4")


def _force_axis(rec: Recording) -> int:
    try:
        axes = rec.config["controller"]["axes"]  # type: ignore[index]
        a = axes[0]
        return _AXES.index(a) if isinstance(a, str) else int(a)
    except (TypeError, KeyError, IndexError, ValueError):
        return 2


def phase_spans(rec: Recording) -> list[tuple[float, float, str]]:
    """``(start s, end s, label)`` of every run of samples in one task phase (the phases of
    the configuration by name; ``done`` after the task completed)."""
    if rec.samples.size == 0:
        return []
    t = rec["time_ns"].astype(np.float64) * 1e-9
    ph = rec.phase_index()
    names: list[str] = []
    try:
        names = [p["kind"] for p in rec.config["task"]["phases"]]  # type: ignore[index]
    except (TypeError, KeyError):
        names = [
            p.get("name", str(p["phase"])) for p in sorted(rec.phases, key=lambda p: p["phase"])
        ]
    edges = np.flatnonzero(np.diff(ph) != 0) + 1
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [ph.size]))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    out = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        p = int(ph[s])
        if p < 0:
            continue
        label = names[p] if p < len(names) else "done"
        out.append((float(t[s]), float(t[e - 1]) + dt, f"{p} {label}" if p < len(names) else label))
    return out


def _label_rows(
    spans: list[tuple[float, float, str]], t0: float, t1: float, width_in: float
) -> list[int]:
    """A row for every label so that none overlaps the one before it in its row."""
    per_s = width_in * 72.0 / max(t1 - t0, 1e-9)  # points per second
    rows: list[float] = []  # the right end (s) of the last label in each row
    out = []
    for start, end, text in spans:
        mid = 0.5 * (start + end)
        half = 0.5 * (len(text) * 5.2 + 6.0) / per_s  # ~5.2 pt per character at 8 pt
        left, right = mid - half, mid + half
        for i, last in enumerate(rows):
            if left > last:
                rows[i] = right
                out.append(i)
                break
        else:
            rows.append(right)
            out.append(len(rows) - 1)
    return out


def _tip_positions(rec: Recording) -> NDArray[np.float64] | None:
    from iaac.run import scene

    if rec.config is None or "q" not in rec.fields:
        return None
    _, pos = scene.link_poses(rec.config.get("arm", {}), rec["q"])
    return pos[:, -1]


def plot(data: str | Path | Recording, png: str | Path, axis: int | None = None) -> Path:
    """Draws the run's plot (see the module docs) into ``png``; returns its path.

    ``axis``: the force axis (0–5; default: the first of the recorded ``controller.axes``).
    Raises ValueError when the recording has no samples.
    """
    out = Path(png)
    figure(data, axis).savefig(out, dpi=100)
    return out


def figure(data: str | Path | Recording, axis: int | None = None) -> Figure:
    """The run's plot as a matplotlib Figure (what :func:`plot` saves); the phase strip is its
    first axes, the phase labels its texts."""
    from matplotlib.figure import Figure

    from iaac.run import scene
    from iaac.run.telemetry import load

    rec = data if not isinstance(data, (str, Path)) else load(data)
    if rec.samples.size == 0:
        raise ValueError("the recording has no samples to plot")
    a = _force_axis(rec) if axis is None else int(axis)
    t = rec["time_ns"].astype(np.float64) * 1e-9
    f = rec["wrench_filtered"][:, a]
    fd = rec["fd"][:, a]
    fname = _FORCES[a]
    unit = "N" if a < 3 else "N·m"
    lin = a < 3
    pos_unit, pos_scale = ("mm", 1e3) if lin else ("mrad", 1e3)

    fig = Figure(figsize=(12, 11), layout="constrained")
    grid = fig.add_gridspec(6, 1, height_ratios=(0.32, 2.2, 1.1, 1.1, 1.6, 1.2))
    strip = fig.add_subplot(grid[0])
    axes = [fig.add_subplot(grid[i], sharex=strip) for i in range(1, 6)]
    force, err, off, posax, timing = axes
    t0, t1 = float(t[0]), float(t[-1])

    spans = phase_spans(rec)
    rows = _label_rows(spans, t0, t1, 10.0)
    nrows = max(rows, default=0) + 1
    for i, ((s, e, text), row) in enumerate(zip(spans, rows, strict=True)):
        shade = _SHADES[i % len(_SHADES)]
        for ax in axes:
            ax.axvspan(s, e, color=shade, lw=0, zorder=0)
        strip.axvspan(s, e, color=shade, lw=0)
        strip.text(
            0.5 * (s + e),
            (nrows - row - 0.5) / nrows,
            text,
            ha="center",
            va="center",
            fontsize=8,
            transform=strip.get_xaxis_transform(),
        )
    strip.set_ylim(0, 1)
    strip.set_yticks([])
    strip.set_title(f"run of {t1 - t0:.2f} s — force axis {_AXES[a]} (task frame)", fontsize=10)
    strip.tick_params(labelbottom=False)

    force.plot(t, fd, "--", lw=1.2, color="C1", label=f"{fname}d (desired)")
    force.plot(t, f, lw=0.8, color="C0", label=f"{fname} (filtered, task frame)")
    force.set_ylabel(f"force ({unit})")

    err.plot(t, f - fd, lw=0.6, color="C3", label=f"{fname} − {fname}d")
    err.axhline(0.0, color="0.4", lw=0.5)
    err.set_ylabel(f"error ({unit})")

    off.plot(t, rec["ex"][:, a] * pos_scale, lw=0.9, color="C4", label=f"ex {_AXES[a]}")
    off.axhline(0.0, color="0.4", lw=0.5)
    off.set_ylabel(f"ex ({pos_unit})")

    # Before the task starts the engine has no pose yet (xd, xr zero): not drawn.
    started = rec.phase_index() >= 0
    xr = np.where(started, rec["xr"][:, a] * pos_scale, np.nan)
    xd = np.where(started, rec["xd"][:, a] * pos_scale, np.nan)
    posax.plot(t, xr, lw=1.0, color="C2", label=f"xr {_AXES[a]}")
    posax.plot(t, xd, ":", lw=1.0, color="0.3", label=f"xd {_AXES[a]}")
    tip = _tip_positions(rec) if lin else None
    if tip is not None:
        posax.plot(
            t, tip[:, a] * pos_scale, lw=0.6, color="C0", alpha=0.7, label="tool tip (measured q)"
        )
        height = scene.surface_height(rec.config) if a == 2 else None
        if height is not None:
            posax.plot(
                t,
                height(tip[:, 0], tip[:, 1]) * pos_scale,
                lw=1.4,
                color="saddlebrown",
                label="surface under the tip",
            )
    posax.set_ylabel(f"{_AXES[a]} ({pos_unit})")

    late = (rec["wake_ns"].astype(np.int64) - rec["time_ns"].astype(np.int64)) * 1e-3
    busy = rec["busy_ns"].astype(np.float64) * 1e-3
    timing.plot(t, late, lw=0.5, color="C5", label="lateness (wake − deadline)")
    timing.plot(t, busy, lw=0.5, color="C7", label="work (wake → sample)")
    over = np.flatnonzero(rec["missed"] > 0) if "missed" in rec.fields else np.zeros(0, int)
    if over.size:
        timing.plot(t[over], late[over], "v", color="red", ms=4, label=f"overruns ({over.size})")
    timing.set_yscale("symlog", linthresh=10.0)
    timing.set_ylabel("cycle (µs)")
    timing.set_xlabel("bus time (s)")

    for ax in axes:
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.margins(x=0)
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.005, 1.0),
            fontsize=8,
            frameon=False,
            borderaxespad=0.0,
        )
        if ax is not timing:
            ax.tick_params(labelbottom=False)
    return fig
