"""iaac: integral adaptive admittance force control for EtherCAT robot arms.

The control law and the models run in the Rust core (``iaac._core``, private); this package is
the public API:

- :class:`IntegralAdmittance` — the paper's law, eq. (9)–(14), on six axes;
- :class:`ClassicalAdmittance`, :class:`AdaptivePosition`, :class:`AdaptiveVelocity` — the
  traditional laws (1)–(6) the paper compares with;
- :class:`FirFilter`, :class:`FirstOrderLowPass` — force filters;
- :class:`Profile` — xd(t), fd(t) and surface profiles; :class:`SrsArm` — 7-DOF kinematics;
- :class:`Spring`, :class:`UniformNoise` — the environment of eq. (15) and the sensor noise;
- :class:`StiffnessEstimator` — the online estimate of the contact stiffness ke;
- :func:`simulate` — the section 4 closed loop, returning a :class:`SimResult`;
- :mod:`iaac.analysis` — Routh bound, transfer functions, discrete delayed poles, step metrics.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from iaac._core import (
        AdaptivePosition,
        AdaptiveVelocity,
        ClassicalAdmittance,
        FirFilter,
        FirstOrderLowPass,
        IntegralAdmittance,
        Profile,
        Spring,
        SrsArm,
        StiffnessEstimator,
        UniformNoise,
        __version__,
    )
    from iaac.sim import SimResult, simulate

__all__ = [
    "AdaptivePosition",
    "AdaptiveVelocity",
    "ClassicalAdmittance",
    "FirFilter",
    "FirstOrderLowPass",
    "IntegralAdmittance",
    "Profile",
    "SimResult",
    "Spring",
    "SrsArm",
    "StiffnessEstimator",
    "UniformNoise",
    "__version__",
    "simulate",
]

# The names load on first use: the native module (and numpy with it) is not imported until a
# name needs it, so that ``iaac run`` takes its signals over before anything slow happens.
_HOME = {
    name: "iaac.sim" if name in ("SimResult", "simulate") else "iaac._core" for name in __all__
}


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'iaac' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
