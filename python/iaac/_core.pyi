"""Type stubs of the private native module ``iaac._core``. Use the public API in ``iaac``."""

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

PerAxis = float | Sequence[float] | NDArray[np.float64]
Vec = NDArray[np.float64]

class IntegralAdmittance:
    """Integral adaptive admittance control on six axes (x, y, z, rx, ry, rz), eq. (9)–(14).

    Per axis: m ëx + b ėx + k ex = sat(ef + ki ∫ef dt) with ef = f − fd and ex = xr − xd (a positive
    ex retracts). Each of ``m``, ``b``, ``k``, ``ki``, ``u_max`` is one number for all axes or six.
    ``realization="cascade"`` (default): integrator → saturation with anti-windup → Tustin
    admittance, accurate in float64 and able to saturate; ``"direct"``: eq. (14) verbatim.
    Raises ValueError/TypeError naming the parameter for any invalid value.
    """

    def __init__(
        self,
        m: PerAxis,
        b: PerAxis,
        k: PerAxis,
        ki: PerAxis,
        dt: float,
        u_max: PerAxis | None = None,
        realization: Literal["cascade", "direct"] = "cascade",
    ) -> None: ...
    def step(self, force_error: ArrayLike) -> Vec:
        """One sample: the force error (6,) → the position correction ex (6,)."""
    def filter(self, force_error: ArrayLike) -> Vec:
        """A whole (N, 6) force-error record → (N, 6) corrections, continuing from the current
        state (the GIL is released while it runs)."""
    def coefficients(self, axis: int = 0) -> tuple[Vec, Vec]:
        """(num, den) of eq. (13) for one axis, four each, normalized so that den[0] = 1."""
    def reset(self) -> None:
        """Returns every axis to rest."""
    def set_enabled(self, axis: int, enabled: bool) -> None:
        """Enables or disables force control on one axis (a disabled axis yields ex = 0)."""
    @property
    def enabled(self) -> list[bool]: ...
    @property
    def dt(self) -> float: ...
    @property
    def realization(self) -> Literal["cascade", "direct"]: ...
    @property
    def m(self) -> Vec: ...
    @m.setter
    def m(self, value: PerAxis) -> None: ...
    @property
    def b(self) -> Vec: ...
    @b.setter
    def b(self, value: PerAxis) -> None: ...
    @property
    def k(self) -> Vec: ...
    @k.setter
    def k(self, value: PerAxis) -> None: ...
    @property
    def ki(self) -> Vec: ...
    @ki.setter
    def ki(self, value: PerAxis) -> None: ...
    @property
    def u_max(self) -> Vec | None: ...
    @u_max.setter
    def u_max(self, value: PerAxis | None) -> None: ...
    @property
    def u(self) -> Vec | None:
        """The admittance input u after saturation at the last step (cascade only)."""
    @property
    def saturated(self) -> list[bool]:
        """Which axes were saturated at the last step."""
