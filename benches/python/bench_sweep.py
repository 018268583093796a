"""Throughput of ``iaac sweep`` on the paper's section 4 scenario (30 s at 1 kHz, 30 000 samples
per simulation): serial, and on a dask LocalCluster with 2 worker processes.

What is timed is the sweep itself, ``iaac.tools.sweep.execute.run`` into a fresh output directory:
point generation, the Rust batches with their metrics, the vectorized stability prediction, the
Arrow tables sent back to the driver and every Parquet part written — what ``iaac sweep`` does
before its report. The cluster is started and warmed up before timing.

Usage: ``python benches/python/bench_sweep.py [--points N] [--batch B|auto] [--repeat R]
[--json F] [--performance-report HTML]``. Figures are the best of R repetitions (the machine
may be shared: its load average is printed too). Besides wall-clock rates it reports where the
CPU went during the cluster runs — the workers' threads that run the batches, their other
threads (dask's event loop, heartbeats, monitors, serialization) and the driver (the scheduler,
the nannies, the client, the Parquet writes) — against the serial run's CPU: the overhead that
decides the scaling, whatever else runs on the machine.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from iaac.tools import sweep
from iaac.tools.sweep.cluster import local_cluster
from iaac.tools.sweep.execute import choose_batch_size, prepare, run

SPEC = """
[sweep]
name = "bench"
seed = 1
batch_size = {batch}
[parameters]
ki = {{ start = 1.0, stop = 200.0, num = {points}, scale = "log" }}
"""


def _cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


def timed_run(spec: sweep.Spec, client: Any = None) -> tuple[float, float]:
    """Run the whole sweep into a fresh directory; wall seconds and driver CPU seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        prepare(spec, "", Path(tmp))
        t, c = time.perf_counter(), _cpu_seconds()
        stats = run(spec, Path(tmp), client=client)
        wall, cpu = time.perf_counter() - t, _cpu_seconds() - c
    assert stats.computed_points == spec.n_points
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=2000)
    parser.add_argument(
        "--batch", default="auto", help="points per task, or auto (the sweep's choice; the default)"
    )
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument(
        "--dask-defaults",
        action="store_true",
        help="a stock LocalCluster instead of the sweep's (the baseline)",
    )
    parser.add_argument(
        "--performance-report",
        metavar="HTML",
        help="write dask's performance report of the last cluster run",
    )
    args = parser.parse_args()
    batch = '"auto"' if args.batch == "auto" else int(args.batch)
    spec = sweep.parse_spec(SPEC.format(points=args.points, batch=batch))
    assert spec.template["duration"] == 30.0 and spec.axis("dt").values[0] == 1e-3

    load_before = os.getloadavg()
    timed_run(sweep.parse_spec(SPEC.format(points=8, batch=batch)))  # warm-up: imports
    serial = min(timed_run(spec) for _ in range(args.repeat))

    import psutil
    from dask.distributed import Client, LocalCluster, performance_report

    def worker_cpu() -> dict[int, float]:
        """CPU seconds of each thread of a worker process (the busiest runs the batches)."""
        return {t.id: t.user_time + t.system_time for t in psutil.Process().threads()}

    def split(
        before: dict[str, dict[int, float]], after: dict[str, dict[int, float]]
    ) -> tuple[float, float]:
        """(the batch threads' CPU, every other thread's) between two worker_cpu readings."""
        tasks = rest = 0.0
        for w, threads in after.items():
            delta = sorted(c - before[w].get(tid, 0.0) for tid, c in threads.items())
            tasks, rest = tasks + delta[-1], rest + sum(delta[:-1])
        return tasks, rest

    if args.dask_defaults:  # the baseline: dask's stock LocalCluster
        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
        )
        client = Client(cluster)
    else:  # what `iaac sweep` starts
        client, cluster = local_cluster(2)
    with cluster, client:
        timed_run(sweep.parse_spec(SPEC.format(points=64, batch=batch)), client)  # warm-up
        runs = []
        for i in range(args.repeat):
            report = (
                performance_report(filename=args.performance_report)
                if args.performance_report and i == args.repeat - 1
                else contextlib.nullcontext()
            )
            w0 = client.run(worker_cpu)
            with report:
                wall, driver = timed_run(spec, client)
            runs.append((wall, driver, *split(w0, client.run(worker_cpu))))
        wall, driver, tasks, others = min(runs)
    load_after = os.getloadavg()
    s, c = spec.n_points / serial[0], spec.n_points / wall
    result = {
        "scenario": "section4, 30 s at 1 kHz, first-order filter, noise 0.2 N",
        "points": spec.n_points,
        "repeat": args.repeat,
        "batch_size_serial": choose_batch_size(spec, 1),
        "batch_size_cluster2": choose_batch_size(spec, 2),
        "serial_per_s": round(s, 1),
        "cluster2_per_s": round(c, 1),
        "scaling_2_workers": round(c / s, 3),
        "per_core_minute_serial_wall": round(60 * s),
        "per_cpu_minute_serial": round(60 * spec.n_points / serial[1]),
        "cluster2_wall_s": round(wall, 3),
        "serial_cpu_s": round(serial[1], 3),
        "cluster2_task_threads_cpu_s": round(tasks, 3),
        "cluster2_worker_other_threads_cpu_s": round(others, 3),
        "cluster2_driver_cpu_s": round(driver, 3),
        "cluster2_cpu_utilization": round((tasks + others + driver) / (2 * wall), 3),
        "cluster": "dask defaults" if args.dask_defaults else "iaac.tools.sweep.cluster",
        "cpus": os.cpu_count(),
        "loadavg_before": load_before,
        "loadavg_after": load_after,
    }
    for k, v in result.items():
        print(f"{k:30s} {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
