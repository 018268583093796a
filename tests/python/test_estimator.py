"""The stiffness estimator through the bindings: in the section 4 loop with ±0.2 N noise."""

import numpy as np
import pytest

import iaac


def test_the_estimate_in_the_simulated_loop() -> None:
    law = iaac.IntegralAdmittance(m=1.0, b=300.0, k=0.0, ki=20.0, dt=1e-3)
    r = iaac.simulate(
        law,
        dt=1e-3,
        duration=5.0,
        ke=100_000.0,
        axis=2,
        desired_force=iaac.Profile.quintic(0.0, 1.0, 0.0, 5.0),
        noise=0.2,
        seed=7,
    )
    est = iaac.StiffnessEstimator(1e-3)
    x, f = np.ascontiguousarray(r.x), np.ascontiguousarray(r.f_measured)
    taken = est.update_many(x, f)
    e = est.estimate()
    assert e is not None and e["confident"] and taken > 100
    assert abs(e["ke"] - 100_000.0) <= 0.1 * 100_000.0
    assert e["upper"] > e["ke"] > 0.0 and e["sigma"] > 0.0


def test_nothing_is_learnt_out_of_contact_or_at_rest() -> None:
    est = iaac.StiffnessEstimator(1e-3)
    rng = np.random.default_rng(1)
    assert not any(est.update(0.0, 0.5 + 0.2 * rng.uniform(-1, 1)) for _ in range(1000))
    assert not any(est.update(-1e-4, 5.0 + 0.2 * rng.uniform(-1, 1)) for _ in range(1000))
    assert est.estimate() is None


def test_bad_settings_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="memory_s"):
        iaac.StiffnessEstimator(1e-3, memory_s=-1.0)
