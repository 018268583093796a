"""The run summary, from the telemetry: force error per task phase, cycle statistics, the stop.

:func:`summarize` takes a :class:`iaac.run.telemetry.Recording` (or a file path); a
:class:`SummaryAccumulator` builds the same thing block by block while a run is drained, keeping
only the columns it needs. The result, a :class:`Summary`, renders as a rich table
(:func:`render`) and as JSON (:meth:`Summary.to_dict`, the ``--summary FILE`` of ``iaac run``).

Definitions (per sample, on the force axes, filtered force ``f`` against ``fd``):

- force error ``e = f − fd``: mean, RMS, max |e| per phase and force axis, by the phase index
  of each sample (the engine's ``phase`` field); samples before the first phase (enabling, tare:
  index −1), after the task completed (index = number of phases) and from the stop's decision
  on (the ramp-down and retract) belong to no phase;
- cycles: count (samples recorded), gaps (cycle numbers missing from the record: samples dropped
  or lost before the file), overruns (cycles that woke after one or more deadlines had passed,
  ``missed > 0``) and missed deadlines (their sum), late replies (cycles with the ``reply_late``
  bit: a reply to an earlier frame came after its deadline), lost frames (cycles with
  ``frame_lost``, no reply in time, less the late replies: no reply ever came) and
  working-counter errors (cycles with that bit);
- warnings: more than :data:`MISSED_DEADLINES_WARN` of the deadlines missed (missed deadlines
  over the deadlines that passed, cycles run plus missed), with the real-time advice of the
  README's "On a real network card" (:func:`deadline_warning`, which the live status shows too);
- period: differences of consecutive wake times (ns), its percentiles; jitter: wake time minus
  deadline (``wake_ns − time_ns``, the cycle's lateness), its percentiles;
- force sensor (a run on the CAN source, :mod:`iaac.can`): the reader's frames and bad frames by
  kind, and the age of the sample each cycle used (``force_age_ns``: frame timestamp to the
  cycle), its percentiles;
- stages (from the engine's statistics, when its report is at hand): each stage of the cycle's
  work, and the whole work, in µs and as a share of the period (:mod:`iaac.run.stages`);
- emergencies (from the engine's report): the devices' CoE emergencies, each with its bus time,
  device, CiA 301 code and meaning, error register and manufacturer bytes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from rich.markup import escape

from iaac.run.stages import render_stages, stage_table

if TYPE_CHECKING:
    from rich.console import Console

    from iaac.run.telemetry import Recording

__all__ = [
    "MISSED_DEADLINES_WARN",
    "PERCENTILES",
    "CycleStats",
    "PhaseError",
    "Summary",
    "SummaryAccumulator",
    "deadline_warning",
    "render",
    "summarize",
    "write_json",
]

#: Percentiles reported for period and jitter.
PERCENTILES: tuple[float, ...] = (50.0, 90.0, 99.0, 99.9)
_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
_FRAME_LOST = 1 << 0
#: ``force_age_ns`` of a cycle that used no external sample.
_NO_AGE = 2**64 - 1
_WKC_ERROR = 1 << 1
_REPLY_LATE = 1 << 16
_AFTER_SYNC0 = 1 << 17
#: Cycles at the start of a DC run that the deviation's maximum leaves out (the lock settling,
#: crates/iaac-engine/src/dc.rs ``SETTLE_CYCLES``).
DC_SETTLE_CYCLES = 64
#: Above this fraction of the deadlines missed, the summary and the live status warn.
MISSED_DEADLINES_WARN = 0.001


def deadline_warning(missed: int, cycles: int) -> str | None:
    """The warning for a run that missed ``missed`` deadlines while running ``cycles`` cycles,
    or None when at most :data:`MISSED_DEADLINES_WARN` of the deadlines (cycles + missed) were
    missed."""
    missed, cycles = int(missed or 0), int(cycles or 0)
    deadlines = cycles + missed
    if deadlines == 0 or missed <= MISSED_DEADLINES_WARN * deadlines:
        return None
    return (
        f"missed {missed} of {deadlines} deadlines ({100.0 * missed / deadlines:.2g} %): the "
        'host did not run the cycle in time; see README, "On a real network card" (isolate '
        "a CPU, SCHED_FIFO, cyclictest)"
    )


#: Warning bits (FaultFlags): the reference held to its motion bound; fd clamped to the limit.
_REFERENCE_LIMITED = 1 << 14
_FD_CLAMPED = 1 << 15


@dataclass(frozen=True)
class PhaseError:
    """Force-error statistics of one phase on one force axis (N or N·m)."""

    phase: int
    name: str
    axis: str
    samples: int
    mean: float
    rms: float
    #: The 99th percentile of |error|: the phase's error without its single worst samples.
    p99_abs: float
    max_abs: float
    duration: float


@dataclass(frozen=True)
class CycleStats:
    """Cycle statistics (times in µs)."""

    count: int
    gaps: int
    overruns: int
    missed_deadlines: int
    lost_frames: int
    late_replies: int
    wkc_errors: int
    period_mean_us: float
    period_min_us: float
    period_max_us: float
    period_percentiles_us: dict[str, float]
    jitter_max_us: float
    jitter_percentiles_us: dict[str, float]
    #: ``bus.sync`` of the run (``"dc"`` or ``"free_run"``), None when unknown.
    sync: str | None = None
    #: DC: the largest deviation of a frame from its place after SYNC0 once the lock settled.
    dc_offset_max_us: float = math.nan
    #: DC: frames that reached the drives after the SYNC0 edge they were meant for.
    frames_after_sync0: int = 0


@dataclass(frozen=True)
class Summary:
    """What a run did: per-phase force error, cycle statistics, the stop, the files."""

    phases: tuple[PhaseError, ...]
    cycles: CycleStats
    stop: dict[str, Any] | None
    duration: float
    files: dict[str, str] = field(default_factory=dict)
    exit_status: int | None = None
    #: The CAN force source's report (reader counters, ``age_us`` percentiles), else None.
    force_sensor: dict[str, Any] | None = None
    #: Cycles in which the cycle's limits acted: ``reference_limited_cycles`` (the reference
    #: held to its speed or acceleration bound), ``fd_clamped_cycles`` (fd clamped to the force
    #: limit).
    limits: dict[str, int] = field(default_factory=dict)
    #: What the telemetry file holds: ``file``, ``samples_written``, ``samples_unrecorded``
    #: (drained after the recording stopped) and ``error`` (why it stopped: a full disk), else
    #: empty.
    telemetry: dict[str, Any] = field(default_factory=dict)
    #: What the run should not have done though it went on (:func:`deadline_warning`).
    warnings: tuple[str, ...] = ()
    #: The gain guard (docs/design.md §2.10): ``count`` (its changes, from the telemetry), and
    #: ``events`` (the engine's report: time_s, axis, action, ke, b, ki, oscillation_rms) when
    #: the run's report is at hand; the last ``ke_estimate`` per force axis (N/m, None if none).
    guard: dict[str, Any] = field(default_factory=dict)
    #: The CoE emergencies the devices sent (the engine's report): ``count`` and ``events``
    #: [{position, device, at_ns, code, register, data, meaning}], empty when the report is not
    #: at hand.
    emergencies: dict[str, Any] = field(default_factory=dict)
    #: The cycle's stage timing (:func:`iaac.run.stages.stage_table`), empty when unknown.
    stages: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The summary as JSON data (NaN → None)."""

        def num(x: Any) -> Any:
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: num(v) for k, v in x.items()}
            return x

        out = {
            "phases": [{k: num(v) for k, v in p.__dict__.items()} for p in self.phases],
            "cycles": {k: num(v) for k, v in self.cycles.__dict__.items()},
            "stop": self.stop,
            "duration_s": num(self.duration),
            "files": dict(self.files),
            "exit_status": self.exit_status,
            "limits": dict(self.limits),
            "telemetry": dict(self.telemetry),
            "warnings": list(self.warnings),
            "guard": {
                k: ([num(e) for e in v] if isinstance(v, list) else num(v))
                for k, v in self.guard.items()
            },
            "emergencies": dict(self.emergencies),
        }
        if self.force_sensor is not None:
            out["force_sensor"] = num(self.force_sensor)
        if self.stages:
            out["stages"] = self.stages
        return out


def _pct_key(p: float) -> str:
    return f"p{p:g}"


def _percentiles(x: NDArray[np.float64]) -> dict[str, float]:
    if x.size == 0:
        return {_pct_key(p): math.nan for p in PERCENTILES}
    values = np.percentile(x, PERCENTILES)
    return {_pct_key(p): float(v) for p, v in zip(PERCENTILES, values, strict=True)}


class SummaryAccumulator:
    """Builds a :class:`Summary` from blocks of samples as they are drained.

    Args:
        force_axes: indices (0–5) of the force-controlled axes.
        phase_names: names of the task phases, by index.
    """

    def __init__(
        self, force_axes: Sequence[int], phase_names: Sequence[str], sync: str | None = None
    ) -> None:
        self.force_axes = tuple(int(a) for a in force_axes)
        self.phase_names = list(phase_names)
        self.sync = sync
        self._cols: dict[str, list[NDArray[Any]]] = {
            k: []
            for k in (
                "cycle",
                "time_ns",
                "wake_ns",
                "missed",
                "faults",
                "phase",
                "error",
                "age",
                "guard_events",
                "ke",
                "dc",
            )
        }

    def add(self, samples: NDArray[np.void], phase: NDArray[np.int64]) -> None:
        """Adds a block; ``phase`` is each sample's phase index (−1 before the first)."""
        if samples.size == 0:
            return
        c = self._cols
        for name in ("cycle", "time_ns", "wake_ns", "missed", "faults"):
            c[name].append(np.asarray(samples[name]).astype(np.int64))
        c["phase"].append(np.asarray(phase, dtype=np.int64))
        f = samples["wrench_filtered"][:, self.force_axes]
        fd = samples["fd"][:, self.force_axes]
        c["error"].append(np.asarray(f - fd, dtype=np.float64))
        names = samples.dtype.names or ()
        if "guard_events" in names:
            c["guard_events"].append(np.asarray(samples["guard_events"]).astype(np.int64))
            c["ke"].append(
                np.asarray(samples["ke_estimate"][-1:, self.force_axes], dtype=np.float64)
            )
        if "force_age_ns" in names:
            age = np.asarray(samples["force_age_ns"])
            age = age[age != _NO_AGE].astype(np.float64)  # the engine's "none"
            c["age"].append(age[np.isfinite(age)])  # a recording's (NaN)
        if "dc_offset_ns" in (samples.dtype.names or ()):
            c["dc"].append(np.asarray(samples["dc_offset_ns"]).astype(np.int64))

    def force_age_us(self) -> dict[str, float]:
        """Percentiles (p50, p99) and max of the external force sample's age at use, µs."""
        parts = self._cols["age"]
        age = np.concatenate(parts) * 1e-3 if parts else np.zeros(0)
        pct = {_pct_key(p): math.nan for p in (50.0, 99.0)}
        if age.size:
            pct = {
                _pct_key(p): float(v)
                for p, v in zip((50.0, 99.0), np.percentile(age, (50.0, 99.0)), strict=True)
            }
        return {**pct, "max": float(age.max()) if age.size else math.nan, "samples": int(age.size)}

    def _col(self, name: str) -> NDArray[Any]:
        parts = self._cols[name]
        if not parts:
            return (
                np.zeros((0, len(self.force_axes)))
                if name == "error"
                else np.zeros(0, dtype=np.int64)
            )
        return np.concatenate(parts)

    def result(
        self,
        stop: dict[str, Any] | None = None,
        files: dict[str, str] | None = None,
        exit_status: int | None = None,
        force_sensor: dict[str, Any] | None = None,
        telemetry: dict[str, Any] | None = None,
        guard_events: Sequence[dict[str, Any]] | None = None,
        emergencies: Sequence[dict[str, Any]] | None = None,
        emergency_count: int | None = None,
        engine_stats: dict[str, Any] | None = None,
    ) -> Summary:
        """The summary of everything added so far (``force_sensor``: the CAN source's report,
        ``telemetry``: what the file holds, each carried as it is; ``guard_events``: the
        engine report's list of the guard's changes; ``emergencies``, ``emergency_count``: its
        CoE emergencies; ``engine_stats``: its statistics, whose stage timing the summary
        shows)."""
        cycle, t, wake = self._col("cycle"), self._col("time_ns"), self._col("wake_ns")
        missed, faults = self._col("missed"), self._col("faults")
        phase, error = self._col("phase"), self._col("error")
        stop_at = None if stop is None else stop.get("at_ns")
        phases = []
        for p in sorted(set(phase.tolist())):
            if p < 0 or p >= len(self.phase_names):
                continue  # before the task, or after it completed
            sel = phase == p
            if stop_at is not None:
                # The stop's ramp-down is not the phase's tracking.
                sel &= t < int(stop_at)
            n = int(sel.sum())
            if n == 0:
                continue
            name = self.phase_names[p] if p < len(self.phase_names) else str(p)
            span = (t[sel][-1] - t[sel][0]) * 1e-9 if n > 1 else 0.0
            for j, a in enumerate(self.force_axes):
                e = error[sel, j]
                e = e[np.isfinite(e)]
                if e.size:
                    mag = np.abs(e)
                    stats = (
                        float(e.mean()),
                        float(np.sqrt(np.mean(e * e))),
                        float(np.percentile(mag, 99)),
                        float(mag.max()),
                    )
                else:
                    stats = (math.nan,) * 4
                phases.append(PhaseError(p, name, _AXES[a], n, *stats, float(span)))
        period = np.diff(wake).astype(np.float64) * 1e-3
        jitter = (wake - t).astype(np.float64) * 1e-3
        gaps = int(np.sum(np.maximum(np.diff(cycle) - 1, 0))) if cycle.size > 1 else 0
        late = int(np.count_nonzero(faults & _REPLY_LATE))
        dc = self._col("dc")
        settled = dc[DC_SETTLE_CYCLES:] if self.sync == "dc" else dc[:0]
        dc_max = float(np.abs(settled).max()) * 1e-3 if settled.size else math.nan
        cycles = CycleStats(
            count=int(cycle.size),
            gaps=gaps,
            overruns=int(np.count_nonzero(missed > 0)),
            missed_deadlines=int(missed.sum()),
            lost_frames=max(int(np.count_nonzero(faults & _FRAME_LOST)) - late, 0),
            late_replies=late,
            wkc_errors=int(np.count_nonzero(faults & _WKC_ERROR)),
            period_mean_us=float(period.mean()) if period.size else math.nan,
            period_min_us=float(period.min()) if period.size else math.nan,
            period_max_us=float(period.max()) if period.size else math.nan,
            period_percentiles_us=_percentiles(period),
            jitter_max_us=float(jitter.max()) if jitter.size else math.nan,
            jitter_percentiles_us=_percentiles(jitter),
            sync=self.sync,
            dc_offset_max_us=dc_max,
            frames_after_sync0=int(np.count_nonzero(faults & _AFTER_SYNC0)),
        )
        duration = float((t[-1] - t[0]) * 1e-9) if t.size > 1 else 0.0
        limits = {
            "reference_limited_cycles": int(np.count_nonzero(faults & _REFERENCE_LIMITED)),
            "fd_clamped_cycles": int(np.count_nonzero(faults & _FD_CLAMPED)),
        }
        warning = deadline_warning(cycles.missed_deadlines, cycles.count)
        guard: dict[str, Any] = {}
        counts = self._col("guard_events")
        if counts.size:
            ke = self._cols["ke"][-1][-1] if self._cols["ke"] else []
            guard = {
                "count": int(counts.max()),
                "ke_estimate": {
                    _AXES[a]: float(v) for a, v in zip(self.force_axes, ke, strict=True)
                },
            }
        if guard_events is not None:
            guard["events"] = [dict(e) for e in guard_events]
        return Summary(
            tuple(phases),
            cycles,
            stop,
            duration,
            dict(files or {}),
            exit_status,
            force_sensor,
            limits,
            dict(telemetry or {}),
            () if warning is None else (warning,),
            guard,
            _emergencies(emergencies, emergency_count),
            stages=stage_table(engine_stats),
        )


def _emergencies(events: Sequence[dict[str, Any]] | None, count: int | None) -> dict[str, Any]:
    """The report's emergencies as the summary carries them (empty without a report)."""
    if events is None:
        return {}
    kept = [dict(e, data=list(e.get("data", []))) for e in events]
    return {"count": len(kept) if count is None else int(count), "events": kept}


def _phase_names(rec: Recording) -> list[str]:
    try:
        # rec.config None (a file without one) raises the TypeError caught below.
        return [str(p["kind"]) for p in rec.config["task"]["phases"]]  # type: ignore[index]
    except (TypeError, KeyError):
        return [
            p.get("name", str(p["phase"])) for p in sorted(rec.phases, key=lambda r: r["phase"])
        ]


def _sync(rec: Recording) -> str | None:
    try:
        return str(rec.config["bus"]["sync"])  # type: ignore[index]
    except (TypeError, KeyError):
        return None


def _force_axes(rec: Recording) -> list[int]:
    try:
        # rec.config None (a file without one) raises the TypeError caught below.
        return [int(a) for a in rec.config["controller"]["axes"]]  # type: ignore[index]
    except (TypeError, KeyError, ValueError):
        return [2]


def summarize(
    data: str | Path | Recording,
    force_axes: Sequence[int] | None = None,
    stop: dict[str, Any] | None = None,
) -> Summary:
    """The summary of a recording (or a telemetry file). Force axes and phase names come from
    the recorded configuration unless given; the stop from the file's stop record."""
    from iaac.run import telemetry

    rec = data if isinstance(data, telemetry.Recording) else telemetry.load(data)
    acc = SummaryAccumulator(
        _force_axes(rec) if force_axes is None else force_axes, _phase_names(rec), _sync(rec)
    )
    acc.add(rec.samples, rec.phase_index())
    if stop is None and rec.stop is not None:
        stop = rec.stop.get("stop")
    exit_status = None if rec.stop is None else rec.stop.get("exit_status")
    return acc.result(stop, exit_status=exit_status)


def write_json(summary: Summary, path: str | Path) -> Path:
    """Writes the summary as JSON (indented) and returns the path."""
    out = Path(path)
    out.write_text(
        json.dumps(summary.to_dict(), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    return out


def _f(x: float, fmt: str = ".3f") -> str:
    return "—" if not math.isfinite(x) else f"{x:{fmt}}"


def emergency_line(e: dict[str, Any]) -> str:
    """One emergency as the summary prints it: when, which device, the code with its CiA 301
    meaning, the error register and the five bytes."""
    data = " ".join(f"{int(b):02x}" for b in e.get("data", []))
    return escape(
        f"emergency: {int(e['at_ns']) * 1e-9:.3f} s {e['device']} (position {e['position']}): "
        f"{int(e['code']):#06x} {e['meaning']} (register {int(e['register']):#04x}, "
        f"data {data})"
    )


def render(summary: Summary, console: Console | None = None) -> None:
    """Prints the summary as rich tables."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console(highlight=False)
    t = Table(title="force error per phase (f − fd)", header_style="bold")
    for col in ("phase", "axis", "samples", "duration", "mean", "RMS", "p99 |e|", "max |e|"):
        t.add_column(col, justify="left" if col in ("phase", "axis") else "right")
    for p in summary.phases:
        t.add_row(
            f"{p.phase} {p.name}",
            p.axis,
            str(p.samples),
            f"{p.duration:.2f} s",
            _f(p.mean, "+.4f"),
            _f(p.rms, ".4f"),
            _f(p.p99_abs, ".4f"),
            _f(p.max_abs, ".4f"),
        )
    console.print(t)
    c = summary.cycles
    ct = Table(title="cycles", header_style="bold", show_header=False)
    ct.add_column("")
    ct.add_column("", justify="right")
    ct.add_row("cycles", f"{c.count} ({summary.duration:.3f} s)")
    ct.add_row("overruns (missed deadlines)", f"{c.overruns} ({c.missed_deadlines})")
    ct.add_row(
        "lost frames / late replies / WKC errors",
        f"{c.lost_frames} / {c.late_replies} / {c.wkc_errors}",
    )
    ct.add_row("samples missing from the record", str(c.gaps))
    if c.sync is not None:
        ct.add_row("sync", "DC (SYNC0 every cycle)" if c.sync == "dc" else "free run")
    if c.sync == "dc":
        ct.add_row(
            "DC: deviation from the place after SYNC0, max / frames after SYNC0",
            f"{_f(c.dc_offset_max_us, '.2f')} µs / {c.frames_after_sync0}",
        )
    ct.add_row(
        "period mean [min, max]",
        f"{_f(c.period_mean_us, '.2f')} µs [{_f(c.period_min_us, '.1f')}, "
        f"{_f(c.period_max_us, '.1f')}]",
    )
    ct.add_row(
        "period " + " / ".join(c.period_percentiles_us),
        " / ".join(_f(v, ".1f") for v in c.period_percentiles_us.values()) + " µs",
    )
    ct.add_row(
        "jitter " + " / ".join(c.jitter_percentiles_us) + " / max",
        " / ".join(_f(v, ".1f") for v in c.jitter_percentiles_us.values())
        + f" / {_f(c.jitter_max_us, '.1f')} µs",
    )
    lim = summary.limits
    if lim:
        # The task's own velocity steps (the stop at contact, the start of a retract) are held
        # to the acceleration bound too: a few cycles per run are normal.
        ct.add_row(
            "cycles with xr held to its motion bound / fd clamped",
            f"{lim.get('reference_limited_cycles', 0)} / {lim.get('fd_clamped_cycles', 0)}",
        )
    console.print(ct)
    render_stages(summary.stages, console)
    for e in summary.guard.get("events", []):
        console.print(
            f"guard: {e['time_s']:.3f} s axis {_AXES[int(e['axis'])]} {e['action']} "
            f"(ke ≤ {e['ke']:.0f} N/m): b {e['b']:.4g}, ki {e['ki']:.4g}"
        )
    if summary.guard.get("count", 0) > len(summary.guard.get("events", [])):
        console.print(f"guard: {summary.guard['count']} changes in all")
    for e in summary.emergencies.get("events", []):
        console.print(emergency_line(e))
    if summary.emergencies.get("count", 0) > len(summary.emergencies.get("events", [])):
        console.print(f"emergency: {summary.emergencies['count']} in all")
    for w in summary.warnings:
        console.print(f"[bold yellow]warning:[/bold yellow] {escape(w)}")
    if summary.force_sensor is not None:
        _render_force_sensor(summary.force_sensor, console)
    stop = summary.stop
    if stop is None:
        console.print("stop: [bold red]none recorded[/bold red]")
    else:
        console.print(
            f"stop: {stop.get('kind')} — {escape(str(stop.get('message')))}"
            + (f" (reaction: {stop['reaction']})" if stop.get("reaction") else "")
        )
        states = {1: "INIT", 2: "PRE-OP", 3: "BOOT", 4: "SAFE-OP", 8: "OP"}
        for e in stop.get("al_errors") or []:
            console.print(
                f"bus: device {e.get('position')} in "
                f"{states.get(e.get('state'), e.get('state'))} with AL status "
                f"{int(e.get('code', 0)):#06x} ({escape(str(e.get('text')))})"
            )
    tele = summary.telemetry
    if tele.get("error"):
        console.print(
            f"[bold yellow]telemetry: recording stopped[/bold yellow] "
            f"({escape(str(tele['error']))}): {tele.get('samples_written', 0)} samples "
            f"written, {tele.get('samples_unrecorded', 0)} not recorded"
        )
    for what, path in summary.files.items():
        console.print(f"{what}: {escape(str(path))}")


def _render_force_sensor(fs: dict[str, Any], console: Console) -> None:
    from rich.table import Table

    t = Table(
        title=escape(
            f"force sensor ({fs.get('source')}: {fs.get('interface')} "
            f"{fs.get('channel')}, {fs.get('base_id')})"
        ),
        header_style="bold",
        show_header=False,
    )
    t.add_column("")
    t.add_column("", justify="right")
    r = fs.get("reader") or {}
    t.add_row("frames / samples", f"{r.get('frames', 0)} / {r.get('samples', 0)}")
    bad = {k: v for k, v in (r.get("bad") or {}).items() if v}
    t.add_row(
        "bad frames",
        f"{r.get('bad_total', 0)}"
        + (" (" + ", ".join(f"{k} {v}" for k, v in bad.items()) + ")" if bad else ""),
    )
    if r.get("link_fault"):
        t.add_row("link fault", f"latched ({r.get('link_fault_kind')})")
    age = fs.get("age_us") or {}
    t.add_row(
        "sample age at use p50 / p99 / max",
        " / ".join(_f(float(age.get(k, math.nan)), ".0f") for k in ("p50", "p99", "max")) + " µs",
    )
    errors = {k: v for k, v in (r.get("errors") or {}).items() if v}
    if errors:
        t.add_row("reader errors", escape(", ".join(f"{k} {v}" for k, v in errors.items())))
    console.print(t)
    if fs.get("log_error"):
        # Below the table, whole: the message holds a path and the OS's words.
        dropped = (fs.get("log_frames") or {}).get("dropped", 0)
        console.print(
            f"[red]CAN log:[/red] {escape(str(fs['log_error']))} ({dropped} frames not written)"
        )
