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
        self._pending: list[str] = []

    def __enter__(self) -> TerminalControls:
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        return self

    def __exit__(self, et: type | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        if self._saved is not None:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
        sys.stderr.write("\n")

    def __call__(self) -> str | None:
        if not self._pending and select.select([self.fd], [], [], 0)[0]:
            self._pending = parse_keys(os.read(self.fd, 64).decode("latin-1"))
        return self._pending.pop(0) if self._pending else None


def parse_keys(data: str) -> list[str]:
    """Commands in a burst of key bytes (escape sequences are 3 bytes); unknown keys ignored."""
    out = []
    i = 0
    while i < len(data):
        n = 3 if data.startswith("\x1b[", i) else 1
        cmd = _KEYS.get(data[i:i + n])
        if cmd:
            out.append(cmd)
        i += n
    return out


def status_line(t: float, end: float, paused: bool, speed: float) -> None:
    """Show the log clock on one line (carriage return, no newline)."""
    state = "paused " if paused else "playing"
    sys.stderr.write(f"\r  log clock {t:9.3f} s / {end:.3f} s  {speed:g}x  {state}  "
                     "[space pause, arrows seek, q quit] ")
    sys.stderr.flush()
