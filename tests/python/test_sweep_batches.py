"""How ``iaac sweep`` cuts its points into dask tasks: the automatic batch size, kept for
resumes."""

from __future__ import annotations

from pathlib import Path

import pytest

from iaac.tools import sweep
from iaac.tools.sweep.execute import TASK_SAMPLES, choose_batch_size, finished_batches, prepare, run

SECTION4 = """
[sweep]
batch_size = {batch}
[parameters]
ki = {{ start = 1.0, stop = 200.0, num = {n}, scale = "log" }}
"""


def _spec(n: int, batch: str = '"auto"') -> sweep.Spec:
    return sweep.parse_spec(SECTION4.format(n=n, batch=batch))


@pytest.mark.parametrize(
    ("n", "workers", "size"),
    [
        (2000, 2, 250),  # 4 batches per worker
        (2000, 1, 500),
        (7, 2, 1),  # tiny: one point per batch
        (10**6, 2, 666),  # capped: 30 000 samples a point, 2·10⁷ a batch
    ],
)
def test_the_automatic_batch_size_balances_the_workers_and_caps_a_task(
    n: int, workers: int, size: int
) -> None:
    spec = _spec(n)
    got = choose_batch_size(spec, workers)
    assert got == size
    batches = -(-n // got)
    assert batches >= 4 * workers or got == 1
    assert got * 30_000 <= TASK_SAMPLES


def test_a_given_batch_size_is_kept_and_a_bad_one_is_refused_naming_the_key() -> None:
    assert choose_batch_size(_spec(100, "7"), 2) == 7
    for bad in ('"big"', "0", "2.5"):
        with pytest.raises(sweep.SpecError, match=r"`sweep\.batch_size`"):
            _spec(100, bad)


def test_a_resume_cuts_the_batches_the_sweep_started_with(tmp_path: Path) -> None:
    spec = sweep.parse_spec(
        SECTION4.format(n=12, batch='"auto"') + "[scenario]\nduration = 1.0\nsurface_start = 0.5\n"
    )
    out = tmp_path / "o"
    prepare(spec, "", out)
    # A sweep started on 2 workers (which choose 2 points a batch), then resumed serially (which
    # would choose 3): the resume keeps 2, reuses the finished batches and fills the gaps.
    assert (choose_batch_size(spec, 2), choose_batch_size(spec, 1)) == (2, 3)
    (out / "batch_size").write_text("2\n")
    first = run(spec, out)
    assert first.computed_points == 12 and finished_batches(out) == set(range(6))
    for i in (1, 4):
        (out / "parts" / f"batch-{i:08d}.parquet").unlink()
    again = run(spec, out)
    assert (again.reused_points, again.computed_points) == (8, 4)
    assert finished_batches(out) == set(range(6))
    assert (out / "batch_size").read_text().strip() == "2"


def test_a_resume_refuses_parts_of_an_unknown_batch_size(tmp_path: Path) -> None:
    spec = _spec(12)
    out = tmp_path / "o"
    prepare(spec, "", out)
    (out / "parts" / "batch-00000000.parquet").write_bytes(b"")
    with pytest.raises(sweep.ResumeError, match="unknown size"):
        run(spec, out)
    (out / "batch_size").write_text("many\n")
    with pytest.raises(sweep.ResumeError, match="not a batch size"):
        run(spec, out)
