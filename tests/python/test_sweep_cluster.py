"""``iaac sweep --scheduler``: a real ``dask scheduler`` and two ``dask worker`` processes on
loopback, started and cleaned up by the test, run the same sweep as a serial run."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from iaac.cli import main

SPEC = """
[sweep]
name = "cluster"
seed = 4
batch_size = 3
[scenario]
duration = 2.0
surface_start = 1.5
[parameters]
ki = { start = 5.0, stop = 400.0, num = 4, scale = "log" }
ke = [10000.0, 80000.0]
noise = { low = 0.0, high = 0.3 }
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[str]:
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    procs: list[subprocess.Popen[bytes]] = []
    logs = []
    try:
        for i, cmd in enumerate(
            [
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                [
                    *dask,
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    "w0",
                ],
                [
                    *dask,
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    "w1",
                ],
            ]
        ):
            log = open(tmp_path / f"dask-{i}.log", "wb")  # noqa: SIM115 - closed below
            logs.append(log)
            procs.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT))
            if i == 0:
                time.sleep(0.5)
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
            assert len(client.scheduler_info()["workers"]) == 2
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        for log in logs:
            log.close()


@pytest.mark.timeout(180)
def test_scheduler_sweep_equals_the_serial_one(cluster: str, tmp_path: Path) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    assert (
        main(["sweep", str(spec), "--out", str(tmp_path / "serial"), "--workers", "0", "--quiet"])
        == 0
    )
    assert (
        main(
            ["sweep", str(spec), "--out", str(tmp_path / "dist"), "--scheduler", cluster, "--quiet"]
        )
        == 0
    )
    a = pq.read_table(tmp_path / "serial" / "results.parquet")
    b = pq.read_table(tmp_path / "dist" / "results.parquet")
    assert a.num_rows == b.num_rows == 8
    assert a.schema == b.schema
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if isinstance(x[0], float):
            assert np.array_equal(np.array(x), np.array(y), equal_nan=True), name
        else:
            assert x == y, name
    assert (tmp_path / "dist" / "best.toml").read_text() == (
        tmp_path / "serial" / "best.toml"
    ).read_text()
