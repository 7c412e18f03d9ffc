"""Shared by the GCS/commander/mission/client tests: a SITL pair with its links on free ports.

(No tests here; the ``test_gcs`` prefix keeps it beside the GCS tests it serves.)
"""

from __future__ import annotations

import contextlib
import math
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav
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
         ideal_sensors: bool = False, fc_record: Path | None = None,
         log: Path | None = None) -> Iterator[Sitl]:
    """A running pair (no scenario: landed at home, ground on) with GCS + offboard links;
    ``fc_record``: the FC's per-step record (``fomav fc --record``), written at the stop;
    ``log``: the FC's MCAP flight log (none by default)."""
    g, o = free_port(), free_port()
    extra = ["--gcs", f"127.0.0.1:{g}", "--offboard", f"127.0.0.1:{o}", *(fc_extra or [])]
    cfg = PairConfig(scenario=None, realtime=realtime, rate=rate, echo=False,
                     ideal_sensors=ideal_sensors, fc_extra=extra, start_timeout=30.0,
                     fc_record=fc_record, log=log)
    pair = Pair(cfg)
    pair.start()
    try:
        yield Sitl(pair, g, o, extra)
    finally:
        pair.stop()


def connect(port: int, **kw: Any) -> Any:
    """A pymavlink GCS listening where the autopilot sends (as QGC/MAVProxy do).

    With a 4 MB receive buffer: in lockstep the telemetry comes at the pair's speed
    (~10x real time), and a test busy sending for a moment must not lose a
    STATUSTEXT to the default ~200-datagram buffer.
    """
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                   source_component=190, **kw)
    m.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    return m


def wait(m: Any, kind: str | list[str], timeout: float = 10.0, cond: Any = None) -> Any:
    """The next message of ``kind`` (satisfying ``cond``) within ``timeout`` wall seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = m.recv_match(type=kind, blocking=True, timeout=max(0.01, end - time.monotonic()))
        if msg is not None and (cond is None or cond(msg)):
            return msg
    raise AssertionError(f"no {kind} within {timeout} s")


def until(fn: Any, timeout: float, what: str, period: float = 0.1) -> Any:
    """``fn()``'s first true value, polled every ``period`` wall seconds (a client's state:
    MAVSDK telemetry); AssertionError naming ``what`` after ``timeout``."""
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = fn()
        if last:
            return last
        time.sleep(period)
    raise AssertionError(f"{what} within {timeout} s (last {last!r})")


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


def set_param(m: Any, name: str, value: float, int32: bool = False) -> None:
    """PARAM_SET by name (an INT32 byte-wise, as PX4 encodes it) and wait for the echo."""
    from fomav.params.store import int_to_wire

    wire = int_to_wire(int(value)) if int32 else value
    m.mav.param_set_send(1, 1, name.encode(), wire,
                         mav.MAV_PARAM_TYPE_INT32 if int32 else mav.MAV_PARAM_TYPE_REAL32)
    wait(m, "PARAM_VALUE", cond=lambda p: p.param_id == name)


def wait_prearm(m: Any) -> None:
    """Until SYS_STATUS says the pre-arm checks pass (estimator converged, sensors up)."""
    wait(m, "SYS_STATUS", 30, lambda st: st.onboard_control_sensors_health
         & mav.MAV_SYS_STATUS_PREARM_CHECK)


def arm_and_take_off(m: Any, altitude: float = 1.5) -> None:
    """Pre-arm, MIS_TAKEOFF_ALT, arm, NAV_TAKEOFF (altitude NaN: the parameter's), accepted."""
    wait_prearm(m)
    set_param(m, "MIS_TAKEOFF_ALT", altitude)
    assert command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    nan = float("nan")
    assert command(m, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == \
        mav.MAV_RESULT_ACCEPTED


def ready_commander() -> Any:
    """A Commander alone (no processes) with FORITSM's parameters, healthy, at t = 0."""
    from fomav.commander.commander import Commander
    from fomav.control import controller_class, resolve_gains
    from fomav.control.base import VehicleState
    from fomav.mission.plan import Geo
    from fomav.params.table import build_store, builtin_trees

    store = build_store(builtin_trees("foritsm", resolve_gains(controller_class("foritsm"),
                                                               None)), 500.0)
    c = Commander(store, Geo(*HOME), hover_thrust=4.76, thrust_max=14.3)
    h = c.health
    h.estimator_ready = h.sensors_ok = h.gps_ok = True
    c.update(-5.0, VehicleState(t=-5.0))
    c.update(0.0, VehicleState(t=0.0))
    return c
