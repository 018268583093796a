"""Throughput of ``IntegralAdmittance.filter`` against its two baselines, measured in one run.

Baselines, on the same (N, 6) force-error data and the same law (eq. (14), Fig. 5 parameters):

* ``scipy.signal.lfilter`` — the same third-order direct form, either one call per axis or one
  call on the whole (N, 6) array along axis 0, whichever is faster in the run (the baseline);
* a pure-Python per-sample loop of eq. (14) over six axes (run on a slice and scaled, as it is
  slow).

Usage: ``python benches/python/bench_admittance.py [--samples N] [--repeat R] [--json FILE]``.
Each figure is the best of R repetitions (the machine is shared and noisy; the best is the least
disturbed). Ratios are computed from figures taken in the same run; the load average before and
after is in the report. Target: the cascade ≥ 3× the faster lfilter.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import scipy.signal

import iaac

M, B, K, KI, DT = 1.0, 200.0, 1000.0, 5.0, 1e-3


def python_loop(ef: np.ndarray, num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """Eq. (14) for six axes, one sample at a time, in plain Python floats."""
    n = ef.shape[0]
    out = [[0.0] * 6 for _ in range(n)]
    e1 = [0.0] * 6
    e2 = [0.0] * 6
    e3 = [0.0] * 6
    y1 = [0.0] * 6
    y2 = [0.0] * 6
    y3 = [0.0] * 6
    b0, b1, b2, b3 = (float(c) for c in num)
    _, a1, a2, a3 = (float(c) for c in den)
    rows = ef.tolist()
    for i in range(n):
        row = rows[i]
        o = out[i]
        for j in range(6):
            e0 = row[j]
            y = (
                b0 * e0
                + b1 * e1[j]
                + b2 * e2[j]
                + b3 * e3[j]
                - a1 * y1[j]
                - a2 * y2[j]
                - a3 * y3[j]
            )
            e3[j], e2[j], e1[j] = e2[j], e1[j], e0
            y3[j], y2[j], y1[j] = y2[j], y1[j], y
            o[j] = y
    return np.asarray(out)


def best_of(repeat: int, fn) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--python-samples", type=int, default=20_000)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args(argv)

    load_before = os.getloadavg()
    rng = np.random.default_rng(0)
    ef = rng.uniform(-1.0, 1.0, size=(args.samples, 6))
    results = {}
    for realization in ("cascade", "direct"):
        law = iaac.IntegralAdmittance(M, B, K, KI, DT, realization=realization)

        def run_iaac(law: iaac.IntegralAdmittance = law) -> None:
            law.reset()
            law.filter(ef)

        t_iaac = best_of(args.repeat, run_iaac)
        results[realization] = t_iaac
    # Eq. (13)'s coefficients, the same for both realizations.
    num, den = iaac.IntegralAdmittance(M, B, K, KI, DT).coefficients(0)

    def run_lfilter() -> None:
        for j in range(6):
            scipy.signal.lfilter(num, den, ef[:, j])

    def run_lfilter_2d() -> None:
        scipy.signal.lfilter(num, den, ef, axis=0)

    t_lfilter_axes = best_of(args.repeat, run_lfilter)
    t_lfilter_2d = best_of(args.repeat, run_lfilter_2d)
    t_lfilter = min(t_lfilter_axes, t_lfilter_2d)
    py_slice = ef[: args.python_samples]
    t_python = best_of(max(1, args.repeat // 3), lambda: python_loop(py_slice, num, den))
    t_python *= args.samples / args.python_samples

    n6 = args.samples * 6
    report = {
        "samples": args.samples,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "lfilter_baseline": "per axis" if t_lfilter_axes <= t_lfilter_2d else "axis=0",
        "axis_samples_per_s": {
            "iaac_cascade": n6 / results["cascade"],
            "iaac_direct": n6 / results["direct"],
            "scipy_lfilter": n6 / t_lfilter,
            "scipy_lfilter_per_axis": n6 / t_lfilter_axes,
            "scipy_lfilter_axis0": n6 / t_lfilter_2d,
            "python_loop": n6 / t_python,
        },
        "ratio_cascade_over_lfilter": t_lfilter / results["cascade"],
        "ratio_direct_over_lfilter": t_lfilter / results["direct"],
        "ratio_cascade_over_python": t_python / results["cascade"],
        "ratio_direct_over_python": t_python / results["direct"],
    }
    print(json.dumps(report, indent=2))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
