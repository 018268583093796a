"""Linear analysis of one IAAC force axis: transfer functions, stability, step metrics, margins.

Everything here is per Cartesian axis (the six axes are independent, the gains diagonal) and follows
the paper's equations (numbers as in the paper), checked by derivation:

* admittance law ``H(s) = Ex/Ef = (s + ki) / (s (m s² + b s + k))`` (12);
* spring contact ``f = ke (xe - x)`` with ideal position tracking ``x = xr`` (15) closing the loop
  through the loop gain ``L(s) = ke H(s)``;
* closed loops ``F/Fd = ke (s + ki) / D(s)`` (17) and ``F/N = ke s (m s² + b s + k) / D(s)`` (18,
  typo corrected), ``D(s) = m s³ + b s² + (k + ke) s + ki ke`` (19);
* Routh: stable iff ``0 < ki < b (k + ke) / (m ke)`` (21).

The sampled loop is the one a real controller runs: the admittance is discretized
with the Tustin (bilinear) rule, and the force measured at sample ``n`` results from the command
sent ``delay`` samples earlier, ``f(n) = ke (xe - xr(n - delay))``. Its loop gain is
``L(z) = ke z^-delay H(z)`` and its closed loop ``F/Fd = L / (1 + L)``. With ``delay = 0`` Tustin
maps the continuous closed loop exactly (stable iff the Routh condition holds); with ``delay = 1``
the admissible ``ki`` shrinks, which is why stability must be judged on this loop.

Numerics: the z-domain transfer functions are returned for simulation and inspection, but poles,
stability, the ki bound and the margins of the sampled loop are computed in the bilinear variable
``p = (z - 1)/(z + 1)``, where the loop is formed from the gains without cancellation (see
``_p_plane_loop``). At small dt the z-polynomial's roots crowd around z = 1 and are sensitive to
the rounding of its coefficients (a lightly damped loop at dt = 10 µs was misjudged that way).

The verdict and the ki bound of the sampled loop (:func:`discrete_stable`,
:func:`discrete_ki_bound`) come from the native core (``iaac._core.sampled_loop_stable`` and
``sampled_loop_ki_bound``): an exact sign test, Routh–Hurwitz on the same p-plane polynomial, with
no root computed. The ki bound takes about 0.1 ms there; its scan and bisection on numpy roots
took 50 to 150 ms (one to eight samples of delay); the run configuration's gain check (in Rust,
on the same sign test) runs for every ``set-gains`` request. The
method is documented in ``crates/iaac-core/src/stability/mod.rs``. Everything else here — transfer
functions, poles, step metrics, margins — is pure Python on numpy, scipy and python-control,
independent of the core, so that the tests can cross-check the two (the old numpy scan is kept as
their reference). Every function validates its parameters and raises ``ValueError`` (bad value)
or ``TypeError`` (not a real number) naming the parameter, the value and the allowed range.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, fields
from fractions import Fraction
from typing import Any

import control
import numpy as np
import scipy.signal
from numpy.typing import NDArray

from iaac import _core

__all__ = [
    "CONTACT_NUMBER_RANGE",
    "Analysis",
    "Margins",
    "OutOfRangeError",
    "SlowResponseError",
    "StepMetrics",
    "admittance_tf",
    "analyze",
    "continuous_poles",
    "continuous_stable",
    "discrete_admittance_tf",
    "discrete_filtered_force_tf",
    "discrete_filtered_ki_bound",
    "discrete_filtered_pole_radius",
    "discrete_force_bandwidth_hz",
    "discrete_force_tf",
    "discrete_ki_bound",
    "discrete_loop_tf",
    "discrete_poles",
    "discrete_stable",
    "disturbance_tf",
    "force_tf",
    "loop_tf",
    "margins",
    "range_error",
    "routh_bound",
    "step_metrics",
    "validate_parameters",
]

#: Largest measurement delay accepted, in samples. The loop's polynomials have degree ``3 + delay``
#: and the margins' crossing polynomials twice that: beyond about 30 samples python-control's
#: polynomial method overflows. Twenty samples (20 ms at 1 kHz) covers any EtherCAT loop.
MAX_DELAY = 20


# Step-response horizon, in time constants of the slowest closed-loop mode (e^-10 ≈ 5e-5 of that
# mode's residue is left), and the sampling of continuous responses, per fastest time constant.
_STEP_HORIZON_TIME_CONSTANTS = 10.0
_STEP_SAMPLES_PER_FAST_TIME_CONSTANT = 50.0
# python-control steps continuous responses in a Python loop: keep them short.
_STEP_MIN_CONTINUOUS_SAMPLES = 1_000
_STEP_MAX_CONTINUOUS_SAMPLES = 20_000
# Widest spread of decay rates (fastest/slowest) of a continuous step response that is measured:
# past it the matrix exponentials of the coarse grids overflow.
_STEP_MAX_CONTINUOUS_SPAN = 1e8


# --------------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------------


def _real(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise TypeError when it is not a real number."""
    # bool is an int subclass; a flag passed as a gain is a bug, not a 0/1 gain.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(
            f"{name} must be a real number, got {value!r} of type {type(value).__name__}"
        )
    return float(value)


def _positive(name: str, value: object) -> float:
    """Validate a parameter whose allowed range is (0, inf)."""
    x = _real(name, value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(
            f"{name} = {x!r} is out of range: {name} must be finite and > 0, allowed range (0, inf)"
        )
    return x


def _non_negative(name: str, value: object) -> float:
    """Validate a parameter whose allowed range is [0, inf)."""
    x = _real(name, value)
    if not (math.isfinite(x) and x >= 0.0):
        raise ValueError(
            f"{name} = {x!r} is out of range: {name} must be finite and >= 0, "
            f"allowed range [0, inf)"
        )
    return x


def _delay(value: object) -> int:
    """Validate the measurement delay, an integer number of samples in [0, MAX_DELAY]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(
            f"delay must be an integer number of samples, got {value!r} "
            f"of type {type(value).__name__}"
        )
    d = int(value)
    if not 0 <= d <= MAX_DELAY:
        raise ValueError(
            f"delay = {value!r} is out of range: delay must be an integer in "
            f"[0, {MAX_DELAY}] samples"
        )
    return d


def _axis(m: object, b: object, k: object) -> tuple[float, float, float]:
    """Validate the admittance parameters m > 0, b >= 0, k >= 0."""
    return _positive("m", m), _non_negative("b", b), _non_negative("k", k)


def validate_parameters(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> None:
    """Check the parameters of :func:`analyze` without analyzing.

    Raises:
        ValueError: a value is out of range: m, ke, dt must be finite and > 0, b, k, ki finite
            and >= 0, delay an integer in [0, MAX_DELAY]. The message names the parameter, the value
            and the allowed range.
        TypeError: a parameter is not a real number (delay: not an integer).
    """
    _axis(m, b, k)
    _non_negative("ki", ki)
    _positive("ke", ke)
    _positive("dt", dt)
    _delay(delay)


# --------------------------------------------------------------------------------------------------
# Continuous loop
# --------------------------------------------------------------------------------------------------


def routh_bound(m: float, b: float, k: float, ke: float) -> float:
    """Upper end of the stable integral gains of the continuous loop, eq. (21).

    The continuous closed loop is stable iff ``0 < ki < b (k + ke) / (m ke)``; for a stiff
    environment (``ke >> k``) the bound tends to ``b / m`` (22). It is necessary but not sufficient
    for the sampled loop with its measurement delay: see :func:`discrete_ki_bound`.

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ke: contact stiffness of environment and arm (N/m), > 0.

    Returns:
        The bound ``b (k + ke) / (m ke)`` in 1/s (0 when b = 0: no ki stabilizes the loop).
    """
    m, b, k = _axis(m, b, k)
    ke = _positive("ke", ke)
    return b * (k + ke) / (m * ke)


def admittance_tf(m: float, b: float, k: float, ki: float) -> control.TransferFunction:
    """The admittance law ``H(s) = Ex/Ef = (s + ki) / (s (m s² + b s + k))``, eq. (12).

    Input is the force error ``ef = f - fd`` (N), output the position correction ``ex = xr - xd``
    (m). The ``s`` of the integral action is kept in the denominator even when ``ki = 0`` (no
    cancellation), so the state dimension does not depend on the gain.

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain of the force error (1/s), >= 0.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    return control.tf([1.0, ki], [m, b, k, 0.0])


def loop_tf(m: float, b: float, k: float, ki: float, ke: float) -> control.TransferFunction:
    """Continuous loop gain ``L(s) = ke H(s)`` (negative feedback), from eqs. (12) and (15).

    ``F/Fd = L / (1 + L)``; its margins are those of :func:`margins` with ``dt = None``.
    Parameter ranges as in :func:`force_tf`.
    """
    h = admittance_tf(m, b, k, ki)
    ke = _positive("ke", ke)
    return control.tf(ke * _num(h), _den(h))


def _char_poly(m: float, b: float, k: float, ki: float, ke: float) -> NDArray[np.float64]:
    """Coefficients of ``D(s) = m s³ + b s² + (k + ke) s + ki ke`` (19), highest power first."""
    return np.array([m, b, k + ke, ki * ke])


def force_tf(m: float, b: float, k: float, ki: float, ke: float) -> control.TransferFunction:
    """Continuous closed loop from desired to contact force, ``F/Fd = ke (s + ki) / D(s)`` (17).

    Its DC gain is 1 for every ki > 0: constant force set-points are tracked without error.

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain (1/s), >= 0.
        ke: contact stiffness (N/m), > 0.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    return control.tf([ke, ke * ki], _char_poly(m, b, k, ki, ke))


def disturbance_tf(m: float, b: float, k: float, ki: float, ke: float) -> control.TransferFunction:
    """Continuous closed loop from the surface disturbance to the force, eq. (18), typo corrected.

    ``F/N = ke s (m s² + b s + k) / D(s)`` with ``N = xe - xd``, the offset of the environment from
    the planned path. The paper prints the numerator as ``ke s (m s² + k s + k)``; the derivation
    from (12) and (15) gives ``m s² + b s + k``, which is what this returns.
    ``F/N(0) = 0``: a constant offset is rejected. A ramp ``N = v t`` leaves a steady error
    ``v k / ki`` (0 for k = 0), a slow sinusoid of amplitude A and frequency ω ≪ ki (k = 0) about
    ``A b ω² / ki``. Parameter ranges as in :func:`force_tf`.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    return control.tf([ke * m, ke * b, ke * k, 0.0], _char_poly(m, b, k, ki, ke))


def _sort_continuous(poles: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Order poles most critical first: decreasing real part, then decreasing imaginary part."""
    return poles[np.lexsort((-poles.imag, -poles.real))]


def continuous_poles(m: float, b: float, k: float, ki: float, ke: float) -> NDArray[np.complex128]:
    """Poles of the continuous closed loop, the roots of ``D(s)`` (19).

    Returns:
        Three complex poles, most critical (largest real part) first.
        Parameter ranges as in :func:`force_tf`.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    poles = np.roots(_char_poly(m, b, k, ki, ke)).astype(np.complex128)
    # np.roots drops trailing zero coefficients (ki = 0); the root at s = 0 belongs to D(s).
    poles = np.concatenate([poles, np.zeros(3 - poles.size, dtype=np.complex128)])
    return _sort_continuous(poles)


def continuous_stable(m: float, b: float, k: float, ki: float, ke: float) -> bool:
    """Whether the continuous closed loop is asymptotically stable (every pole has Re < 0).

    Decided from the computed poles, not from (21), so that it checks the Routh bound. ``ki = 0``
    leaves the integrator's pole at s = 0 exactly, which is not asymptotically stable.
    Parameter ranges as in :func:`force_tf`.
    """
    poles = continuous_poles(m, b, k, ki, ke)
    return bool(np.max(poles.real) < 0.0)


# --------------------------------------------------------------------------------------------------
# Sampled loop with measurement delay
# --------------------------------------------------------------------------------------------------


def _num(sys: control.TransferFunction) -> NDArray[np.float64]:
    """Numerator coefficients of a SISO transfer function, highest power first."""
    return np.atleast_1d(np.asarray(sys.num[0][0], dtype=np.float64))


def _den(sys: control.TransferFunction) -> NDArray[np.float64]:
    """Denominator coefficients of a SISO transfer function, highest power first."""
    return np.atleast_1d(np.asarray(sys.den[0][0], dtype=np.float64))


def _tustin(
    num_s: NDArray[np.float64], den_s: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tustin discretization by exact substitution ``s = (2/dt) (z - 1)/(z + 1)``.

    Returns ``(num_z, den_z)`` with ``den_z[0] = 1``. Each power ``s^i`` of an order-n rational
    function becomes ``(2/dt)^i (z - 1)^i (z + 1)^(n - i)``, so every coefficient is a short sum of
    terms computed to rounding. ``scipy.signal.cont2discrete`` (behind ``control.sample_system``)
    goes through a state-space realization and back and, for the admittance (12) at dt = 1 ms, loses
    about 1e-8 relative accuracy in the numerator; this route agrees with the paper's closed-form
    coefficients (13) to rounding (tested), and with ``control.sample_system`` to that 1e-8.
    """
    n = den_s.size - 1
    q = 2.0 / dt
    zm1 = np.array([1.0, -1.0])
    zp1 = np.array([1.0, 1.0])

    def substitute(coeffs: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros(n + 1)
        degree = coeffs.size - 1
        for j, c in enumerate(coeffs):
            i = degree - j  # power of s carried by this coefficient
            if c == 0.0:
                continue
            term = np.array([c * q**i])
            for _ in range(i):
                term = np.polymul(term, zm1)
            for _ in range(n - i):
                term = np.polymul(term, zp1)
            out += term
        return out

    num_z = substitute(num_s)
    den_z = substitute(den_s)
    return num_z / den_z[0], den_z / den_z[0]


def _discrete_admittance_coeffs(
    m: float, b: float, k: float, ki: float, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tustin coefficients of H(z), unvalidated (callers validate)."""
    return _tustin(np.array([1.0, ki]), np.array([m, b, k, 0.0]), dt)


def _discrete_char_poly(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Numerator ``ke Nh(z)`` and characteristic polynomial ``z^delay Dh(z) + ke Nh(z)``.

    ``H(z) = Nh/Dh``; the closed loop ``F/Fd = ke z^-d H / (1 + ke z^-d H)`` multiplied through by
    ``z^d Dh`` gives these polynomials (degrees 3 and 3 + delay), without any cancellation.
    """
    nh, dh = _discrete_admittance_coeffs(m, b, k, ki, dt)
    num = ke * nh
    den = np.polyadd(np.concatenate([dh, np.zeros(delay)]), num)
    return num, den


def discrete_admittance_tf(
    m: float, b: float, k: float, ki: float, dt: float
) -> control.TransferFunction:
    """The controller ``H(z)``: Tustin discretization of (12) with period dt, eqs. (13)-(14).

    Equal to the paper's ``T²/2 · (b0 z³ + b1 z² + b2 z + b3) / (a0 z³ + a1 z² + a2 z + a3)`` (13)
    and to ``control.sample_system(admittance_tf(...), dt, method="tustin")`` (see ``_tustin`` for
    why the coefficients are formed by exact substitution rather than by that call).

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain (1/s), >= 0.
        dt: control period (s), > 0.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    dt = _positive("dt", dt)
    nh, dh = _discrete_admittance_coeffs(m, b, k, ki, dt)
    return control.tf(nh, dh, dt)


def discrete_loop_tf(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> control.TransferFunction:
    """Sampled loop gain ``L(z) = ke z^-delay H(z)`` (negative feedback).

    ``f(n) = ke (xe - xr(n - delay))``: the force read at sample n answers the command sent
    ``delay`` samples before. Parameter ranges as in :func:`discrete_force_tf`.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    nh, dh = _discrete_admittance_coeffs(m, b, k, ki, dt)
    return control.tf(ke * nh, np.concatenate([dh, np.zeros(delay)]), dt)


def discrete_force_tf(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> control.TransferFunction:
    """Sampled closed loop from desired to measured force, with the measurement delay.

    ``F/Fd = ke Nh(z) / (z^delay Dh(z) + ke Nh(z))`` where ``H(z) = Nh/Dh`` is the Tustin admittance
    (:func:`discrete_admittance_tf`) and the plant is ``f(n) = ke (xe - x(n))``, ``x(n) =
    xr(n - delay)``. Its DC gain is 1 (H has its integrator pole at z = 1).

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain (1/s), >= 0.
        ke: contact stiffness (N/m), > 0.
        dt: control period (s), > 0.
        delay: measurement delay in samples, integer in [0, MAX_DELAY]; 1 for a real loop, 0 gives
            the Tustin image of the continuous closed loop.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    num, den = _discrete_char_poly(m, b, k, ki, ke, dt, delay)
    return control.tf(num, den, dt)


def discrete_force_bandwidth_hz(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> float:
    """The −3 dB bandwidth of :func:`discrete_force_tf`, Hz: the lowest frequency at which the
    measured force follows fd with at most 1/√2 of its gain at DC — above it, the loop cannot
    follow a force profile. Found on a grid of 2000 log-spaced frequencies from 1 mHz to the
    Nyquist rate and refined linearly between the two around the crossing; the Nyquist rate when
    the gain never falls that far. Parameter ranges as in :func:`discrete_force_tf`."""
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    num, den = _discrete_char_poly(m, b, k, ki, ke, dt, delay)
    nyquist = 0.5 / dt
    f = np.geomspace(min(1e-3, nyquist / 10.0), nyquist, 2000)
    z = np.exp(2j * np.pi * f * dt)
    gain = np.abs(np.polyval(num, z) / np.polyval(den, z))
    dc = abs(np.polyval(num, 1.0) / np.polyval(den, 1.0))
    below = np.nonzero(gain < dc / math.sqrt(2.0))[0]
    if below.size == 0 or not math.isfinite(dc):
        return nyquist
    i = int(below[0])
    if i == 0:
        return float(f[0])
    g0, g1, target = gain[i - 1], gain[i], dc / math.sqrt(2.0)
    return float(f[i - 1] + (f[i] - f[i - 1]) * (g0 - target) / (g0 - g1))


def discrete_filtered_force_tf(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    taps: Sequence[float],
    delay: int = 1,
) -> control.TransferFunction:
    """Sampled closed loop from desired force to the *measured* force when the law acts on the
    FIR-filtered force, as the engine does.

    With ``L(z) = ke z^-delay H(z)`` (:func:`discrete_loop_tf`) and the filter
    ``G(z) = Σ g_i z^-i``, the law sees ``G F`` and ``F = L (Fd − G F)``:
    ``F/Fd = L / (1 + L G)``. Its DC gain is ``1 / G(1)``, 1 for a unity-gain filter: the
    filtered force tracks fd, and the force before the filter leads it by about the filter's
    group delay — the error of the contact force itself (what a noise-free run measures) is
    therefore larger than :func:`discrete_force_tf`'s by about ``delay_g · dfd/dt``. The filter
    is taken as the exact polynomial, not as a pure delay. With ``taps = [1]`` this is
    :func:`discrete_force_tf`.

    Args:
        m, b, k, ki, ke, dt, delay: as in :func:`discrete_force_tf`.
        taps: the FIR's coefficients ``g_0 … g_{N-1}`` (finite, at least one, not all zero).
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    g = np.asarray(taps, dtype=np.float64).ravel()
    if g.size == 0 or not np.all(np.isfinite(g)) or not np.any(g):
        raise ValueError(
            f"taps = {list(g)!r} is invalid; allowed: at least one finite coefficient, not all zero"
        )
    nh, dh = _discrete_admittance_coeffs(m, b, k, ki, dt)
    # Multiplied through by z^(delay + N - 1) Dh(z): G(z) = Ng(z) / z^(N-1), Ng = g read as a
    # polynomial in z, highest power first.
    lift = np.concatenate([[1.0], np.zeros(g.size - 1)])
    num = np.polymul(ke * nh, lift)
    den = np.polyadd(np.concatenate([dh, np.zeros(delay + g.size - 1)]), np.polymul(ke * nh, g))
    return control.tf(num, den, dt)


def _sort_discrete(poles: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Order poles most critical first: decreasing modulus, then decreasing imaginary part."""
    return poles[np.lexsort((-poles.imag, -np.abs(poles)))]


def _p_plane_loop(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int, reduced: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The sampled loop gain ``ke z^-delay H(z)`` in the bilinear variable ``p = (z - 1)/(z + 1)``.

    Tustin is the substitution ``s = p / h`` with ``h = dt/2``, and ``z^-1 = (1 - p)/(1 + p)``, so
    with ``H = N/D``::

        L(p) = ke (1 - p)^d N(p/h) / ((1 + p)^d D(p/h))

    is exact, and computed here from m, b, k, ki, ke without going through z-coefficients. Scaled
    by ``h³`` the coefficients are (m, b h, k h², ke h², ke ki h³): no cancellation, none of the
    ill-conditioning of the z-polynomial, whose roots crowd around z = 1 when dt is small against
    the loop's time scales. ``|z| < 1`` iff ``Re p < 0``; on the unit circle ``p = j tan(ω dt/2)``.
    ``reduced`` cancels the exact ``p/p`` of ``ki = 0`` (integrator against the zero at -ki).

    Returns:
        ``(num_p, den_p)``, highest power first; the characteristic polynomial is their sum.
    """
    h = 0.5 * dt
    lead = np.array([1.0])
    lag = np.array([1.0])
    for _ in range(delay):
        lead = np.polymul(lead, [1.0, 1.0])
        lag = np.polymul(lag, [-1.0, 1.0])
    if reduced:
        num = ke * h * h * lag
        den = np.polymul(lead, [m, b * h, k * h * h])
    else:
        num = ke * h * h * np.polymul(lag, [1.0, ki * h])
        den = np.polymul(lead, [m, b * h, k * h * h, 0.0])
    return num, den


def _discrete_p_roots(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> NDArray[np.complex128]:
    """Closed-loop poles in the p-plane (``3 + delay`` of them), see :func:`_p_plane_loop`."""
    num, den = _p_plane_loop(m, b, k, ki, ke, dt, delay)
    roots = np.roots(np.polyadd(den, num)).astype(np.complex128)
    # np.roots drops trailing zero coefficients: with ki = 0 the root p = 0 (z = 1) is exact.
    return np.concatenate([roots, np.zeros(3 + delay - roots.size, dtype=np.complex128)])


def _discrete_poles_unchecked(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> NDArray[np.complex128]:
    p = _discrete_p_roots(m, b, k, ki, ke, dt, delay)
    return (1.0 + p) / (1.0 - p)


def discrete_poles(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> NDArray[np.complex128]:
    """Poles of the sampled closed loop, the roots of ``z^delay Dh(z) + ke Nh(z)``.

    They are computed in the bilinear variable ``p = (z - 1)/(z + 1)`` and mapped back with
    ``z = (1 + p)/(1 - p)``: the p-polynomial is formed from the gains without cancellation and
    stays well conditioned at small dt, where the roots of the z-polynomial, crowding around z = 1,
    are sensitive to the rounding of its coefficients (see ``_p_plane_loop``).

    Returns:
        ``3 + delay`` complex poles, most critical (largest modulus) first.
        Parameter ranges as in :func:`discrete_force_tf`.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    return _sort_discrete(_discrete_poles_unchecked(m, b, k, ki, ke, dt, delay))


def discrete_stable(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> bool:
    """Whether the sampled loop with its measurement delay is stable: max |pole| < 1.

    Decided without computing a pole, by the Routh–Hurwitz sign test on the characteristic
    polynomial in the bilinear variable p (``|z| < 1`` iff ``Re p < 0``; the polynomial of
    :func:`discrete_poles`), in the native core (``iaac._core.sampled_loop_stable``). ``ki = 0`` is
    reported unstable: the integrator's mode is then exactly on the unit circle.
    Parameter ranges as in :func:`discrete_force_tf`.
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    return _core.sampled_loop_stable(m, b, k, ki, ke, dt, delay)


def discrete_ki_bound(
    m: float, b: float, k: float, ke: float, dt: float, delay: int = 1, rtol: float = 1e-9
) -> float:
    """Largest integral gain for which the sampled, delayed loop is stable.

    The result is the upper end ``ki*`` of the stable interval ``(0, ki*)`` that starts at
    ``ki = 0+`` (near 0 the integrator's pole sits just inside z = 1 when the rest of the loop is
    stable). It is located in two stages:

    1. a geometric scan of ratio 2^(1/8) from 1e-6 times the Routh bound (21) (or 1e-6/dt when that
       bound is 0) upwards, stopping at the first unstable gain;
    2. bisection between the last stable and the first unstable gain, on the verdict of
       :func:`discrete_stable` (the sign test in the p-plane).

    Both stages run in the native core (``iaac._core.sampled_loop_ki_bound``, well under a
    millisecond up to ``MAX_DELAY``), each step the same arithmetic as :func:`discrete_stable`.

    Tolerance: the returned gain is judged stable by :func:`discrete_stable` and one ``rtol``
    (relative) above it unstable, i.e. the boundary lies in ``[result, result (1 + rtol)]`` up to
    the rounding of the sign test (with delay 0, bisected to ``rtol = 1e-13``, the result matches
    the Routh bound to 1e-12). An unstable window narrower than one scan step would go unseen.
    With ``delay = 0`` the result equals the Routh bound (Tustin maps the left half plane onto the
    unit disc); with ``delay >= 1`` it is below it.

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ke: contact stiffness (N/m), > 0.
        dt: control period (s), > 0.
        delay: measurement delay in samples, integer in [0, MAX_DELAY].
        rtol: relative tolerance of the bisection, in [1e-15, 0.1].

    Returns:
        ``ki*`` in 1/s, or 0.0 when the loop is unstable even for the smallest scanned gain (for
        instance b = 0, or a contact too stiff for the sampled admittance); ``math.inf`` when no
        gain up to 1e15 times the scan start destabilizes it.
    """
    m, b, k = _axis(m, b, k)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    rtol = _real("rtol", rtol)
    if not (math.isfinite(rtol) and 1e-15 <= rtol <= 0.1):
        raise ValueError(f"rtol = {rtol!r} is out of range: allowed range [1e-15, 0.1]")
    return _core.sampled_loop_ki_bound(m, b, k, ke, dt, delay, rtol=rtol)


def _filter_args(taps: Sequence[float] | None, first_order_alpha: float | None) -> dict[str, Any]:
    """Validated filter arguments of the native loop functions (at most one filter)."""
    if taps is not None and first_order_alpha is not None:
        raise ValueError("taps and first_order_alpha: give at most one filter, got both")
    if taps is not None:
        g = np.asarray(taps, dtype=np.float64).ravel()
        if g.size == 0 or not np.all(np.isfinite(g)) or not np.any(g):
            raise ValueError(
                f"taps = {list(g)!r} is invalid; allowed: at least one finite "
                "coefficient, not all zero"
            )
        return {"taps": [float(x) for x in g]}
    if first_order_alpha is not None:
        a = _real("first_order_alpha", first_order_alpha)
        if not 0.0 < a <= 1.0:
            raise ValueError(f"first_order_alpha = {a!r} is out of range: allowed range (0, 1]")
        return {"first_order_alpha": a}
    return {}


def discrete_filtered_pole_radius(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
    delay: int = 1,
) -> float:
    """Largest pole modulus of the sampled loop with its force filter in the feedback.

    The loop of :func:`discrete_filtered_force_tf`: the law acts on the filtered force, the
    filter being the FIR ``taps`` or the first-order low-pass ``y(n) = y(n−1) + α (x(n) −
    y(n−1))`` with ``α = first_order_alpha`` — its exact transfer function, not a pure delay
    (a linear-phase FIR of N taps is not the delay (N − 1)/2 it has at low frequency: that
    model is far too pessimistic). Resolved to about 2e-13 (the native bisection on the sign
    test). Parameter ranges as in :func:`discrete_force_tf`; taps finite, not all zero, at most
    64; α in (0, 1].
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    return _core.sampled_loop_pole_radius(
        m, b, k, ki, ke, dt, delay, **_filter_args(taps, first_order_alpha)
    )


def discrete_filtered_ki_bound(
    m: float,
    b: float,
    k: float,
    ke: float,
    dt: float,
    taps: Sequence[float] | None = None,
    first_order_alpha: float | None = None,
    delay: int = 1,
    rtol: float = 1e-9,
) -> float:
    """Largest stable ki of the sampled loop with its force filter in the feedback (the loop of
    :func:`discrete_filtered_pole_radius`), by the scan and bisection of
    :func:`discrete_ki_bound` on the same sign test. Without a filter it is
    :func:`discrete_ki_bound`."""
    m, b, k = _axis(m, b, k)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    rtol = _real("rtol", rtol)
    if not (math.isfinite(rtol) and 1e-15 <= rtol <= 0.1):
        raise ValueError(f"rtol = {rtol!r} is out of range: allowed range [1e-15, 0.1]")
    return _core.sampled_loop_ki_bound(
        m, b, k, ke, dt, delay, rtol=rtol, **_filter_args(taps, first_order_alpha)
    )


# --------------------------------------------------------------------------------------------------
# Step metrics and margins
# --------------------------------------------------------------------------------------------------


def _to_float(x: Any) -> float:
    return float(np.real_if_close(np.asarray(x)).real)


def _json_fields(obj: Any) -> dict[str, float | None]:
    """A dataclass of floats as a JSON-ready dict (see `_json_number`)."""
    return {f.name: _json_number(getattr(obj, f.name)) for f in fields(obj)}


def _json_number(x: float) -> float | None:
    """A float for JSON: NaN and infinities (not representable in JSON) become None."""
    return x if math.isfinite(x) else None


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """Metrics of the unit step response of a closed loop (a unit force step for F/Fd).

    All fields are NaN when the system is not asymptotically stable (no steady state exists).

    Attributes:
        rise_time: time from 10 % to 90 % of the final value (s).
        overshoot: peak above the final value, in percent of it.
        settling_time: time after which the response stays within 2 % of the final value (s).
        steady_state_error: ``1 - dcgain``: the relative force error left once settled.
    """

    rise_time: float
    overshoot: float
    settling_time: float
    steady_state_error: float

    def to_dict(self) -> dict[str, float | None]:
        """JSON-ready dict; NaN (unstable system) becomes None."""
        return _json_fields(self)


def _siso_lti(name: str, sys: object) -> control.TransferFunction:
    if not isinstance(sys, (control.TransferFunction, control.StateSpace)):
        raise TypeError(
            f"{name} must be a control.TransferFunction or control.StateSpace, "
            f"got {type(sys).__name__}"
        )
    if not sys.issiso():
        raise ValueError(
            f"{name} must be single-input single-output, got "
            f"{sys.ninputs} inputs and {sys.noutputs} outputs"
        )
    return control.tf(sys) if isinstance(sys, control.StateSpace) else sys


class SlowResponseError(ValueError):
    """A stable system settles too slowly for its step response to be simulated and measured,
    or its simulation is too ill-conditioned to be trusted (it overflows, or never rises)."""


def step_metrics(
    sys: control.TransferFunction | control.StateSpace,
    *,
    settling_threshold: float = 0.02,
    max_samples: int = 5_000_000,
) -> StepMetrics:
    """Rise time, overshoot, settling time and steady-state error of the unit step response.

    Works for continuous and discrete systems; the metrics come from ``control.step_info``, the
    steady-state error is ``1 - control.dcgain(sys)``. The time vector is chosen here rather than by
    python-control, which caps discrete responses at 5000 samples (5 s at 1 kHz, too short for a
    slow integrator): it spans 10 time constants of the slowest pole (e^-10 ≈ 5e-5 of that mode is
    left, far inside the settling band).

    * Continuous: python-control simulates the response (exactly at its samples) on 1000 to 20000
      uniform samples, 50 per fastest time constant when that fits; the time metrics are resolved
      to one sample.
    * Discrete: the response at the system's own period is computed with
      ``scipy.signal.lfilter`` (python-control steps discrete responses in a Python loop, too slow
      for millions of samples) and handed to ``control.step_info`` as data.

    Args:
        sys: SISO ``control.TransferFunction`` or ``control.StateSpace``, continuous or discrete.
        settling_threshold: settling band as a fraction of the final value, in (0, 1).
        max_samples: largest discrete response length, integer >= 100.

    Returns:
        The metrics; all NaN when the system is not asymptotically stable.

    Raises:
        SlowResponseError: (a ValueError) a discrete system needs more than ``max_samples`` samples
            to settle.
    """
    tf = _siso_lti("sys", sys)
    thr = _real("settling_threshold", settling_threshold)
    if not (0.0 < thr < 1.0):
        raise ValueError(
            f"settling_threshold = {settling_threshold!r} is out of range: allowed range (0, 1)"
        )
    if isinstance(max_samples, bool) or not isinstance(max_samples, numbers.Integral):
        raise TypeError(
            f"max_samples must be an integer, got {max_samples!r} "
            f"of type {type(max_samples).__name__}"
        )
    if max_samples < 100:
        raise ValueError(f"max_samples = {max_samples!r} is out of range: allowed range >= 100")

    nan = math.nan
    num, den = _num(tf), _den(tf)
    poles = np.roots(den).astype(np.complex128)
    if tf.isdtime(strict=True):
        dt = float(tf.dt)
        radius = np.abs(poles)
        if poles.size and np.max(radius) >= 1.0:
            return StepMetrics(nan, nan, nan, nan)
        # Decay rate (1/s) of each mode; poles at z = 0 (pure delays) die in finitely many samples.
        nonzero = radius[radius > 0.0]
        slowest = float(np.min(-np.log(nonzero)) / dt) if nonzero.size else 1.0 / dt
        n = max(math.ceil(_STEP_HORIZON_TIME_CONSTANTS / (slowest * dt)) + 1, 20)
        if n > max_samples:
            raise SlowResponseError(
                f"the step response settles too slowly to measure: the slowest pole (time "
                f"constant {1.0 / slowest:.3g} s) needs {n} samples of {dt:g} s, more than "
                f"max_samples = {max_samples}"
            )
        # lfilter reads coefficients as powers of z^-1: pad the numerator to the denominator's
        # length so that a relative degree r keeps its r-sample delay.
        padded = np.concatenate([np.zeros(den.size - num.size), num])
        response = scipy.signal.lfilter(padded, den, np.ones(n))
        dc = _to_float(control.dcgain(tf))
        info = control.step_info(
            response, timepts=np.arange(n) * dt, final_output=dc, SettlingTimeThreshold=thr
        )
    else:
        if poles.size and np.max(poles.real) >= 0.0:
            return StepMetrics(nan, nan, nan, nan)
        if poles.size:
            slowest = float(np.min(-poles.real))
            fastest = float(np.max(np.abs(poles)))
        else:
            slowest = fastest = 1.0
        if fastest > _STEP_MAX_CONTINUOUS_SPAN * slowest:
            raise SlowResponseError(
                f"the step response spans too many time scales to measure: its slowest pole "
                f"decays {fastest / slowest:.3g} times slower than its fastest, more than "
                f"{_STEP_MAX_CONTINUOUS_SPAN:.0e}"
            )
        t_final = _STEP_HORIZON_TIME_CONSTANTS / slowest
        needed = math.ceil(t_final * fastest * _STEP_SAMPLES_PER_FAST_TIME_CONSTANT) + 1
        dc = _to_float(control.dcgain(tf))
        try:
            with np.errstate(over="raise", invalid="raise"):
                t, y = _continuous_step(tf, t_final, needed)
        except FloatingPointError as exc:
            raise SlowResponseError(
                f"the simulated step response overflows ({exc}): the loop's realization is "
                "too ill-conditioned to simulate"
            ) from exc
        try:
            info = control.step_info(y, timepts=t, final_output=dc, SettlingTimeThreshold=thr)
        except IndexError as exc:  # python-control finds no rise: y never nears dc
            raise SlowResponseError(
                f"the step response does not rise toward its final value {dc:.3g} within "
                f"{t_final:.3g} s of simulation"
            ) from exc
    return StepMetrics(
        rise_time=float(info["RiseTime"]),
        overshoot=float(info["Overshoot"]),
        settling_time=float(info["SettlingTime"]),
        steady_state_error=1.0 - dc,
    )


def _continuous_step(
    tf: control.TransferFunction, t_final: float, needed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The unit step response over ``[0, t_final]``, exact at its samples (python-control's
    matrix exponential), ``needed`` uniform samples resolving the fastest mode.

    Up to :data:`_STEP_MAX_CONTINUOUS_SAMPLES` that is one uniform grid. Beyond (python-control
    steps it in a Python loop), grids of that many samples whose spacing grows a hundredfold
    from one to the next, each taken where the one before ends: every instant t is sampled at
    most t/200 apart after the first grid, so a mode still alive at t (time constant ≳ t/50)
    is resolved too.
    """
    cap = _STEP_MAX_CONTINUOUS_SAMPLES
    if needed <= cap:
        t = np.linspace(0.0, t_final, max(needed, _STEP_MIN_CONTINUOUS_SAMPLES))
        return t, np.asarray(control.step_response(tf, T=t).outputs, dtype=np.float64)
    h = t_final / (needed - 1)
    times, values, covered = [], [], -1.0
    while covered < t_final:
        t = np.arange(cap, dtype=np.float64) * h
        if t[-1] >= t_final:
            t = np.linspace(0.0, t_final, max(round(t_final / h) + 1, 2))
        y = np.asarray(control.step_response(tf, T=t).outputs, dtype=np.float64)
        later = t > covered
        times.append(t[later])
        values.append(y[later])
        covered, h = float(t[-1]), h * 100.0
    return np.concatenate(times), np.concatenate(values)


@dataclass(frozen=True, slots=True)
class Margins:
    """Stability margins of a loop gain L (negative feedback), from ``control.stability_margins``.

    Attributes:
        gain_margin: factor by which L (equivalently ke) can grow before instability;
            ``inf`` when the phase never crosses -180° (which alone does not mean stable: with
            k = 0 and ki > b/m the phase stays below -180°; check the stability verdicts).
        phase_margin: phase margin in degrees at the gain crossover; ``inf`` without crossover.
        stability_margin: smallest distance of the Nyquist curve from -1.
        phase_crossover: frequency where the gain margin is taken (rad/s); NaN if none.
        gain_crossover: frequency where the phase margin is taken (rad/s); NaN if none.
    """

    gain_margin: float
    phase_margin: float
    stability_margin: float
    phase_crossover: float
    gain_crossover: float

    def to_dict(self) -> dict[str, float | None]:
        """JSON-ready dict; ``inf`` (no crossover) and NaN (no frequency) become None."""
        return _json_fields(self)


def _margins_of(result: Sequence[Any]) -> Margins:
    gm, pm, sm, wpc, wgc, _ = (float(np.asarray(x).real) for x in result)
    return Margins(
        gain_margin=gm,
        phase_margin=pm,
        stability_margin=sm,
        phase_crossover=wpc,
        gain_crossover=wgc,
    )


def margins(
    m: float, b: float, k: float, ki: float, ke: float, dt: float | None = None, delay: int = 1
) -> Margins:
    """Gain and phase margins of the loop gain, continuous or sampled with delay.

    With ``dt = None`` the continuous loop ``L(s) = ke H(s)`` goes to ``control.stability_margins``
    (its exact polynomial method). With a period, the sampled loop ``L(z) = ke z^-delay H(z)`` is
    taken in the bilinear variable ``p = (z - 1)/(z + 1)`` (``p = j tan(ω dt/2)`` on the unit
    circle, see ``_p_plane_loop``) and that continuous-time image goes to the same polynomial
    method; crossover frequencies are mapped back with ``ω = (2/dt) atan(ν)``. Margins are
    invariant under the map. Why not hand the discrete loop to ``stability_margins`` directly: its
    discrete polynomial method flags this low-gain loop as numerically doubtful (a UserWarning) and
    accepts unit-circle roots with a tolerance, eps^(1/n), loose enough to admit spurious crossings
    near z = 1; its fallback, an interpolated FRD, is 300 times slower. The p-plane result agrees
    with a dense FRD of the z-domain loop to 1e-10 (tested).

    With ``ki = 0`` the exact cancellation of the integrator against the zero at -ki is made
    before the call: left in, the response at ω = 0 is 0/0 (a NaN and a RuntimeWarning inside
    ``stability_margins``).

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain (1/s), >= 0.
        ke: contact stiffness (N/m), > 0.
        dt: control period (s), > 0, or None for the continuous loop.
        delay: measurement delay in samples, integer in [0, MAX_DELAY] (ignored when dt is None).
    """
    if dt is None:
        lc = loop_tf(m, b, k, ki, ke)
        if ki == 0.0:
            lc = control.tf([float(ke)], [float(m), float(b), float(k)])
        return _margins_of(control.stability_margins(lc))
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    # The exact p/p of ki = 0 is cancelled for the reason given above.
    num, den = _p_plane_loop(m, b, k, ki, ke, dt, delay, reduced=ki == 0.0)
    gm, pm, sm, nu_pc, nu_gc, _ = control.stability_margins(control.tf(num, den))
    # p = j ν on the unit circle with ν = tan(ω dt/2)
    return _margins_of((gm, pm, sm, 2.0 / dt * np.arctan(nu_pc), 2.0 / dt * np.arctan(nu_gc), 0.0))


# --------------------------------------------------------------------------------------------------
# Whole analysis
# --------------------------------------------------------------------------------------------------


def _pole_list(poles: tuple[complex, ...]) -> list[list[float]]:
    return [[p.real, p.imag] for p in poles]


@dataclass(frozen=True, slots=True)
class Analysis:
    """Everything :func:`analyze` finds about one axis.

    Attributes:
        m, b, k, ki, ke, dt, delay: the analyzed parameters.
        routh_bound: continuous bound on ki, eq. (21) (1/s).
        discrete_ki_bound: upper end of the stable interval of ki of the sampled loop with its
            delay (1/s): the interval from 0+ (:func:`discrete_ki_bound`), or the one that
            holds the analyzed ki when that is stable beyond it.
        discrete_ki_floor: lower end of that interval (1/s): 0, or, when the loop is stable at
            the analyzed ki but not for every smaller one (a lightly damped admittance that the
            integral action stabilizes), where its stable interval begins.
        continuous_stable: the continuous loop (17) is stable.
        discrete_stable: the sampled loop with its measurement delay is stable.
        continuous_poles: poles of (17), most critical first (1/s).
        discrete_poles: poles of the sampled closed loop, largest modulus first.
        discrete_pole_radius: the largest pole modulus of the sampled loop (< 1: stable).
        continuous_step: unit force-step metrics of the continuous loop.
        discrete_step: unit force-step metrics of the sampled loop.
        continuous_margins: margins of ``ke H(s)``.
        discrete_margins: margins of ``ke z^-delay H(z)``.
        notes: why a result is missing, e.g. step metrics of a loop that settles too slowly to
            simulate (its metrics are then NaN).
    """

    m: float
    b: float
    k: float
    ki: float
    ke: float
    dt: float
    delay: int
    routh_bound: float
    discrete_ki_bound: float
    discrete_ki_floor: float
    continuous_stable: bool
    discrete_stable: bool
    continuous_poles: tuple[complex, ...]
    discrete_poles: tuple[complex, ...]
    discrete_pole_radius: float
    continuous_step: StepMetrics
    discrete_step: StepMetrics
    continuous_margins: Margins
    discrete_margins: Margins
    notes: tuple[str, ...] = ()

    @property
    def stable(self) -> bool:
        """Both the continuous and the sampled delayed loop are stable."""
        return self.continuous_stable and self.discrete_stable

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready nested dict (``json.dumps(..., allow_nan=False)`` accepts it).

        Poles are ``[re, im]`` pairs; non-finite numbers (NaN metrics of an unstable loop, infinite
        margins) become None.
        """
        return {
            "parameters": {
                "m": self.m,
                "b": self.b,
                "k": self.k,
                "ki": self.ki,
                "ke": self.ke,
                "dt": self.dt,
                "delay": self.delay,
            },
            "routh_bound": _json_number(self.routh_bound),
            "discrete_ki_bound": _json_number(self.discrete_ki_bound),
            "discrete_ki_floor": self.discrete_ki_floor,
            "stable": self.stable,
            "continuous": {
                "stable": self.continuous_stable,
                "poles": _pole_list(self.continuous_poles),
                "step": self.continuous_step.to_dict(),
                "margins": self.continuous_margins.to_dict(),
            },
            "discrete": {
                "stable": self.discrete_stable,
                "poles": _pole_list(self.discrete_poles),
                "pole_radius": self.discrete_pole_radius,
                "step": self.discrete_step.to_dict(),
                "margins": self.discrete_margins.to_dict(),
            },
            "notes": list(self.notes),
        }


class OutOfRangeError(ValueError):
    """Parameters valid one by one, together outside the range :func:`analyze` is accurate for.

    The message names the parameter, its value and what is allowed (see :func:`range_error`).
    """


#: The range of the contact number ``ke T²/m`` that :func:`analyze` accepts: the contact's
#: loop gain at the sampling rate (the spring's mode ``sqrt(ke/m)`` in units of ``1/T``,
#: squared). Outside it the loop polynomials' coefficients span so many decades that float64
#: loses the contact: below about 1e-14 scipy's transfer-function conversion takes its
#: coefficients for zeros, above about 1e15 the sampled poles reach z = ∞ by rounding. The
#: range keeps a hundredfold margin from both.
CONTACT_NUMBER_RANGE = (1e-12, 1e12)


def range_error(m: float, b: float, k: float, ki: float, ke: float, dt: float) -> str | None:
    """Why the parameters lie outside the range :func:`analyze` is accurate for, or None.

    The range is the engine's sampled range (``iaac._core.sampled_gain_error``: m from 1e-6 to
    1e6, ``k T²/m <= 1``, ``b T/m <= 10``, ``ki T <= 1``: where the sampled analysis describes
    the law the engine runs, so that whatever is analysed here can be run, and nothing the
    engine refuses is called stable), and the contact number ``ke T²/m`` within
    :data:`CONTACT_NUMBER_RANGE`. Parameters must be valid first (:func:`validate_parameters`).

    Returns:
        ``"<name> = <value> is out of the range this analysis is accurate for; allowed: …"``,
        naming the first parameter found outside, or None inside the range.
    """
    refused = _core.sampled_gain_error(m, b, k, ki, dt)
    if refused is not None:
        name, value, allowed = refused
        # the engine's words, and the limit they give at these m and dt
        limit = {
            "b": (10.0 * m / dt, "N s/m"),
            "k": (m / (dt * dt), "N/m"),
            "ki": (1.0 / dt, "1/s"),
        }.get(name)
        here = f", here {name} <= {limit[0]:.6g} {limit[1]}" if limit else ""
        return (
            f"{name} = {value!r} is out of the range this analysis is accurate for; "
            f"allowed: {allowed}{here}"
        )
    lo, hi = CONTACT_NUMBER_RANGE
    contact = ke * dt * dt / m
    if not lo <= contact <= hi:
        return (
            f"ke = {ke!r} is out of the range this analysis is accurate for; allowed: "
            f"{lo:g} m/T² <= ke <= {hi:g} m/T² (the contact number ke T²/m is "
            f"{contact:.3g}), here {lo * m / (dt * dt):.3g} to {hi * m / (dt * dt):.3g} N/m"
        )
    return None


def _admittance_only_poles(
    m: float, b: float, k: float, ke: float, dt: float, delay: int
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Continuous and sampled closed-loop poles of ki = 0, the integrator cancelled.

    With ki = 0 the law is the admittance ``1/(m s² + b s + k)``: H(s) = (s + 0)/(s (…)) has the
    pole at s = 0 and the zero at s = −ki on top of each other, an exact cancellation. The loop
    then has ``2`` (continuous) and ``2 + delay`` (sampled) poles, from the reduced p-plane
    polynomial (see ``_p_plane_loop``).
    """
    cont = np.roots([m, b, k + ke]).astype(np.complex128)
    num, den = _p_plane_loop(m, b, k, 0.0, ke, dt, delay, reduced=True)
    p = np.roots(np.polyadd(den, num)).astype(np.complex128)
    return _sort_continuous(cont), _sort_discrete((1.0 + p) / (1.0 - p))


def _hurwitz(coeffs: NDArray[np.floating[Any]]) -> bool:
    """Whether every root of the real polynomial ``coeffs`` (highest power first) has Re < 0.

    The Routh array in exact rational arithmetic on the float coefficients as given: no rounding
    enters the verdict (a zero in the first column means a root on or right of the axis, or a
    pair symmetric about it: not strictly stable).
    """
    c = [Fraction(float(x)) for x in np.trim_zeros(np.asarray(coeffs, dtype=np.float64), "f")]
    if c and c[0] < 0:
        c = [-x for x in c]
    rows = [c[0::2], c[1::2]]
    while len(rows[-1]) < len(rows[-2]):
        rows[-1].append(Fraction(0))
    for _ in range(len(c) - 2):
        a, b_ = rows[-2], rows[-1]
        if b_[0] == 0:
            return False
        nxt = [(b_[0] * a[i + 1] - a[0] * b_[i + 1]) / b_[0] for i in range(len(a) - 1)]
        rows.append(nxt + [Fraction(0)] * (len(b_) - len(nxt)))
    return all(r[0] > 0 for r in rows[: len(c)])


def _admittance_only_force_tfs(
    m: float, b: float, k: float, ke: float, dt: float, delay: int
) -> tuple[control.TransferFunction, control.TransferFunction]:
    """F/Fd of ki = 0, continuous ``ke / (m s² + b s + k + ke)`` and sampled (Tustin, delay)."""
    cont = control.tf([ke], [m, b, k + ke])
    nh, dh = _tustin(np.array([1.0]), np.array([m, b, k]), dt)
    den = np.polyadd(np.concatenate([dh, np.zeros(delay)]), ke * nh)
    return cont, control.tf(ke * nh, den, dt)


def _step_or_note(sys: control.TransferFunction, label: str, notes: list[str]) -> StepMetrics:
    """Step metrics of a stable loop, or NaN and a note when it settles too slowly to measure."""
    try:
        return step_metrics(sys)
    except SlowResponseError as exc:
        notes.append(f"{label} step metrics not measured: {exc}")
        return StepMetrics(math.nan, math.nan, math.nan, math.nan)


def analyze(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int = 1
) -> Analysis:
    """Analyze one axis: Routh bound, stability and poles of the continuous and the sampled delayed
    loop, unit force-step metrics, margins and the sampled loop's ki bound.

    Args:
        m: virtual mass (kg), > 0.
        b: virtual damping (N s/m), >= 0.
        k: virtual stiffness (N/m), >= 0.
        ki: integral gain (1/s), >= 0; 0 is the plain admittance (the integrator's pole and the
            zero at −ki cancel exactly): its loops have 2 and 2 + delay poles, stable for b > 0
            (continuous), and its force step keeps the error ``k / (k + ke)``.
        ke: contact stiffness (N/m), > 0.
        dt: control period (s), > 0.
        delay: measurement delay in samples, integer in [0, MAX_DELAY].

    The verdicts agree with the bounds by construction: the continuous loop is stable iff
    ``0 < ki < routh_bound`` (21) (for ki = 0: iff b > 0), and the sampled loop's verdict and its
    ki bound come from the same sign test (:func:`discrete_stable`, :func:`discrete_ki_bound`).
    A stable loop that settles too slowly for its step response to be simulated (more than 5e6
    samples, see :func:`step_metrics`) gets NaN step metrics and a line in ``notes``.

    Raises:
        OutOfRangeError: (a ValueError) the parameters lie outside the range this analysis is
            accurate for (:func:`range_error`).
        ValueError: a parameter is out of range (the message names it).
        TypeError: a parameter is not a real number (delay: not an integer).
    """
    m, b, k = _axis(m, b, k)
    ki = _non_negative("ki", ki)
    ke = _positive("ke", ke)
    dt = _positive("dt", dt)
    delay = _delay(delay)
    refused = range_error(m, b, k, ki, ke, dt)
    if refused is not None:
        raise OutOfRangeError(refused)
    # The loop depends on the gains only through b T/m, k T²/m, ki T and ke T²/m (time in
    # periods, forces per unit mass): analysed in those numbers, nothing over- or underflows
    # whatever the units; times are scaled back by T, frequencies by 1/T.
    beta, kappa, iota, eps = b * dt / m, k * dt * dt / m, ki * dt, ke * dt * dt / m
    unit = (1.0, beta, kappa, iota, eps)
    notes: list[str] = []
    if ki == 0.0:
        cpoles, dpoles = _admittance_only_poles(1.0, beta, kappa, eps, 1.0, delay)
        c_stable = beta > 0.0
        radius = float(np.max(np.abs(dpoles)))
        num, den = _p_plane_loop(1.0, beta, kappa, 0.0, eps, 1.0, delay, reduced=True)
        d_stable = _hurwitz(np.polyadd(den, num))
        c_tf, d_tf = _admittance_only_force_tfs(1.0, beta, kappa, eps, 1.0, delay)
        notes.append(
            "ki = 0: the plain admittance 1/(m s² + b s + k) (the integrator's pole at "
            "s = 0 cancels the zero at s = −ki)"
        )
    else:
        cpoles = continuous_poles(*unit)
        dpoles = discrete_poles(*unit, 1.0, delay)
        c_stable = iota < routh_bound(1.0, beta, kappa, eps)
        d_stable = discrete_stable(*unit, 1.0, delay)
        radius = _core.sampled_loop_pole_radius(*unit, 1.0, delay)
        c_tf, d_tf = force_tf(*unit), discrete_force_tf(*unit, 1.0, delay)
    # The radius is resolved to about 2e-13: a pole closer to the unit circle than that is put
    # on the side of it the exact verdict says.
    radius = min(radius, 1.0) if d_stable else max(radius, 1.0)
    interval = _stable_interval(beta, kappa, iota, eps, delay, d_stable)
    if interval[0] > 0.0:
        notes.append(
            f"the sampled loop is stable for ki from {interval[0] / dt:.6g} to "
            f"{interval[1] / dt:.6g} 1/s only: unstable below, its admittance too lightly "
            f"damped for the delay without the integral action"
        )
    # An unstable loop has no steady state: its metrics are NaN, nothing is simulated. The
    # sampled loop's coefficients are those of the period T: only its time axis is in seconds.
    nan_step = StepMetrics(math.nan, math.nan, math.nan, math.nan)
    c_step = _step_or_note(c_tf, "continuous", notes) if c_stable else nan_step
    d_tf = control.tf(_num(d_tf), _den(d_tf), dt)
    d_step = _step_or_note(d_tf, "discrete", notes) if d_stable else nan_step
    return Analysis(
        m=m,
        b=b,
        k=k,
        ki=ki,
        ke=ke,
        dt=dt,
        delay=delay,
        routh_bound=routh_bound(m, b, k, ke),
        discrete_ki_bound=interval[1] / dt,
        discrete_ki_floor=interval[0] / dt,
        continuous_stable=c_stable,
        discrete_stable=d_stable,
        continuous_poles=tuple(complex(p) / dt for p in cpoles),
        discrete_poles=tuple(complex(p) for p in dpoles),
        discrete_pole_radius=radius,
        continuous_step=_in_seconds(c_step, dt),
        discrete_step=d_step,
        continuous_margins=_in_hertz(margins(*unit), dt),
        discrete_margins=_in_hertz(margins(*unit, 1.0, delay), dt),
        notes=tuple(notes),
    )


#: Ratio of the geometric scan of :func:`_stable_interval` (that of :func:`discrete_ki_bound`).
_SCAN_RATIO = 2.0**0.125


def _stable_interval(
    beta: float, kappa: float, iota: float, eps: float, delay: int, stable: bool, rtol: float = 1e-9
) -> tuple[float, float]:
    """The stable interval of ``ki T`` of the sampled loop (in periods) that the analysis reports.

    Normally that from 0+ (:func:`discrete_ki_bound`); when the loop is stable at ``iota`` above
    it, the interval around ``iota`` instead — scanned geometrically down and up from ``iota``
    and both ends bisected on the same sign test to ``rtol``, so that the verdict at ``iota``
    and the reported interval never disagree.
    """
    bound = discrete_ki_bound(1.0, beta, kappa, eps, 1.0, delay, rtol=rtol)
    if not stable or iota <= bound * (1.0 + rtol):
        return 0.0, bound

    def stable_at(x: float) -> bool:
        return bool(_core.sampled_loop_stable(1.0, beta, kappa, x, eps, 1.0, delay))

    def edge(inside: float, step: float) -> float:
        outside = inside * step
        while stable_at(outside) and 1e-300 < outside < 1e300:
            inside, outside = outside, outside * step
        while abs(outside - inside) > rtol * max(inside, outside):
            mid = math.sqrt(inside * outside)
            inside, outside = (mid, outside) if stable_at(mid) else (inside, mid)
        return inside

    return edge(iota, 1.0 / _SCAN_RATIO), edge(iota, _SCAN_RATIO)


def _in_seconds(s: StepMetrics, dt: float) -> StepMetrics:
    """Step metrics of the loop in periods, times scaled to seconds."""
    return StepMetrics(s.rise_time * dt, s.overshoot, s.settling_time * dt, s.steady_state_error)


def _in_hertz(g: Margins, dt: float) -> Margins:
    """Margins of the loop in periods, crossover frequencies scaled to rad/s."""
    return Margins(
        g.gain_margin,
        g.phase_margin,
        g.stability_margin,
        g.phase_crossover / dt,
        g.gain_crossover / dt,
    )
