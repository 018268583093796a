"""Running a sweep: batches of points, each batch one task that runs every simulation in Rust
(``iaac._core.sweep_batch``, GIL released) and computes the predictions vectorized; serially or
on dask.distributed; results written batch by batch as Parquet so that a killed sweep resumes.

Output layout of ``DIR``::

    spec.toml            the specification as given (a resumed sweep must match it)
    parts/batch-NNNNNNNN.parquet   one file per finished batch, written atomically
    results.parquet      all points, sorted by point index (written at the end)
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from iaac.sweep.points import generate
from iaac.sweep.predict import predict
from iaac.sweep.spec import PARAMETERS, Spec

_PART = "batch-{:08d}.parquet"


class ResumeError(ValueError):
    """The output directory holds a different sweep."""


def run_batch(spec: Spec, batch: int) -> pa.Table:
    """Compute batch ``batch`` of ``spec``: its points, metrics, predictions and verdicts."""
    from iaac import _core

    start = batch * spec.batch_size
    stop = min(start + spec.batch_size, spec.n_points)
    cols = generate(spec, start, stop)
    inputs = {name: np.ascontiguousarray(cols[name], dtype=np.float64) for name in PARAMETERS}
    inputs["seed"] = cols["seed"]
    metrics = _core.sweep_batch(inputs, **spec.template_kwargs())
    errors = metrics.pop("error")
    pred = predict(cols)
    ok = np.array([e is None for e in errors])
    simulated = ~metrics["diverged"] & ok
    table: dict[str, Any] = {**cols, **metrics, **pred}
    table["simulated_stable"] = simulated
    # A point's verdicts disagree when the simulated outcome differs from the prediction.
    table["disagree_routh"] = ok & (pred["routh_stable"] != simulated)
    table["disagree_discrete"] = ok & (pred["discrete_stable"] != simulated)
    table["error"] = pa.array(errors, type=pa.string())
    return pa.table(table)


def _write_part(table: pa.Table, path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)  # atomic: a part either exists whole or not at all


def finished_batches(out: Path) -> set[int]:
    """Indices of the batches whose part file exists in ``out``."""
    parts = out / "parts"
    if not parts.is_dir():
        return set()
    return {int(p.name[6:14]) for p in parts.glob("batch-*.parquet")}


@dataclass
class RunStats:
    """What a run did."""

    total_points: int
    computed_points: int
    reused_points: int
    seconds: float


def prepare(spec: Spec, spec_text: str, out: Path, *, restart: bool = False) -> None:
    """Create ``out`` for ``spec``, or check it holds the same sweep (to resume it)."""
    marker = out / "spec.digest"
    if restart and out.exists():
        shutil.rmtree(out / "parts", ignore_errors=True)
        marker.unlink(missing_ok=True)
    (out / "parts").mkdir(parents=True, exist_ok=True)
    if marker.exists():
        if marker.read_text().strip() != spec.digest():
            raise ResumeError(f"{out} holds results of a different specification; use another "
                              f"--out directory or --restart to discard them")
    else:
        marker.write_text(spec.digest() + "\n")
        (out / "spec.toml").write_text(spec_text)


def run(spec: Spec, out: Path, *, client: Any = None,
        progress: Callable[[int, int], None] | None = None,
        max_in_flight: int | None = None) -> RunStats:
    """Run every batch of ``spec`` not yet in ``out/parts``, serially or on a dask ``client``.

    ``progress(done_points, total_points)`` is called after each batch. Batches already written
    are not recomputed. Returns the counts of computed and reused points.
    """
    t0 = time.perf_counter()
    n_batches = -(-spec.n_points // spec.batch_size)
    done = finished_batches(out) & set(range(n_batches))
    todo = [i for i in range(n_batches) if i not in done]
    size = _batch_sizes(spec, n_batches)
    reused = int(sum(int(size[i]) for i in done))
    computed = 0
    if progress:
        progress(reused, spec.n_points)
    for batch, table in _execute(spec, todo, client, max_in_flight):
        _write_part(table, out / "parts" / _PART.format(batch))
        computed += int(table.num_rows)
        if progress:
            progress(reused + computed, spec.n_points)
    return RunStats(spec.n_points, computed, reused, time.perf_counter() - t0)


def _batch_sizes(spec: Spec, n_batches: int) -> NDArray[np.int64]:
    size = np.full(n_batches, spec.batch_size, dtype=np.int64)
    if n_batches:
        size[-1] = spec.n_points - spec.batch_size * (n_batches - 1)
    return size


def _execute(spec: Spec, todo: list[int], client: Any,
             max_in_flight: int | None) -> Iterator[tuple[int, pa.Table]]:
    if client is None:
        for batch in todo:
            yield batch, run_batch(spec, batch)
        return
    from dask.distributed import as_completed

    workers = max(1, len(client.scheduler_info().get("workers", {})))
    limit = max_in_flight or 4 * workers
    spec_future = client.scatter(spec, broadcast=True)
    pending = iter(todo)
    futures = {}
    ac = as_completed()
    for batch in pending:
        f = client.submit(run_batch, spec_future, batch, pure=False)
        futures[f.key] = batch
        ac.add(f)
        if len(futures) >= limit:
            break
    for f in ac:
        batch = futures.pop(f.key)
        table = f.result()
        f.release()
        nxt = next(pending, None)
        if nxt is not None:
            g = client.submit(run_batch, spec_future, nxt, pure=False)
            futures[g.key] = nxt
            ac.add(g)
        yield batch, table


def collect(out: Path) -> pa.Table:
    """All parts of ``out`` as one table sorted by point index."""
    parts = sorted((out / "parts").glob("batch-*.parquet"))
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return table.sort_by("point")
