"""Tests of iaac.analysis against the paper's equations (checked by derivation) and independent
references.

Independent references used here: the paper's closed-form Tustin coefficients (13) and its
difference equation (14) simulated in a plain loop with the one-sample delay; python-control's own
``sample_system``, ``feedback`` and ``step_info``; loop algebra (F/Fd = L/(1+L), F/N = ke/(1+L));
the closed-form critical contact stiffness of the Routh condition.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from typing import Any

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from iaac import _core
from iaac import analysis as an
from reference import (
    discrete_ki_bound_numpy,
    discrete_max_real_p_numpy,
    discrete_stable_numpy,
    sampled_loop_stable_mp,
)

# Fig. 5 baseline of the paper.
FIG5: dict[str, Any] = {"m": 1.0, "b": 200.0, "k": 1000.0, "ki": 5.0, "ke": 27000.0}
DT = 1e-3

# Hypothesis is derandomized: the examples are the same on every run (fixed seeds).
PROPS = settings(max_examples=150, deadline=None, derandomize=True)

masses = st.floats(0.1, 10.0)
dampings = st.floats(1.0, 3000.0)
stiffnesses = st.floats(0.0, 1e4)
contacts = st.floats(100.0, 1e6)


def paper_coefficients(
    m: float, b: float, k: float, ki: float, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """H(z) = T²/2 (b0 z³ + ... + b3) / (a0 z³ + ... + a3), eq. (13), normalized to a0 = 1."""
    bb = np.array([2 + t * ki, 2 + 3 * t * ki, 3 * t * ki - 2, t * ki - 2])
    aa = np.array(
        [
            4 * m + 2 * b * t + k * t * t,
            -12 * m - 2 * b * t + k * t * t,
            12 * m - 2 * b * t - k * t * t,
            -4 * m + 2 * b * t - k * t * t,
        ]
    )
    return t * t / 2 * bb / aa[0], aa / aa[0]


def coeffs(sys: control.TransferFunction) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(sys.num[0][0], float), np.asarray(sys.den[0][0], float)


def at(sys: control.TransferFunction, s: complex) -> complex:
    return complex(np.squeeze(sys(s)))


# --------------------------------------------------------------------------------------------------
# Continuous loop
# --------------------------------------------------------------------------------------------------


def test_routh_bound_of_the_fig5_baseline() -> None:
    # b (k + ke) / (m ke) = 200 * 28000 / 27000
    assert an.routh_bound(1, 200, 1000, 27000) == pytest.approx(207.4074074074074, rel=1e-15)


@PROPS
@given(m=masses, b=dampings, k=st.floats(0.0, 10.0))
def test_routh_bound_tends_to_b_over_m_for_a_stiff_contact(m: float, b: float, k: float) -> None:
    # eq. (22): ke >> k; the bound exceeds b/m by the factor 1 + k/ke <= 1 + 1e-8
    bound = an.routh_bound(m, b, k, 1e9)
    assert bound == pytest.approx(b / m * (1 + k / 1e9), rel=1e-14)
    assert b / m * (1 - 1e-15) <= bound <= b / m * (1 + 1.01e-8)


def test_admittance_tf_is_eq_12() -> None:
    num, den = coeffs(an.admittance_tf(2.0, 300.0, 50.0, 7.0))
    np.testing.assert_array_equal(num, [1.0, 7.0])
    np.testing.assert_array_equal(den, [2.0, 300.0, 50.0, 0.0])


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ki=st.floats(0.01, 100.0),
    ke=contacts,
    w=st.floats(1e-2, 1e4),
)
def test_closed_loops_follow_from_the_loop_gain(
    m: float, b: float, k: float, ki: float, ke: float, w: float
) -> None:
    # F = ke (N - ex), ex = H (F - Fd)  ⇒  F/Fd = L/(1+L), F/N = ke/(1+L), L = ke H. The second
    # identity is what fixes the typo of (18): its numerator must be ke s (m s² + b s + k).
    s = 1j * w
    loop = at(an.loop_tf(m, b, k, ki, ke), s)
    assert at(an.force_tf(m, b, k, ki, ke), s) == pytest.approx(loop / (1 + loop), rel=1e-9)
    assert at(an.disturbance_tf(m, b, k, ki, ke), s) == pytest.approx(ke / (1 + loop), rel=1e-9)


def test_disturbance_numerator_is_the_corrected_eq_18() -> None:
    num, den = coeffs(an.disturbance_tf(1.0, 300.0, 40.0, 20.0, 27000.0))
    np.testing.assert_allclose(num, 27000.0 * np.array([1.0, 300.0, 40.0, 0.0]), rtol=1e-15)
    np.testing.assert_allclose(den, [1.0, 300.0, 27040.0, 20.0 * 27000.0], rtol=1e-15)


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ki=st.floats(0.01, 1000.0), ke=contacts)
def test_force_step_has_no_steady_error_and_offsets_are_rejected(
    m: float, b: float, k: float, ki: float, ke: float
) -> None:
    assert float(control.dcgain(an.force_tf(m, b, k, ki, ke))) == pytest.approx(1.0, abs=1e-12)
    assert float(control.dcgain(an.disturbance_tf(m, b, k, ki, ke))) == 0.0


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ki=st.floats(0.01, 1000.0),
    ke=contacts,
    v=st.floats(-1.0, 1.0),
)
def test_ramp_disturbance_leaves_v_k_over_ki(
    m: float, b: float, k: float, ki: float, ke: float, v: float
) -> None:
    # Final value of F for N = v t: lim s→0 s · F/N · v/s² = v · (F/N)/s at 0 = v k / ki.
    gn = an.disturbance_tf(m, b, k, ki, ke)
    per_s = control.tf(np.asarray(gn.num[0][0])[:-1], gn.den[0][0])  # (F/N)/s: drop the s
    assert v * float(control.dcgain(per_s)) == pytest.approx(v * k / ki, rel=1e-9, abs=1e-15)


def test_ramp_disturbance_is_rejected_with_k_zero_in_time() -> None:
    # A sloped surface crossed at 5 mm/s with the Section 4 gains, k = 0: the force error decays to
    # 0; with k = 100 it settles at v k / ki = 0.025 N.
    v, t = 5e-3, np.linspace(0.0, 3.0, 6001)
    for k, expected in ((0.0, 0.0), (100.0, v * 100.0 / 20.0)):
        gn = an.disturbance_tf(1.0, 300.0, k, 20.0, 27000.0)
        resp = control.forced_response(gn, timepts=t, inputs=v * t)
        assert resp.outputs[-1] == pytest.approx(expected, abs=1e-6)


@PROPS
@given(m=masses, b=dampings, ki=st.floats(1.0, 100.0), ke=contacts, amplitude=st.floats(1e-4, 1e-2))
def test_slow_sinusoidal_surface_error_is_a_b_w2_over_ki(
    m: float, b: float, ki: float, ke: float, amplitude: float
) -> None:
    # k = 0, ω ≪ ki and ω ≪ b/m: |F| ≈ A b ω² / ki; the relative deviation is O(ω/ki).
    assume(ki < b / m)  # the continuous loop must be stable for a steady sinusoid to exist
    w = 1e-3 * min(ki, b / m)
    gain = abs(at(an.disturbance_tf(m, b, 0.0, ki, ke), 1j * w))
    assert amplitude * gain == pytest.approx(amplitude * b * w * w / ki, rel=5e-3)


def test_sinusoid_prediction_for_the_section4_gains() -> None:
    # m = 1, b = 300, k = 0, ki = 20, a 2 mm bump of 0.5 rad/s: 2e-3 · 300 · 0.25 / 20 = 7.5 mN.
    gain = abs(at(an.disturbance_tf(1.0, 300.0, 0.0, 20.0, 27000.0), 0.5j))
    assert 2e-3 * gain == pytest.approx(7.5e-3, rel=0.03)


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ke=contacts)
def test_routh_bound_separates_stable_from_unstable(
    m: float, b: float, k: float, ke: float
) -> None:
    bound = an.routh_bound(m, b, k, ke)
    assert an.continuous_stable(m, b, k, bound * (1 - 1e-3), ke)
    assert not an.continuous_stable(m, b, k, bound * (1 + 1e-3), ke)


def test_integral_gain_zero_is_not_asymptotically_stable() -> None:
    poles = an.continuous_poles(1, 200, 1000, 0.0, 27000)
    assert poles.size == 3 and poles[0] == 0.0
    assert not an.continuous_stable(1, 200, 1000, 0.0, 27000)
    assert not an.discrete_stable(1, 200, 1000, 0.0, 27000, DT)


def test_continuous_poles_are_roots_of_d_and_sorted_most_critical_first() -> None:
    poles = an.continuous_poles(**FIG5)
    d = np.array([1.0, 200.0, 28000.0, 5.0 * 27000.0])
    np.testing.assert_allclose(np.polyval(d, poles), 0.0, atol=1e-6)
    assert list(poles.real) == sorted(poles.real, reverse=True)
    # slow integrator pole near -ki ke / (k + ke), then the admittance pair
    assert poles[0].real == pytest.approx(-4.9952, rel=1e-4)


# --------------------------------------------------------------------------------------------------
# Sampled loop
# --------------------------------------------------------------------------------------------------


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ki=st.floats(0.0, 1000.0), dt=st.floats(1e-5, 1e-2))
def test_tustin_admittance_is_eq_13(m: float, b: float, k: float, ki: float, dt: float) -> None:
    num, den = coeffs(an.discrete_admittance_tf(m, b, k, ki, dt))
    pnum, pden = paper_coefficients(m, b, k, ki, dt)
    scale = np.max(np.abs(pnum))
    np.testing.assert_allclose(num, pnum, rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(den, pden, rtol=0, atol=1e-14)


def test_tustin_admittance_matches_control_sample_system() -> None:
    # python-control (scipy cont2discrete) goes through state space and back; at the Fig. 5
    # baseline its numerator is off by ~7e-9 of its largest coefficient, ours by rounding only.
    ours = an.discrete_admittance_tf(1, 200, 1000, 5, DT)
    ref = control.sample_system(an.admittance_tf(1, 200, 1000, 5), DT, method="tustin")
    num, den = coeffs(ours)
    rnum, rden = coeffs(ref)
    np.testing.assert_allclose(num, rnum, rtol=0, atol=1e-7 * np.max(np.abs(rnum)))
    np.testing.assert_allclose(den, rden, rtol=0, atol=1e-14)
    assert ours.dt == DT


def simulate_eq14_loop(
    m: float, b: float, k: float, ki: float, ke: float, t: float, n: int
) -> np.ndarray:
    """Force of the real loop for a unit force step: (14) in a plain loop, f(n) = -ke ex(n-1).

    xd = xe = 0, so the force is ke (xe - xr(n-1)) = -ke ex(n-1) (a positive ex retracts).
    """
    bb = np.array([2 + t * ki, 2 + 3 * t * ki, 3 * t * ki - 2, t * ki - 2])
    aa = np.array(
        [
            4 * m + 2 * b * t + k * t * t,
            -12 * m - 2 * b * t + k * t * t,
            12 * m - 2 * b * t - k * t * t,
            -4 * m + 2 * b * t - k * t * t,
        ]
    )
    ef = np.zeros(n + 3)
    ex = np.zeros(n + 3)
    f = np.zeros(n)
    for i in range(n):
        j = i + 3  # three zero samples of history before the step
        f[i] = -ke * ex[j - 1]
        ef[j] = f[i] - 1.0
        ex[j] = (
            t * t / (2 * aa[0]) * (bb @ ef[j - 3 : j + 1][::-1])
            - (aa[1:] @ ex[j - 3 : j][::-1]) / aa[0]
        )
    return f


@pytest.mark.parametrize(
    "params", [FIG5, {"m": 1.0, "b": 300.0, "k": 0.0, "ki": 20.0, "ke": 27000.0}]
)
def test_discrete_force_tf_is_the_delayed_eq14_loop(params: dict[str, float]) -> None:
    n = 400
    f = simulate_eq14_loop(**params, t=DT, n=n)
    num, den = coeffs(an.discrete_force_tf(**params, dt=DT, delay=1))
    step = scipy.signal.lfilter(np.concatenate([[0.0], num]), den, np.ones(n))
    np.testing.assert_allclose(step, f, rtol=0, atol=1e-9)
    assert f[0] == 0.0 and f[1] != 0.0  # one-sample measurement delay


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_discrete_force_tf_equals_control_feedback_of_the_loop(delay: int) -> None:
    ours = an.discrete_force_tf(**FIG5, dt=DT, delay=delay)
    ref = control.feedback(an.discrete_loop_tf(**FIG5, dt=DT, delay=delay), 1)
    num, den = coeffs(ours)
    rnum, rden = coeffs(ref)
    np.testing.assert_allclose(den / den[0], rden / rden[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(num / den[0], rnum / rden[0], rtol=1e-12)
    poles = an.discrete_poles(**FIG5, dt=DT, delay=delay)
    assert poles.size == 3 + delay
    assert list(np.abs(poles)) == sorted(np.abs(poles), reverse=True)
    # computed in the p-plane, they are the roots of the z-domain denominator
    np.testing.assert_allclose(
        np.sort_complex(poles), np.sort_complex(np.roots(den)), rtol=0, atol=1e-10
    )


def engine_fir_taps(taps: int = 15, cutoff_hz: float = 50.0) -> np.ndarray:
    """The engine's own FIR (the default configuration's: 15 taps, 50 Hz at 1 kHz, Hamming)."""
    from iaac import FirFilter

    return np.asarray(FirFilter(cutoff_hz, 1.0 / DT, taps, "hamming").taps)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_the_filtered_loop_is_control_feedback_through_the_engines_fir(delay: int) -> None:
    taps = engine_fir_taps()
    ours = an.discrete_filtered_force_tf(**FIG5, dt=DT, taps=taps, delay=delay)
    fir = control.tf(taps, np.concatenate([[1.0], np.zeros(taps.size - 1)]), DT)
    ref = control.feedback(an.discrete_loop_tf(**FIG5, dt=DT, delay=delay), fir)
    z = np.exp(1j * 2 * math.pi * np.array([0.05, 0.2, 2.0, 20.0, 200.0]) * DT)
    np.testing.assert_allclose(ours(z), ref(z), rtol=1e-9)
    assert control.dcgain(ours) == pytest.approx(1.0, abs=1e-9)  # unit-gain filter
    # Without a filter it is the plain sampled loop.
    plain = an.discrete_filtered_force_tf(**FIG5, dt=DT, taps=[1.0], delay=delay)
    np.testing.assert_allclose(
        plain(z), an.discrete_force_tf(**FIG5, dt=DT, delay=delay)(z), rtol=1e-12
    )


def test_the_force_before_the_filter_leads_fd_by_the_filters_delay() -> None:
    # The law regulates the filtered force: at a frequency well inside the loop's bandwidth the
    # force before the filter leads fd by about the FIR's group delay (7 samples for 15 taps),
    # which the loop without the filter does not show.
    taps = engine_fir_taps()
    w = 2 * math.pi * 0.2
    z = np.exp(1j * w * DT)
    filtered = an.discrete_filtered_force_tf(**FIG5, dt=DT, taps=taps)(z)
    plain = an.discrete_force_tf(**FIG5, dt=DT)(z)
    lead_s = (np.angle(filtered) - np.angle(plain)) / w
    assert lead_s == pytest.approx(7 * DT, rel=0.05)


@pytest.mark.parametrize("taps", [[], [0.0, 0.0], [1.0, math.nan]])
def test_bad_filter_taps_are_refused_by_name(taps: list[float]) -> None:
    with pytest.raises(ValueError, match=r"taps = .* is invalid; allowed: at least one finite"):
        an.discrete_filtered_force_tf(**FIG5, dt=DT, taps=taps)


@pytest.mark.parametrize("ki", [1.0, 4.0, 20.0])
def test_the_filtered_pole_radius_is_that_of_the_filtered_closed_loop(ki: float) -> None:
    # the 31-tap FIR of the paper's section 4 reading: its exact polynomial in the loop
    import iaac

    taps = list(iaac.FirFilter(20.0, 1000.0, 31).taps)
    p = dict(m=1.0, b=300.0, k=0.0, ki=ki, ke=27000.0)
    den = np.asarray(an.discrete_filtered_force_tf(**p, dt=DT, taps=taps).den[0][0])
    roots = float(np.max(np.abs(np.roots(den))))
    assert an.discrete_filtered_pole_radius(**p, dt=DT, taps=taps) == pytest.approx(roots, abs=1e-9)


def test_the_31_tap_fir_in_the_loop_allows_ki_up_to_about_4() -> None:
    # not the 0 of a pure delay of 16 samples: the FIR is not its low-frequency delay
    import iaac

    taps = list(iaac.FirFilter(20.0, 1000.0, 31).taps)
    bound = an.discrete_filtered_ki_bound(1.0, 300.0, 0.0, 27000.0, DT, taps=taps)
    assert bound == pytest.approx(4.050, abs=1e-3)
    assert an.discrete_ki_bound(1.0, 300.0, 0.0, 27000.0, DT, 16) == 0.0
    for ki, stable in ((0.99 * bound, True), (1.01 * bound, False)):
        r = an.discrete_filtered_pole_radius(1.0, 300.0, 0.0, ki, 27000.0, DT, taps=taps)
        assert (r < 1.0) is stable
    # without a filter it is discrete_ki_bound; a first-order low-pass by its α
    assert an.discrete_filtered_ki_bound(
        **{k: v for k, v in FIG5.items() if k != "ki"}, dt=DT
    ) == an.discrete_ki_bound(1.0, 200.0, 1000.0, 27000.0, DT)
    alpha = 1.0 - math.exp(-2.0 * math.pi * 20.0 / 1000.0)
    assert an.discrete_filtered_ki_bound(
        1.0, 300.0, 0.0, 27000.0, DT, first_order_alpha=alpha
    ) == pytest.approx(64.25, abs=0.01)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"taps": [1.0], "first_order_alpha": 0.5}, "at most one filter"),
        ({"taps": [0.0]}, "taps = "),
        ({"first_order_alpha": 1.5}, "first_order_alpha = 1.5 is out of range"),
        ({"first_order_alpha": 0.0}, "first_order_alpha = 0.0 is out of range"),
    ],
)
def test_the_filtered_functions_refuse_bad_filters_by_name(
    kwargs: dict[str, Any], words: str
) -> None:
    with pytest.raises(ValueError, match=words):
        an.discrete_filtered_ki_bound(1.0, 300.0, 0.0, 27000.0, DT, **kwargs)
    with pytest.raises(ValueError, match=words):
        an.discrete_filtered_pole_radius(1.0, 300.0, 0.0, 5.0, 27000.0, DT, **kwargs)


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ki=st.floats(0.1, 500.0),
    ke=contacts,
    dt=st.floats(1e-4, 2e-3),
    delay=st.integers(0, 2),
)
def test_discrete_dc_gain_is_one(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> None:
    sys = an.discrete_force_tf(m, b, k, ki, ke, dt, delay)
    num, den = coeffs(sys)
    # Structurally 1: H has its integrator pole at z = 1, so den(1) = ke Nh(1) = num(1). In
    # float64 coefficients of order one, num(1) and den(1) are cancellation sums of size
    # ~ ke ki dt³: the DC gain is 1 to within eps times this condition number (5e-6 at
    # ke = 100, ki = 0.5, dt = 0.1 ms; 2e-12 at the Fig. 5 baseline).
    cond = (np.sum(np.abs(num)) + np.sum(np.abs(den))) / abs(math.fsum(num))
    assert abs(float(control.dcgain(sys)) - 1.0) <= 16 * np.finfo(float).eps * cond


def test_discrete_dc_gain_of_the_fig5_baseline() -> None:
    assert float(control.dcgain(an.discrete_force_tf(**FIG5, dt=DT))) == pytest.approx(
        1.0, abs=1e-11
    )


def bound_fraction() -> st.SearchStrategy[float]:
    """ki as a fraction of the Routh bound, away from the boundary itself."""
    return st.floats(0.01, 3.0).filter(lambda x: abs(x - 1.0) > 0.02)


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ke=contacts,
    frac=bound_fraction(),
    dt=st.floats(1e-5, 1e-1),
)
def test_tustin_without_delay_preserves_stability(
    m: float, b: float, k: float, ke: float, frac: float, dt: float
) -> None:
    # The bilinear map sends the left half plane onto the unit disc: with delay 0 the sampled loop
    # is the exact image of the continuous one, at any period.
    ki = frac * an.routh_bound(m, b, k, ke)
    assert an.discrete_stable(m, b, k, ki, ke, dt, delay=0) == an.continuous_stable(m, b, k, ki, ke)


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ke=contacts, frac=bound_fraction())
def test_stable_delayed_loop_implies_stable_continuous_loop_at_small_dt(
    m: float, b: float, k: float, ke: float, frac: float
) -> None:
    ki = frac * an.routh_bound(m, b, k, ke)
    fastest = float(np.max(np.abs(an.continuous_poles(m, b, k, ki, ke))))
    dt = 1e-3 / fastest
    discrete = an.discrete_stable(m, b, k, ki, ke, dt, delay=1)
    continuous = an.continuous_stable(m, b, k, ki, ke)
    # (the converse fails for lightly damped loops: one sample of delay, a phase lag of
    # 1e-3 rad at crossover here, can outweigh a damping ratio of 1e-3)
    assert (not discrete) or continuous


def test_fig5_discrete_bound_is_below_the_routh_bound() -> None:
    m, b, k, ke = 1.0, 200.0, 1000.0, 27000.0
    routh = an.routh_bound(m, b, k, ke)
    bound = an.discrete_ki_bound(m, b, k, ke, DT, delay=1)
    # measured: 152.998 (1/s) against 207.407 for the continuous loop, 26 % lower
    assert bound == pytest.approx(152.998, abs=1e-3)
    assert bound < 0.75 * routh
    assert an.discrete_stable(m, b, k, bound, ke, DT)
    assert not an.discrete_stable(m, b, k, bound * (1 + 2e-9), ke, DT)
    # ...while the continuous loop is still stable there: the Routh bound is not sufficient
    assert an.continuous_stable(m, b, k, bound * 1.2, ke)
    assert not an.discrete_stable(m, b, k, bound * 1.2, ke, DT)


def test_discrete_bound_falls_with_delay_and_equals_routh_without() -> None:
    m, b, k, ke = 1.0, 200.0, 1000.0, 27000.0
    bounds = [an.discrete_ki_bound(m, b, k, ke, DT, delay=d) for d in (0, 1, 2, 3)]
    assert bounds[0] == pytest.approx(an.routh_bound(m, b, k, ke), rel=1e-8)
    assert bounds == sorted(bounds, reverse=True)
    assert bounds[3] < bounds[2] < bounds[1]


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ke=contacts, dt=st.floats(1e-4, 2e-3))
def test_discrete_bound_is_a_stability_boundary(
    m: float, b: float, k: float, ke: float, dt: float
) -> None:
    bound = an.discrete_ki_bound(m, b, k, ke, dt, rtol=1e-9)
    assume(0.0 < bound < math.inf)
    assert an.discrete_stable(m, b, k, bound, ke, dt)
    assert not an.discrete_stable(m, b, k, bound * (1 + 2e-9), ke, dt)
    assert an.discrete_stable(m, b, k, bound * 0.5, ke, dt)
    assert bound <= an.routh_bound(m, b, k, ke) * (1 + 1e-9)


def test_too_stiff_a_contact_has_no_stable_ki_at_1khz() -> None:
    # ke = 1e6 against b = 200: the admittance loop alone crosses over near ke/b = 5000 rad/s,
    # beyond Nyquist (3142 rad/s); the continuous Routh bound (200.2) says nothing of it.
    assert an.routh_bound(1.0, 200.0, 1000.0, 1e6) == pytest.approx(200.2)
    assert an.discrete_ki_bound(1.0, 200.0, 1000.0, 1e6, DT) == 0.0
    assert not an.discrete_stable(1.0, 200.0, 1000.0, 1e-3, 1e6, DT)
    assert an.continuous_stable(1.0, 200.0, 1000.0, 1e-3, 1e6)


def test_discrete_bound_is_zero_without_damping() -> None:
    # b = 0: D(s) lacks its s² term, no ki > 0 stabilizes either loop.
    assert an.routh_bound(1.0, 0.0, 1000.0, 27000.0) == 0.0
    assert an.discrete_ki_bound(1.0, 0.0, 1000.0, 27000.0, DT) == 0.0


# The verdict and the bound come from the native core's sign test; the numpy algorithm they replaced
# (roots of the p-plane polynomial, scan, bisection) is the reference they must reproduce.


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    dt=st.floats(1e-5, 1e-2),
    delay=st.integers(0, an.MAX_DELAY),
    crossover=st.floats(0.005, 1.5),
)
def test_discrete_ki_bound_reproduces_the_numpy_scan(
    m: float, b: float, k: float, dt: float, delay: int, crossover: float
) -> None:
    # ke from the crossover ke/b in radians per (delay + 1) samples: most such loops have a
    # bound (a contact drawn freely mostly has none: stable at no ki once ke dt (delay + 1) > b).
    ke = crossover * b / (dt * (delay + 1))
    ours = an.discrete_ki_bound(m, b, k, ke, dt, delay, rtol=1e-9)
    old = discrete_ki_bound_numpy(m, b, k, ke, dt, delay, rtol=1e-9)
    if old in (0.0, math.inf):
        assert ours == old
    else:
        # Both end on a bracket [lo, lo (1 + rtol)] around the same boundary.
        assert ours == pytest.approx(old, rel=2e-9)


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ke=contacts,
    dt=st.floats(1e-5, 1e-2),
    delay=st.integers(0, an.MAX_DELAY),
    frac=st.floats(0.0, 3.0),
)
def test_discrete_stable_reproduces_the_numpy_roots(
    m: float, b: float, k: float, ke: float, dt: float, delay: int, frac: float
) -> None:
    ki = frac * an.routh_bound(m, b, k, ke)
    if ki > 0.0:
        # Away from the boundary, where numpy's rounding of Re p could not decide.
        assume(abs(discrete_max_real_p_numpy(m, b, k, ki, ke, dt, delay)) > 1e-12)
    assert an.discrete_stable(m, b, k, ki, ke, dt, delay) == discrete_stable_numpy(
        m, b, k, ki, ke, dt, delay
    )


@pytest.mark.parametrize(
    ("m", "b", "k", "ke", "dt", "delay", "taps"),
    [
        (1.0, 200.0, 1000.0, 27000.0, 1e-3, 1, 0),
        (1.0, 300.0, 0.0, 27000.0, 1e-3, 8, 0),
        (1.0, 200.0, 1000.0, 27000.0, 1e-5, 1, 0),
        (0.172, 5.91, 1510.0, 5060.0, 1.54e-5, 4, 0),
        (2.0, 3000.0, 500.0, 27000.0, 1e-3, 20, 0),
        (1.0, 1500.0, 0.0, 27000.0, 1e-3, 1, 15),
        (1.0, 3000.0, 0.0, 27000.0, 1e-3, 1, 31),
        (1.0, 3000.0, 0.0, 27000.0, 1.25e-4, 1, 31),
    ],
)
def test_the_sign_test_is_exact_to_1e11_against_60_digits(
    m: float, b: float, k: float, ke: float, dt: float, delay: int, taps: int
) -> None:
    # The float64 bound, bisected to 1e-13, against the same test in 60-digit arithmetic: the true
    # boundary lies within 1e-11 of it (the z-domain Jury test misses by up to 1e-6 here, or fails).
    fir = list(scipy.signal.firwin(taps, 50.0, fs=1.0 / dt)) if taps else None
    bound = _core.sampled_loop_ki_bound(m, b, k, ke, dt, delay, taps=fir, rtol=1e-13)
    assert 0.0 < bound < math.inf
    assert sampled_loop_stable_mp(m, b, k, bound * (1 - 1e-11), ke, dt, delay, fir)
    assert not sampled_loop_stable_mp(m, b, k, bound * (1 + 1e-11), ke, dt, delay, fir)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_the_filtered_verdict_is_that_of_the_filtered_closed_loop(delay: int) -> None:
    # The engine's loop: FIR or first-order low-pass in the feedback path, against the poles of
    # python-control's feedback interconnection in z (well conditioned at 1 kHz).
    fir = list(scipy.signal.firwin(15, 50.0, fs=1000.0, window="hamming"))
    alpha = -math.expm1(-2.0 * math.pi * 30.0 / 1000.0)
    lowpass = control.tf([alpha, 0.0], [1.0, alpha - 1.0], DT)
    loop = {"m": 1.0, "b": 300.0, "k": 0.0, "ke": 27000.0}
    for ki in (1.0, 5.0, 20.0, 40.0, 80.0):
        for feedback, kwargs in (
            (control.tf(fir, [1.0] + [0.0] * 14, DT), {"taps": fir}),
            (lowpass, {"first_order_alpha": alpha}),
        ):
            closed = control.feedback(
                an.discrete_loop_tf(**loop, ki=ki, dt=DT, delay=delay), feedback
            )
            radius = float(np.max(np.abs(closed.poles())))
            assert abs(radius - 1.0) > 1e-6
            args = (1.0, 300.0, 0.0, ki, 27000.0, DT, delay)
            assert _core.sampled_loop_stable(*args, **kwargs) == (radius < 1.0), (ki, kwargs)
            assert _core.sampled_loop_pole_radius(*args, **kwargs) == pytest.approx(
                radius, abs=1e-9
            )


def test_the_b_floor_is_where_the_ki_bound_reaches_ki() -> None:
    fir = list(scipy.signal.firwin(15, 50.0, fs=1000.0, window="hamming"))
    floor = _core.sampled_loop_b_floor(1.0, 0.0, 5.0, 27000.0, DT, 5000.0, 1, taps=fir)
    assert floor is not None and 0.0 < floor < 300.0
    assert _core.sampled_loop_stable(1.0, floor, 0.0, 5.0, 27000.0, DT, 1, taps=fir)
    assert not _core.sampled_loop_stable(
        1.0, floor * (1 - 2e-9), 0.0, 5.0, 27000.0, DT, 1, taps=fir
    )
    bound = _core.sampled_loop_ki_bound(1.0, floor, 0.0, 27000.0, DT, 1, taps=fir)
    assert bound == pytest.approx(5.0, rel=1e-6)
    margin = _core.sampled_loop_b_floor(
        1.0, 0.0, 5.0, 27000.0, DT, 5000.0, 1, taps=fir, max_radius=0.999
    )
    assert margin is not None and margin > floor
    assert _core.sampled_loop_pole_radius(1.0, margin, 0.0, 5.0, 27000.0, DT, 1, taps=fir) < 0.999
    assert _core.sampled_loop_b_floor(1.0, 0.0, 0.0, 27000.0, DT, 5000.0) is None


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"delay": -1}, "`delay` = -1"),
        ({"delay": 33}, "`delay` = 33"),
        ({"taps": []}, "`taps` is empty"),
        ({"taps": [0.0, 0.0]}, "`taps`"),
        ({"taps": [1.0], "first_order_alpha": 0.5}, "`first_order_alpha` conflicts with `taps`"),
        ({"first_order_alpha": 1.5}, "`first_order_alpha` = 1.5"),
        ({"dt": 0.0}, "`dt` = 0"),
        ({"ke": math.nan}, "`ke` must be finite"),
        ({"m": -1.0}, "`m` = -1"),
    ],
)
def test_the_core_refuses_bad_loops_by_name(kwargs: dict[str, Any], words: str) -> None:
    args = {"m": 1.0, "b": 200.0, "k": 1000.0, "ki": 5.0, "ke": 27000.0, "dt": DT} | kwargs
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        _core.sampled_loop_stable(**args)


# --------------------------------------------------------------------------------------------------
# Step metrics
# --------------------------------------------------------------------------------------------------


def test_fig5_step_metrics_continuous_and_discrete() -> None:
    cont = an.step_metrics(an.force_tf(**FIG5))
    ref = control.step_info(an.force_tf(**FIG5), timepts=np.linspace(0, 2.0, 200001))
    assert cont.rise_time == pytest.approx(ref["RiseTime"], abs=2e-4)
    assert cont.overshoot == pytest.approx(ref["Overshoot"], abs=0.01)
    assert cont.settling_time == pytest.approx(ref["SettlingTime"], abs=2e-4)
    assert cont.steady_state_error == pytest.approx(0.0, abs=1e-12)
    # measured: rise 11.2 ms, overshoot 9.79 %, settling 36.0 ms
    assert cont.overshoot == pytest.approx(9.786, abs=0.01)

    disc = an.step_metrics(an.discrete_force_tf(**FIG5, dt=DT))
    # the one-sample delay costs damping: overshoot 15.7 %, settling 51 ms
    assert disc.overshoot == pytest.approx(15.66, abs=0.01)
    assert disc.settling_time == pytest.approx(0.051, abs=1e-9)
    assert disc.steady_state_error == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_discrete_step_metrics_equal_step_info_on_its_own_simulation(delay: int) -> None:
    sys = an.discrete_force_tf(1.0, 300.0, 0.0, 20.0, 27000.0, DT, delay)
    ours = an.step_metrics(sys)
    ref = control.step_info(sys, timepts=np.arange(4000) * DT)
    assert ours.rise_time == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert ours.overshoot == pytest.approx(ref["Overshoot"], rel=1e-9)
    assert ours.settling_time == pytest.approx(ref["SettlingTime"], abs=1e-12)


def overshoot(**params: float) -> float:
    return an.step_metrics(an.force_tf(**{**FIG5, **params})).overshoot


def rise(**params: float) -> float:
    return an.step_metrics(an.force_tf(**{**FIG5, **params})).rise_time


def test_fig5_trends_of_the_paper() -> None:
    # Section 3: overshoot grows with m and ki, falls with b; larger k slows the response; a
    # stiffer contact is faster with more overshoot.
    assert overshoot(m=0.5) < overshoot() < overshoot(m=2.0)
    assert overshoot(b=300.0) < overshoot() < overshoot(b=150.0)
    assert overshoot(ki=2.0) < overshoot() < overshoot(ki=10.0)
    assert rise(k=0.0) < rise() < rise(k=5000.0)
    assert rise(ke=50000.0) < rise() < rise(ke=10000.0)
    assert overshoot(ke=10000.0) < overshoot() < overshoot(ke=50000.0)


def test_unstable_system_has_nan_metrics() -> None:
    for sys in (
        an.force_tf(1, 200, 1000, 300, 27000),
        an.discrete_force_tf(1, 200, 1000, 160, 27000, DT),
    ):
        metrics = an.step_metrics(sys)
        assert all(math.isnan(x) for x in dataclasses.astuple(metrics))


def test_step_metrics_long_horizon_and_limit() -> None:
    # ki = 0.05: the response jumps to ke/(k + ke) = 0.964 and the integrator closes the last
    # 3.6 % with time constant τ = (k + ke)/(ki ke) = 20.7 s, entering the 2 % band at
    # τ ln(0.0357/0.02) = 12.0 s. The horizon, 10 τ = 207,000 samples at 1 kHz, is beyond the
    # 5000 samples python-control would simulate by itself.
    sys = an.discrete_force_tf(1, 200, 1000, 0.05, 27000, DT)
    metrics = an.step_metrics(sys)
    tau = 28000.0 / (0.05 * 27000.0)
    # (first-order estimate: the slow pole and its residue are not exactly those; 11.83 s measured)
    assert metrics.settling_time == pytest.approx(tau * math.log(1000.0 / 28000.0 / 0.02), rel=0.03)
    assert metrics.steady_state_error == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(an.SlowResponseError, match="max_samples = 1000"):
        an.step_metrics(sys, max_samples=1000)


def test_step_metrics_validates_its_arguments() -> None:
    with pytest.raises(TypeError, match="sys"):
        an.step_metrics([1.0, 2.0])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="settling_threshold"):
        an.step_metrics(an.force_tf(**FIG5), settling_threshold=1.5)
    with pytest.raises(ValueError, match="single-input"):
        an.step_metrics(control.rss(2, 2, 2))


# --------------------------------------------------------------------------------------------------
# Margins
# --------------------------------------------------------------------------------------------------


@PROPS
@given(m=masses, b=dampings, k=st.floats(1.0, 1e4), ke=contacts, excess=st.floats(0.05, 10.0))
def test_continuous_gain_margin_is_the_critical_contact_stiffness(
    m: float, b: float, k: float, ke: float, excess: float
) -> None:
    # Scaling L by g is scaling ke. Routh: unstable iff ke (m ki - b) > b k, so for m ki > b the
    # critical stiffness is b k / (m ki - b) and the gain margin is that over ke.
    ki = b / m * (1 + excess)
    margins = an.margins(m, b, k, ki, ke)
    assert margins.gain_margin == pytest.approx(b * k / (m * ki - b) / ke, rel=1e-6)


@PROPS
@given(m=masses, b=dampings, k=stiffnesses, ke=contacts, frac=st.floats(0.01, 0.99))
def test_continuous_gain_margin_is_infinite_when_ki_below_b_over_m(
    m: float, b: float, k: float, ke: float, frac: float
) -> None:
    margins = an.margins(m, b, k, frac * b / m, ke)
    assert margins.gain_margin == math.inf
    assert math.isnan(margins.phase_crossover)
    assert 0.0 < margins.phase_margin < 180.0


@PROPS
@given(
    m=masses,
    b=dampings,
    k=stiffnesses,
    ke=st.floats(1e3, 1e5),
    frac=st.floats(0.05, 0.9),
    dt=st.floats(2e-4, 2e-3),
    delay=st.integers(1, 2),
)
def test_discrete_margins_put_a_pole_on_the_unit_circle(
    m: float, b: float, k: float, ke: float, frac: float, dt: float, delay: int
) -> None:
    bound = an.discrete_ki_bound(m, b, k, ke, dt, delay)
    assume(0.0 < bound < math.inf)
    ki = frac * bound
    margins = an.margins(m, b, k, ki, ke, dt, delay)
    assume(math.isfinite(margins.gain_margin))
    assert margins.gain_margin > 1.0  # stable loop
    # ke x gain margin puts a closed-loop pole on the circle at the phase-crossover frequency
    poles = an.discrete_poles(m, b, k, ki, ke * margins.gain_margin, dt, delay)
    assert np.max(np.abs(poles)) == pytest.approx(1.0, abs=1e-9)
    crit = poles[np.argmin(np.abs(np.abs(poles) - 1.0))]
    assert abs(np.angle(crit)) / dt == pytest.approx(margins.phase_crossover, rel=1e-6)
    # |L| = 1 at the gain crossover, with the phase margin to -180°. L(e^{jωdt}) is evaluated as
    # ke e^{-jωd·dt} H(s) at the Tustin image s = j (2/dt) tan(ω dt/2) of the frequency: the
    # z-coefficients of discrete_loop_tf lose up to ~1e-9 here (ω dt down to 1e-3).
    w = margins.gain_crossover
    loop = (
        ke
        * np.exp(-1j * w * dt * delay)
        * at(an.admittance_tf(m, b, k, ki), 2j / dt * np.tan(w * dt / 2))
    )
    assert abs(loop) == pytest.approx(1.0, rel=1e-9)
    assert np.degrees(np.angle(loop)) + 180.0 == pytest.approx(margins.phase_margin, abs=1e-6)


def test_fig5_margins_against_a_dense_frequency_response() -> None:
    lz = an.discrete_loop_tf(**FIG5, dt=DT, delay=1)
    omega = np.geomspace(1e-2, np.pi / DT, 20001)[:-1]
    ref = control.stability_margins(control.frd(lz, omega, smooth=True))
    ours = an.margins(**FIG5, dt=DT, delay=1)
    # measured: gain margin 7.558 (17.6 dB), phase margin 52.0° (continuous: ∞ and 58.8°)
    assert ours.gain_margin == pytest.approx(ref[0], rel=1e-10)
    assert ours.phase_margin == pytest.approx(ref[1], rel=1e-10)
    assert ours.phase_crossover == pytest.approx(ref[3], rel=1e-10)
    assert ours.gain_margin == pytest.approx(7.558, abs=1e-3)
    cont = an.margins(**FIG5)
    assert cont.gain_margin == math.inf
    assert cont.phase_margin == pytest.approx(58.78, abs=0.01)


def test_margins_of_ki_zero_are_those_of_the_plain_admittance() -> None:
    ours = an.margins(1.0, 200.0, 1000.0, 0.0, 27000.0)
    ref = control.stability_margins(control.tf([27000.0], [1.0, 200.0, 1000.0]))
    assert ours.phase_margin == pytest.approx(ref[1], rel=1e-12)
    disc = an.margins(1.0, 200.0, 1000.0, 0.0, 27000.0, DT)
    assert math.isfinite(disc.gain_margin) and disc.gain_margin > 1.0


# --------------------------------------------------------------------------------------------------
# analyze()
# --------------------------------------------------------------------------------------------------


def test_analyze_fig5_baseline() -> None:
    result = an.analyze(**FIG5, dt=DT)
    assert result.routh_bound == pytest.approx(207.407, abs=1e-3)
    assert result.continuous_stable and result.discrete_stable and result.stable
    assert len(result.continuous_poles) == 3 and len(result.discrete_poles) == 4
    assert result.discrete_pole_radius == pytest.approx(0.99502, abs=1e-5)
    assert result.discrete_ki_bound == pytest.approx(152.998, abs=1e-3)
    assert result.notes == ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.ki = 6.0  # type: ignore[misc]


def test_analyze_to_dict_is_strict_json() -> None:
    data = an.analyze(**FIG5, dt=DT).to_dict()
    text = json.dumps(data, allow_nan=False)
    back: dict[str, Any] = json.loads(text)
    assert set(back) == {
        "parameters",
        "routh_bound",
        "discrete_ki_bound",
        "discrete_ki_floor",
        "stable",
        "continuous",
        "discrete",
        "notes",
    }
    assert back["discrete_ki_floor"] == 0.0
    assert set(back["continuous"]) == {"stable", "poles", "step", "margins"}
    assert set(back["discrete"]) == {"stable", "poles", "pole_radius", "step", "margins"}
    assert set(back["discrete"]["step"]) == {
        "rise_time",
        "overshoot",
        "settling_time",
        "steady_state_error",
    }
    assert back["continuous"]["margins"]["gain_margin"] is None  # infinite
    assert back["parameters"] == {**FIG5, "dt": DT, "delay": 1}
    assert len(back["discrete"]["poles"]) == 4 and len(back["discrete"]["poles"][0]) == 2


def test_analyze_unstable_discrete_loop() -> None:
    result = an.analyze(1.0, 200.0, 1000.0, 160.0, 27000.0, DT)
    assert result.continuous_stable and not result.discrete_stable and not result.stable
    assert result.discrete_pole_radius > 1.0
    assert math.isnan(result.discrete_step.overshoot)
    assert result.discrete_margins.gain_margin < 1.0
    data = result.to_dict()
    json.dumps(data, allow_nan=False)
    assert data["discrete"]["step"]["overshoot"] is None


def test_analyze_without_integral_action_is_the_plain_admittance() -> None:
    # ki = 0: the integrator's pole at s = 0 cancels the zero at s = −ki; what is left is the
    # admittance 1/(m s² + b s + k) against the spring, 2 (+ delay) poles, stable for b > 0, and
    # its force step keeps the error k/(k + ke). Margins are those of ke/(m s² + b s + k).
    result = an.analyze(1.0, 200.0, 1000.0, 0.0, 27000.0, DT)
    assert result.continuous_stable and result.discrete_stable and result.stable
    assert len(result.continuous_poles) == 2 and len(result.discrete_poles) == 3
    np.testing.assert_allclose(
        sorted(np.array(result.continuous_poles).real),
        sorted(np.roots([1.0, 200.0, 28000.0]).real),
        rtol=1e-12,
    )
    assert result.discrete_pole_radius < 1.0
    for step in (result.continuous_step, result.discrete_step):
        assert step.steady_state_error == pytest.approx(1000.0 / 28000.0, rel=1e-9)
    assert result.continuous_margins.phase_margin > 0.0
    assert "plain admittance" in result.notes[0]
    json.dumps(result.to_dict(), allow_nan=False)


def test_analyze_notes_a_step_response_too_slow_to_simulate() -> None:
    # b/ke = 30 s: the stable loop needs 6e6 samples of 0.1 ms to settle.
    result = an.analyze(1.0, 3000.0, 0.0, 5.0, 100.0, 1e-4)
    assert result.discrete_stable
    assert math.isnan(result.discrete_step.settling_time)
    assert len(result.notes) == 1 and "too slowly" in result.notes[0]
    assert "samples of 0.0001 s" in result.notes[0]
    # the continuous loop, a lightly damped pair (ω = 0.41 rad/s, ζ = 0.04) beside the fast
    # pole at −3000, is measured on grids of growing spacing: settling ≈ 4/(ζ ω) ≈ 240 s
    assert result.continuous_step.overshoot == pytest.approx(88.3, abs=0.1)
    assert result.continuous_step.settling_time == pytest.approx(232.0, rel=0.01)


# --------------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------------

GOOD = {"m": 1.0, "b": 200.0, "k": 1000.0, "ki": 5.0, "ke": 27000.0, "dt": 1e-3}
BAD: list[tuple[str, float, str]] = [
    ("m", 0.0, "(0, inf)"),
    ("m", -1.0, "(0, inf)"),
    ("m", math.nan, "(0, inf)"),
    ("m", math.inf, "(0, inf)"),
    ("b", -1.0, "[0, inf)"),
    ("b", math.nan, "[0, inf)"),
    ("k", -0.5, "[0, inf)"),
    ("k", math.inf, "[0, inf)"),
    ("ki", -2.0, "[0, inf)"),
    ("ki", -math.inf, "[0, inf)"),
    ("ke", 0.0, "(0, inf)"),
    ("ke", -27000.0, "(0, inf)"),
    ("dt", 0.0, "(0, inf)"),
    ("dt", -1e-3, "(0, inf)"),
    ("dt", math.nan, "(0, inf)"),
]

FUNCTIONS: dict[str, tuple[Callable[..., Any], tuple[str, ...]]] = {
    "routh_bound": (an.routh_bound, ("m", "b", "k", "ke")),
    "admittance_tf": (an.admittance_tf, ("m", "b", "k", "ki")),
    "loop_tf": (an.loop_tf, ("m", "b", "k", "ki", "ke")),
    "force_tf": (an.force_tf, ("m", "b", "k", "ki", "ke")),
    "disturbance_tf": (an.disturbance_tf, ("m", "b", "k", "ki", "ke")),
    "continuous_poles": (an.continuous_poles, ("m", "b", "k", "ki", "ke")),
    "continuous_stable": (an.continuous_stable, ("m", "b", "k", "ki", "ke")),
    "discrete_admittance_tf": (an.discrete_admittance_tf, ("m", "b", "k", "ki", "dt")),
    "discrete_loop_tf": (an.discrete_loop_tf, ("m", "b", "k", "ki", "ke", "dt")),
    "discrete_force_tf": (an.discrete_force_tf, ("m", "b", "k", "ki", "ke", "dt")),
    "discrete_poles": (an.discrete_poles, ("m", "b", "k", "ki", "ke", "dt")),
    "discrete_stable": (an.discrete_stable, ("m", "b", "k", "ki", "ke", "dt")),
    "discrete_ki_bound": (an.discrete_ki_bound, ("m", "b", "k", "ke", "dt")),
    "margins": (an.margins, ("m", "b", "k", "ki", "ke", "dt")),
    "analyze": (an.analyze, ("m", "b", "k", "ki", "ke", "dt")),
}


def cases() -> list[tuple[str, str, float, str]]:
    return [
        (fn, name, value, rng)
        for fn, (_, params) in FUNCTIONS.items()
        for name, value, rng in BAD
        if name in params
    ]


@pytest.mark.parametrize(("fn", "name", "value", "rng"), cases())
def test_bad_values_are_rejected_naming_parameter_value_and_range(
    fn: str, name: str, value: float, rng: str
) -> None:
    func, params = FUNCTIONS[fn]
    kwargs = {p: GOOD[p] for p in params}
    kwargs[name] = value
    with pytest.raises(ValueError) as info:
        func(**kwargs)
    message = str(info.value)
    assert message.startswith(f"{name} = {value!r}")
    assert rng in message


@pytest.mark.parametrize("value", ["1.0", None, True, [1.0], 1 + 2j])
def test_non_numbers_are_type_errors(value: object) -> None:
    with pytest.raises(TypeError, match=r"^m must be a real number"):
        an.force_tf(value, 200.0, 1000.0, 5.0, 27000.0)  # type: ignore[arg-type]


def test_numpy_scalars_and_ints_are_accepted() -> None:
    args: tuple[Any, ...] = (np.float64(1.0), np.int64(200), 1000, np.float32(27000.0))
    assert an.routh_bound(*args) == pytest.approx(207.4074, rel=1e-6)


def test_longest_delay_is_analyzed_consistently() -> None:
    result = an.analyze(1.0, 300.0, 0.0, 20.0, 27000.0, DT, delay=an.MAX_DELAY)
    assert len(result.discrete_poles) == 3 + an.MAX_DELAY
    assert not result.discrete_stable  # 20 ms of delay: gain margin 0.54
    assert result.discrete_margins.gain_margin == pytest.approx(0.5416, abs=1e-4)
    poles = an.discrete_poles(
        1.0, 300.0, 0.0, 20.0, 27000.0 * result.discrete_margins.gain_margin, DT, an.MAX_DELAY
    )
    assert np.max(np.abs(poles)) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(
    ("delay", "error"), [(-1, ValueError), (21, ValueError), (1.0, TypeError), (True, TypeError)]
)
def test_delay_must_be_a_sample_count(delay: object, error: type[Exception]) -> None:
    with pytest.raises(error, match=r"^delay"):
        an.discrete_poles(**FIG5, dt=DT, delay=delay)  # type: ignore[arg-type]


def test_bisection_tolerance_is_validated() -> None:
    with pytest.raises(ValueError, match="rtol"):
        an.discrete_ki_bound(1.0, 200.0, 1000.0, 27000.0, DT, rtol=0.5)
