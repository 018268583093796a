"""The machine's floor: rt-tests' cyclictest at a master's period, CPU and priority."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from rate_result import Result, late_events, quantiles_us


def machine_floor(rate: float, duration: float, cpu: int, fifo: int) -> Result | None:
    """cyclictest, the field's measure of a machine's timer wake-up latency, for ``duration`` s:
    how late a thread that only sleeps to absolute deadlines wakes on this machine. No master
    that sleeps to its deadlines can overrun less. None without cyclictest."""
    period_us = round(1e6 / rate)
    argv = ["cyclictest", "-q", "-m", "-t1", f"-a{cpu}", f"-p{fifo}", f"-i{period_us}"]
    try:
        proc = subprocess.run(
            # cyclictest's -D takes whole seconds (a fraction makes it run for ever).
            [*argv, f"-D{max(1, round(duration))}", "-v"],
            capture_output=True,
            text=True,
            check=False,
        )
    except FileNotFoundError:
        return None
    if proc.returncode != 0:
        sys.exit(f"bench_rate: cyclictest failed: {proc.stderr.strip()}")
    # -v: one "thread: cycle: latency (µs)" line per wake-up.
    latencies = np.array(
        [int(line.rsplit(":", 1)[1]) for line in proc.stdout.splitlines() if line.count(":") == 2]
    )
    if latencies.size == 0:
        sys.exit(f"bench_rate: cyclictest printed no samples: {proc.stdout[:200]!r}")
    # cyclictest does not skip deadlines: after a stall it wakes late a few times in a row while
    # catching up, one event as the engine counts it.
    p50, p99, _, top = quantiles_us(latencies * 1000)
    nan = float("nan")
    return Result(
        what="cyclictest (the machine)",
        rate_hz=rate,
        cycles=int(latencies.size),
        overruns=late_events(latencies >= period_us),
        lost_frames=0,
        jitter_p50_us=p50,
        jitter_p99_us=p99,
        jitter_max_us=top,
        work_p50_us=nan,
        work_p99_us=nan,
        work_p999_us=nan,
        work_max_us=nan,
        busy_p99_us=nan,
        stop="completed",
    )
