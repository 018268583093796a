"""Time to validate a gain set as ``iaac ctl set-gains`` does: the whole run configuration with
the new gains (``Config.with_changes``, the Rust schema: ranges, the sampled loop with its
measurement delay and its filter as an exact polynomial), against the numpy scan the check used
before (roots of the p-plane polynomial with the filter read as a pure delay, geometric scan,
bisection; kept in ``tests/python/reference.py``), measured in one run.

The controllers: the default configuration's (m = 1, b = 300, k = 0, ki = 5, ke = 27000 N/m,
a 15-tap FIR at 1 kHz), the same with a 31-tap FIR, and that with b = 1500. Both verdicts are
printed; they may differ where reading the FIR as a pure delay is too pessimistic.

Usage: ``python benches/python/bench_gain_check.py [--repeat N] [--old-repeat N] [--json FILE]``.
Prints one JSON line: per controller the verdict, the median and p99 of one validation in ms, old
and new, and the ratio of the medians. Target: a validation in at most 10 ms.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from iaac.errors import ConfigError
from iaac.run import config

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "python"))
from reference import discrete_ki_bound_numpy

TARGET_MS = 10.0


def times_ms(fn: Callable[[], object], repeat: int) -> list[float]:
    """Wall time of each of ``repeat`` calls, in ms (one warm-up call first)."""
    fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(1e3 * (time.perf_counter() - t0))
    return out


def summary(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    p99 = ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]
    return {"median_ms": statistics.median(ordered), "p99_ms": p99, "n": len(ordered)}


def validate(base: config.Config, changes: dict[str, Any]) -> str:
    """The schema's verdict on ``base`` with the controller ``changes``."""
    try:
        base.with_changes({"controller": changes})
    except ConfigError as exc:
        return f"refused: {exc.allowed}"
    return "accepted"


def old_verdict(c: config.Config, changes: dict[str, Any]) -> str:
    """The numpy scan's verdict: ki below the bound of the loop with the FIR as a pure delay."""
    ctl = c.controller
    b = changes.get("b", ctl.b[2])
    taps = changes.get("filter", {}).get("taps", ctl.filter.taps)
    delay = 1 + (taps - 1) // 2
    bound = discrete_ki_bound_numpy(ctl.m[2], b, ctl.k[2], ctl.ke[2], 1.0 / c.rate_hz, delay)
    return f"ki < {bound:.4g}" if ctl.ki[2] < bound else f"refused (ki bound {bound:.4g})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000)
    parser.add_argument("--old-repeat", type=int, default=30)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)

    base = config.default()
    controllers: dict[str, dict[str, Any]] = {
        "default_fir15": {},
        "fir31": {"filter": {"taps": 31}},
        "fir31_b1500": {"filter": {"taps": 31}, "b": 1500.0},
    }
    report: dict[str, object] = {"rate_hz": base.rate_hz, "target_ms": TARGET_MS}
    for name, changes in controllers.items():
        new = summary(times_ms(lambda ch=changes: validate(base, ch), args.repeat))
        old = summary(times_ms(lambda ch=changes: old_verdict(base, ch), args.old_repeat))
        report[name] = {
            "verdict": validate(base, changes),
            "old_verdict": old_verdict(base, changes),
            "new": new,
            "old": old,
            "ratio_old_over_new": old["median_ms"] / new["median_ms"],
            "within_target": new["p99_ms"] <= TARGET_MS,
        }
    print(json.dumps(report))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
