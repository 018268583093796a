"""One measurement of the rate benchmark, and the statistics every master's row is made of."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Result:
    """One measurement: a master (or cyclictest) at one rate for one duration.

    ``overruns`` counts late wake-up *events* (woken a period or more after the deadline, a
    run of consecutive late wake-ups counted once), the same rule for every row, so that
    ``late_fraction`` compares across rows. ``work_*`` is the cycle's own work, µs: from the
    reply to the outputs being ready (decode, control, safety, encode; the wait for the bus left
    out); ``busy_p99_us`` the wake-up to the outputs being ready, the exchange included. NaN for
    cyclictest."""

    what: str
    rate_hz: float
    cycles: int
    overruns: int
    lost_frames: int
    jitter_p50_us: float
    jitter_p99_us: float
    jitter_max_us: float
    work_p50_us: float
    work_p99_us: float
    work_p999_us: float
    work_max_us: float
    busy_p99_us: float
    stop: str

    @property
    def late_fraction(self) -> float:
        return self.overruns / self.cycles if self.cycles else 1.0


def quantiles_us(values_ns: np.ndarray) -> tuple[float, float, float, float]:
    """p50, p99, p99.9 and the maximum, µs (NaN when empty)."""
    if values_ns.size == 0:
        return (float("nan"),) * 4
    q = np.quantile(values_ns, [0.5, 0.99, 0.999]) / 1e3
    return float(q[0]), float(q[1]), float(q[2]), float(values_ns.max()) / 1e3


def late_events(late: np.ndarray) -> int:
    """How many runs of consecutive ``True`` (late wake-ups) ``late`` holds."""
    if late.size == 0:
        return 0
    return int(late[0]) + int(np.count_nonzero(late[1:] & ~late[:-1]))
