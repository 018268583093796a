"""Throughput of ``iaac sweep`` on the paper's section 4 scenario (30 s at 1 kHz, 30 000 samples
per simulation): serial, and on a dask LocalCluster with 2 worker processes.

What is timed is the sweep's task, ``iaac.sweep.execute.run_batch`` (point generation, the Rust
batch with its metrics, the vectorized stability prediction, the Arrow table), so the figures are
what a sweep gets, not the bare simulator. The cluster is started and warmed up before timing.

Usage: ``python benches/python/bench_sweep.py [--points N] [--batch B] [--repeat R] [--json F]``.
Figures are the best of R repetitions (the machine is shared: note its load, printed here too).
Besides wall-clock rates it reports simulations per CPU-minute (process CPU time of the batches),
which is what "per core-minute" means on a machine whose cores are shared with other work.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from iaac import sweep
from iaac.sweep.execute import run_batch

SPEC = """
[sweep]
name = "bench"
seed = 1
batch_size = {batch}
[parameters]
ki = {{ start = 1.0, stop = 200.0, num = {points}, scale = "log" }}
"""


def timed_batch(spec: sweep.Spec, batch: int) -> tuple[int, float]:
    """Run one batch; return its row count and the CPU time it took in its process."""
    c = time.process_time()
    rows = run_batch(spec, batch).num_rows
    return rows, time.process_time() - c


def serial(spec: sweep.Spec) -> tuple[float, float]:
    """Simulations per wall second and per CPU second, one process."""
    n_batches = -(-spec.n_points // spec.batch_size)
    t, cpu = time.perf_counter(), 0.0
    for i in range(n_batches):
        cpu += timed_batch(spec, i)[1]
    return spec.n_points / (time.perf_counter() - t), spec.n_points / cpu


def cluster(spec: sweep.Spec, client: object) -> tuple[float, float]:
    """Simulations per wall second on the client's workers (results gathered to the driver)
    and per CPU second of the workers."""
    n_batches = -(-spec.n_points // spec.batch_size)
    t = time.perf_counter()
    futures = [client.submit(timed_batch, spec, i, pure=False)  # type: ignore[attr-defined]
               for i in range(n_batches)]
    cpu = sum(f.result()[1] for f in futures)
    return spec.n_points / (time.perf_counter() - t), spec.n_points / cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=2000)
    parser.add_argument("--batch", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    spec = sweep.parse_spec(SPEC.format(points=args.points, batch=args.batch))
    assert spec.template["duration"] == 30.0 and spec.axis("dt").values[0] == 1e-3

    load_before = os.getloadavg()
    run_batch(spec, 0)  # warm-up: imports, first allocation
    s_runs = [serial(spec) for _ in range(args.repeat)]
    s, s_cpu = max(r[0] for r in s_runs), max(r[1] for r in s_runs)

    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=40) as lc, Client(lc) as client:
        client.run(lambda: __import__("iaac.sweep.execute"))
        cluster(spec, client)  # warm-up
        c_runs = [cluster(spec, client) for _ in range(args.repeat)]
        c, c_cpu = max(r[0] for r in c_runs), max(r[1] for r in c_runs)
    load_after = os.getloadavg()
    result = {
        "scenario": "section4, 30 s at 1 kHz, first-order filter, noise 0.2 N",
        "points": spec.n_points, "batch_size": spec.batch_size, "repeat": args.repeat,
        "serial_per_s": round(s, 1), "cluster2_per_s": round(c, 1),
        "scaling_2_workers": round(c / s, 3),
        "per_core_minute_serial_wall": round(60 * s),
        "per_cpu_minute_serial": round(60 * s_cpu),
        "per_cpu_minute_cluster2_workers": round(60 * c_cpu),
        "cpus": os.cpu_count(), "loadavg_before": load_before, "loadavg_after": load_after,
    }
    for k, v in result.items():
        print(f"{k:26s} {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
