"""The task-profile scenario of ``iaac sweep``: fd(t), xd(t) and the surface from profiles in the
specification, an error band per phase; the same table serially and on a 2-worker cluster."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import iaac
from iaac.tools import sweep
from iaac.tools.sweep import points
from sweep_cases import serial_and_two_workers

# Load 0 → 5 N smoothly over 1 s, hold, step to 8 N at 2 s; the surface rises 1 mm/s from 2.5 s.
TASK = """
[sweep]
name = "task"
scenario = "profile"
seed = 3
objective = "phase_step_rms_error"
pareto = ["phase_load_max_error", "phase_step_rms_error"]
[scenario]
duration = 3.5
force = 5.0
hold_start = 1.5
surface_start = 2.0
fd = { kind = "piecewise", pieces = [
    { start = 0.0, profile = { kind = "quintic", t0 = 0.0, t1 = 1.0, v0 = 0.0, v1 = 5.0 } },
    { start = 2.0, profile = 8.0 } ] }
surface = { kind = "piecewise", pieces = [
    { start = 0.0, profile = 0.0 },
    { start = 2.5, profile = { kind = "ramp", t0 = 2.5, v0 = 0.0, slope = 0.001 } } ] }
phases = { load = 1.0, hold = 2.0, step = 2.5, slide = 3.5 }
[filter]
kind = ["none", "first_order"]
[parameters]
ki = [10.0, 60.0]
ke = [10000.0, 40000.0]
noise = { low = 0.0, high = 0.2 }
"""


def test_the_task_profile_drives_the_run_and_its_phases_have_error_bands() -> None:
    # Without noise (the sweep's u64 seeds do not fit iaac.simulate's), rerun one point.
    spec = sweep.parse_spec(TASK.replace("noise = { low = 0.0, high = 0.2 }", "noise = 0.0"))
    assert spec.n_points == 8
    from iaac.tools.sweep.execute import run_batch

    t = run_batch(spec, 0, 8)
    # Point 5: ki = 60, ke = 10 000, first-order filter. Rerun it with iaac.simulate.
    row = {name: t.column(name)[5].as_py() for name in t.column_names}
    assert (row["ki"], row["ke"], row["filter_kind"]) == (60.0, 10000.0, "first_order")
    law = iaac.IntegralAdmittance(m=1.0, b=300.0, k=0.0, ki=60.0, dt=1e-3)
    fd = iaac.Profile.piecewise(
        [(0.0, iaac.Profile.quintic(0.0, 1.0, 0.0, 5.0)), (2.0, iaac.Profile.constant(8.0))]
    )
    surface = iaac.Profile.piecewise(
        [(0.0, iaac.Profile.constant(0.0)), (2.5, iaac.Profile.ramp(2.5, 0.0, 0.001))]
    )
    r = iaac.simulate(
        law,
        dt=1e-3,
        duration=3.5,
        ke=10000.0,
        surface=surface,
        desired_force=fd,
        noise=0.0,
        filter=iaac.FirstOrderLowPass(30.0, 1000.0),
        axis=0,
    )
    e = r.f - r.fd
    for name, (a, b) in {
        "load": (0, 1000),
        "hold": (1000, 2000),
        "step": (2000, 2500),
        "slide": (2500, 3500),
    }.items():
        assert row[f"phase_{name}_max_error"] == pytest.approx(np.abs(e[a:b]).max(), rel=1e-12)
        assert row[f"phase_{name}_rms_error"] == pytest.approx(
            np.sqrt(np.mean(e[a:b] ** 2)), rel=1e-12
        )
    # The step of fd at 2 s is the largest disturbance after the loading.
    assert row["phase_step_max_error"] > row["phase_hold_max_error"]


def test_the_task_scenario_gives_the_same_table_serially_and_on_two_workers(tmp_path: Path) -> None:
    _, _, table = serial_and_two_workers(sweep.parse_spec(TASK), tmp_path)
    assert table.num_rows == 8 and "phase_slide_rms_error" in table.column_names
    assert set(table.column("filter_kind").to_pylist()) == {"none", "first_order"}


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (("fd = {", "fdd = {"), "scenario.fdd"),
        (
            ('kind = "quintic", t0 = 0.0, t1 = 1.0', 'kind = "quintic", t0 = 0.0, t1 = 0.0'),
            "scenario.fd.pieces[0].profile.t1",
        ),
        (('kind = "ramp"', 'kind = "parabola"'), "scenario.surface.pieces[1].profile.kind"),
        (("step = 2.5", "step = 0.5"), "scenario.phases.step"),
        (("slide = 3.5", "slide = 4.0"), "scenario.phases.slide"),
        (("slide = 3.5", "Slide = 3.4"), "scenario.phases.Slide"),
        (
            ('objective = "phase_step_rms_error"', 'objective = "phase_jump_rms_error"'),
            "sweep.objective",
        ),
        (
            ("noise = { low", "surface_frequency = 0.5\nnoise = { low"),
            "parameters.surface_frequency",
        ),
    ],
)
def test_bad_task_profiles_and_phases_are_refused_naming_the_key(
    change: tuple[str, str], key: str
) -> None:
    text = TASK.replace(*change)
    assert text != TASK
    with pytest.raises(sweep.SpecError, match=re.escape(f"`{key}")):
        sweep.parse_spec(text)


def test_a_profile_scenario_needs_fd() -> None:
    with pytest.raises(sweep.SpecError, match=re.escape("`scenario.fd`: is required")):
        sweep.parse_spec('[sweep]\nscenario = "profile"\n')
    # Point generation does not depend on the profiles (only the grid and the seed).
    spec = sweep.parse_spec(TASK)
    assert points.generate(spec, 0, 8)["filter_kind"].tolist() == ["none", "first_order"] * 4
