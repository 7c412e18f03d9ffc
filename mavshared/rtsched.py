"""How both ends of the sim link ask Linux for an on-time real-time loop.

The flight controller and the simulator each run a fixed-rate loop in real
time. Two kernel settings decide whether they wake up on time on a shared
machine (docs/sitl.md, "Real time"):

* the timer slack: 50 µs by default, added to every timed wait;
* the scheduling class: at normal priority any other process on the core can
  delay a wake-up by a scheduler slice (ms), which at 500 Hz is a missed
  deadline. PX4 on Linux runs its tasks ``SCHED_FIFO`` when it may, and so do we
  (``--rt-priority``, 0 = normal). Both loops block most of each period, and the
  kernel's real-time throttling keeps a runaway loop from owning a core.
"""

from __future__ import annotations

import ctypes
import os
import sys

PR_SET_TIMERSLACK = 29
TIMER_SLACK_NS = 1000  # 1 µs instead of the default 50 µs
DEFAULT_RT_PRIORITY = 10  # SCHED_FIFO priority of the real-time loops (1..99)


def precise_timers() -> bool:
    """Set this thread's timer slack to 1 µs (Linux); True when it was set."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, TIMER_SLACK_NS,
                                                       0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def realtime_priority(priority: int) -> str:
    """Run this process ``SCHED_FIFO`` at ``priority`` (0: leave it alone); what it got.

    Not permitted (no root or ``CAP_SYS_NICE``, or a zero real-time budget in a
    container) is not an error: the loop runs at normal priority and the
    returned text says so, for the start-up line.
    """
    if priority <= 0:
        return "normal priority"
    if not hasattr(os, "sched_setscheduler"):
        return "normal priority (no SCHED_FIFO on this system)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(min(priority, 99)))
    except OSError as exc:
        return f"normal priority (SCHED_FIFO {priority} not permitted: {exc.strerror})"
    return f"SCHED_FIFO {min(priority, 99)}"


def background_priority(realtime: bool) -> None:
    """For a helper process of a loop (the flight-log writer): never delay the loop.

    In real time ``SCHED_IDLE``: it runs only when a core has nothing else to do
    (a normal-priority writer on the loop's core delayed its wake-ups to ms).
    In lockstep ``SCHED_BATCH``: throughput, no wake-up preemption, but a fair
    share, because there the loops hand off rather than idle.
    """
    policy = getattr(os, "SCHED_IDLE" if realtime else "SCHED_BATCH", None)
    if policy is None:
        return
    try:
        os.sched_setscheduler(0, policy, os.sched_param(0))
    except OSError:
        pass
