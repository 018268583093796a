"""Helpers of the sweep tests: equal tables bit for bit, and one sweep run serially and on the
2-worker LocalCluster ``iaac sweep`` starts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from iaac.tools import sweep
from iaac.tools.sweep.cluster import local_cluster


def assert_same_table(a: pa.Table, b: pa.Table) -> None:
    """Equal tables, bit for bit, NaN equal to NaN (pyarrow's equals says NaN != NaN)."""
    assert a.schema == b.schema and a.num_rows == b.num_rows
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if a.schema.field(name).type == pa.float64():
            np.testing.assert_array_equal(np.array(x), np.array(y), err_msg=name)
            assert np.array_equal(np.array(x).view(np.uint64), np.array(y).view(np.uint64))
        else:
            assert x == y, name


def serial_and_two_workers(spec: sweep.Spec, tmp_path: Path) -> tuple[Any, Any, pa.Table]:
    """Run ``spec`` serially and on 2 workers; check both give the same table and best gain set.
    Returns both summaries and the table."""
    serial = sweep.run_sweep(spec, tmp_path / "serial")
    client, cluster = local_cluster(2)
    with cluster, client:
        dist = sweep.run_sweep(spec, tmp_path / "dist", client=client)
    a = pq.read_table(tmp_path / "serial" / "results.parquet")
    assert_same_table(a, pq.read_table(tmp_path / "dist" / "results.parquet"))
    assert a.num_rows == spec.n_points
    assert serial["computed"] == dist["computed"] == spec.n_points
    assert serial["best"] == dist["best"]
    assert (tmp_path / "dist" / "best.toml").read_text() == (
        tmp_path / "serial" / "best.toml"
    ).read_text()
    return serial, dist, a
