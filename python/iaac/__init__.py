"""iaac: integral adaptive admittance force control for EtherCAT robot arms."""

from iaac._core import __version__

__all__ = ["__version__"]
