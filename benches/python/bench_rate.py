"""The rate ladder: the daemon's cycle in real time at 1 to 20 kHz, judged against the machine's
floor measured in the same run, beside the same cycle written in Python on pysoem.

Benchmark, not a test. In one run, against one emulator, at each rate of the ladder:

- **cyclictest (the machine)**: rt-tests' cyclictest at the rate's interval, on the masters' CPU
  and priority, for the same duration, just before the masters at that rate: a thread that does
  nothing but sleep to absolute deadlines. Its late wake-ups (a period or more; a run of them
  counted once, as the engine counts an overrun) are the machine's floor.
- **daemon, emulated in-process**: ``iaac._core.Engine`` (the engine ``iaac run`` starts) on the
  in-process emulated arm: no network in the cycle.
- **daemon, veth**: the same engine on a raw socket at one end of a veth pair; ``iaac sim
  --iface`` serves the emulated arm at the other end inside a network namespace, pinned to the
  other CPU at SCHED_FIFO ``--fifo - 10``: the real path of a network card.
- **Python cycle on pysoem, veth**: the daemon's control cycle written in Python on numpy
  (``python_cycle.py``: the wrench through the forward kinematics, the FIR, the IAAC law, the
  analytic SRS inverse kinematics, the safety checks, the CSP targets) driving SOEM through the
  same veth pair, sleeping to absolute deadlines like the engine. Its ladder starts at 250 Hz and
  stops at the first rate it does not sustain.

Each daemon run is a hold of 0 N in free space (the whole cycle runs: IAAC, inverse kinematics,
CSP targets, telemetry; the law with a spring k = 1000 N/m and no integral, since in free space
the integral of the tare's residual bias would walk the arm away over a minute). Every master
runs at SCHED_FIFO ``--fifo``, pinned to ``--cpu``, memory locked; and the daemon once more
in-process at ``--default-scheduler-rates`` without any of that (``iaac run``'s defaults), to
show what the real-time options buy.

The verdicts, per rate: the **floor ratio** = the master's late fraction / the machine's (the
machine's counted as at least one event in the run, so that a clean floor does not divide by
zero) — target ≤ 1.0 up to 10 kHz, ≤ 1.5 at 16 and 20 kHz; p99 wake-up jitter ≤ 50 µs; at 10 kHz,
the daemon's cycle work p99.9 under 40 % of the period. A master *sustains* a rate when its floor
ratio meets the target and the run completed. Against the Python cycle: the daemon sustains ≥ 10×
its highest rate, or its cycle-work p99 is ≤ 1/10 of the Python cycle's.

Needs root (namespaces, raw sockets, SCHED_FIFO), pysoem and cyclictest (Debian: rt-tests).

    python benches/python/bench_rate.py                     # 20 s per measurement
    python benches/python/bench_rate.py --duration 5 --json rate.json

Prints a table and the verdicts; ``--json FILE`` also writes every number.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict

import numpy as np

from iaac import _core
from python_cycle import check_against_core
from rate_floor import machine_floor
from rate_line import served_line
from rate_result import Result
from soem_cycle import python_loop, soem_master

# 16 kHz's period (62.5 µs) is not a whole number of microseconds, which the drives'
# interpolation period (0x60C2) must be: the rung is 62 µs.
LADDER = (1000, 4000, 8000, 10000, 16129, 20000)
PYTHON_LADDER = (250, 500, 1000, 2000, 4000, 8000)
DEFAULT_SCHEDULER_RATES = (1000, 8000)


def ratio_target(rate: float) -> float:
    return 1.0 if rate <= 10_000 else 1.5


def _daemon_config(interface: str, rate: float, duration: float, cpu: int | None, fifo: int) -> str:
    """The default run with the benchmark's cycle, on ``interface``, as RunConfig changes; with
    ``fifo`` 0 the cycle's real-time options are the defaults (normal scheduler, no pinning, no
    memory lock), as ``iaac run`` starts without them."""
    cycle: dict[str, object] = {"rate_hz": rate, "clock": "realtime", "duration": duration}
    if fifo:
        cycle |= {"fifo_priority": fifo, "cpus": [cpu], "lock_memory": True, "timer_slack_ns": 1}
    return json.dumps(
        {
            "bus": {"interface": interface},
            "cycle": cycle,
            # A hold of 0 N in free space: every part of the cycle runs, nothing touches the
            # world, so one measurement leaves the arm as the next one finds it.
            "task": {"phases": [{"kind": "hold", "fd": 0.0, "duration": duration}]},
            # Free space has no environment to close the force loop: with k = 0 and ki > 0 the
            # tare's residual bias (~0.01 N) is integrated twice and walks the arm into a joint
            # limit within a minute. A spring and no integral keep it where it is; the cycle's
            # work is the same for any gains.
            "controller": {"law": "classical", "k": 1000.0},
            # Counted, not stopped on: the benchmark wants the count over the whole duration.
            "safety": {"max_lost_frames": 1000, "stuck_samples": 0},
        }
    )


def _stop(report: dict) -> str:
    """ "completed" for a run that ended as planned (its task done, or its duration reached),
    else the stop's kind and message."""
    stop = report["stop"]
    if not stop:
        return "none"
    if stop["kind"] in ("completed", "duration"):
        return "completed"
    return f"{stop['kind']}: {stop['message']}"


def daemon(what: str, bus: str, rate: float, duration: float, cpu: int | None, fifo: int) -> Result:
    """One engine run; this thread feeds the watchdog and drains the telemetry every 20 ms as
    ``iaac run``'s supervisor does, off the cycle's CPU, where a deployment puts it."""
    config = _core.RunConfig.default().with_changes(_daemon_config(bus, rate, duration, cpu, fifo))
    engine = _core.Engine(config)
    affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, (affinity - {cpu}) if cpu is not None else affinity)
    try:
        engine.start()
        beats = 0
        while not engine.finished:
            time.sleep(0.02)
            # The supervisor's heartbeat, which the engine's watchdog expects.
            beats += 1
            with contextlib.suppress(_core.EngineError):
                engine.send(_core.Heartbeat(beats))
            engine.drain()
        report = engine.join()
    finally:
        os.sched_setaffinity(0, affinity)
    s = report["stats"]
    # The cycle's own work: the engine's stage timing of the work without the exchange.
    compute = s["compute"]
    w50, w99, w999, wmax = (compute[k] / 1e3 for k in ("p50_ns", "p99_ns", "p999_ns", "max_ns"))
    return Result(
        what=what,
        rate_hz=rate,
        cycles=s["cycles"],
        overruns=s["overrun_events"],
        lost_frames=s["lost_frames"],
        jitter_p50_us=s["jitter_p50_ns"] / 1e3,
        jitter_p99_us=s["jitter_p99_ns"] / 1e3,
        jitter_max_us=s["jitter_max_ns"] / 1e3,
        work_p50_us=w50,
        work_p99_us=w99,
        work_p999_us=w999,
        work_max_us=wmax,
        busy_p99_us=s["work"]["p99_ns"] / 1e3,
        stop=_stop(report),
    )


@contextmanager
def real_time(cpu: int, fifo: int) -> Iterator[None]:
    """The calling thread pinned to ``cpu`` at SCHED_FIFO ``fifo``, memory locked (what the
    engine's ``rt`` options do for its cycle thread), restored on exit."""
    affinity, policy = os.sched_getaffinity(0), os.sched_getscheduler(0)
    param = os.sched_getparam(0)
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))
    libc = ctypes.CDLL(None, use_errno=True)
    libc.mlockall(3)  # MCL_CURRENT | MCL_FUTURE
    try:
        yield
    finally:
        libc.munlockall()
        os.sched_setscheduler(0, policy, param)
        os.sched_setaffinity(0, affinity)


def verdict(master: Result, floor: Result | None) -> dict[str, float | bool | None]:
    """The floor ratio and the targets at the master's rate."""
    if floor is None:
        return {"floor_ratio": None, "sustained": master.stop.startswith("completed")}
    floor_fraction = max(floor.overruns, 1) / floor.cycles
    ratio = master.late_fraction / floor_fraction
    out: dict[str, float | bool | None] = {
        "floor_late_fraction": floor.late_fraction,
        "late_fraction": master.late_fraction,
        "floor_ratio": ratio,
        "ratio_met": ratio <= ratio_target(master.rate_hz),
        "jitter_met": master.jitter_p99_us <= 50.0,
        "sustained": ratio <= ratio_target(master.rate_hz) and master.stop.startswith("completed"),
    }
    if master.rate_hz == 10_000 and master.what.startswith("daemon"):
        out["work_p999_fraction"] = master.work_p999_us * 1e-6 * master.rate_hz
        out["work_met"] = master.work_p999_us * 1e-6 * master.rate_hz < 0.4
    return out


def _table(results: list[Result]) -> str:
    head = (
        f"{'what':<30}{'rate Hz':>8}{'cycles':>9}{'late':>6}{'lost':>6}"
        f"{'jitter p50/p99/max µs':>23}{'work p50/p99/p99.9/max µs':>28}  stop"
    )
    rows = [head, "-" * len(head)]
    for r in results:
        jitter = f"{r.jitter_p50_us:.0f}/{r.jitter_p99_us:.0f}/{r.jitter_max_us:.0f}"
        work = (
            f"{r.work_p50_us:.1f}/{r.work_p99_us:.1f}/{r.work_p999_us:.1f}/{r.work_max_us:.0f}"
            if not np.isnan(r.work_p50_us)
            else "—"
        )
        rows.append(
            f"{r.what:<30}{r.rate_hz:>8.0f}{r.cycles:>9}{r.overruns:>6}{r.lost_frames:>6}"
            f"{jitter:>23}{work:>28}  {r.stop}"
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=20.0, help="s per measurement (default 20)")
    p.add_argument("--cpu", type=int, default=1, help="CPU of the masters (default 1)")
    p.add_argument("--server-cpu", type=int, default=0, help="CPU of the emulator (default 0)")
    p.add_argument("--fifo", type=int, default=80, help="SCHED_FIFO priority of the masters")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument(
        "--rates",
        type=lambda t: tuple(int(r) for r in t.split(",")),
        default=LADDER,
        help="the daemon's ladder, Hz, comma-separated (default: %(default)s)",
    )
    p.add_argument("--no-python", action="store_true", help="leave the Python cycle's ladder out")
    p.add_argument(
        "--default-scheduler-rates",
        type=lambda t: tuple(int(r) for r in t.split(",") if r),
        default=DEFAULT_SCHEDULER_RATES,
        help="rates the daemon also runs in-process with the defaults: no FIFO, no pinning, "
        "no memory lock (default: %(default)s; '' for none)",
    )
    a = p.parse_args(argv)
    if os.geteuid() != 0:
        sys.exit("bench_rate: needs root (network namespaces, raw sockets, SCHED_FIFO)")
    # The Python cycle does the daemon's work, not less.
    law_diff, ik_diff = check_against_core()
    load = os.getloadavg()
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs; "
        f"{a.duration:g} s per measurement; the Python cycle is the daemon's: its law to "
        f"{law_diff:.1g} m, its inverse kinematics to {ik_diff:.1g} rad",
        flush=True,
    )
    results: list[Result] = []
    rows: list[dict] = []

    def measure(floor: Result | None, master: Result) -> dict:
        results.append(master)
        row = {"what": master.what, "rate_hz": master.rate_hz, **verdict(master, floor)}
        rows.append(row)
        print(_table([master]).splitlines()[-1], flush=True)
        return row

    floors: dict[float, Result | None] = {}

    def floor_at(rate: float) -> Result | None:
        floors[rate] = machine_floor(rate, a.duration, a.cpu, a.fifo)
        if floors[rate] is not None:
            results.append(floors[rate])
            print(_table([floors[rate]]).splitlines()[-1], flush=True)
        return floors[rate]

    with served_line(a.server_cpu, a.fifo - 10) as host:
        for rate in a.rates:
            floor = floor_at(rate)
            measure(
                floor,
                daemon("daemon, emulated in-process", "emulated", rate, a.duration, a.cpu, a.fifo),
            )
            measure(floor, daemon("daemon, veth", host, rate, a.duration, a.cpu, a.fifo))
        # What a user gets without the real-time options (the floor is the FIFO one: what the
        # machine could give).
        for rate in a.default_scheduler_rates:
            floor = floors.get(rate) or floor_at(rate)
            what = "daemon, in-process, no FIFO"
            measure(floor, daemon(what, "emulated", rate, a.duration, None, 0))
        # The Python cycle last: after pysoem a drive of the emulated arm is left in fault, and
        # the engine's safety monitor stops at the first cycle on a faulted drive.
        for rate in () if a.no_python else PYTHON_LADDER:
            floor = floors.get(rate) or floor_at(rate)
            with soem_master(host) as master, real_time(a.cpu, a.fifo):
                result = python_loop(master, rate, a.duration)
            if not measure(floor, result)["sustained"]:
                break
    summary = _summary(results, rows, load, a.duration)
    print()
    print(_table(results))
    print()
    for line in _verdict_lines(summary):
        print(line)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(
                {"summary": summary, "rows": rows, "results": [asdict(r) for r in results]},
                f,
                indent=1,
            )
    return 0


def _highest(rows: list[dict], what: str) -> float:
    """The highest rung ``what`` sustains with every rung below it sustained too (a rung that
    passes above one that failed is the floor's noise, not a rate the master keeps)."""
    highest = 0.0
    for r in sorted((r for r in rows if r["what"] == what), key=lambda r: r["rate_hz"]):
        if not r["sustained"]:
            break
        highest = r["rate_hz"]
    return highest


def _summary(results: list[Result], rows: list[dict], load: tuple, duration: float) -> dict:
    python = "Python cycle on pysoem, veth"
    daemon_veth = _highest(rows, "daemon, veth")
    python_rate = _highest(rows, python)
    work = {
        r.what: r.work_p99_us
        for r in results
        if r.rate_hz == 1000 and r.what != "cyclictest (the machine)"
    }
    return {
        "load_average": load,
        "duration_s": duration,
        "daemon_in_process_sustained_hz": _highest(rows, "daemon, emulated in-process"),
        "daemon_veth_sustained_hz": daemon_veth,
        "python_sustained_hz": python_rate,
        "rate_ratio": daemon_veth / python_rate if python_rate else None,
        "work_p99_us_at_1khz": work,
        "work_ratio": work.get(python, float("nan")) / work["daemon, veth"]
        if "daemon, veth" in work
        else None,
    }


def _verdict_lines(summary: dict) -> Iterator[str]:
    yield (
        f"sustained within the floor ratio: daemon in-process "
        f"{summary['daemon_in_process_sustained_hz']:.0f} Hz, daemon over veth "
        f"{summary['daemon_veth_sustained_hz']:.0f} Hz, the Python cycle "
        f"{summary['python_sustained_hz']:.0f} Hz"
    )
    rate_ratio, work_ratio = summary["rate_ratio"], summary["work_ratio"]
    held = (rate_ratio or 0) >= 10 or (work_ratio or 0) >= 10
    yield (
        f"daemon against the Python cycle: rate {rate_ratio or float('nan'):.1f}×, cycle work "
        f"p99 at 1 kHz {work_ratio or float('nan'):.1f}× — the 10× target "
        f"{'holds' if held else 'does not hold'}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
