"""Sustained rate and jitter of the daemon's cycle in real time, beside a pysoem loop.

Benchmark, not a test. In one run, against one emulator:

- **cyclictest (the machine)**: rt-tests' cyclictest at each rate, on the masters' CPU and
  priority, for the same duration — a thread that does nothing but sleep to absolute deadlines.
  Its late wake-ups (a period or more, counted once per event) are the machine's floor: no
  master that sleeps to its deadlines can overrun less.
- **daemon, veth**: ``iaac._core.Engine`` (the engine ``iaac run`` starts) on a raw socket at one
  end of a veth pair; ``iaac sim --iface`` serves the emulated arm at the other end, inside a
  network namespace — the real path of a network card. At each rate of the ladder (250 Hz …
  8 kHz, as pysoem's below) for ``--duration`` s each: a hold of 0 N in free space (the whole
  cycle runs: IAAC, inverse kinematics, CSP targets, telemetry; the law with a spring
  k = 1000 N/m and no integral, since in free space the integral of the tare's residual bias
  would walk the arm away over a minute), counting overruns (cycles woken a period or more
  late), lost frames, period (min/mean/max) and wake-up jitter (p50/p99/max;
  |wake - deadline|).
- **daemon, emulated**: the same on the in-process emulated arm (no network in the cycle).
- **pysoem, veth**: a Python loop driving SOEM (pysoem) through the same veth pair against the
  same emulator: the same process-data exchange (seven CSP drives' controlword and target
  encoded, statuswords, positions and the F/T reading decoded, the working counter checked),
  sleeping to absolute deadlines like the engine. Its sustainable rate is the highest rate of
  a ladder (250 Hz … 8 kHz) it keeps for the duration without an overrun or a lost frame. A
  reply not in by ¾ of the period after the cycle's deadline is lost for both masters (SOEM
  would take it up to a scheduler tick late and count it good).
- **free-running exchange rate** of both over veth: the daemon on its virtual clock (no
  sleeping: a cycle starts when the last ended), pysoem with no sleep.
- **the far end's turnaround** at the wire (dumpcap on the masters' end of the pair, tshark
  pairing each cyclic request with its reply), in short captured runs of each master: what a
  master with no cost of its own would still wait each cycle. pysoem's free-running cycle over
  that turnaround bounds what any master can do over pysoem's loop on this line.

Both masters get the same real-time treatment (``--fifo`` SCHED_FIFO priority, pinned to
``--cpu``); the emulator server runs at FIFO priority ``--fifo - 10`` on the other CPU. Needs root
(namespaces, raw sockets, SCHED_FIFO), pysoem and cyclictest (Debian package rt-tests; without it
the floor rows are left out).

    python benches/python/bench_rate.py                     # 60 s per measurement
    python benches/python/bench_rate.py --duration 5 --json rate.json

Prints a table; ``--json FILE`` also writes every number.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import uuid
from contextlib import contextmanager
from dataclasses import asdict, dataclass

from iaac import _core

RATES = (1000, 4000, 8000)
LADDER = (250, 500, 1000, 2000, 4000, 8000)
COUNTS_PER_RAD = 2**19 / (2 * 3.141592653589793)
CSP = 8


@dataclass
class Result:
    """One measurement."""

    what: str
    rate_hz: float
    cycles: int
    wall_s: float
    overruns: int
    lost_frames: int
    period_min_us: float
    period_mean_us: float
    period_max_us: float
    jitter_p50_us: float
    jitter_p99_us: float
    jitter_max_us: float
    stop: str

    @property
    def clean(self) -> bool:
        return self.overruns == 0 and self.lost_frames == 0 and self.stop == "completed"


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        sys.exit(f"bench_rate: ip {' '.join(args)} failed: {r.stderr.strip()}")


@contextmanager
def served_line(server_cpu: int, server_fifo: int):
    """A namespace holding one end of a veth pair, ``iaac sim --iface`` serving there (pinned,
    SCHED_FIFO); yields the host end."""
    tag = uuid.uuid4().hex[:6]
    ns, host, peer = f"iabr{tag}", f"ibh{tag}", f"ibp{tag}"
    _ip("netns", "add", ns)
    proc = None
    try:
        _ip("link", "add", host, "type", "veth", "peer", "name", peer)
        _ip("link", "set", peer, "netns", ns)
        _ip("link", "set", host, "up")
        _ip("-n", ns, "link", "set", peer, "up")
        proc = subprocess.Popen(
            [
                "ip",
                "netns",
                "exec",
                ns,
                "taskset",
                "-c",
                str(server_cpu),
                "chrt",
                "-f",
                str(server_fifo),
                sys.executable,
                "-m",
                "iaac",
                "sim",
                "--iface",
                peer,
            ],
            stderr=subprocess.PIPE,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        assert proc.stderr is not None
        first = proc.stderr.readline()
        if "SubDevices on interface" not in first:
            sys.exit(f"bench_rate: iaac sim did not come up: {first}{proc.stderr.read()}")
        yield host
    finally:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
        subprocess.run(["ip", "link", "del", host], capture_output=True, check=False)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)


def _daemon_config(
    interface: str, clock: str, rate: float, duration: float, cpu: int, fifo: int
) -> _core.RunConfig:
    """The default run with the benchmark's cycle, on ``interface`` ("emulated" or a network
    interface)."""
    return _core.RunConfig.default().with_changes(
        json.dumps(
            {
                "bus": {"interface": interface},
                "cycle": {
                    "rate_hz": rate,
                    "clock": clock,
                    "duration": duration,
                    "fifo_priority": fifo,
                    "cpus": [cpu],
                    "lock_memory": True,
                    "timer_slack_ns": 1,
                },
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
    )


def daemon(
    what: str, bus: str, clock: str, rate: float, duration: float, cpu: int, fifo: int
) -> Result:
    """One engine run; the supervisor side drains telemetry every 20 ms as ``iaac run`` does,
    off the cycle's CPU, where a deployment puts it (this kernel does not preempt everywhere in
    kernel code: a normal thread sharing the cycle's CPU delays the cycle's wake-ups)."""
    engine = _core.Engine(_daemon_config(bus, clock, rate, duration, cpu, fifo))
    affinity = os.sched_getaffinity(0)
    os.sched_setaffinity(0, (affinity - {cpu}) or affinity)
    try:
        engine.start()
        first = None
        while not engine.finished:
            time.sleep(0.02)
            engine.drain()
            if first is None and engine.stats()["cycles"] > 0:
                first = (time.monotonic(), engine.stats()["cycles"])
        end = time.monotonic()
        report = engine.join()
    finally:
        os.sched_setaffinity(0, affinity)
    s = report["stats"]
    t0, c0 = first if first is not None else (end, 0)
    wall = end - t0
    return Result(
        what=what,
        rate_hz=(s["cycles"] - c0) / wall if clock == "virtual" else rate,
        cycles=s["cycles"],
        wall_s=wall,
        overruns=s["overrun_events"] if clock == "realtime" else 0,
        lost_frames=s["lost_frames"],
        period_min_us=s["period_min_ns"] / 1e3,
        period_mean_us=s["period_mean_ns"] / 1e3,
        period_max_us=s["period_max_ns"] / 1e3,
        jitter_p50_us=s["jitter_p50_ns"] / 1e3,
        jitter_p99_us=s["jitter_p99_ns"] / 1e3,
        jitter_max_us=s["jitter_max_ns"] / 1e3,
        stop=(
            f"{report['stop']['kind']}: {report['stop']['message']}"
            if report["stop"] and report["stop"]["kind"] != "completed"
            else report["stop"]["kind"]
            if report["stop"]
            else "none"
        ),
    )


@contextmanager
def real_time(cpu: int, fifo: int):
    """The calling thread pinned to ``cpu`` at SCHED_FIFO ``fifo`` (what the engine's ``rt``
    options do for its cycle thread), restored on exit."""
    affinity, policy = os.sched_getaffinity(0), os.sched_getscheduler(0)
    param = os.sched_getparam(0)
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)
        os.sched_setaffinity(0, affinity)


class SoemMaster:
    """pysoem at OP on the served arm, drives enabled in CSP, holding their positions."""

    def __init__(self, iface: str) -> None:
        import pysoem

        self.pysoem = pysoem
        self.m = pysoem.Master()
        self.m.open(iface)
        if self.m.config_init() != 8:
            sys.exit("bench_rate: pysoem did not find the 8 SubDevices")
        self.m.config_map()
        self.m.state_check(pysoem.SAFEOP_STATE, 50_000)
        self.drives, self.sensor = self.m.slaves[:7], self.m.slaves[7]
        self.m.send_processdata()
        self.m.receive_processdata(100_000)
        # Hold where the joints are (read from a cycle's inputs, before any target is sent).
        self.hold = [struct.unpack_from("<i", bytes(s.input), 2)[0] for s in self.drives]
        self.m.state = pysoem.OP_STATE
        self.m.write_state()
        for _ in range(1000):
            self.exchange(0x06, 100_000)
            if self.m.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE:
                break
        for word in (0x06,) * 10 + (0x07,) * 10 + (0x0F,) * 10:
            self.exchange(word, 100_000)

    def exchange(self, controlword: int, timeout_us: int) -> tuple[bool, int]:
        """One cycle's process data: outputs encoded, sent, received, inputs decoded; whether
        the working counter was the expected one, and when the reply was in (CLOCK_MONOTONIC ns).

        SOEM's own time-out is not a bound: its receive loop sleeps in ``recv`` with a 1 µs
        ``SO_RCVTIMEO``, which the kernel rounds up to a scheduler tick, so a reply up to a tick
        late is taken and counted good. The caller judges the reply's time itself."""
        for drive, target in zip(self.drives, self.hold, strict=True):
            drive.output = struct.pack("<Hib", controlword, target, CSP)
        self.m.send_processdata()
        ok = self.m.receive_processdata(timeout_us) == self.m.expected_wkc
        replied = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        self.status = [struct.unpack_from("<Hi", bytes(d.input), 0) for d in self.drives]
        self.wrench = struct.unpack_from("<6i", bytes(self.sensor.input), 0)
        return ok, replied

    def close(self) -> None:
        # Drives disabled (controlword 0: disable voltage) before INIT, as the engine leaves them.
        for _ in range(20):
            self.exchange(0x00, 100_000)
        self.m.state = self.pysoem.INIT_STATE
        self.m.write_state()
        self.m.close()


def _percentile(sorted_values: list[int], q: float) -> float:
    return float(sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))])


def soem(master: SoemMaster, rate: float | None, duration: float) -> Result:
    """The pysoem loop at ``rate`` (absolute deadlines on CLOCK_MONOTONIC), or free-running."""
    clock = time.CLOCK_MONOTONIC
    period = int(1e9 / rate) if rate else 0
    # Reply time-out: ¾ period, as the engine's on a network card (free-running: SOEM's 2 ms).
    # A reply counts as lost by the engine's rule: not in by ¾ of the period after the cycle's
    # deadline (SOEM itself takes replies up to a scheduler tick late, see exchange).
    timeout_us = max(period * 3 // 4000, 1) if rate else 2000
    jitters, wakes = [], []
    overruns = lost = late = cycles = 0
    start = time.clock_gettime_ns(clock)
    deadline, end = start + period, start + int(duration * 1e9)
    while True:
        if period:
            now = time.clock_gettime_ns(clock)
            if now < deadline:
                time.sleep((deadline - now) / 1e9)
            wake = time.clock_gettime_ns(clock)
            jitters.append(abs(wake - deadline))
            missed = (wake - deadline) // period
            if missed > 0:
                overruns += 1
                deadline += missed * period
        else:
            wake = time.clock_gettime_ns(clock)
        wakes.append(wake)
        if wake >= end:
            break
        ok, replied = master.exchange(0x0F, timeout_us)
        if period and ok and replied > deadline + period * 3 // 4:
            late += 1
        if not ok or (period and replied > deadline + period * 3 // 4):
            lost += 1
        cycles += 1
        deadline += period
    wall = (wakes[-1] - start) / 1e9
    periods = sorted(b - a for a, b in itertools.pairwise(wakes)) or [0]
    jitters.sort()
    return Result(
        what="pysoem, veth",
        rate_hz=rate if rate else cycles / wall,
        cycles=cycles,
        wall_s=wall,
        overruns=overruns,
        lost_frames=lost,
        period_min_us=periods[0] / 1e3,
        period_mean_us=sum(periods) / len(periods) / 1e3,
        period_max_us=periods[-1] / 1e3,
        jitter_p50_us=_percentile(jitters, 0.5) / 1e3 if jitters else 0.0,
        jitter_p99_us=_percentile(jitters, 0.99) / 1e3 if jitters else 0.0,
        jitter_max_us=jitters[-1] / 1e3 if jitters else 0.0,
        stop=f"completed; {late} of the lost came late (SOEM counted them good)"
        if late
        else "completed",
    )


def soem_run(host: str, rate: float | None, duration: float, cpu: int, fifo: int) -> Result:
    """pysoem brought up on ``host``, one measurement, the bus back to INIT."""
    master = SoemMaster(host)
    try:
        with real_time(cpu, fifo):
            return soem(master, rate, duration)
    finally:
        master.close()


def machine_floor(rate: float, duration: float, cpu: int, fifo: int) -> Result | None:
    """cyclictest (rt-tests), the field's measure of a machine's timer wake-up latency, at the
    master's period, CPU and priority for the same duration: how late a thread that only
    sleeps to absolute deadlines wakes on this machine. An overrun is counted as the engine
    counts one, once per late wake-up event (cyclictest does not skip deadlines: after a stall
    it wakes late a few times in a row while catching up). None without cyclictest."""
    period_us = round(1e6 / rate)
    try:
        proc = subprocess.run(
            [
                "cyclictest",
                "-q",
                "-m",
                "-t1",
                f"-a{cpu}",
                f"-p{fifo}",
                f"-i{period_us}",
                f"-D{duration:g}s",
                "-v",
            ],
            capture_output=True,
            text=True,
            check=False,
        )
    except FileNotFoundError:
        return None
    if proc.returncode != 0:
        sys.exit(f"bench_rate: cyclictest failed: {proc.stderr.strip()}")
    # -v: one "thread: cycle: latency (µs)" line per wake-up.
    latencies = [
        int(line.rsplit(":", 1)[1]) for line in proc.stdout.splitlines() if line.count(":") == 2
    ]
    if not latencies:
        sys.exit(f"bench_rate: cyclictest printed no samples: {proc.stdout[:200]!r}")
    events = sum(
        1
        for prev, cur in zip([0, *latencies], latencies, strict=False)
        if cur >= period_us and prev < period_us
    )
    ordered = sorted(latencies)
    return Result(
        what="cyclictest (the machine)",
        rate_hz=rate,
        cycles=len(latencies),
        wall_s=duration,
        overruns=events,
        lost_frames=0,
        period_min_us=0.0,
        period_mean_us=0.0,
        period_max_us=0.0,
        jitter_p50_us=_percentile(ordered, 0.5),
        jitter_p99_us=_percentile(ordered, 0.99),
        jitter_max_us=float(ordered[-1]),
        stop="completed",
    )


@contextmanager
def wire(iface: str, into: dict[str, dict[str, float]], key: str):
    """dumpcap on ``iface`` for the block; afterwards the cyclic (LRW) frames' turnaround at the
    wire — request seen, reply seen, on the master's end of the veth pair: the emulator and the
    pair, none of the master — as ``into[key] = {frames, p50_us, p99_us}``. Left out without
    dumpcap and tshark (Debian: tshark)."""
    if not (shutil.which("dumpcap") and shutil.which("tshark")):
        yield
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "wire.pcapng")
        cap = subprocess.Popen(
            ["dumpcap", "-q", "-i", iface, "-B", "64", "-w", path],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        # dumpcap says "File: ..." on stderr once it captures.
        assert cap.stderr is not None
        cap.stderr.readline()
        try:
            yield
        finally:
            cap.terminate()
            cap.communicate(timeout=10)
        fields = subprocess.run(
            [
                "tshark",
                "-r",
                path,
                "-Y",
                "ecat",
                "-T",
                "fields",
                "-e",
                "frame.time_epoch",
                "-e",
                "eth.src",
                "-e",
                "ecat.cmd",
                "-e",
                "ecat.idx",
            ],
            capture_output=True,
            text=True,
            check=False,
        ).stdout
    sent: dict[str, float] = {}
    turnaround: list[float] = []
    for line in fields.splitlines():
        parts = line.split("\t")
        if len(parts) < 4 or not parts[2].startswith("0x0c"):
            continue
        t, src, idx = float(parts[0]), parts[1], parts[3].split(",")[0]
        # The first SubDevice sets the locally-administered bit of the source MAC in replies.
        if int(src[:2], 16) & 0x02 == 0:
            sent[idx] = t
        elif idx in sent:
            turnaround.append((t - sent.pop(idx)) * 1e6)
    if turnaround:
        turnaround.sort()
        into[key] = {
            "frames": len(turnaround),
            "p50_us": _percentile(turnaround, 0.5),
            "p99_us": _percentile(turnaround, 0.99),
        }


def _table(results: list[Result]) -> str:
    head = (
        f"{'what':<28}{'rate Hz':>9}{'cycles':>9}{'overrun':>8}{'lost':>6}"
        f"{'period min/mean/max µs':>25}{'jitter p50/p99/max µs':>24}  stop"
    )
    rows = [head, "-" * len(head)]
    for r in results:
        period = f"{r.period_min_us:.0f}/{r.period_mean_us:.1f}/{r.period_max_us:.0f}"
        jitter = f"{r.jitter_p50_us:.0f}/{r.jitter_p99_us:.0f}/{r.jitter_max_us:.0f}"
        rows.append(
            f"{r.what:<28}{r.rate_hz:>9.0f}{r.cycles:>9}{r.overruns:>8}{r.lost_frames:>6}"
            f"{period:>25}{jitter:>24}  {r.stop}"
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=60.0, help="s per measurement (default 60)")
    p.add_argument(
        "--free-duration",
        type=float,
        default=10.0,
        help="s of each free-running measurement (default 10)",
    )
    p.add_argument(
        "--wire-duration",
        type=float,
        default=3.0,
        help="s of each captured run measuring the far end's turnaround (default 3)",
    )
    p.add_argument("--cpu", type=int, default=1, help="CPU of the masters (default 1)")
    p.add_argument("--server-cpu", type=int, default=0, help="CPU of the emulator (default 0)")
    p.add_argument("--fifo", type=int, default=80, help="SCHED_FIFO priority of the masters")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    a = p.parse_args(argv)
    if os.geteuid() != 0:
        sys.exit("bench_rate: needs root (network namespaces, raw sockets, SCHED_FIFO)")
    load = os.getloadavg()
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs; "
        f"{a.duration:g} s per measurement",
        flush=True,
    )
    results: list[Result] = []

    def done(r: Result) -> None:
        results.append(r)
        print(_table([r]).splitlines()[-1], flush=True)

    # The machine's own floor first, at each rate: no master can overrun less than a thread
    # that only sleeps to its deadlines.
    floors = [machine_floor(rate, a.duration, a.cpu, a.fifo) for rate in RATES]
    if None in floors:
        print(
            "bench_rate: cyclictest not found (Debian: apt-get install rt-tests); the "
            "machine's floor is not measured",
            file=sys.stderr,
        )
    for f in floors:
        if f is not None:
            done(f)
    turnaround: dict[str, dict[str, float]] = {}
    with served_line(a.server_cpu, a.fifo - 10) as host:
        # The daemon first: after the pysoem loop a drive of the emulated arm is left in fault,
        # and the engine's safety monitor stops at the first cycle on a faulted drive.
        # The daemon over the same ladder as pysoem, so both sustainable rates are read alike.
        for rate in LADDER:
            done(daemon("daemon, veth", host, "realtime", rate, a.duration, a.cpu, a.fifo))
        done(
            daemon(
                "daemon, veth, free-running", host, "virtual", 8000, a.free_duration, a.cpu, a.fifo
            )
        )
        for rate in LADDER:
            done(soem_run(host, rate, a.duration, a.cpu, a.fifo))
        free = soem_run(host, None, a.free_duration, a.cpu, a.fifo)
        free.what = "pysoem, veth, free-running"
        done(free)
        # The far end's turnaround, captured in runs of their own (a capture takes CPU from
        # the run it watches): the daemon's frames and pysoem's, free-running.
        with wire(host, turnaround, "daemon"):
            captured = {"daemon": daemon("", host, "virtual", 8000, a.wire_duration, a.cpu, a.fifo)}
        with wire(host, turnaround, "pysoem"):
            captured["pysoem"] = soem_run(host, None, a.wire_duration, a.cpu, a.fifo)
        for who, t in turnaround.items():
            t["rate_hz"] = captured[who].rate_hz
    for rate in RATES:
        done(
            daemon(
                "daemon, emulated in-process",
                "emulated",
                "realtime",
                rate,
                a.duration,
                a.cpu,
                a.fifo,
            )
        )
    sustained = [r.rate_hz for r in results if r.what == "pysoem, veth" and r.clean]
    pysoem_rate = max(sustained, default=0.0)
    daemon_rate = max(
        (r.rate_hz for r in results if r.what == "daemon, veth" and r.clean), default=0.0
    )
    free = {r.what: r.rate_hz for r in results if "free-running" in r.what}
    summary = {
        "machine_overruns": {
            f"{r.rate_hz:.0f}": r.overruns for r in results if r.what.startswith("cyclictest")
        },
        "load_average": load,
        "duration_s": a.duration,
        "daemon_sustained_hz": daemon_rate,
        "pysoem_sustained_hz": pysoem_rate,
        "sustained_ratio": daemon_rate / pysoem_rate if pysoem_rate else None,
        "daemon_free_hz": free["daemon, veth, free-running"],
        "pysoem_free_hz": free["pysoem, veth, free-running"],
        "free_ratio": free["daemon, veth, free-running"] / free["pysoem, veth, free-running"],
        "wire_turnaround": turnaround,
    }
    if "pysoem" in turnaround:
        # A master with no cost of its own would still wait the far end's turnaround each
        # cycle: the most any master can do over pysoem's free-running loop on this line. Both
        # figures from the same captured run (the host's load moves from minute to minute).
        t = turnaround["pysoem"]
        summary["ratio_bound"] = 1e6 / t["rate_hz"] / t["p50_us"]
    print()
    print(_table(results))
    print()
    ratio = f"{summary['sustained_ratio']:.1f}×" if summary["sustained_ratio"] else "n/a"
    print(
        f"sustained without overrun or loss over veth: daemon {daemon_rate:.0f} Hz, pysoem "
        f"{pysoem_rate:.0f} Hz ({ratio}); free-running exchange: daemon "
        f"{summary['daemon_free_hz']:.0f}/s, pysoem {summary['pysoem_free_hz']:.0f}/s "
        f"({summary['free_ratio']:.1f}×)"
    )
    for who, t in turnaround.items():
        print(
            f"turnaround at the wire while {who} ran free ({t['rate_hz']:.0f}/s): p50 "
            f"{t['p50_us']:.1f} µs, p99 {t['p99_us']:.1f} µs over {t['frames']:.0f} frames"
        )
    if "ratio_bound" in summary:
        print(
            f"bound on any master's free-running rate over pysoem's on this line: "
            f"{summary['ratio_bound']:.1f}× (pysoem's cycle / the far end's turnaround, same "
            "captured run)"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": summary, "results": [asdict(r) for r in results]}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
