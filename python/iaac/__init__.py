"""iaac: integral adaptive admittance force control for EtherCAT robot arms.

The control law and the models run in the Rust core (``iaac._core``, private); this package is
the public API. Offline analysis (Routh bound, transfer functions, discrete poles, step metrics)
lives in :mod:`iaac.analysis`.
"""

from iaac._core import IntegralAdmittance, __version__

__all__ = ["IntegralAdmittance", "__version__"]
