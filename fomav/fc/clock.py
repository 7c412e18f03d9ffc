"""The real-time clock of the flight controller: a fixed-rate schedule with no drift.

Release ``k`` is at ``t0 + k·period`` on the monotonic clock, computed from
the start time, never from the last wake-up, so lateness does not accumulate.
Waiting is split as ARCHITECTURE.md's measurements suggest: block (in the
caller's ``wait`` function, which also services the link) until ``spin_s``
before the release, then spin the remaining few hundred microseconds, because
a blocked process on these VMs wakes up to ~2 ms late now and then.

Per step it records the start lateness (wake-up jitter: start − release) and
counts a deadline miss when a step finishes after the next release; a step that
starts more than a whole period late skips the releases it missed (counted as
misses) instead of bursting to catch up.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


class RealtimeClock:
    """Fixed-rate release times with lateness and deadline-miss accounting."""

    def __init__(self, period: float, spin_s: float = 0.0007,
                 now: Callable[[], float] = time.perf_counter):
        if period <= 0:
            raise ValueError(f"period must be > 0, got {period}")
        self.period = period
        self.spin_s = spin_s
        self.now = now
        self.t0 = now()
        self.k = 0
        self.misses = 0
        self.skipped = 0
        self.lateness: list[float] = []
        self._started = 0.0

    def release(self, k: int | None = None) -> float:
        """Monotonic time of release ``k`` (default: the next one)."""
        return self.t0 + (self.k if k is None else k) * self.period

    def wait(self, block: Callable[[float], None]) -> float:
        """Wait for the next release; ``block(seconds)`` may sleep or poll a socket.

        Returns the lateness of the start (s). ``block`` is called repeatedly
        while more than ``spin_s`` remains, then the last stretch is spun.
        """
        release = self.release()
        now = self.now
        t = now()
        while release - t > self.spin_s:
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
        self._started = t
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
