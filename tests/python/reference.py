"""Extended-precision references the tests compare the Rust core against.

mpmath at 40 significant digits evaluates the law itself, so rounding in the reference is ~1e-40
— far below the 1e-10 the core is held to. (numpy.longdouble, 64-bit mantissa, is not enough: with
k = 0 the direct form's double pole at z = 1 amplifies even its rounding to ~1e-10 within a few
thousand samples when the damping is light.)

The sampled loop's stability has two references: the numpy algorithm ``iaac.analysis`` used before
the native core's sign test replaced it (roots of the p-plane polynomial, scan, bisection), which
the core must reproduce, and the same sign test in 60 digits, which says how exact the core is.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np

_CTX = mpmath.MPContext()
_CTX.dps = 40


def coefficients_mp(m: float, b: float, k: float, ki: float, dt: float) -> tuple[list, list]:
    """Eq. (13) in 40-digit arithmetic: (num, den) normalized so that den[0] = 1."""
    mpf = _CTX.mpf
    m, b, k, ki, t = (mpf(v) for v in (m, b, k, ki, dt))
    b_ = [2 + t * ki, 2 + 3 * t * ki, 3 * t * ki - 2, t * ki - 2]
    a_ = [
        4 * m + 2 * b * t + k * t * t,
        -12 * m - 2 * b * t + k * t * t,
        12 * m - 2 * b * t - k * t * t,
        -4 * m + 2 * b * t - k * t * t,
    ]
    gain = t * t / (2 * a_[0])
    return [gain * v for v in b_], [v / a_[0] for v in a_]


def coefficients_ref(
    m: float, b: float, k: float, ki: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (13) computed in 40 digits and rounded once to float64."""
    num, den = coefficients_mp(m, b, k, ki, dt)
    return np.array([float(v) for v in num]), np.array([float(v) for v in den])


def iaac_response_ref(ef: np.ndarray, m: float, b: float, k: float, ki: float, dt: float) -> list:
    """The exact response of the law (13)/(14) to ``ef`` (one axis), in 40-digit arithmetic."""
    num, den = coefficients_mp(m, b, k, ki, dt)
    b0, b1, b2, b3 = num
    _, a1, a2, a3 = den
    zero = _CTX.mpf(0)
    e1 = e2 = e3 = y1 = y2 = y3 = zero
    out = []
    for v in np.asarray(ef, dtype=float).tolist():
        e0 = _CTX.mpf(v)
        y = b0 * e0 + b1 * e1 + b2 * e2 + b3 * e3 - a1 * y1 - a2 * y2 - a3 * y3
        e3, e2, e1 = e2, e1, e0
        y3, y2, y1 = y2, y1, y
        out.append(y)
    return out


def relative_error(actual: np.ndarray, reference: list) -> float:
    """max |actual − reference| / max |reference| (the figure docs/design.md §2.8 quotes)."""
    scale = max(abs(r) for r in reference)
    worst = max(
        abs(_CTX.mpf(float(a)) - r)
        for a, r in zip(np.asarray(actual).tolist(), reference, strict=True)
    )
    return float(worst / scale) if scale else float(worst)


def to_float(reference: list) -> np.ndarray:
    """The reference rounded to float64."""
    return np.array([float(r) for r in reference])


def filter_response_ref(ef: np.ndarray, num: np.ndarray, den: np.ndarray) -> list:
    """The exact response of the difference equation with these (float64) coefficients: what
    any float64 evaluation of them is trying to compute. Its distance to the law's exact response
    is the coefficients' own rounding; a realization's distance to it is its arithmetic's."""
    b = [_CTX.mpf(float(v)) for v in num]
    a = [_CTX.mpf(float(v)) for v in den]
    zero = _CTX.mpf(0)
    e1 = e2 = e3 = y1 = y2 = y3 = zero
    out = []
    for v in np.asarray(ef, dtype=float).tolist():
        e0 = _CTX.mpf(v)
        y = (b[0] * e0 + b[1] * e1 + b[2] * e2 + b[3] * e3 - a[1] * y1 - a[2] * y2 - a[3] * y3) / a[
            0
        ]
        e3, e2, e1 = e2, e1, e0
        y3, y2, y1 = y2, y1, y
        out.append(y)
    return out


# --------------------------------------------------------------------------------------------------
# The sampled loop's verdict and ki bound as iaac.analysis computed them in numpy, before they moved
# to the native core's sign test: the roots of the p-plane characteristic polynomial, then a
# geometric scan and a bisection on "max Re p < 0".
# --------------------------------------------------------------------------------------------------

_KI_SCAN_RATIO = 2.0**0.125
_KI_SCAN_START = 1e-6
_KI_SCAN_SPAN = 1e15


def _p_plane_char_poly(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> np.ndarray:
    """``(1 + p)^d p (m p² + b h p + k h²) + ke h² (1 − p)^d (p + ki h)``, h = dt/2, highest
    power first."""
    h = 0.5 * dt
    lead = np.array([1.0])
    lag = np.array([1.0])
    for _ in range(delay):
        lead = np.polymul(lead, [1.0, 1.0])
        lag = np.polymul(lag, [-1.0, 1.0])
    num = ke * h * h * np.polymul(lag, [1.0, ki * h])
    den = np.polymul(lead, [m, b * h, k * h * h, 0.0])
    return np.polyadd(den, num)


def discrete_stable_numpy(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> bool:
    """The old verdict: every root of the p-plane polynomial (numpy.roots) has Re p < 0."""
    if ki == 0.0:
        return False
    return bool(np.max(np.roots(_p_plane_char_poly(m, b, k, ki, ke, dt, delay)).real) < 0.0)


def discrete_max_real_p_numpy(
    m: float, b: float, k: float, ki: float, ke: float, dt: float, delay: int
) -> float:
    """max Re p over the roots of the p-plane polynomial (how far the old verdict was from 0)."""
    return float(np.max(np.roots(_p_plane_char_poly(m, b, k, ki, ke, dt, delay)).real))


def discrete_ki_bound_numpy(
    m: float, b: float, k: float, ke: float, dt: float, delay: int = 1, rtol: float = 1e-9
) -> float:
    """The old ``discrete_ki_bound``: scan of ratio 2^(1/8) from 1e-6 × the Routh bound, then
    bisection, each step :func:`discrete_stable_numpy`."""

    def stable(ki: float) -> bool:
        return discrete_stable_numpy(m, b, k, ki, ke, dt, delay)

    bound = b * (k + ke) / (m * ke)
    start = _KI_SCAN_START * (bound if bound > 0.0 else 1.0 / dt)
    if not stable(start):
        return 0.0
    lo = start
    hi = lo * _KI_SCAN_RATIO
    while stable(hi):
        lo = hi
        hi = lo * _KI_SCAN_RATIO
        if hi > start * _KI_SCAN_SPAN:
            return math.inf
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


# --------------------------------------------------------------------------------------------------
# The sign test in 60 digits: how exact the native core's float64 verdict is.
# --------------------------------------------------------------------------------------------------

_WIDE = mpmath.MPContext()
_WIDE.dps = 60


def _mp_polymul(a: list, b: list) -> list:
    out = [_WIDE.mpf(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def _mp_polyadd(a: list, b: list) -> list:
    n = max(len(a), len(b))
    a = [_WIDE.mpf(0)] * (n - len(a)) + list(a)
    b = [_WIDE.mpf(0)] * (n - len(b)) + list(b)
    return [x + y for x, y in zip(a, b, strict=True)]


def sampled_loop_stable_mp(
    m: float,
    b: float,
    k: float,
    ki: float,
    ke: float,
    dt: float,
    delay: int,
    taps: list[float] | None = None,
) -> bool:
    """Routh–Hurwitz in 60 digits on the p-plane polynomial of the FIR-filtered loop, formed
    exactly from the float64 inputs: ``(1 + p)^(d + N − 1) p (m p² + b h p + k h²)
    + ke h² (1 − p)^d Σ g_i (1 − p)^i (1 + p)^(N − 1 − i) (p + ki h)``, highest power first."""
    one = _WIDE.mpf(1)
    g = [one] if taps is None else [_WIDE.mpf(float(v)) for v in taps]
    n_taps = len(g)
    m, b, k, ki, ke = (_WIDE.mpf(float(v)) for v in (m, b, k, ki, ke))
    h = _WIDE.mpf(float(dt)) / 2
    plus, minus = [one, one], [-one, one]
    lead = [one]
    for _ in range(delay + n_taps - 1):
        lead = _mp_polymul(lead, plus)
    ng = [_WIDE.mpf(0)]
    for i, gi in enumerate(g):
        term = [gi]
        for _ in range(i):
            term = _mp_polymul(term, minus)
        for _ in range(n_taps - 1 - i):
            term = _mp_polymul(term, plus)
        ng = _mp_polyadd(ng, term)
    lag = ng
    for _ in range(delay):
        lag = _mp_polymul(lag, minus)
    c = _mp_polyadd(
        _mp_polymul(lead, [m, b * h, k * h * h, _WIDE.mpf(0)]),
        [ke * h * h * v for v in _mp_polymul(lag, [one, ki * h])],
    )
    if c[0] < 0:
        c = [-v for v in c]
    if not all(v > 0 for v in c):
        return False
    upper, lower = c[0::2], c[1::2]
    for _ in range(len(c) - 2):
        ratio = upper[0] / lower[0]
        new = [
            upper[j + 1] - ratio * (lower[j + 1] if j + 1 < len(lower) else 0)
            for j in range(len(upper) - 1)
        ]
        if not new[0] > 0:
            return False
        upper, lower = lower, new
    return True
