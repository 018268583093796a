"""CPU priority of the CAN threads (the Notifier's, the emulated sensor's).

A sample's age in the cycle is, mostly, how long these Python threads wait for a CPU: on a busy
machine a thread at the default priority waits behind every other runnable task. On Linux a
thread is a task with its own nice value, so :func:`favour_this_thread` lowers the calling
thread's to :data:`NICE` — allowed to root or with CAP_SYS_NICE; elsewhere it is left as it is.
Not a real-time policy: a SCHED_FIFO Python thread waiting for the GIL could starve the thread
that holds it.
"""

from __future__ import annotations

import os
import threading

__all__ = ["NICE", "favour_this_thread"]

#: The nice value of the CAN threads (the default is 0; lower runs first).
NICE = -10


def favour_this_thread(nice: int = NICE) -> bool:
    """Lower the calling thread's nice value; whether it could."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    except (OSError, AttributeError):  # not permitted, or not Linux
        return False
    return True
