"""Keys and a status line for ``fomav replay`` when stdin is a terminal.

Space pauses and resumes, left/right arrows seek 5 s, up/down 30 s, ``q``
quits; the log clock is shown on one status line on stderr.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from types import TracebackType

SEEK_SMALL = 5.0
SEEK_LARGE = 30.0
_KEYS = {
    " ": "pause", "q": "quit", "Q": "quit",
    "\x1b[C": f"seek:{SEEK_SMALL}", "\x1b[D": f"seek:{-SEEK_SMALL}",
    "\x1b[A": f"seek:{SEEK_LARGE}", "\x1b[B": f"seek:{-SEEK_LARGE}",
}


class TerminalControls:
    """Context manager putting the tty in cbreak mode; call it to poll one command."""

    def __init__(self, fd: int | None = None) -> None:
        self.fd = sys.stdin.fileno() if fd is None else fd
        self._saved: list | None = None

    def __enter__(self) -> TerminalControls:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(self, et: type | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
        sys.stderr.write("\n")

    def __call__(self) -> str | None:
        if not select.select([self.fd], [], [], 0)[0]:
            return None
        data = os.read(self.fd, 16).decode("latin-1")
        return _KEYS.get(data) or _KEYS.get(data[:1]) or _KEYS.get(data[:3])


def status_line(t: float, end: float, paused: bool, speed: float) -> None:
    """Show the log clock on one line (carriage return, no newline)."""
    state = "paused " if paused else "playing"
    sys.stderr.write(f"\r  log clock {t:9.3f} s / {end:.3f} s  {speed:g}x  {state}  "
                     "[space pause, arrows seek, q quit] ")
    sys.stderr.flush()
