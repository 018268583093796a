"""The live status of a run on a terminal (rich ``Live``): phase, time, force and fd on the force
axes, the error, cycle statistics, faults. Off when stdout is not a terminal (a pipe or a file
gets the summary only)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from rich.markup import escape

from iaac.run.engine import fault_names
from iaac.run.summary import deadline_warning

if TYPE_CHECKING:
    from rich.console import Console
    from rich.live import Live
    from rich.table import Table

__all__ = ["LiveStatus", "status_table"]

_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")


def status_table(
    status: dict[str, Any],
    sample: NDArray[np.void] | None,
    force_axes: Sequence[int],
    phase_names: Sequence[str],
) -> Table:
    """The status panel: a two-column table from a status snapshot and the newest sample."""
    from rich.table import Table

    t = Table(show_header=False, box=None, padding=(0, 1))
    t.add_column(style="bold")
    t.add_column()
    phase = status.get("phase")
    pname = phase_names[phase] if phase is not None and 0 <= phase < len(phase_names) else "—"
    t.add_row("mode", str(status.get("mode", "—")))
    t.add_row("phase", f"{phase} {pname}" if phase is not None else "—")
    time_ns = status.get("time_ns") or 0
    t.add_row("time", f"{time_ns * 1e-9:9.3f} s")
    if sample is not None:
        for a in force_axes:
            f = float(sample["wrench_filtered"][a])
            fd = float(sample["fd"][a])
            t.add_row(_AXES[a], f"{f:+8.3f}  fd {fd:+8.3f}  error {f - fd:+8.4f}")
    t.add_row(
        "cycles",
        f"{status.get('cycles', 0)}  overruns {status.get('overruns', 0)}  "
        f"lost frames {status.get('lost_frames', 0)}  "
        f"late replies {status.get('late_replies') or 0}  "
        f"WKC errors {status.get('wkc_errors', 0)}",
    )
    warning = deadline_warning(status.get("missed_deadlines") or 0, status.get("cycles") or 0)
    if warning is not None:
        t.add_row("warning", f"[bold yellow]{escape(warning)}[/bold yellow]")
    faults = int(status.get("faults") or 0)
    names = [n for n in fault_names(faults) if n != "stopped"]
    t.add_row("faults", "[bold red]" + ", ".join(names) + "[/bold red]" if names else "none")
    return t


class LiveStatus:
    """A live status panel, refreshed by :meth:`update`; a no-op when not on a terminal.

    Args:
        force_axes: the force-controlled axes (0–5).
        phase_names: the task's phase names.
        console: where to draw (default: stdout).
        enabled: force on or off (default: on iff the console is a terminal).
    """

    def __init__(
        self,
        force_axes: Sequence[int],
        phase_names: Sequence[str],
        console: Console | None = None,
        enabled: bool | None = None,
    ) -> None:
        from rich.console import Console

        self.console = console or Console(file=sys.stdout)
        self.enabled = self.console.is_terminal if enabled is None else enabled
        self.force_axes = tuple(force_axes)
        self.phase_names = list(phase_names)
        self._live: Live | None = None
        self.updates = 0

    def __enter__(self) -> LiveStatus:
        if self.enabled:
            from rich.live import Live

            self._live = Live(
                console=self.console, refresh_per_second=10, transient=False, auto_refresh=False
            )
            self._live.__enter__()
        return self

    def update(self, status: dict[str, Any], sample: NDArray[np.void] | None) -> None:
        """Redraws with a status snapshot and the newest sample (None: none yet)."""
        if self._live is None:
            return
        self._live.update(
            status_table(status, sample, self.force_axes, self.phase_names), refresh=True
        )
        self.updates += 1

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.__exit__(None, None, None)
            self._live = None
