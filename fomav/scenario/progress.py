"""The progress bar of a flight on stderr, in simulated seconds, shown once the flight
has lasted :data:`DELAY_S` of wall time.

Why the delay: a flight that ends sooner needs no bar (an in-process scenario flies
25 s in ~0.1 s), and the bar's library, tqdm, costs ~35 ms to import, most of it
``importlib.metadata``, which it reads its own version with: a tenth of an in-process
``fomav scenario run``. tqdm's own ``delay`` hides a bar but not its import, so the
bar is made only when it is to be shown.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

DELAY_S = 0.5  # s of wall time before the bar appears


class FlightBar:
    """``advance(t, postfix)`` as the flight goes, :meth:`close` at its end."""

    def __init__(self, total: float, label: str = "") -> None:
        self.total = round(total, 3)
        self.label = label  # after "s sim" (e.g. "(SITL)")
        self._t0 = time.perf_counter()
        self._bar: Any = None

    def advance(self, t: float, postfix: str, refresh: bool = False) -> None:
        """The flight has reached simulated time ``t``; ``postfix`` e.g. its real-time factor."""
        bar = self._bar
        if bar is None:
            if time.perf_counter() - self._t0 < DELAY_S:
                return
            bar = self._bar = _tqdm(self.total, self.label)
        bar.update(round(min(t, self.total) - bar.n, 6))
        bar.set_postfix_str(postfix, refresh=refresh)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _tqdm(total: float, label: str) -> Any:
    from tqdm import tqdm

    # one process, one bar: a thread lock (tqdm's default lock also makes a multiprocessing
    # one, whose imports cost more than the bar)
    tqdm.set_lock(threading.RLock())
    tail = f" {label}" if label else ""
    return tqdm(total=total, unit="s", file=sys.stderr, leave=False,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim" + tail
                           + " [{elapsed}{postfix}]")
