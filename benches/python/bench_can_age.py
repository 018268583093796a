"""Age of the CAN F/T sensor's sample when the cycle uses it: the frame's timestamp to the cycle's
wake, the telemetry's ``force_age_ns``, p50 and p99, at 1 kHz, in real time on the emulated arm.

Three set-ups, each the default task with its move shortened to ``--move-mm`` (the embedded
emulated CAN sensor at 1 kHz, ±0.2 N noise), measured in one run of this script:

* ``iaac run`` — the product path: the supervisor with its MCAP telemetry and drain thread, the
  reader on python-can's ``virtual`` bus behind a Notifier thread, the emulated sensor's thread;
* ``can source`` — the engine and :class:`iaac.can.CanForceSource` only (virtual bus, Notifier,
  reader, emulator), no telemetry file: what the CAN path costs without the supervisor's load;
* ``direct`` (the baseline) — the same emulator, codec and reader with the frames handed straight
  from the emulator's thread to the reader (no bus, no Notifier thread): what is left is the
  sampling itself — an unsynchronised 1 kHz sensor read by a 1 kHz cycle is on average half a
  period old.

Ratios are against ``direct``. Usage: ``python benches/python/bench_can_age.py [--move-mm MM]
[--json FILE]``. A real-time measurement on a shared machine: run it on an idle one.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import can
import numpy as np

from iaac import config, engine, supervisor, telemetry
from iaac.can import CanForceSource, SensorEmulator, SensorReader, WorldSource

NO_AGE = np.iinfo(np.uint64).max


def can_config(move_mm: float) -> config.Config:
    text = config.DEFAULT_TOML.replace('source = "ethercat"', 'source = "can"').replace(
        "to = [-0.1, 0.0, 0.0] }", f"to = [{-move_mm * 1e-3!r}, 0.0, 0.0] }}"
    )
    return config.loads(text)


def ages_us(samples: np.ndarray) -> np.ndarray:
    a = samples["force_age_ns"]
    return a[a != NO_AGE].astype(np.float64) * 1e-3


class DirectBus(can.BusABC):
    """The baseline's "bus": each frame sent goes to the reader at once, on the sender's thread,
    stamped as python-can's virtual bus stamps it (``time.time()`` at send)."""

    def __init__(self, reader: SensorReader) -> None:
        self._reader = reader
        super().__init__(channel="direct")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        msg.timestamp = time.time()
        self._reader.on_message_received(msg)

    def _recv_internal(self, timeout: float | None):
        return None, False


def run_engine(cfg: config.Config, direct: bool) -> np.ndarray:
    """The engine with the CAN source (or the direct baseline), heartbeats from here."""
    e = engine.NativeEngine(cfg)
    fs = cfg.force_sensor
    if direct:
        reader = SensorReader(e.publish_force, max_bad_frames=fs.max_bad_frames)
        bus = DirectBus(reader)
        source = SensorEmulator(
            bus, WorldSource(e), rate_hz=fs.rate_hz, noise=fs.noise, seed=fs.seed
        ).start()

        def stop() -> None:
            source.stop()
            bus.shutdown()
    else:
        src = CanForceSource(fs, e.publish_force, world=e).start()
        stop = src.stop
    chunks, seq = [], 0
    try:
        e.start()
        while not e.join(cfg.api.heartbeat_period):
            seq += 1
            e.send(engine.Heartbeat(seq))
            chunks.append(e.drain())
        chunks.append(e.drain())
    finally:
        stop()
    stop_reason = e.stop_reason()
    if stop_reason is None or stop_reason["kind"] != "completed":
        sys.exit(f"the run did not complete: {stop_reason}")
    return np.concatenate(chunks)


def run_supervised(cfg: config.Config, tmp: Path) -> np.ndarray:
    from rich.console import Console

    tele = tmp / "bench.mcap"
    cfg = cfg.with_overrides(telemetry=config.TelemetryConfig(file=str(tele), png=False))
    with open("/dev/null", "w") as devnull:
        status = supervisor.run(
            cfg,
            supervisor.RunOptions(socket="", live=False, signals=False),
            console=Console(file=devnull),
        )
    if status != 0:
        sys.exit(f"iaac run exited {status}")
    return telemetry.load(tele).samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--move-mm", type=float, default=20.0)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    cfg = can_config(args.move_mm)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        rows["iaac run"] = ages_us(run_supervised(cfg, Path(tmp)))
    rows["can source"] = ages_us(run_engine(cfg, direct=False))
    rows["direct"] = ages_us(run_engine(cfg, direct=True))
    base = {p: float(np.percentile(rows["direct"], p)) for p in (50, 99)}
    out = {}
    print(
        f"sample age at use, µs ({cfg.cycle.rate_hz:g} Hz cycle, {cfg.force_sensor.rate_hz:g} "
        "Hz sensor)"
    )
    print(
        f"{'set-up':<12} {'samples':>8} {'p50':>8} {'p99':>8} {'max':>8} {'p50/base':>9} "
        f"{'p99/base':>9}"
    )
    for name, a in rows.items():
        p50, p99 = float(np.percentile(a, 50)), float(np.percentile(a, 99))
        out[name] = {
            "samples": int(a.size),
            "p50_us": p50,
            "p99_us": p99,
            "max_us": float(a.max()),
            "p50_ratio": p50 / base[50],
            "p99_ratio": p99 / base[99],
        }
        print(
            f"{name:<12} {a.size:>8} {p50:>8.0f} {p99:>8.0f} {a.max():>8.0f} "
            f"{p50 / base[50]:>9.2f} {p99 / base[99]:>9.2f}"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
