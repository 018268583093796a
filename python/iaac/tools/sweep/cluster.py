"""The LocalCluster a sweep starts by default: one single-threaded worker process per core, with
dask's periodic bookkeeping turned down.

A sweep's tasks are long (a second or so of Rust with the GIL released), so what dask does
between them is pure overhead on the cores the simulations need. Measured on 2 idle cores
(``benches/python/bench_sweep.py``, BENCHMARKS.md), an idle 2-worker LocalCluster takes about
7 % of a core with the defaults: each worker's statistical profiler samples the running thread
every 10 ms, and every server (the scheduler, each nanny and worker) wakes every 20 ms to watch
its event loop. Neither helps a sweep, so both are turned down here; and the workers have no
memory limit, which spares the nannies (in the driver process) polling each worker's memory ten
times a second — a sweep worker holds one simulation trace. Idle, the cluster then takes about
a quarter of what it does with the defaults. Work stealing stays on (it moves a queued batch off
a slow worker).

The nannies also start their workers with ``MALLOC_TRIM_THRESHOLD_=65536`` (to hand freed memory
back to the system quickly). Setting it fixes glibc's mmap threshold at 128 KiB, so each of a
simulation trace's eleven 240 KB arrays (30 000 samples) gets its own page-aligned mapping: the
arrays then start at the same offset within a page, and the loop that writes all eleven at
index n most likely keeps evicting its own cache lines (4K aliasing; the slowdown is measured,
this cause is inferred). The batches ran 7–12 % slower for it
(measured: the same Rust batch with and without the variable, one process, and in 2 processes
at once). A sweep's memory is a trace per worker, so the sweep's workers go without it.
"""

from __future__ import annotations

from typing import Any

#: dask configuration for the sweep's LocalCluster (read when the scheduler, nannies and workers
#: start; the nannies pass it on to their worker processes).
QUIET_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


def _worker_environ() -> dict[str, Any]:
    """dask's environment for new worker processes, without ``MALLOC_TRIM_THRESHOLD_``."""
    import dask

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    return env


def local_cluster(n_workers: int) -> tuple[Any, Any]:
    """A started ``LocalCluster`` of ``n_workers`` single-threaded processes and its client."""
    import dask
    from dask.distributed import Client, LocalCluster

    config = {**QUIET_CONFIG, "distributed.nanny.pre-spawn-environ": _worker_environ()}
    with dask.config.set(config):
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=40,
            memory_limit=0,
        )
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    return client, cluster
