"""A synthetic flight log made by the real writer from real pymavlink-built frames.

Shared by the log and replay tests (import ``make_flight_log``); it also holds
a test of its own that the generator logs what it claims.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from fomav.control.base import Command, Reference, VehicleState
from fomav.log import FlightLog
from mavshared.codec import Encoder

PARAMS = {  # name -> (value, MAV_PARAM_TYPE)
    "MIS_TAKEOFF_ALT": (2.5, mav.MAV_PARAM_TYPE_REAL32),
    "MPC_XY_VEL_MAX": (12.0, mav.MAV_PARAM_TYPE_REAL32),
    "SYS_AUTOSTART": (10016, mav.MAV_PARAM_TYPE_INT32),
    "COM_RC_IN_MODE": (1, mav.MAV_PARAM_TYPE_INT32),
}


@dataclass
class Made:
    """What :func:`make_flight_log` wrote, for the tests to compare with."""

    path: Path
    gcs_frames: list[tuple[int, bytes]] = field(default_factory=list)
    sim_in: list[tuple[int, bytes]] = field(default_factory=list)
    sim_out: list[tuple[int, bytes]] = field(default_factory=list)
    steps: int = 0


def make_flight_log(path: Path, seconds: float = 2.0, rate_hz: float = 100.0,
                    gcs_rate_hz: float = 20.0, **writer_kw) -> Made:
    """A hover-and-circle flight: sim-link frames every step, GCS telemetry, internals."""
    made = Made(Path(path))
    fc = mav.MAVLink(None, srcSystem=1, srcComponent=1)  # pymavlink packs the GCS frames
    sim = Encoder(1, 25)
    fce = Encoder(1, 1)
    dt_ns = int(1e9 / rate_hz)
    gcs_every = max(1, int(rate_hz / gcs_rate_hz))
    hb_every = int(rate_hz)
    n = int(seconds * rate_hz)
    meta = {"scenario": {"name": "synthetic", "file": "none.yaml"},
            "vehicle": {"mass": "0.486"}}
    with FlightLog(path, metadata=meta, command_line=["fomav", "test"], **writer_kw) as log:
        for name, (value, typ) in PARAMS.items():
            log.param(0, name, value, typ)
        log.event("info", "armed", 0)
        for k in range(n):
            t_ns = k * dt_ns
            t = t_ns / 1e9
            x, y, z = math.cos(t), math.sin(t), 1.0 + 0.1 * t
            usec = t_ns // 1000
            sensor = sim.hil_sensor(usec, 0.0, 0.0, -9.81, 0.0, 0.0, 0.1, 0.2, 0.0, 0.4,
                                    1013.0, 0.0, z, 20.0, 0x1FFF, 0)
            truth = sim.hil_state_quaternion(usec, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.1,
                                             473977000, 85455000, int(z * 1000), 0, 0, 0, 0,
                                             0, 0, 0, -1000)
            act = fce.hil_actuator_controls(usec, [0.5, 0.5, 0.5, 0.5] + [0.0] * 12, 129, 1)
            log.mavlink("sim", "in", t_ns, sensor)
            log.mavlink("sim", "in", t_ns, truth)
            log.mavlink("sim", "out", t_ns, act)
            made.sim_in += [(t_ns, sensor), (t_ns, truth)]
            made.sim_out.append((t_ns, act))
            st = VehicleState(t, (x, y, z), (-y, x, 0.1), (-x, -y, 0.0), (0.01, -0.01, t * 0.1))
            ref = Reference((x, y, z + 0.01), (-y, x, 0.1), (-x, -y, 0.0), t * 0.1)
            cmd = Command(4.77, (0.001, -0.001, 0.0), (0.0, 0.0, t * 0.1),
                          {"e_x": 0.01, "S_x": 0.02, "sigma_x": 0.001, "U0_x": 0.1, "U1_x": 0.2})
            log.control_step(t_ns, st, ref, cmd)
            log.record("/sim/truth", t_ns, {"pos": (x, y, z), "vel": (-y, x, 0.1),
                                            "euler": (0.0, 0.0, t * 0.1),
                                            "rates": (0.0, 0.0, 0.1)}, "fomav.Truth")
            log.record("/fc/motors", t_ns, {"commands": (0.5, 0.5, 0.5, 0.5),
                                            "saturated": (False,) * 4}, "fomav.Motors")
            log.pose("/pose/truth", t_ns, "world", (x, y, z), (1.0, 0.0, 0.0, 0.0))
            if k % gcs_every == 0:
                frames = []
                if k % hb_every == 0:
                    frames.append(mav.MAVLink_heartbeat_message(
                        mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                        mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED,
                        4 << 16 | 3 << 24, mav.MAV_STATE_ACTIVE, 3).pack(fc))
                    log.location_fix(t_ns, 47.3977, 8.5455, 488.0 + z)
                frames.append(mav.MAVLink_attitude_message(usec // 1000, 0.0, 0.0, t * 0.1,
                                                           0.0, 0.0, 0.1).pack(fc))
                frames.append(mav.MAVLink_local_position_ned_message(
                    usec // 1000, x, -y, -z, 0.0, 0.0, 0.0).pack(fc))
                for f in frames:
                    log.mavlink("gcs", "out", t_ns, f)
                    made.gcs_frames.append((t_ns, f))
        log.event("info", "landed", n * dt_ns)
        made.steps = n
    return made


def test_generator_logs_every_gcs_frame(tmp_path: Path) -> None:
    from fomav.log import open_log

    made = make_flight_log(tmp_path / "f.mcap", seconds=1.0)
    log = open_log(made.path)
    raw = [m for m in log.messages(["/mavlink/gcs/out/raw"])]
    assert len(raw) == len(made.gcs_frames) > 20
    assert log.complete
