"""``iaac sim --fifo 50 --cpu 1``: the emulator's serving thread real-time, and still serving SOEM.

``iaac sim`` serves the arm on one end of a veth pair inside a network namespace with its serving
thread at SCHED_FIFO priority 50, pinned to CPU 1, the process's memory locked; the test reads
the thread's policy, priority and affinity back from the kernel (``/proc/PID/task/TID/stat``,
``os.sched_getaffinity``), then pysoem (SOEM) opens the other end, finds the eight SubDevices,
reads the PDO mapping by CoE and brings the line to SAFE-OP and OP with the expected working
counter. Needs root and at least two CPUs; skipped only outside CI.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from netns import namespaced_veth, served_arm, soem_into_op, unavailable

pysoem = pytest.importorskip("pysoem")

PRIORITY, CPU = 50, 1
SCHED_FIFO = 1  # the policy number in /proc/PID/task/TID/stat (sched(7))


def _threads(pid: int) -> dict[str, int]:
    """Thread name → thread id of process ``pid``."""
    tasks = Path(f"/proc/{pid}/task")
    return {(t / "comm").read_text().strip(): int(t.name) for t in tasks.iterdir()}


def _policy_and_priority(pid: int, tid: int) -> tuple[int, int]:
    """(policy, rt_priority) of a thread: fields 41 and 40 of its stat (proc(5))."""
    stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
    after_name = stat.rsplit(")", 1)[1].split()  # field 3 onward; the name may hold spaces
    return int(after_name[41 - 3]), int(after_name[40 - 3])


@pytest.fixture
def served():
    """``iaac sim --iface PEER --fifo 50 --cpu 1`` in a namespace: (host end, process)."""
    if os.cpu_count() is None or CPU not in os.sched_getaffinity(0):
        unavailable(f"CPU {CPU} is not available to this process")
    with (
        namespaced_veth("ecrt", "ert", "ers") as (ns, host, peer),
        served_arm(ns, peer, "--fifo", str(PRIORITY), "--cpu", str(CPU)) as proc,
    ):
        yield host, proc


def test_the_serving_thread_runs_sched_fifo_on_its_cpu_and_serves_soem(served):
    host, proc = served
    # `ip netns exec` execs the command: the Popen's pid is the Python process.
    tid = _threads(proc.pid)["ecat-sim"]
    assert _policy_and_priority(proc.pid, tid) == (SCHED_FIFO, PRIORITY)
    assert os.sched_getscheduler(tid) == os.SCHED_FIFO
    assert os.sched_getparam(tid).sched_priority == PRIORITY
    assert os.sched_getaffinity(tid) == {CPU}
    # Only the serving thread: the interpreter's own stays where it was.
    assert _policy_and_priority(proc.pid, proc.pid) == (0, 0)
    status = Path(f"/proc/{proc.pid}/status").read_text()
    locked_kib = int(next(ln for ln in status.splitlines() if ln.startswith("VmLck:")).split()[1])
    assert locked_kib > 0, "mlockall locked the process's memory"

    m = pysoem.Master()
    m.open(host)
    try:
        assert m.config_init() == 8
        assert m.config_map() == 7 * (7 + 15) + 28
        soem_into_op(m, pysoem)
        wkcs = []
        for _ in range(1000):
            m.send_processdata()
            wkcs.append(m.receive_processdata(100_000))
        assert wkcs == [m.expected_wkc] * 1000
        m.state = pysoem.INIT_STATE
        m.write_state()
    finally:
        m.close()
    assert _policy_and_priority(proc.pid, tid) == (SCHED_FIFO, PRIORITY), "for the whole run"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "0 malformed, 0 lost" in err, err
