"""Time to validate a gain set: ``iaac.config.stability_error``, as ``iaac ctl set-gains`` runs it,
with the native sign test against the numpy scan it replaced, measured in one run.

The controller is the default configuration's (``python/iaac/default.toml``: m = 1, b = 300, k = 0,
ki = 5, ke = 27000 N/m, a 15-tap FIR at 1 kHz, so a loop delay of 8 samples), the same with a
31-tap FIR (16 samples; refused, no ki is stable at b = 300) and that with b = 1500 (accepted). "old" is the same call with ``iaac.analysis.discrete_stable`` and
``discrete_ki_bound`` swapped for the numpy implementation they had before (roots of the p-plane
polynomial, geometric scan, bisection), kept in ``tests/python/reference.py``; both must return
the same verdict and bound, which is checked.

Usage: ``python benches/python/bench_gain_check.py [--repeat N] [--old-repeat N] [--json FILE]``.
Prints one JSON line: per controller the median and p99 of one validation in ms, old and new, and
the ratio of the medians. Target: a validation in at most 10 ms.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import replace
from pathlib import Path
from unittest import mock

from iaac import analysis, config

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "python"))
from reference import discrete_ki_bound_numpy, discrete_stable_numpy  # noqa: E402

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


def old_numpy() -> AbstractContextManager[object]:
    """Context in which the analysis runs the numpy scan it had before the native sign test."""
    return mock.patch.multiple(analysis, discrete_stable=discrete_stable_numpy,
                               discrete_ki_bound=discrete_ki_bound_numpy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000)
    parser.add_argument("--old-repeat", type=int, default=30)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)

    default = config.loads(config.DEFAULT_TOML)
    rate = default.cycle.rate_hz
    fir31 = replace(default.controller, filter=replace(default.controller.filter, taps=31))
    controllers = {
        "default_fir15": default.controller,
        # Refused: 16 samples of delay leave no stable ki at b = 300 (the scan stops at its start).
        "fir31": fir31,
        # Accepted: with b = 1500 the whole scan and bisection run.
        "fir31_b1500": replace(fir31, b=(1500.0,) * 6),
    }
    report: dict[str, object] = {"rate_hz": rate, "target_ms": TARGET_MS}
    for name, ctl in controllers.items():
        new_result = config.check_stability(ctl, rate)
        with old_numpy():
            old_result = config.check_stability(ctl, rate)
        if new_result != old_result:
            raise SystemExit(f"{name}: the verdicts differ: {new_result} vs {old_result}")
        new = summary(times_ms(lambda c=ctl: config.stability_error(c, rate), args.repeat))
        with old_numpy():
            old = summary(times_ms(lambda c=ctl: config.stability_error(c, rate),
                                   args.old_repeat))
        report[name] = {
            "loop_delay_samples": ctl.loop_delay_samples(rate),
            "ki_bound": new_result[0].ki_bound,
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
