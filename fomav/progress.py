"""The progress bars of scenario runs and sweeps: one line on stderr, redrawn in place.

`` 40%|████      | 10.0/25.1 s sim [00:01, 33.1x real time]``, as tqdm drew them
(a 10-character bar, at most one redraw per 0.1 s, the line erased at the end),
without importing tqdm: its package loads its CLI and importlib.metadata (email,
zipfile), 0.19 G instructions, 7 % of an in-process run (docs/performance.md).
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

BAR_WIDTH = 10
_EIGHTHS = " ▏▎▍▌▋▊▉"


class ProgressBar:
    """``n`` of ``total`` as ``counts`` (a format of ``n`` and ``total``) with a bar.

    Drawn when made, at most every ``interval`` wall seconds on :meth:`update`, on
    :meth:`set_postfix_str` with ``refresh``; :meth:`close` erases the line.
    """

    def __init__(self, total: float, counts: str, file: TextIO | None = None,
                 interval: float = 0.1) -> None:
        self.total = total
        self.n: float = 0
        self._counts = counts
        self._file = sys.stderr if file is None else file
        self._interval = interval
        self._t0 = time.monotonic()
        self._drawn_at = -math.inf
        self._postfix = ""
        self._width = 0  # of the line on screen
        self._draw()

    def update(self, n: float) -> None:
        self.n += n
        if time.monotonic() - self._drawn_at >= self._interval:
            self._draw()

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        self._postfix = text
        if refresh:
            self._draw()

    def close(self) -> None:
        if self._width:
            self._file.write("\r" + " " * self._width + "\r")
            self._file.flush()
            self._width = 0

    def line(self) -> str:
        """What the bar shows now."""
        frac = min(max(self.n / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        eighths = int(frac * BAR_WIDTH * 8)
        full, part = divmod(eighths, 8)
        bar = "█" * full + (_EIGHTHS[part] if full < BAR_WIDTH else "")
        postfix = f", {self._postfix}" if self._postfix else ""
        counts = self._counts.format(n=self.n, total=self.total)
        return (f"{frac * 100:3.0f}%|{bar:<{BAR_WIDTH}}| {counts} "
                f"[{_clock(time.monotonic() - self._t0)}{postfix}]")

    def _draw(self) -> None:
        text = self.line()
        self._file.write("\r" + text + " " * max(0, self._width - len(text)))
        self._file.flush()
        self._width = max(self._width, len(text))
        self._drawn_at = time.monotonic()


def _clock(seconds: float) -> str:
    """``MM:SS`` (``H:MM:SS`` from an hour on), as tqdm shows elapsed time."""
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def progress_bar(total: float, counts: str, enabled: bool = True) -> ProgressBar | None:
    """A :class:`ProgressBar` on stderr, or None when not ``enabled`` (``--no-progress``)."""
    return ProgressBar(total, counts) if enabled else None
