"""Shared by the GCS/commander/mission/client tests: a SITL pair with its links on free ports.

(No tests here; the name keeps it in the GCS engineer's test files.)
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from pymavlink import mavutil
from support import free_port

from fomav.scenario.sitl_runner import Pair, PairConfig
from mavshared.units import MapProjection

HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's, the FC's default
PROJ = MapProjection(HOME[0], HOME[1])


@dataclass
class Sitl:
    pair: Pair
    gcs_port: int
    offboard_port: int
    extra: list[str] = field(default_factory=list)

    def fc_output(self) -> str:
        fc = self.pair.fc
        return "\n".join(fc.lines + fc.err_lines) if fc is not None else ""


@contextlib.contextmanager
def sitl(realtime: bool = False, rate: int | None = None, fc_extra: list[str] | None = None,
         ideal_sensors: bool = False) -> Iterator[Sitl]:
    """A running pair (no scenario: landed at home, ground on) with GCS + offboard links."""
    g, o = free_port(), free_port()
    extra = ["--gcs", f"127.0.0.1:{g}", "--offboard", f"127.0.0.1:{o}", *(fc_extra or [])]
    cfg = PairConfig(scenario=None, realtime=realtime, rate=rate, echo=False,
                     ideal_sensors=ideal_sensors, fc_extra=extra, start_timeout=30.0)
    pair = Pair(cfg)
    pair.start()
    try:
        yield Sitl(pair, g, o, extra)
    finally:
        pair.stop()


def connect(port: int, **kw: Any) -> Any:
    """A pymavlink GCS listening where the autopilot sends (as QGC/MAVProxy do)."""
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190, **kw)


def wait(m: Any, kind: str | list[str], timeout: float = 10.0, cond: Any = None) -> Any:
    """The next message of ``kind`` (satisfying ``cond``) within ``timeout`` wall seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = m.recv_match(type=kind, blocking=True, timeout=max(0.01, end - time.monotonic()))
        if msg is not None and (cond is None or cond(msg)):
            return msg
    raise AssertionError(f"no {kind} within {timeout} s")


def command(m: Any, cmd: int, *params: float, timeout: float = 5.0) -> int:
    """COMMAND_LONG to the autopilot; the result of its COMMAND_ACK."""
    p = [*params, *([0.0] * (7 - len(params)))]
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    return wait(m, "COMMAND_ACK", timeout, lambda a: a.command == cmd).result


def latlon(north: float, east: float) -> tuple[float, float]:
    return PROJ.reproject(north, east)


def ned(msg: Any) -> tuple[float, float, float]:
    return (msg.x, msg.y, msg.z)


def dist(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return math.dist(a, b)
