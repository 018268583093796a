"""The cycle's stage timing in the run summary: how long each stage of the engine's real-time
cycle took (docs/design.md §3.1), so a user sees what fits at a rate.

:func:`stage_table` turns the engine's statistics (``stats`` of the run report: ``stages``,
``work``, ``stage_bin_ns``, ``nominal_period_ns``) into the summary's ``stages`` block; a
summary without the engine's report (an offline summary of a recording) has none.
:func:`render_stages` prints it as a table: per stage (in the order the cycle runs them,
:data:`iaac._core.CYCLE_STAGES`) p50, p99, p99.9 and max in µs, and p99.9 as a share of the
period; then the whole cycle's work (wake-up to encoded outputs, the telemetry's ``busy_ns``)
and last its ``compute``, the work without the exchange (what the cycle itself computes, the wait
for the bus left out: on a network card the exchange is mostly the line's turnaround).

The percentiles are upper bin edges, known to ``resolution_us`` (a thousandth of the period);
count, mean and max are exact. The bins cover one period: a percentile beyond it lies in the
overflow bin and is the maximum in the JSON (an upper bound), ``> period`` in the table. The
stages of a cycle sum to no more than its work: the rest is the engine's bookkeeping before the
exchange.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from rich.markup import escape

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["COMPUTE", "WORK", "render_stages", "stage_table"]

#: The name of the whole work's row.
WORK = "work"
#: The name of the row of the work without the exchange.
COMPUTE = "compute"
_QUANTILES = (("p50_us", "p50_ns"), ("p99_us", "p99_ns"), ("p999_us", "p999_ns"))


def _us(ns: Any) -> float:
    """ns → µs, to the ns."""
    return round(float(ns) * 1e-3, 3)


def _row(name: str, t: Mapping[str, Any], period_ns: float) -> dict[str, Any]:
    row: dict[str, Any] = {"stage": name, "count": int(t["count"])}
    for key, ns in _QUANTILES:
        row[key] = _us(t[ns])
    row["max_us"] = _us(t["max_ns"])
    row["mean_us"] = _us(t["mean_ns"])
    row["p999_of_period"] = float(t["p999_ns"]) / period_ns if period_ns > 0 else None
    return row


def stage_table(stats: Mapping[str, Any] | None) -> dict[str, Any]:
    """The summary's ``stages`` block from the engine's statistics: ``period_us``,
    ``resolution_us``, ``rows`` (one per stage, then the work and the compute time: stage,
    count, p50_us, p99_us, p999_us, max_us, mean_us, p999_of_period); empty when ``stats``
    holds no stage timing."""
    if not stats or not isinstance(stats.get("stages"), Mapping):
        return {}
    period_ns = float(stats.get("nominal_period_ns") or 0)
    rows = [_row(str(name), t, period_ns) for name, t in stats["stages"].items()]
    rows.append(_row(WORK, stats["work"], period_ns))
    if isinstance(stats.get(COMPUTE), Mapping):
        rows.append(_row(COMPUTE, stats[COMPUTE], period_ns))
    return {
        "period_us": _us(period_ns),
        "resolution_us": _us(stats.get("stage_bin_ns") or 0),
        "rows": rows,
    }


def _percentile(us: float, period_us: float) -> str:
    """A percentile as the table prints it: beyond the period it lies in the histogram's
    overflow bin, known only to be more than the period (its value is the exact maximum)."""
    return f"> {period_us:.2f}" if period_us > 0 and us > period_us else f"{us:.2f}"


def _last_stage(rows: list[dict[str, Any]]) -> str:
    return str([r["stage"] for r in rows if r["stage"] not in (WORK, COMPUTE)][-1])


def render_stages(table: Mapping[str, Any], console: Console) -> None:
    """Prints the ``stages`` block as a table (nothing when it is empty)."""
    from rich.table import Table

    if not table.get("rows"):
        return
    t = Table(
        title=f"cycle stages (µs, percentiles to {table['resolution_us']:.3g} µs; "
        f"period {table['period_us']:.4g} µs)",
        header_style="bold",
    )
    for col in ("stage", "p50", "p99", "p99.9", "max", "p99.9 / period"):
        t.add_column(col, justify="left" if col == "stage" else "right")
    rows = table["rows"]
    period = float(table["period_us"])
    last_stage = _last_stage(rows)
    for r in rows:
        share = r["p999_of_period"]
        cells = [_percentile(r[k], period) for k in ("p50_us", "p99_us", "p999_us")]
        t.add_row(
            escape(r["stage"]),
            *cells,
            f"{r['max_us']:.2f}",
            "—" if share is None else ("> 100 %" if share > 1.0 else f"{100.0 * share:.1f} %"),
            style="bold" if r["stage"] in (WORK, COMPUTE) else None,
            end_section=r["stage"] == last_stage,  # a line above the whole work
        )
    console.print(t)
