"""Extended-precision references the tests compare the Rust core against.

``numpy.longdouble`` is the x87 80-bit format on x86-64 (64-bit mantissa, eps ≈ 1.1e-19), about
2,000 times finer than float64: enough to measure a float64 realization's error down to 1e-13.
"""

from __future__ import annotations

import numpy as np

LD = np.longdouble


def coefficients_ld(m: float, b: float, k: float, ki: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (13) in extended precision: (num, den) normalized so that den[0] = 1."""
    m, b, k, ki, t = (LD(v) for v in (m, b, k, ki, dt))
    b_ = np.array([2 + t * ki, 2 + 3 * t * ki, 3 * t * ki - 2, t * ki - 2], dtype=LD)
    a_ = np.array(
        [
            4 * m + 2 * b * t + k * t * t,
            -12 * m - 2 * b * t + k * t * t,
            12 * m - 2 * b * t - k * t * t,
            -4 * m + 2 * b * t - k * t * t,
        ],
        dtype=LD,
    )
    return b_ * (t * t / (2 * a_[0])), a_ / a_[0]


def iaac_response_ld(ef: np.ndarray, m: float, b: float, k: float, ki: float, dt: float) -> np.ndarray:
    """The response of eq. (14) to ``ef`` (one axis), evaluated in extended precision."""
    num, den = coefficients_ld(m, b, k, ki, dt)
    x = np.asarray(ef, dtype=LD)
    y = np.zeros(x.shape[0], dtype=LD)
    e1 = e2 = e3 = LD(0)
    y1 = y2 = y3 = LD(0)
    b0, b1, b2, b3 = num
    _, a1, a2, a3 = den
    for n in range(x.shape[0]):
        e0 = x[n]
        yn = b0 * e0 + b1 * e1 + b2 * e2 + b3 * e3 - a1 * y1 - a2 * y2 - a3 * y3
        e3, e2, e1 = e2, e1, e0
        y3, y2, y1 = y2, y1, yn
        y[n] = yn
    return y


def relative_error(actual: np.ndarray, reference: np.ndarray) -> float:
    """max |actual − reference| / max |reference| (the figure DESIGN.md §2.8 quotes)."""
    ref = np.asarray(reference, dtype=LD)
    scale = np.max(np.abs(ref))
    if scale == 0:
        return float(np.max(np.abs(np.asarray(actual, dtype=LD))))
    return float(np.max(np.abs(np.asarray(actual, dtype=LD) - ref)) / scale)
