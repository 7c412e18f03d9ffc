"""Helpers shared by several test files (no tests here)."""

from __future__ import annotations

import socket
from pathlib import Path


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (bound, read, released)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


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
