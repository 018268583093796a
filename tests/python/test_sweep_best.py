"""Tests of a sweep's filter dimension and of its best gain set: ``best.toml`` is accepted and run
by ``iaac run --config``."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from iaac.cli import main
from iaac.tools import sweep

# 2 s runs over ki and the three filter kinds (a 7-tap FIR: 3 samples of delay).
FILTERS = """
[sweep]
name = "filters"
seed = 5
objective = "hold_rms_error"
[scenario]
duration = 2.0
surface_start = 1.5
[filter]
kind = ["none", "first_order", "fir"]
taps = 7
[parameters]
ki = [10.0, 40.0]
ke = 10000.0
noise = 0.0                # the seeds (from the point index) then do not matter
"""


def test_the_filter_kind_is_a_sweep_dimension_equal_to_one_kind_swept_alone(tmp_path: Path) -> None:
    spec = sweep.parse_spec(FILTERS)
    assert spec.n_points == 6
    sweep.run_sweep(spec, tmp_path / "all")
    t = pq.read_table(tmp_path / "all" / "results.parquet")
    assert t.column("filter_kind").to_pylist() == ["none", "first_order", "fir"] * 2
    assert t.column("fir_taps").to_pylist() == [7] * 6
    for kind in ("none", "first_order", "fir"):
        one = FILTERS.replace('kind = ["none", "first_order", "fir"]', f'kind = "{kind}"')
        sweep.run_sweep(sweep.parse_spec(one), tmp_path / kind)
        alone = pq.read_table(tmp_path / kind / "results.parquet")
        rows = [i for i, k in enumerate(t.column("filter_kind").to_pylist()) if k == kind]
        for name in ("ki", *sweep.spec.METRICS, "pole_radius", "simulated_stable"):
            np.testing.assert_array_equal(
                t.column(name).to_numpy()[rows], alone.column(name).to_numpy(), err_msg=name
            )
    # The filters change the response: the FIR's delay and the low-pass's lag differ.
    over = t.column("overshoot").to_numpy()
    assert len(set(np.round(over[:3], 9))) == 3


def test_bad_filter_dimensions_are_refused_naming_the_key() -> None:
    for text, key in (
        ("[filter]\nkind = []", "filter.kind"),
        ('[filter]\nkind = ["fir", "kalman"]', "filter.kind[1]"),
        ('[filter]\nkind = ["fir", "fir"]', "filter.kind"),
        ("[filter]\ntaps = [7, 2]", "filter.taps[1]"),
    ):
        with pytest.raises(sweep.SpecError, match=re.escape(f"`{key}`")):
            sweep.parse_spec(text)


def test_best_toml_is_accepted_and_run_by_iaac_run(tmp_path: Path) -> None:
    info = sweep.run_sweep(sweep.parse_spec(FILTERS), tmp_path / "o")
    best = tmp_path / "o" / "best.toml"
    controller = tomllib.loads(best.read_text())["controller"]
    t = pq.read_table(tmp_path / "o" / "results.parquet")
    row = t.column("point").to_pylist().index(info["best"]["point"])
    assert controller["ki"] == t.column("ki")[row].as_py()
    assert controller["filter"]["kind"] == t.column("filter_kind")[row].as_py()
    assert main(["config", "--check", str(best)]) == 0
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--config",
            str(best),
            "--clock",
            "virtual",
            "--duration",
            "0.5",
            "--telemetry",
            "",
            "--socket",
            "",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 4, run.stderr  # stopped at the --duration, as asked
