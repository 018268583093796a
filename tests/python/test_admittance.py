"""IntegralAdmittance from Python: the law of eq. (13)/(14), its two realizations, saturation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

import iaac
from reference import (
    coefficients_ref,
    filter_response_ref,
    iaac_response_ref,
    relative_error,
    to_float,
)

# Parameter ranges a user of the paper's law meets: m in kg, b in N·s/m, k in N/m, ki in 1/s.
ms = st.floats(0.05, 20.0)
bs = st.floats(1.0, 2000.0)
ks = st.floats(0.0, 5000.0)
kis = st.floats(0.0, 50.0)
dts = st.sampled_from([1e-3, 5e-4, 2.5e-4, 1.25e-4])


def single_axis(law: iaac.IntegralAdmittance, ef: np.ndarray) -> np.ndarray:
    """Runs ``law`` on ``ef`` applied to the x axis only and returns the x column."""
    data = np.zeros((ef.shape[0], 6))
    data[:, 0] = ef
    return law.filter(data)[:, 0]


@settings(max_examples=200, deadline=None)
@given(m=ms, b=bs, k=ks, ki=kis, dt=dts)
def test_coefficients_equal_scipy_bilinear(m, b, k, ki, dt):
    """(c) eq. (13) is the Tustin map of H(s) = (s + ki)/(s(m s² + b s + k)) (docs/design.md §1)."""
    num, den = iaac.IntegralAdmittance(m, b, k, ki, dt).coefficients()
    snum, sden, _ = scipy.signal.cont2discrete(([1.0, ki], [m, b, k, 0.0]), dt, method="bilinear")
    snum = np.ravel(snum)
    assert den[0] == 1.0
    np.testing.assert_allclose(den, sden, rtol=0, atol=1e-12)
    np.testing.assert_allclose(num, snum, rtol=0, atol=1e-12)
    # scipy goes through a state-space round trip and loses ~1e-9 relative on num (of order
    # T²/8m); the closed form (13) in extended precision pins our coefficients much tighter.
    rnum, rden = coefficients_ref(m, b, k, ki, dt)
    np.testing.assert_allclose(num, rnum, rtol=1e-14, atol=0)
    # den = a_i/a0, each a_i a sum of terms up to 12m/a0 ≈ 3 in size that may cancel: a few
    # roundings of that size, absolute.
    np.testing.assert_allclose(den, rden, rtol=0, atol=4e-15)


def test_coefficients_of_each_axis_and_bad_axis():
    law = iaac.IntegralAdmittance([1, 2, 3, 4, 5, 6], 200, 0, 5, 1e-3)
    assert not np.allclose(law.coefficients(0)[0], law.coefficients(5)[0])
    with pytest.raises(ValueError, match="axis"):
        law.coefficients(6)


def direct_and_lfilter_errors(m, b, k, ki, ef, dt=1e-3):
    """Errors of the direct form (14) and of scipy's lfilter on the same coefficients: against
    the exact law (total error) and against the exact response of the rounded coefficients (the
    arithmetic's own error, the part an implementation controls)."""
    ref = iaac_response_ref(ef, m, b, k, ki, dt)
    law = iaac.IntegralAdmittance(m, b, k, ki, dt, realization="direct")
    num, den = law.coefficients()
    direct, lfilt = single_axis(law, ef), scipy.signal.lfilter(num, den, ef)
    exact_rounded = filter_response_ref(ef, num, den)
    return {
        "ref": ref,
        "direct": relative_error(direct, ref),
        "lfilter": relative_error(lfilt, ref),
        "direct_arith": relative_error(direct, exact_rounded),
        "lfilter_arith": relative_error(lfilt, exact_rounded),
    }


@settings(max_examples=25, deadline=None)
@given(m=ms, b=bs, k=st.sampled_from([0.0, 10.0, 1000.0]), ki=kis, seed=st.integers(0, 2**32 - 1))
def test_cascade_matches_extended_precision_and_direct_is_as_accurate_as_lfilter(m, b, k, ki, seed):
    """(c) the cascade equals an extended-precision evaluation of the law to 1e-10 relative; the
    direct form (14) is as accurate as scipy.signal.lfilter, the same direct form."""
    dt = 1e-3
    ef = np.random.default_rng(seed).uniform(-1.0, 1.0, 1500)
    e = direct_and_lfilter_errors(m, b, k, ki, ef, dt)
    cascade = single_axis(iaac.IntegralAdmittance(m, b, k, ki, dt), ef)
    assert relative_error(cascade, e["ref"]) < 1e-10
    # Both run the same rounded coefficients (13), whose rounding neither removes. Of the
    # arithmetic error on top, ours is usually far smaller (median 0.16× lfilter's, see below);
    # a single lightly damped case can still favour lfilter's rounding path (measured up to 3.0×
    # over 60 random cases), never by more.
    assert e["direct_arith"] <= 4.0 * e["lfilter_arith"] + 1e-15


def test_direct_form_is_at_least_as_accurate_as_lfilter_over_many_cases():
    """Over 40 seeded random parameter sets: the direct form's arithmetic error is well below
    lfilter's (median ratio ≤ 0.5; measured 0.16: its compensated dot product rounds once per
    sample), and its total error against the exact law no larger on average (measured 0.92)."""
    rng = np.random.default_rng(20261214)
    arith, total = [], []
    for _ in range(40):
        m, b, ki = rng.uniform(0.05, 20.0), rng.uniform(1.0, 2000.0), rng.uniform(0.0, 50.0)
        k = float(rng.choice([0.0, 10.0, 1000.0]))
        e = direct_and_lfilter_errors(m, b, k, ki, rng.uniform(-1, 1, 1000))
        arith.append(e["direct_arith"] / e["lfilter_arith"])
        total.append(e["direct"] / e["lfilter"])
    assert float(np.median(arith)) <= 0.5
    assert float(np.mean(total)) <= 1.0


@settings(max_examples=30, deadline=None)
@given(m=ms, b=bs, k=ks, ki=kis, dt=dts, seed=st.integers(0, 2**32 - 1))
def test_cascade_unsaturated_equals_direct_to_its_rounding(m, b, k, ki, dt, seed):
    """(d) without saturation the two realizations are the same law (docs/design.md §2.2): on six
    axes they agree to within the direct form's own rounding (measured on axis z against the exact
    law)."""
    ef = np.random.default_rng(seed).uniform(-5.0, 5.0, (1000, 6))
    cascade = iaac.IntegralAdmittance(m, b, k, ki, dt).filter(ef)
    direct = iaac.IntegralAdmittance(m, b, k, ki, dt, realization="direct").filter(ef)
    ref = to_float(iaac_response_ref(ef[:, 2], m, b, k, ki, dt))
    direct_rounding = np.max(np.abs(direct[:, 2] - ref))
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(cascade[:, 2] - direct[:, 2])) <= 2 * direct_rounding + 1e-10 * scale
    # The other axes run the same law on other data; without their own references, hold them to
    # a bound far below any structural difference (which would be of order 1) and far above
    # float64 drift over 1000 samples (≲ 1e-9 relative).
    gap = np.max(np.abs(cascade - direct), axis=0) / np.max(np.abs(direct), axis=0)
    assert np.all(gap <= 1e-7)


@settings(max_examples=50, deadline=None)
@given(u_max=st.floats(0.1, 20.0), ki=st.floats(0.5, 50.0), seed=st.integers(0, 2**32 - 1))
def test_saturation_bounds_u(u_max, ki, seed):
    """(d) |u| never exceeds u_max, whatever the force error."""
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, ki, 1e-3, u_max=u_max)
    ef = np.random.default_rng(seed).uniform(-50.0, 50.0, (500, 6))
    for row in ef:
        law.step(row)
        assert np.all(np.abs(law.u) <= u_max * (1 + 1e-15))


def test_windup_recovers_within_bounded_time():
    """(d) after a long saturated episode (free-space approach, docs/design.md §2.3) the integrator
    has not wound up: once the error reverses, the correction turns around within a bounded time,
    as fast as from rest."""
    dt, ki, u_max = 1e-3, 20.0, 5.0

    def reversal_time(pre_samples: int) -> int:
        law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, ki, dt, u_max=u_max)
        ef = np.zeros((pre_samples + 5000, 6))
        ef[:pre_samples, 2] = -10.0  # ef = -fd in free space: saturates
        ef[pre_samples:, 2] = +10.0  # contact: the error reverses
        x = law.filter(ef)[:, 2]
        velocity = np.diff(x[pre_samples - 1 :])
        return int(np.argmax(velocity > 0))  # samples until the correction turns around

    short, long_ = reversal_time(100), reversal_time(20_000)
    assert 0 < long_ <= short + 5


def test_parameter_change_is_bumpless():
    """Changing m, b, k, ki between steps leaves ex continuous: the jump across the change is no
    larger than the step-to-step change without it."""
    dt = 1e-3
    ef = np.full((600, 6), 2.0)
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, dt)
    head = law.filter(ef[:500])
    law.m, law.b, law.k, law.ki = 2.0, 150.0, 10.0, 5.0
    after = law.step(ef[500])
    typical = np.max(np.abs(np.diff(head[-50:], axis=0)))
    assert np.max(np.abs(after - head[-1])) <= 1.5 * typical
    np.testing.assert_array_equal(law.m, np.full(6, 2.0))


def test_setter_is_atomic_and_names_the_field():
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    with pytest.raises(ValueError, match=r"rz\.ki"):
        law.ki = [1, 1, 1, 1, 1, -1]
    np.testing.assert_array_equal(law.ki, np.full(6, 20.0))


def test_reset_and_disabled_axis():
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    law.set_enabled(1, False)
    out = law.filter(np.ones((100, 6)))
    assert np.all(out[:, 1] == 0.0) and np.all(out[1:, 0] > 0.0)
    assert law.enabled == [True, False, True, True, True, True]
    law.reset()
    first = law.step(np.ones(6))
    np.testing.assert_allclose(first, out[0])


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (dict(m=0.0), ValueError, r"x\.m.*> 0"),
        (dict(b=-1.0), ValueError, r"x\.b.*>= 0"),
        (dict(k=-1.0), ValueError, r"x\.k.*>= 0"),
        (dict(ki=-1.0), ValueError, r"x\.ki.*>= 0"),
        (dict(ki=float("nan")), ValueError, r"ki.*finite"),
        (dict(dt=0.0), ValueError, r"dt.*> 0"),
        (dict(dt=float("inf")), ValueError, r"dt.*finite"),
        (dict(u_max=-1.0), ValueError, r"u_max.*> 0"),
        (dict(m=[1.0, 2.0]), ValueError, r"m.*6 values"),
        (dict(m="heavy"), TypeError, r"m"),
        (dict(realization="tustin"), ValueError, r"realization"),
        (dict(u_max=1.0, realization="direct"), ValueError, r"u_max.*realization"),
    ],
)
def test_bad_parameters_are_refused_by_name(kwargs, exc, match):
    args = dict(m=1.0, b=300.0, k=0.0, ki=20.0, dt=1e-3) | kwargs
    with pytest.raises(exc, match=match):
        iaac.IntegralAdmittance(**args)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (np.ones((10, 5)), r"force_error.*\(N, 6\)"),
        (np.ones(6), r"force_error"),
        (np.array([[1, 2, 3, 4, 5, float("nan")]]), r"force_error.*\[0, 5\].*finite"),
    ],
)
def test_bad_batches_are_refused(data, match):
    law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    with pytest.raises((ValueError, TypeError), match=match):
        law.filter(data)
    with pytest.raises(ValueError, match="force_error"):
        law.step([1.0, 2.0])


@pytest.mark.parametrize("cls", ["IntegralAdmittance", "ClassicalAdmittance", "FirstOrderLowPass"])
def test_a_refused_batch_leaves_the_state_as_it_was(cls):
    """A batch is checked and run block by block: a non-finite element in a late block refuses
    the whole batch, names its element and leaves the law (or filter) where it was."""
    if cls == "IntegralAdmittance":
        law = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    elif cls == "ClassicalAdmittance":
        law = iaac.ClassicalAdmittance(1.0, 300.0, 1000.0, 1e-3)
    else:
        law = iaac.FirstOrderLowPass(30.0, 1000.0)
    rng = np.random.default_rng(5)
    warm = rng.uniform(-1.0, 1.0, (100, 6))
    law.filter(warm)
    data = rng.uniform(-1.0, 1.0, (20_000, 6))
    data[13_000, 2] = float("inf")
    with pytest.raises(ValueError, match=r"\[13000, 2\].*finite"):
        law.filter(data)
    data[13_000, 2] = 0.0
    fresh = law.filter(data)
    # The same as a law that never saw the refused batch.
    if cls == "IntegralAdmittance":
        other = iaac.IntegralAdmittance(1.0, 300.0, 0.0, 20.0, 1e-3)
    elif cls == "ClassicalAdmittance":
        other = iaac.ClassicalAdmittance(1.0, 300.0, 1000.0, 1e-3)
    else:
        other = iaac.FirstOrderLowPass(30.0, 1000.0)
    other.filter(warm)
    np.testing.assert_array_equal(fresh, other.filter(data))
