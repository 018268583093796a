"""The LocalCluster a sweep starts by default: one single-threaded worker process per core, with
dask's periodic bookkeeping turned down.

A sweep's tasks are long (a second or so of Rust with the GIL released), so what dask does
between them is pure overhead on the cores the simulations need. Measured on 2 idle cores
(``benches/python/bench_sweep.py``, BENCHMARKS.md), an idle 2-worker LocalCluster takes about
7 % of a core with the defaults: each worker's statistical profiler samples the running thread
every 10 ms, and every server (the scheduler, each nanny and worker) wakes every 20 ms to watch
its event loop. Neither helps a sweep, so both are turned down here (to well under half).
Work stealing stays on (it moves a queued batch off a slow worker).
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


def local_cluster(n_workers: int) -> tuple[Any, Any]:
    """A started ``LocalCluster`` of ``n_workers`` single-threaded processes and its client."""
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set(QUIET_CONFIG):
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    return client, cluster
