"""Extended-precision references the tests compare the Rust core against.

mpmath at 40 significant digits evaluates the law itself, so rounding in the reference is ~1e-40
— far below the 1e-10 the core is held to. (numpy.longdouble, 64-bit mantissa, is not enough: with
k = 0 the direct form's double pole at z = 1 amplifies even its rounding to ~1e-10 within a few
thousand samples when the damping is light.)
"""

from __future__ import annotations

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


def coefficients_ref(m: float, b: float, k: float, ki: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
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
    """max |actual − reference| / max |reference| (the figure DESIGN.md §2.8 quotes)."""
    scale = max(abs(r) for r in reference)
    worst = max(abs(_CTX.mpf(float(a)) - r) for a, r in zip(np.asarray(actual).tolist(), reference))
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
        y = (b[0] * e0 + b[1] * e1 + b[2] * e2 + b[3] * e3 - a[1] * y1 - a[2] * y2 - a[3] * y3) / a[0]
        e3, e2, e1 = e2, e1, e0
        y3, y2, y1 = y2, y1, y
        out.append(y)
    return out
