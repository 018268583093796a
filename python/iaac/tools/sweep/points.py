"""Point generation: point i of a sweep, its parameters and its seed, from i alone.

The grid is the Cartesian product of the gridded parameters (in :data:`spec.PARAMETERS` order,
the last varying fastest) times ``samples`` draws per grid point. Random parameters and the
noise seed come from a counter-based hash (SplitMix64) of the sweep seed and the point index, so
a point's values do not depend on the batching, the worker or the order of execution: that is
what makes a distributed run equal a serial one and a resumed run equal an uninterrupted one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from iaac.tools.sweep.spec import PARAMETERS, Spec

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def splitmix64(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The SplitMix64 finalizer of ``x`` (element-wise, wrapping uint64 arithmetic)."""
    with np.errstate(over="ignore"):
        z = x + _GOLDEN
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def point_seeds(spec: Spec, index: NDArray[np.int64], stream: int = 0) -> NDArray[np.uint64]:
    """The seed of each point for one ``stream`` (0: the noise; 1 + j: random parameter j)."""
    base = splitmix64(np.array([spec.seed], dtype=np.uint64))[0]
    with np.errstate(over="ignore"):
        key = (
            index.astype(np.uint64) * np.uint64(2 * len(PARAMETERS) + 3) + np.uint64(stream)
        ) ^ base
    return splitmix64(key)


def generate(spec: Spec, start: int, stop: int) -> dict[str, NDArray[Any]]:
    """Columns of points ``start`` to ``stop`` (exclusive): ``point``, ``seed``, every parameter,
    ``filter_kind`` (strings) and ``fir_taps``."""
    index = np.arange(start, stop, dtype=np.int64)
    grid_idx = np.unravel_index(index, spec.grid_shape)
    out: dict[str, NDArray[Any]] = {"point": index, "seed": point_seeds(spec, index)}
    for j, (axis, idx) in enumerate(zip(spec.axes, grid_idx, strict=False)):
        if axis.random:
            u = (point_seeds(spec, index, 1 + j) >> np.uint64(11)).astype(np.float64) * 2.0**-53
            if axis.log:
                v = np.exp(np.log(axis.low) + u * (np.log(axis.high) - np.log(axis.low)))
            else:
                v = axis.low + u * (axis.high - axis.low)
            out[axis.name] = v
        else:
            assert axis.values is not None
            out[axis.name] = axis.values[idx]
    kind_idx, taps_idx = grid_idx[len(spec.axes)], grid_idx[len(spec.axes) + 1]
    out["filter_kind"] = np.array(spec.filter_kinds, dtype=object)[kind_idx]
    out["fir_taps"] = np.array(spec.fir_taps, dtype=np.int64)[taps_idx]
    return out
