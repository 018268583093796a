"""What ``iaac run`` checks before it opens the bus: every file it will write can be written
(telemetry, its plot, the summary, the CAN log), and the disk holds the run's telemetry — so a
path that fails is refused before anything moves, never after the task.

A path is judged by opening it for appending when it exists and by creating a file beside it
when it does not, not by its permission bits: a read-only file system or a path onto a directory
fails the way the real write would.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from iaac.errors import RunRefused

__all__ = ["DiskEstimate", "check_writable", "disk_estimate", "telemetry_bytes_per_sample"]


def check_writable(what: str, path: str | Path) -> Path:
    """``path`` as a file that can be written, or :class:`RunRefused` naming ``what`` (the key
    or option that gave it), the path and what is wrong."""
    p = Path(path)
    if p.is_dir():
        raise RunRefused(f"{what} = {str(p)!r} is a directory; allowed: a file path")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        missing = "does not exist" if not parent.exists() else "is not a directory"
        raise RunRefused(
            f"{what} = {str(p)!r}: its directory {str(parent)!r} {missing}; "
            "allowed: a path in an existing directory"
        )
    try:
        if p.exists():
            # Opened for appending, as the write will find it (a device, a read-only mount).
            with open(p, "ab"):
                pass
        else:
            with tempfile.NamedTemporaryFile(dir=parent, prefix=".iaac-probe-"):
                pass
    except OSError as exc:
        where = "it" if p.exists() else "its directory"
        raise RunRefused(
            f"{what} = {str(p)!r}: {where} cannot be written ({exc.strerror or exc})"
        ) from exc
    return p


def telemetry_bytes_per_sample(dtype_itemsize: int) -> float:
    """Bytes one telemetry sample takes in the MCAP file at most, measured: a block of samples
    of random numbers (what compresses least) written by the telemetry writer to a temporary
    file, divided by its count."""
    import numpy as np

    from iaac import _core
    from iaac.run.telemetry import TelemetryWriter

    n = 4096
    samples = np.zeros(n, dtype=_core.TELEMETRY_DTYPE)
    rng = np.random.default_rng(0)
    for name in samples.dtype.names or ():
        if samples[name].dtype.kind == "f":
            samples[name] = rng.standard_normal(samples[name].shape)
    samples["cycle"] = np.arange(n)
    samples["time_ns"] = samples["cycle"] * 1_000_000
    with tempfile.TemporaryDirectory(prefix="iaac-measure-") as d:
        path = Path(d) / "probe.mcap"
        empty_path = Path(d) / "empty.mcap"
        with TelemetryWriter(empty_path):
            pass
        with TelemetryWriter(path) as w:
            w.write(samples)
        size = path.stat().st_size - empty_path.stat().st_size
    return max(size / n, float(dtype_itemsize))


@dataclass(frozen=True)
class DiskEstimate:
    """The telemetry a run may write against the disk's free space."""

    #: Bytes the run's telemetry may take (every cycle of its longest run).
    needed: int
    #: Bytes free for this user on the telemetry's file system.
    free: int

    @property
    def short(self) -> bool:
        """Whether the disk may fill before the run ends."""
        return self.needed > self.free


def disk_estimate(path: str | Path, longest_run_s: float, rate_hz: float) -> DiskEstimate:
    """The telemetry of a run of at most ``longest_run_s`` at ``rate_hz`` against the free space
    where ``path`` goes."""
    from iaac import _core

    per_sample = telemetry_bytes_per_sample(_core.TELEMETRY_DTYPE.itemsize)
    st = os.statvfs(Path(path).parent if str(Path(path).parent) else ".")
    return DiskEstimate(
        needed=int(per_sample * longest_run_s * rate_hz), free=int(st.f_bavail * st.f_frsize)
    )
