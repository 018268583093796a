"""The Python master of the rate benchmark: pysoem (SOEM) at OP on the served arm, the drives
enabled in CSP, and the daemon's control cycle in Python (``python_cycle``) run in a loop that
sleeps to absolute deadlines like the engine, skipping the deadlines it missed like the engine."""

from __future__ import annotations

import struct
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from python_cycle import CSP, PythonCycle
from rate_result import Result, quantiles_us

COUNTS_PER_RAD = 2**19 / (2 * np.pi)


class SoemMaster:
    """pysoem at OP on the served arm, the drives enabled in CSP, holding their positions."""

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
            self._enable(0x06)
            if self.m.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE:
                break
        for word in (0x06,) * 10 + (0x07,) * 10 + (0x0F,) * 10:
            self._enable(word)

    def _enable(self, controlword: int) -> None:
        for drive, target in zip(self.drives, self.hold, strict=True):
            drive.output = struct.pack("<Hib", controlword, target, CSP)
        self.m.send_processdata()
        self.m.receive_processdata(100_000)

    def exchange(self, outputs: list[bytes], timeout_us: int) -> tuple[bool, int]:
        """Sends ``outputs``, takes the reply: whether the working counter was the expected one,
        and when the reply was in (CLOCK_MONOTONIC ns). SOEM's own time-out is not a bound (its
        receive sleeps in ``recv`` with a 1 µs ``SO_RCVTIMEO``, which the kernel rounds up to a
        tick), so the caller judges the reply's time itself."""
        for drive, out in zip(self.drives, outputs, strict=True):
            drive.output = out
        self.m.send_processdata()
        ok = self.m.receive_processdata(timeout_us) == self.m.expected_wkc
        return ok, time.clock_gettime_ns(time.CLOCK_MONOTONIC)

    def close(self) -> None:
        # Drives disabled (controlword 0: disable voltage) before INIT, as the engine leaves them.
        for _ in range(20):
            self._enable(0x00)
        self.m.state = self.pysoem.INIT_STATE
        self.m.write_state()
        self.m.close()


def python_loop(master: SoemMaster, rate: float, duration: float) -> Result:
    """The Python cycle on pysoem at ``rate`` for ``duration`` s."""
    cycle = PythonCycle(rate, COUNTS_PER_RAD)
    cycle.start(master.hold)
    clock = time.CLOCK_MONOTONIC
    period = int(1e9 / rate)
    n = int(duration * rate) + 1
    jitter, work, busy = (np.zeros(n, np.int64) for _ in range(3))
    overruns = lost = cycles = 0
    outputs = [struct.pack("<Hib", 0x0F, t, CSP) for t in master.hold]
    deadline = time.clock_gettime_ns(clock) + period
    while cycles < n:
        now = time.clock_gettime_ns(clock)
        if now < deadline:
            time.sleep((deadline - now) / 1e9)
        wake = time.clock_gettime_ns(clock)
        missed = (wake - deadline) // period
        if missed > 0:
            overruns += 1
        jitter[cycles] = wake - deadline
        # A reply counts as lost by the engine's rule: not in by ¾ of the period after the
        # cycle's deadline.
        ok, replied = master.exchange(outputs, max(period * 3 // 4000, 1))
        ok = ok and replied <= deadline + period * 3 // 4
        lost += not ok
        outputs = cycle.step(
            [bytes(d.input) for d in master.drives], bytes(master.sensor.input), ok
        )
        done = time.clock_gettime_ns(clock)
        work[cycles], busy[cycles] = done - replied, done - wake
        cycles += 1
        deadline += period * (1 + max(missed, 0))
    p50, p99, _, top = quantiles_us(np.abs(jitter))
    w50, w99, w999, wmax = quantiles_us(work)
    return Result(
        what="Python cycle on pysoem, veth",
        rate_hz=rate,
        cycles=cycles,
        overruns=overruns,
        lost_frames=lost,
        jitter_p50_us=p50,
        jitter_p99_us=p99,
        jitter_max_us=top,
        work_p50_us=w50,
        work_p99_us=w99,
        work_p999_us=w999,
        work_max_us=wmax,
        busy_p99_us=quantiles_us(busy)[1],
        stop=f"completed, {cycle.faults} cycles held by its safety checks"
        if cycle.faults
        else "completed",
    )


@contextmanager
def soem_master(iface: str) -> Iterator[SoemMaster]:
    master = SoemMaster(iface)
    try:
        yield master
    finally:
        master.close()
