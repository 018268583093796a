"""Predicted stability of many points at once: the Routh bound (21) and the poles of the sampled
loop with its one-sample measurement delay (docs/design.md §2.4), vectorized.

The poles are those of :func:`iaac.analysis.discrete_poles` with ``delay = 1``, computed the same
way — in the bilinear variable ``p = (z - 1)/(z + 1)`` from the gains without cancellation
(see ``iaac.analysis._p_plane_loop``) — but for a whole batch with one stacked eigenvalue call
instead of one ``np.roots`` per point. The tests check both agree.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Column = NDArray[np.float64]


def routh_bound(m: Column, b: Column, k: Column, ke: Column) -> Column:
    """``b (k + ke) / (m ke)``, eq. (21): the continuous loop is stable iff 0 < ki < this."""
    return b * (k + ke) / (m * ke)


def discrete_pole_radius(
    m: Column, b: Column, k: Column, ki: Column, ke: Column, dt: Column
) -> Column:
    """Largest |z| of the sampled closed loop with one sample of delay, per point.

    The characteristic polynomial in p (h = dt/2) is
    ``(p + 1)(m p³ + b h p² + k h² p) + ke h² (1 - p)(p + ki h)``, of degree 4.
    """
    h = 0.5 * np.asarray(dt, dtype=np.float64)
    m, b, k, ki, ke = (np.asarray(a, dtype=np.float64) for a in (m, b, k, ki, ke))
    g = ke * h * h
    c4 = m
    c3 = m + b * h
    c2 = b * h + k * h * h - g
    c1 = k * h * h + g * (1.0 - ki * h)
    c0 = g * ki * h
    n = c4.shape[0]
    if n == 0:
        return np.zeros(0)
    comp = np.zeros((n, 4, 4))
    comp[:, 0, :] = -np.stack([c3, c2, c1, c0], axis=1) / c4[:, None]
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
    p = np.linalg.eigvals(comp)
    z = (1.0 + p) / (1.0 - p)
    radius: Column = np.max(np.abs(z), axis=1)
    # ki = 0 puts the integrator's pole exactly on z = 1 (p = 0): not asymptotically stable.
    return np.where(ki == 0.0, np.maximum(radius, 1.0), radius)


def predict(cols: dict[str, Column]) -> dict[str, NDArray[Any]]:
    """The predicted columns of a batch: ``routh_bound``, ``routh_stable``, ``pole_radius``,
    ``stability_margin`` (1 − max |z|, > 0 when the sampled loop is stable) and
    ``discrete_stable``."""
    bound = routh_bound(cols["m"], cols["b"], cols["k"], cols["ke"])
    radius = discrete_pole_radius(
        cols["m"], cols["b"], cols["k"], cols["ki"], cols["ke"], cols["dt"]
    )
    return {
        "routh_bound": bound,
        "routh_stable": (cols["ki"] > 0) & (cols["ki"] < bound),
        "pole_radius": radius,
        "stability_margin": 1.0 - radius,
        "discrete_stable": radius < 1.0,
    }
