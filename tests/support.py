"""Helpers shared by several test files (no tests here)."""

from __future__ import annotations

import os
import re
import select
import signal
import socket
import subprocess
import time
from pathlib import Path


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bound, read, released)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


# the progress bar of `fomav scenario run` (SITL and in-process): "... 2.5/120.0 s sim ..."
SIM_PROGRESS = re.compile(rb"(\d+\.\d+)/\d+\.\d+ s sim")


def wait_sim_progress(proc: subprocess.Popen, seconds: float, timeout: float = 60.0) -> str:
    """Read ``proc``'s stderr until its progress bar shows ``seconds`` of sim time flown.

    Returns what was read (the caller adds it to the rest of stderr). Raises when the
    process ends or ``timeout`` wall seconds pass first.
    """
    fd = proc.stderr.fileno()  # type: ignore[union-attr]
    got = b""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if select.select([fd], [], [], 0.1)[0]:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            got += chunk
            flown = [float(m) for m in SIM_PROGRESS.findall(got[-4096:])]
            if flown and max(flown) >= seconds:
                return got.decode(errors="replace")
    raise AssertionError(f"no {seconds:g} s of sim time flown within {timeout:g} s: "
                         f"{got.decode(errors='replace')[-500:]!r}")


def default_sigint() -> None:
    """``preexec_fn`` for a child that a test stops with SIGINT, as Ctrl-C does.

    A shell without job control starts background jobs with SIGINT ignored, children
    inherit that, and Python then installs no KeyboardInterrupt handler: the child would
    never see the test's SIGINT.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / "scenarios" / "vehicles" / "paper-quad.yaml"
# A 1.5 s helix from 0.9 m off: every controller flies it, fast, in process or in the pair.
SHORT = f"""\
name: short
duration: 1.5
vehicle: {VEHICLE}
initial_state: {{position: [0.9, 0.1, 0.9]}}
reference: {{type: helix, radius: 1, omega: 0.5, z0: 1, climb: 0.1,
            yaw: {{amplitude: 0.5, omega: 0.5}}}}
criteria: {{max_position_rms: 10.0}}
"""
