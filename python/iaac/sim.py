"""The closed-loop simulator of the paper's section 4 loop (Fig. 6), run in the Rust core.

Per sample n: x(n) = xr(n−1) (ideal position tracking, one sample of measurement delay),
f(n) = ke·max(0, xe(n) − x(n)) (unilateral; ``contact="bilateral"`` for the paper's linear
spring), measured = f + uniform noise ±a, filtered by the optional filter, ef = filtered − fd(n),
ex(n) = law(ef), xr(n) = xd(n) + ex(n).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from iaac import _core

Law = (
    _core.IntegralAdmittance
    | _core.ClassicalAdmittance
    | _core.AdaptivePosition
    | _core.AdaptiveVelocity
)
ProfileLike = float | _core.Profile


@dataclass(frozen=True)
class SimResult:
    """The whole trace of a run: (N,) arrays for one axis, (N, 6) for six (``t`` is always (N,))."""

    t: NDArray[np.float64]
    xe: NDArray[np.float64]
    xd: NDArray[np.float64]
    xr: NDArray[np.float64]
    x: NDArray[np.float64]
    f: NDArray[np.float64]
    f_measured: NDArray[np.float64]
    f_filtered: NDArray[np.float64]
    fd: NDArray[np.float64]
    ef: NDArray[np.float64]
    ex: NDArray[np.float64]

    def __repr__(self) -> str:
        n = self.t.size
        axes = "one axis" if self.f.ndim == 1 else f"{self.f.shape[1]} axes"
        span = f", t = {self.t[0]:g} to {self.t[-1]:g} s" if n else ""
        return f"SimResult({n} samples, {axes}{span})"


def simulate(
    law: Law,
    *,
    dt: float | None = None,
    duration: float | None = None,
    steps: int | None = None,
    ke: float | Sequence[float] | None = None,
    contact: Literal["unilateral", "bilateral"] = "unilateral",
    surface: ProfileLike | Sequence[ProfileLike] | None = None,
    desired_position: ProfileLike | Sequence[ProfileLike] | None = None,
    desired_force: ProfileLike | Sequence[ProfileLike] | None = None,
    noise: float | Sequence[float] | None = None,
    seed: int = 0,
    filter: _core.FirFilter | _core.FirstOrderLowPass | None = None,
    initial_position: float | Sequence[float] | None = None,
    axis: int | None = None,
) -> SimResult:
    """Runs a fresh copy of ``law`` (from rest; the object itself is not touched) in the loop.

    The loop runs at the law's own period (``dt`` may be given, and must then be the law's);
    a ``filter`` must be designed for that rate. ``axis=None`` runs all six axes (per-axis
    ``ke``, profiles, noise: one value for all or six);
    ``axis=i`` runs the single-axis loop with axis ``i`` of the law. ``duration`` (s) or
    ``steps`` sets the length (default 1000 samples); ``ke`` defaults to 27 000 N/m, the
    profiles to 0, the initial position to xd(0). Bad arguments raise ValueError or TypeError
    naming the parameter.
    """
    trace = _core.simulate(
        law,
        dt=dt,
        duration=duration,
        steps=steps,
        ke=ke,
        contact=contact,
        surface=surface,
        desired_position=desired_position,
        desired_force=desired_force,
        noise=noise,
        seed=seed,
        filter=filter,
        initial_position=initial_position,
        axis=axis,
    )
    return SimResult(**trace)
