"""Tools built on the library and the engine: :mod:`~iaac.tools.reproduce` (the paper's claims
rerun and written up, ``iaac reproduce``) and :mod:`~iaac.tools.sweep` (gain sweeps and
robustness maps on dask, ``iaac sweep``)."""
