"""The real-time clock of the flight controller: a fixed-rate schedule with no drift.

Release ``k`` is at ``t0 + k·period`` on the monotonic clock, computed from
the start time, never from the last wake-up, so lateness does not accumulate.
Waiting is split as the measurements in docs/architecture.md suggest: block (in the
caller's ``wait`` function, which also services the link) until ``spin_s``
before the release, then spin the remaining few hundred microseconds, because
a blocked process on these VMs wakes up to ~2 ms late now and then.

Per step it records the start lateness (wake-up jitter: start − release) and
counts a deadline miss when a step finishes after the next release; a step that
starts more than a whole period late skips the releases it missed (counted as
misses) instead of bursting to catch up.

Three things made steps late or long now and then (docs/fc.md, "Clock"); two
are handled here:

* ``select.poll`` (and socket timeouts) round a timeout *up* to whole
  milliseconds, so a 1.1 ms block slept 2 ms and the spin started after the
  release: :func:`wait_readable` waits with ``select.select`` (µs timeout), and
  ``mavshared.rtsched.precise_timers`` (shared with the sim) drops the kernel's
  50 µs timer slack;
* Python's cyclic GC ran inside steps, and a generation-2 pass over the
  start-up heap took 25-40 ms (a dozen missed releases): the heap is frozen
  after start-up (:mod:`mavshared.heap`), and :class:`SlackGc` runs the young
  collections in the clock's slack (its ``idle`` hook) instead of wherever an
  allocation tips the threshold.
"""

from __future__ import annotations

import gc
import select
import time
from array import array
from collections.abc import Callable
from typing import Any

import numpy as np

GC_MIN_SLACK_S = 0.0004  # run a due collection only with this much time left before the spin
GC_OVERDUE = 4  # ... or anyway once this many thresholds of allocations are pending


def wait_readable(sock: Any, seconds: float) -> bool:
    """Block until ``sock`` is readable or ``seconds`` passed (µs resolution, unlike poll)."""
    if seconds <= 0.0:
        return False
    try:
        return bool(select.select((sock,), (), (), seconds)[0])
    except InterruptedError:
        return False


class SlackGc:
    """Python's young-generation collections moved into the clock's slack time.

    As a context manager it disables the automatic GC (restored on exit); called
    with the slack left before the clock's spin, it runs the collection that is
    due — the generation CPython would pick from the same counters and
    thresholds — when the slack is at least :data:`GC_MIN_SLACK_S`, or anyway
    once :data:`GC_OVERDUE` thresholds of allocations are pending (a loop with
    no slack must not grow without bound). Returns True when it collected, so
    the clock re-reads the time.
    """

    def __init__(self, min_slack_s: float = GC_MIN_SLACK_S):
        self.min_slack_s = min_slack_s
        self.collections = [0, 0, 0]
        self._enabled = False

    def __enter__(self) -> SlackGc:
        self._enabled = gc.isenabled()
        gc.disable()
        return self

    def __exit__(self, *_exc: object) -> None:
        if self._enabled:
            gc.enable()

    def __call__(self, slack_s: float) -> bool:
        c0, c1, c2 = gc.get_count()
        t0, t1, t2 = gc.get_threshold()
        if t0 <= 0 or c0 < t0 or (slack_s < self.min_slack_s and c0 < GC_OVERDUE * t0):
            return False
        gen = 2 if c2 >= t2 and c1 >= t1 else 1 if c1 >= t1 else 0
        gc.collect(gen)
        self.collections[gen] += 1
        return True


class RealtimeClock:
    """Fixed-rate release times with lateness and deadline-miss accounting."""

    def __init__(self, period: float, spin_s: float = 0.0007,
                 now: Callable[[], float] = time.perf_counter,
                 idle: Callable[[float], bool] | None = None):
        if period <= 0:
            raise ValueError(f"period must be > 0, got {period}")
        self.period = period
        self.spin_s = spin_s
        self.now = now
        self.idle = idle  # slack-time work (e.g. SlackGc): idle(seconds before the spin)
        self.t0 = now()
        self.k = 0
        self.misses = 0
        self.skipped = 0
        self.lateness = array("d")  # s, one per step (not a list: the GC walks lists)

    def release(self, k: int | None = None) -> float:
        """Monotonic time of release ``k`` (default: the next one)."""
        return self.t0 + (self.k if k is None else k) * self.period

    def align(self, at: float) -> float:
        """Delay the schedule (once, by less than a period) so releases fall on ``at + n·period``.

        Returns the shift (s). The next release moves later, never earlier, so no
        step is squeezed; after it the schedule is again fixed, without drift.
        """
        shift = (at - self.release()) % self.period
        if self.period - shift < 1e-9:  # on the grid but for rounding: not a whole period
            shift = 0.0
        self.t0 += shift
        return shift

    def wait(self, block: Callable[[float], None]) -> float:
        """Wait for the next release; ``block(seconds)`` may sleep or poll a socket.

        Returns the lateness of the start (s). ``block`` is called repeatedly
        while more than ``spin_s`` remains (``idle`` first, if set: when it did
        some work the time is read again), then the last stretch is spun.
        """
        release = self.release()
        now = self.now
        idle = self.idle
        t = now()
        while release - t > self.spin_s:
            if idle is not None and idle(release - t - self.spin_s):
                t = now()
                continue
            block(release - t - self.spin_s)
            t = now()
        while t < release:
            t = now()
        late = t - release
        if late > self.period:  # overran: skip the missed releases, count them
            missed = int(late // self.period)
            self.k += missed
            self.misses += missed
            self.skipped += missed
            late -= missed * self.period
        self.lateness.append(late)
        return late

    def done(self) -> None:
        """Mark the end of step ``k``: a miss when it ends after release ``k + 1``."""
        if self.now() > self.release(self.k + 1):
            self.misses += 1
        self.k += 1

    def summary(self) -> dict[str, float]:
        """Steps, misses, miss ratio and lateness percentiles (µs)."""
        lat = np.asarray(self.lateness) * 1e6
        steps = max(self.k, 1)
        if lat.size == 0:
            lat = np.zeros(1)
        return {
            "steps": float(self.k),
            "misses": float(self.misses),
            "miss_ratio": self.misses / steps,
            "jitter_p50_us": float(np.percentile(lat, 50)),
            "jitter_p99_us": float(np.percentile(lat, 99)),
            "jitter_p999_us": float(np.percentile(lat, 99.9)),
            "jitter_max_us": float(lat.max()),
        }
