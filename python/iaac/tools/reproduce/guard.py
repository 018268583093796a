"""Beyond the paper: IAAC on a surface stiffer than it was configured for, with and without the
gain guard (docs/design.md §2.10).

The paper's premise is an unknown environment; its bound (21), and the sampled bound the
configuration checks, depend on the contact stiffness ke, which the configuration can only
guess (``controller.ke``). Both runs are the embedded default task (approach, smooth loading to
5 N, the 100 mm move over the ridge) on the full stack (the engine against the emulated arm,
virtual clock, ±0.2 N sensor noise), configured for 27 kN/m while the surface is 270 kN/m:

* gains m = 1, b = 1000, k = 0, no force filter, ki = 0.9 × the sampled bound for 27 kN/m (the
  bus's loop: two samples of delay DC-synchronous) —
  accepted by the configuration's check, unstable on the real surface;
* 2^24-count encoders (at 270 kN/m one count of the default 2^19 is several newtons, below what
  the estimate resolves);
* the loading from the contact force (1 N) to 5 N: the default task's loads from 0 N, which
  lifts the tool off the surface after contact; coming back under the integral's windup it hits
  the 270 kN/m surface at about 28 mm/s (60 N within 7 ms), which no gain guard prevents (the
  windup of docs/design.md §2.3) — that run is the third row;
* once with ``[guard] enabled = false``, once with the guard's defaults.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from iaac.run import config, engine
from iaac.tools.reproduce._common import (
    Advance,
    Claim,
    figure,
    fmt,
    no_progress,
    number,
)

#: The stiffness the configuration is written for, and the surface's, N/m.
CONFIGURED_KE = 27_000.0
SURFACE_KE = 270_000.0
#: The gains: m, b (k = 0) and ki as a fraction of the sampled bound at CONFIGURED_KE.
M, B, KI_OF_BOUND = 1.0, 1000.0, 0.9
COUNTS_PER_REV = 2**24
#: The force axis (z) in the six-vectors.
Z = 2


def ki() -> float:
    """ki: 0.9 × the sampled bound (no filter) at the configured ke, on the loop the default
    bus makes (the run configuration's own bound: its delay is the bus's sync mode's)."""
    loop = config.default().with_changes(
        {"controller": {"m": M, "b": B, "k": 0.0, "ke": CONFIGURED_KE, "filter": {"kind": "none"}}}
    )
    return KI_OF_BOUND * loop.ki_bound(Z)


def run_config(guard: bool, load_from_contact: bool = True) -> config.Config:
    """The default task on the virtual clock, configured for 27 kN/m, on 270 kN/m; with
    ``load_from_contact`` its loading starts from the contact force (1 N) instead of 0 N."""
    c = config.default().with_changes(
        {
            "cycle": {"clock": "virtual"},
            "telemetry": {"png": False},
            "bus": {
                "emulator": {
                    "world": {"ke": SURFACE_KE},
                    "drives": {"encoder_counts_per_rev": COUNTS_PER_REV},
                }
            },
            "controller": {
                "m": M,
                "b": B,
                "k": 0.0,
                "ki": ki(),
                "ke": CONFIGURED_KE,
                "filter": {"kind": "none"},
            },
            "guard": {"enabled": guard},
        }
    )
    if not load_from_contact:
        return c
    phases = [p.to_dict() for p in c.task.phases]
    contact = float(phases[0]["contact_force"])
    phases[1]["fd"] = {**phases[1]["fd"], "v0": contact}
    return c.with_changes({"task": {"phases": phases}})


def _run(c: config.Config) -> dict[str, Any]:
    """Runs ``c`` to its end (whatever stops it): the samples, the stop, the report."""
    e = engine.open_engine(c)
    e.start()
    chunks = []
    while not e.join(0.05):
        chunks.append(e.drain())
    chunks.append(e.drain())
    report = e.report if isinstance(e, engine.NativeEngine) else None
    return {
        "samples": np.concatenate(chunks),
        "stop": e.stop_reason() or {},
        "report": dict(report or {}),
    }


#: The runs: (key, guard on, loading from the contact force).
RUNS = (("without", False, True), ("with", True, True), ("with_from_zero", True, False))
LABELS = {
    "without": "IAAC without the guard",
    "with": "IAAC with the guard",
    "with_from_zero": "IAAC with the guard, loading from 0 N (the default task's)",
}


def steps(quick: bool) -> int:
    """How many times :func:`run` calls its ``advance``."""
    return len(RUNS) + 1


def _result(r: dict[str, Any]) -> dict[str, Any]:
    s = r["samples"]
    f = s["wrench_filtered"][:, Z]
    e = f - s["fd"][:, Z]
    move = s["phase"] == 2
    stopped = (s["faults"] & (1 << 31)) != 0
    tracking = move & ~stopped
    est = s["ke_estimate"][:, Z]
    ok = np.isfinite(est) & ((s["ke_confident"] & (1 << Z)) != 0)
    report = r["report"]
    return {
        "stop": {"kind": r["stop"].get("kind"), "message": r["stop"].get("message")},
        "peak_force_n": number(float(np.max(f))),
        "move_max_abs_n": number(float(np.max(np.abs(e[tracking])))) if tracking.any() else None,
        "move_rms_n": number(float(np.sqrt(np.mean(e[tracking] ** 2)))) if tracking.any() else None,
        "move_completed": bool(r["stop"].get("kind") == "completed"),
        "guard_events": [
            {k: (number(v) if isinstance(v, float) else v) for k, v in ev.items()}
            for ev in report.get("guard_events", [])
        ],
        "final_b": number(float(s["gains_b"][-1, Z])),
        "final_ki": number(float(s["gains_ki"][-1, Z])),
        "ke_estimate": number(float(est[ok][-1])) if ok.any() else None,
    }


def run(out: Path, quick: bool, advance: Advance = no_progress) -> dict[str, Any]:
    """Both runs and the figure."""
    runs = {}
    for key, on, from_contact in RUNS:
        advance(f"guard: the stiff surface, {LABELS[key]} (engine, virtual clock)")
        runs[key] = _run(run_config(on, from_contact))
    advance("guard: figure")
    fig = figure(
        out / "guard.png",
        lambda axes: _draw(axes, runs),
        nrows=3,
        sharex=True,
        size=(10.0, 8.0),
    )
    return {
        "configured_ke": CONFIGURED_KE,
        "surface_ke": SURFACE_KE,
        "gains": {"m": M, "b": B, "k": 0.0, "ki": ki(), "ki_of_bound": KI_OF_BOUND},
        "encoder_counts_per_rev": COUNTS_PER_REV,
        **{key: _result(runs[key]) for key, _, _ in RUNS},
        "figures": [fig],
    }


def _draw(grid: Any, runs: dict[str, dict[str, Any]]) -> None:
    axes = np.ravel(grid)
    for key, style in (
        ("without", {"color": "tab:red", "lw": 0.8}),
        ("with", {"color": "tab:blue", "lw": 0.8}),
    ):
        s = runs[key]["samples"]
        t = s["time_ns"] * 1e-9
        axes[0].plot(t, s["wrench_filtered"][:, Z], label=f"f, {key} the guard", **style)
    s = runs["with"]["samples"]
    t = s["time_ns"] * 1e-9
    axes[0].plot(t, s["fd"][:, Z], "k--", lw=0.8, label="fd")
    axes[0].set_ylabel("force (N)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(
        f"configured for {CONFIGURED_KE / 1e3:g} kN/m, surface {SURFACE_KE / 1e3:g} kN/m",
        fontsize=10,
    )
    axes[1].plot(t, s["gains_ki"][:, Z], color="tab:blue", lw=1.0, label="ki (1/s)")
    axes[1].set_ylabel("ki in force (1/s)")
    axes[1].legend(loc="upper right", fontsize=8)
    est, sig = s["ke_estimate"][:, Z] * 1e-3, s["ke_sigma"][:, Z] * 1e-3
    axes[2].plot(t, est, color="tab:blue", lw=1.0, label="estimate")
    axes[2].fill_between(t, est - 3 * sig, est + 3 * sig, color="tab:blue", alpha=0.2, label="±3σ")
    axes[2].axhline(SURFACE_KE * 1e-3, color="k", lw=0.8, ls="--", label="surface")
    axes[2].axhline(CONFIGURED_KE * 1e-3, color="gray", lw=0.8, ls=":", label="configured")
    axes[2].set_ylabel("ke (kN/m)")
    axes[2].set_xlabel("bus time (s)")
    axes[2].legend(loc="lower right", fontsize=8)


def claims(r: dict[str, Any]) -> list[Claim]:
    """No claim of the paper: the section is an addition (its rows are in :func:`table`)."""
    return []


def table(r: dict[str, Any]) -> str:
    """Markdown rows: IAAC with and without the guard on the stiffer surface."""
    header = (
        "| run | stop | peak force (N) | move: max / RMS \\|f − fd\\| (N) | guard changes | "
        "b, ki at the end | ke estimate (N/m) |"
    )
    lines = [header, "|---|---|---|---|---|---|---|"]
    for key, _, _ in RUNS:
        x = r[key]
        events = ", ".join(f"{e['action']} at {e['time_s']:.2f} s" for e in x["guard_events"])
        lines.append(
            f"| {LABELS[key]} | {x['stop']['kind']}: {x['stop']['message']} | "
            f"{fmt(x['peak_force_n'], '.1f')} | {fmt(x['move_max_abs_n'], '.2f')} / "
            f"{fmt(x['move_rms_n'], '.2f')} | {events or '—'} | {fmt(x['final_b'], '.0f')}, "
            f"{fmt(x['final_ki'], '.1f')} | {fmt(x['ke_estimate'], '.0f')} |"
        )
    return "\n".join(lines)
