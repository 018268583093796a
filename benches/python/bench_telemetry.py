"""The telemetry writer's size and CPU per sample, against the previous JSON writer, in one run.

The samples are a real run's: the default task on the virtual clock (``iaac run --clock
virtual``), read back from its recording and written again, in blocks of ``--block`` samples
(what the supervisor drains every 20 ms at 1 kHz), by

* ``mcap (SDK)`` — :class:`iaac.run.telemetry.TelemetryWriter`: the Foxglove SDK's MCAP writer,
  zstd chunks closed every flush period with their message indexes, the sample as protobuf,
  ``/tf`` and ``/iaac/scene`` at 30 Hz, the URDF and the surface;
* ``json (previous)`` — the writer this one replaced (``python/iaac/run/telemetry.py`` at
  ``--baseline-rev``, taken from git): unchunked, uncompressed MCAP, one JSON text per sample.

Per writer: bytes per sample (the whole file over the samples), the writer's CPU per sample
(process CPU time of the ``write`` calls and the final ``finish``, µs; the SDK compresses in the
calling thread), and the wall time. Ratios are the previous writer's over this one's. Usage:
``python benches/python/bench_telemetry.py [--repeat N] [--block N] [--baseline-rev REV]
[--json FILE]``. The CPU numbers move with the machine's load (printed with them).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iaac.run import config, telemetry

ROOT = Path(__file__).resolve().parents[2]
NO_AGE = np.iinfo(np.uint64).max


def baseline_module(rev: str) -> ModuleType:
    """The previous telemetry module, from git at ``rev``."""
    src = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:python/iaac/run/telemetry.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = Path(tempfile.mkdtemp(prefix="iaac-bench-")) / "telemetry_json.py"
    path.write_text(src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("telemetry_json", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def run_samples(tmp: Path) -> tuple[NDArray[np.void], dict[str, Any]]:
    """The engine samples of a default run (its recording read back, force_age_ns as the
    engine gives it: u64, its maximum for none)."""
    path = tmp / "source.mcap"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "iaac",
            "run",
            "--clock",
            "virtual",
            "--socket",
            "",
            "--telemetry",
            str(path),
        ],
        check=True,
        capture_output=True,
    )
    rec = telemetry.load(path)
    engine_dtype = np.dtype(
        [(n, "<u8" if n == "force_age_ns" else rec.samples.dtype[n]) for n in rec.fields]
    )
    out = np.zeros(rec.samples.size, dtype=engine_dtype)
    for n in rec.fields:
        if n == "force_age_ns":
            age = rec[n]
            out[n] = np.where(np.isfinite(age), np.nan_to_num(age), 0).astype(np.uint64)
            out[n][~np.isfinite(age)] = NO_AGE
        else:
            out[n] = rec[n]
    return out, rec.config or config.default().to_dict()


def measure(make: Any, samples: NDArray[np.void], block: int, path: Path) -> dict[str, float]:
    t0 = time.perf_counter()
    c0 = time.process_time()
    w = make(path)
    for k in range(0, samples.size, block):
        w.write(samples[k : k + block])
    w.finish(stop={"kind": "completed", "message": "bench"}, summary=None, exit_status=0)
    cpu = time.process_time() - c0
    wall = time.perf_counter() - t0
    size = path.stat().st_size
    return {
        "bytes_per_sample": size / samples.size,
        "cpu_us_per_sample": cpu / samples.size * 1e6,
        "wall_s": wall,
        "file_bytes": float(size),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each writer (best CPU kept)")
    ap.add_argument("--block", type=int, default=20, help="samples per write call")
    ap.add_argument(
        "--baseline-rev", default="c989fa5", help="git revision holding the previous JSON writer"
    )
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    old = baseline_module(args.baseline_rev)
    with tempfile.TemporaryDirectory(prefix="iaac-bench-") as d:
        tmp = Path(d)
        samples, cfg = run_samples(tmp)
        t0 = 1_700_000_000_000_000_000
        writers = {
            "mcap (SDK)": lambda p: telemetry.TelemetryWriter(
                p, config=cfg, start_unix_ns=t0, clock=lambda: 0.0
            ),
            "json (previous)": lambda p: old.TelemetryWriter(
                p, config=cfg, start_unix_ns=t0, clock=lambda: 0.0
            ),
        }
        results: dict[str, dict[str, float]] = {}
        for name, make in writers.items():
            runs = [
                measure(make, samples, args.block, tmp / f"{i}.mcap") for i in range(args.repeat)
            ]
            best = min(runs, key=lambda r: r["cpu_us_per_sample"])
            results[name] = best
    load = os.getloadavg()
    print(
        f"{samples.size} samples of a default run ({samples.size / 1000:.1f} s at 1 kHz), "
        f"blocks of {args.block}, best of {args.repeat}; load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs"
    )
    print(f"{'writer':<18}{'B/sample':>10}{'CPU µs/sample':>15}{'wall s':>9}{'MB/hour':>10}")
    for name, r in results.items():
        print(
            f"{name:<18}{r['bytes_per_sample']:>10.1f}{r['cpu_us_per_sample']:>15.1f}"
            f"{r['wall_s']:>9.2f}{r['bytes_per_sample'] * 3.6e6 / 1e6:>10.0f}"
        )
    new, prev = results["mcap (SDK)"], results["json (previous)"]
    print(
        f"previous / this: size {prev['bytes_per_sample'] / new['bytes_per_sample']:.1f}×, "
        f"CPU {prev['cpu_us_per_sample'] / new['cpu_us_per_sample']:.2f}×"
    )
    if args.json:
        Path(args.json).write_text(
            json.dumps({"samples": int(samples.size), "load": load, "results": results}, indent=2)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
