"""Type stubs of the private native module ``iaac._core``. Use the public API in ``iaac``."""

__version__: str
