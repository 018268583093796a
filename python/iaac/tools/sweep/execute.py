"""Running a sweep: batches of points, each batch one task that runs every simulation in Rust
(``iaac._core.sweep_batch``, GIL released) and computes the predictions vectorized; serially or
on dask.distributed; results written batch by batch as Parquet so that a killed sweep resumes.

Output layout of ``DIR``::

    spec.toml            the specification as given (a resumed sweep must match it)
    batch_size           the points per batch it started with (a resume cuts the same batches)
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

from iaac.tools.sweep.points import generate
from iaac.tools.sweep.predict import predict
from iaac.tools.sweep.spec import PARAMETERS, Spec

_PART = "batch-{:08d}.parquet"


class ResumeError(ValueError):
    """The output directory holds a different sweep."""


def run_batch(spec: Spec, start: int, stop: int) -> pa.Table:
    """Compute points ``start`` to ``stop`` (exclusive) of ``spec``: their parameters, metrics,
    predictions and verdicts, as one Arrow table (a few dozen columns: compact to send back)."""
    cols = generate(spec, start, stop)
    metrics, errors = _simulate(spec, cols)
    pred = predict(cols)
    ok = np.array([e is None for e in errors], dtype=bool)
    simulated = ~metrics["diverged"] & ok
    table: dict[str, Any] = {**cols, **metrics, **pred}
    table["simulated_stable"] = simulated
    # A point's verdicts disagree when the simulated outcome differs from the prediction.
    table["disagree_routh"] = ok & (pred["routh_stable"] != simulated)
    table["disagree_discrete"] = ok & (pred["discrete_stable"] != simulated)
    table["error"] = pa.array(errors, type=pa.string())
    return pa.table(table)


def _simulate(
    spec: Spec, cols: dict[str, NDArray[Any]]
) -> tuple[dict[str, NDArray[Any]], list[Any]]:
    """The Rust metrics of every point of ``cols``: one ``sweep_batch`` call per filter (kind,
    taps) present, GIL released for each, the results put back in point order."""
    from iaac import _core

    n = len(cols["point"])
    kinds = cols["filter_kind"]
    taps = np.where(kinds == "fir", cols["fir_taps"], 0)  # taps matter for FIR points only
    metrics: dict[str, NDArray[Any]] = {}
    errors: list[Any] = [None] * n
    for kind, n_taps in sorted({(str(k), int(t)) for k, t in zip(kinds, taps, strict=True)}):
        rows = np.flatnonzero((kinds == kind) & (taps == n_taps))
        inputs = {
            name: np.ascontiguousarray(cols[name][rows], dtype=np.float64) for name in PARAMETERS
        }
        inputs["seed"] = np.ascontiguousarray(cols["seed"][rows])
        got = _core.sweep_batch(inputs, **spec.template_kwargs(kind, n_taps))
        for i, e in zip(rows, got.pop("error"), strict=True):
            errors[i] = e
        for band in ("max", "rms"):  # the phases' bands: n × phases, point by point
            band_error = got.pop(f"phase_{band}_error")
            assert isinstance(band_error, np.ndarray)  # of the values only "error" is a list
            flat = band_error.reshape(len(rows), len(spec.task.phases))
            for j, (phase, _) in enumerate(spec.task.phases):
                got[f"phase_{phase}_{band}_error"] = flat[:, j]
        for name, values in got.items():
            assert isinstance(values, np.ndarray)  # "error" was taken out above
            if name not in metrics:
                metrics[name] = np.empty(n, dtype=values.dtype)
            metrics[name][rows] = values
    return metrics, errors


#: Simulated samples per task when the batch size is chosen (``batch_size = "auto"``): about
#: two thirds of a second of one core at ~30 M samples/s, long against dask's few milliseconds of
#: overhead per task (section 4 at 1 kHz: 30 000 samples per point, 666 points per task).
TASK_SAMPLES = 20_000_000
#: At least this many tasks per worker, so that a small sweep still keeps every worker busy to
#: the end (with one task per worker, one slow worker would hold up the whole sweep).
TASKS_PER_WORKER = 4


def choose_batch_size(spec: Spec, workers: int) -> int:
    """Points per task: ``spec.batch_size`` when given, else from the points and the workers.

    The points are cut into at most k × ``workers`` batches of one size (the last one smaller),
    so every worker gets about as many and none idles long while another finishes; k is at least
    :data:`TASKS_PER_WORKER`, and larger when needed for a batch to simulate at most about
    :data:`TASK_SAMPLES` samples (its cost: the run length over the smallest period).
    """
    if spec.batch_size is not None:
        return spec.batch_size
    dt = spec.axis("dt")
    if dt.random:
        smallest_dt = dt.low
    else:
        assert dt.values is not None  # a grid axis has its values
        smallest_dt = float(np.min(dt.values))
    samples = max(1.0, spec.template["duration"] / smallest_dt)
    cap = max(1, int(TASK_SAMPLES // samples))
    workers = max(1, workers)
    per_worker = max(TASKS_PER_WORKER, -(-spec.n_points // (workers * cap)))
    return max(1, -(-spec.n_points // (workers * per_worker)))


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
        (out / _BATCH_FILE).unlink(missing_ok=True)
    (out / "parts").mkdir(parents=True, exist_ok=True)
    if marker.exists():
        if marker.read_text().strip() != spec.digest():
            raise ResumeError(
                f"{out} holds results of a different specification; use another "
                f"--out directory or --restart to discard them"
            )
    else:
        marker.write_text(spec.digest() + "\n")
        (out / "spec.toml").write_text(spec_text)


#: The batch size a sweep started with, kept so that a resume cuts the same batches (the part
#: files are numbered by batch) whatever number of workers it runs on.
_BATCH_FILE = "batch_size"


def _batch_size(spec: Spec, out: Path, workers: int) -> int:
    path = out / _BATCH_FILE
    if path.exists():
        text = path.read_text().strip()
        if not text.isdigit() or int(text) < 1:
            raise ResumeError(
                f"{path} = {text!r} is not a batch size (a positive integer); "
                f"use --restart to discard the results in {out}"
            )
        return int(text)
    if finished_batches(out) and spec.batch_size is None:
        # Parts without the record: written before batch sizes were chosen, with another size.
        raise ResumeError(
            f"{out} holds batches of an unknown size (no {_BATCH_FILE} file); "
            f"set sweep.batch_size to the size they were run with, or use "
            f"--restart to discard them"
        )
    size = choose_batch_size(spec, workers)
    path.write_text(f"{size}\n")
    return size


def run(
    spec: Spec,
    out: Path,
    *,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
    max_in_flight: int | None = None,
) -> RunStats:
    """Run every batch of ``spec`` not yet in ``out/parts``, serially or on a dask ``client``.

    ``progress(done_points, total_points)`` is called after each batch. Batches already written
    are not recomputed. Returns the counts of computed and reused points.
    """
    t0 = time.perf_counter()
    workers = 1 if client is None else max(1, len(client.scheduler_info().get("workers", {})))
    size = _batch_size(spec, out, workers)
    n_batches = -(-spec.n_points // size)
    done = finished_batches(out) & set(range(n_batches))
    ranges = [(i * size, min((i + 1) * size, spec.n_points)) for i in range(n_batches)]
    todo = [i for i in range(n_batches) if i not in done]
    reused = sum(ranges[i][1] - ranges[i][0] for i in done)
    computed = 0
    if progress:
        progress(reused, spec.n_points)
    for batch, table in _execute(
        spec, [(i, *ranges[i]) for i in todo], client, workers, max_in_flight
    ):
        _write_part(table, out / "parts" / _PART.format(batch))
        computed += int(table.num_rows)
        if progress:
            progress(reused + computed, spec.n_points)
    return RunStats(spec.n_points, computed, reused, time.perf_counter() - t0)


def _execute(
    spec: Spec,
    todo: list[tuple[int, int, int]],
    client: Any,
    workers: int,
    max_in_flight: int | None,
) -> Iterator[tuple[int, pa.Table]]:
    """Yield ``(batch, table)`` for each ``(batch, start, stop)`` of ``todo`` as it finishes."""
    if client is None:
        for batch, start, stop in todo:
            yield batch, run_batch(spec, start, stop)
        return
    from dask.distributed import as_completed

    # Two tasks per worker: one running and the next already there when it ends, so a worker
    # never waits for a round trip to the driver; more would only queue on the scheduler and
    # hold memory (the driver submits the next batch as each result arrives).
    limit = max_in_flight or 2 * workers
    spec_future = client.scatter(spec, broadcast=True)
    pending = iter(todo)
    futures: dict[str, int] = {}
    ac = as_completed()

    def submit(item: tuple[int, int, int]) -> None:
        batch, start, stop = item
        f = client.submit(run_batch, spec_future, start, stop, pure=False)
        futures[f.key] = batch
        ac.add(f)

    for item in pending:
        submit(item)
        if len(futures) >= limit:
            break
    for f in ac:
        batch = futures.pop(f.key)
        table = f.result()
        f.release()
        nxt = next(pending, None)
        if nxt is not None:
            submit(nxt)
        yield batch, table


def collect(out: Path) -> pa.Table:
    """All parts of ``out`` as one table sorted by point index."""
    parts = sorted((out / "parts").glob("batch-*.parquet"))
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return table.sort_by("point")
