"""Properties of the closed force loop (the spring of eq. (15) with the one-sample delay),
checked by running the Rust simulator against the analysis in iaac.analysis:

(a) ki inside the bound and the discrete delayed loop stable → the force step converges to fd
    with no steady-state error;
(b) ki above the continuous Routh bound (21) by a margin → the loop diverges.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import iaac
from iaac import analysis

params = dict(
    m=st.floats(0.2, 10.0),
    b=st.floats(20.0, 1500.0),
    k=st.floats(0.0, 3000.0),
    ke=st.floats(500.0, 60_000.0),
    dt=st.sampled_from([1e-3, 5e-4, 2.5e-4]),
)
MAX_STEPS = 400_000
FD = 5.0


def steps_to_decay(radius: float, factor: float) -> int:
    """Samples for a mode of this pole radius to shrink (radius < 1) or grow (> 1) by ``factor``."""
    return math.ceil(abs(math.log(factor) / math.log(radius)))


@settings(max_examples=60, deadline=None)
@given(**params, fraction=st.floats(0.05, 0.95))
def test_stable_loop_tracks_a_force_step_without_steady_state_error(m, b, k, ke, dt, fraction):
    ki = fraction * analysis.routh_bound(m, b, k, ke)
    assume(analysis.discrete_stable(m, b, k, ki, ke, dt))
    radius = float(np.max(np.abs(analysis.discrete_poles(m, b, k, ki, ke, dt))))
    steps = steps_to_decay(radius, 1e-9) + 100
    assume(steps <= MAX_STEPS)
    law = iaac.IntegralAdmittance(m, b, k, ki, dt)
    r = iaac.simulate(law, dt=dt, steps=steps, ke=ke, contact="bilateral", desired_force=FD, axis=2)
    assert abs(r.f[-1] - FD) <= 1e-6 * FD
    assert np.all(np.isfinite(r.f))


@settings(max_examples=60, deadline=None)
@given(**params, excess=st.floats(1.2, 3.0))
def test_gain_above_the_routh_bound_diverges(m, b, k, ke, dt, excess):
    ki = excess * analysis.routh_bound(m, b, k, ke)
    assert not analysis.continuous_stable(m, b, k, ki, ke)
    assert not analysis.discrete_stable(m, b, k, ki, ke, dt)
    radius = float(np.max(np.abs(analysis.discrete_poles(m, b, k, ki, ke, dt))))
    steps = steps_to_decay(radius, 1e6) + 200
    assume(steps <= MAX_STEPS)
    law = iaac.IntegralAdmittance(m, b, k, ki, dt)
    r = iaac.simulate(law, dt=dt, steps=steps, ke=ke, contact="bilateral", desired_force=FD, axis=2)
    peak = np.max(np.abs(np.nan_to_num(r.f, nan=np.inf)))
    assert peak > 1e3 * FD


def test_fig5_baseline_step_settles_as_the_analysis_predicts():
    """The simulated step and python-control's step_info of the discrete delayed loop agree."""
    m, b, k, ki, ke, dt = 1.0, 200.0, 1000.0, 5.0, 27_000.0, 1e-3
    metrics = analysis.step_metrics(analysis.discrete_force_tf(m, b, k, ki, ke, dt))
    r = iaac.simulate(
        iaac.IntegralAdmittance(m, b, k, ki, dt),
        dt=dt,
        duration=5.0,
        ke=ke,
        contact="bilateral",
        desired_force=1.0,
        axis=2,
    )
    overshoot = (np.max(r.f) - 1.0) * 100
    assert abs(overshoot - metrics.overshoot) < 0.5
    assert abs(r.f[-1] - 1.0) < 1e-3
