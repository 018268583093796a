"""The section 4 closed loop (Fig. 6) from Python: delay, contact, determinism, shapes, errors."""

from __future__ import annotations

import numpy as np
import pytest

import iaac

LAW = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)


def test_position_lags_the_command_by_exactly_one_sample():
    r = iaac.simulate(LAW, steps=200, desired_force=5.0, surface=-0.001, axis=2)
    np.testing.assert_array_equal(r.x[1:], r.xr[:-1])
    assert r.x[0] == r.xd[0]


def test_unilateral_contact_never_pulls_and_bilateral_does():
    # xd far above the surface with a large negative fd: the law pulls away through free space.
    kwargs = dict(steps=3000, surface=0.0, desired_position=0.0005, desired_force=-20.0, axis=2)
    uni = iaac.simulate(LAW, **kwargs)
    bi = iaac.simulate(LAW, contact="bilateral", **kwargs)
    assert np.all(uni.f >= 0.0)
    assert np.min(bi.f) < 0.0


def test_same_seed_same_trace_other_seed_other_noise():
    fir = iaac.FirFilter(30.0, 1000.0, 31)
    kwargs = dict(duration=2.0, desired_force=5.0, surface=0.0, noise=0.2, filter=fir, axis=2)
    a, b = iaac.simulate(LAW, seed=7, **kwargs), iaac.simulate(LAW, seed=7, **kwargs)
    c = iaac.simulate(LAW, seed=8, **kwargs)
    np.testing.assert_array_equal(a.f_measured, b.f_measured)
    assert not np.array_equal(a.f_measured, c.f_measured)
    assert np.max(np.abs(a.f_measured - a.f)) <= 0.2


def test_six_axes_equal_six_single_axis_runs():
    law = iaac.IntegralAdmittance(
        [1, 1, 1, 2, 2, 2], [300, 200, 100, 50, 40, 30], 0.0, [20, 10, 5, 2, 1, 0.5], 1e-3
    )
    six = iaac.simulate(
        law,
        steps=500,
        desired_force=[1, 2, 3, 0.1, 0.2, 0.3],
        ke=[27e3, 1e4, 5e3, 100, 50, 20],
        contact="bilateral",
    )
    assert six.f.shape == (500, 6) and six.t.shape == (500,)
    for axis, (fd, ke) in enumerate(
        zip([1, 2, 3, 0.1, 0.2, 0.3], [27e3, 1e4, 5e3, 100, 50, 20], strict=True)
    ):
        one = iaac.simulate(law, steps=500, desired_force=fd, ke=ke, contact="bilateral", axis=axis)
        np.testing.assert_array_equal(six.f[:, axis], one.f)


def test_simulate_leaves_the_law_object_untouched():
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    before = law.step(np.ones(6))
    law.reset()
    iaac.simulate(law, steps=100, desired_force=5.0)
    np.testing.assert_array_equal(law.step(np.ones(6)), before)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (dict(dt=0.0), ValueError, "dt"),
        (dict(duration=1.0, steps=10), ValueError, "duration"),
        (dict(steps=0), ValueError, "steps"),
        (dict(ke=-1.0), ValueError, "ke"),
        (dict(ke=[1.0, 2.0]), ValueError, "ke"),
        (dict(contact="sticky"), ValueError, "contact"),
        (dict(noise=-0.1), ValueError, "noise"),
        (dict(seed=-1), ValueError, "seed"),
        (dict(surface="flat"), TypeError, "surface"),
        (dict(desired_force=[1.0, 2.0]), ValueError, "desired_force"),
        (dict(filter=3.0), TypeError, "filter"),
        (dict(filter=iaac.FirFilter(30.0, 2000.0, 31)), ValueError, "filter"),
        (dict(axis=6), ValueError, "axis"),
    ],
)
def test_bad_scenarios_are_refused_by_name(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        iaac.simulate(LAW, **kwargs)
    with pytest.raises(TypeError, match="law"):
        iaac.simulate("iaac")


def test_the_loop_runs_at_the_laws_period_and_refuses_another() -> None:
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 5.0, dt=2e-3)
    r = iaac.simulate(law, duration=1.0, axis=2)
    assert r.t[1] - r.t[0] == pytest.approx(2e-3) and r.t.size == 500
    with pytest.raises(ValueError, match=r"parameter `dt`: = 0.001 differs from the law's dt"):
        iaac.simulate(law, dt=1e-3, steps=10)
    for baseline in (
        iaac.ClassicalAdmittance(1.0, 300.0, 0.0, 2e-3),
        iaac.AdaptiveVelocity(0.4, 60.0, 0.1, 2e-3),
    ):
        assert baseline.dt == 2e-3
        assert iaac.simulate(baseline, steps=3).t[-1] == pytest.approx(4e-3)


def test_a_filter_for_another_rate_is_refused_by_name() -> None:
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 5.0, dt=1e-3)
    for f in (iaac.FirstOrderLowPass(20.0, 4000.0), iaac.FirFilter(20.0, 500.0, 15)):
        with pytest.raises(
            ValueError,
            match=r"parameter `filter`: sample_rate_hz = .* differs "
            r"from the loop's 1000 Hz",
        ):
            iaac.simulate(law, steps=10, filter=f)
    iaac.simulate(law, steps=10, filter=iaac.FirstOrderLowPass(20.0, 1000.0))


def test_a_result_prints_in_one_short_line() -> None:
    r = iaac.simulate(iaac.IntegralAdmittance(1.0, 300.0, 0.0, 5.0, dt=1e-3), steps=100_000)
    assert repr(r) == "SimResult(100000 samples, 6 axes, t = 0 to 99.999 s)"
