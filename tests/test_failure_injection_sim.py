"""MAV_CMD_INJECT_FAILURE at the simulator: the shared table, and the real ``python -m sim``
applying what the FC forwards with its scenario fault engine (a test controller on UDP).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from test_sim_process import HOVER, controller, start_sim  # noqa: F401

from mavshared import codec
from mavshared import failure as fl

GPS, GYRO, BARO, MOTOR = (mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_UNIT_SENSOR_GYRO,
                          mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_UNIT_SYSTEM_MOTOR)
OK, OFF, STUCK, WRONG = (mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF, mav.FAILURE_TYPE_STUCK,
                         mav.FAILURE_TYPE_WRONG)


# --- the shared table ------------------------------------------------------------------

@pytest.mark.parametrize(("unit", "kind", "result"), [
    (GPS, OFF, fl.ACCEPTED), (GPS, STUCK, fl.ACCEPTED), (GPS, WRONG, fl.ACCEPTED),
    (GPS, OK, fl.ACCEPTED), (GYRO, STUCK, fl.ACCEPTED), (BARO, OFF, fl.ACCEPTED),
    (GYRO, WRONG, fl.UNSUPPORTED), (BARO, mav.FAILURE_TYPE_GARBAGE, fl.UNSUPPORTED),
    (MOTOR, OFF, fl.ACCEPTED), (MOTOR, OK, fl.ACCEPTED), (MOTOR, STUCK, fl.UNSUPPORTED),
    (mav.FAILURE_UNIT_SENSOR_AIRSPEED, OFF, fl.UNSUPPORTED), (77, OFF, fl.UNSUPPORTED),
    (GPS, 99, fl.UNSUPPORTED),
])
def test_catalogue(unit, kind, result) -> None:
    f = fl.decode(unit, kind, 0)
    assert f is not None and fl.check(f) == result


def test_instances_as_px4_addresses_them() -> None:
    def idx(inst: float, count: int) -> list[int]:
        f = fl.decode(MOTOR, OFF, inst)
        assert f is not None
        return list(fl.instances(f, count))

    assert idx(0, 4) == [0, 1, 2, 3]  # 0: every instance
    assert idx(2, 4) == [1]  # motor 2 is controls[1]
    assert idx(5, 4) == [] and idx(16, 4) == [] and idx(17, 4) == []  # accepted, nothing
    assert idx(-1, 4) == []  # PX4's uint8 of -1 is 255
    assert idx(1.4, 4) == [0]  # lroundf
    assert fl.decode(GPS, OFF, math.nan) is None and fl.decode(math.inf, OFF, 0) is None
    assert fl.params_of(fl.decode(MOTOR, OFF, 3)) == (float(MOTOR), float(OFF), 3.0)


# --- the simulator applies what it is sent ----------------------------------------------

def _inject(c, unit: int, kind: int, instance: int = 0, command: int = fl.MAV_CMD_INJECT_FAILURE,
            target: tuple[int, int] = (codec.SIM_SYSID, codec.SIM_COMPID)) -> None:
    msg = mav.MAVLink_command_long_message(*target, command, 0, unit, kind, instance, 0, 0, 0, 0)
    c.sock.sendto(c.enc.encode(msg), c.sim)


def _acks(c) -> list:
    return [m for m in c.msgs if m.get_type() == "COMMAND_ACK"]


def test_gps_off_stuck_ok_and_gyro_off_through_the_sim_process(start_sim,  # noqa: F811
                                                                controller) -> None:  # noqa: F811
    """GPS off: no HIL_GPS; ok: fixes again; stuck: the same fix repeated; gyro off: its
    fields_updated bits clear; each ACKed ACCEPTED with the time it is in force."""
    sim = start_sim("--duration", "2.0", "--ideal-sensors")
    c = controller(sim.port)
    c.hello()

    def after(n: int) -> None:
        if n == 100:
            _inject(c, GPS, OFF)
        elif n == 300:
            _inject(c, GPS, OK)
        elif n == 500:
            _inject(c, GPS, STUCK)
            _inject(c, GYRO, OFF, 1)
        elif n == 700:
            _inject(c, GYRO, OK, 0)
        elif n == 800:
            _inject(c, MOTOR, mav.FAILURE_TYPE_WRONG, 1)  # unsupported: nothing changes
            _inject(c, 77, OFF)
            _inject(c, GPS, OFF, 2)  # a second GPS does not exist: accepted, nothing

    c.fly(lambda _s, _l: [HOVER] * 4, after=after, sim=sim)
    assert sim.wait() == 0
    acks = _acks(c)
    assert [a.result for a in acks] == [fl.ACCEPTED] * 5 + [fl.UNSUPPORTED] * 2 + \
        [fl.ACCEPTED]
    assert all(a.command == fl.MAV_CMD_INJECT_FAILURE for a in acks)
    t_off, t_ok, t_stuck = (acks[i].result_param2 * 1e-3 for i in (0, 1, 2))
    assert 0.19 <= t_off <= 0.21 and 0.59 <= t_ok <= 0.61 and 0.99 <= t_stuck <= 1.01
    gps_t = [m.time_usec * 1e-6 for m in c.of_type("HIL_GPS")]
    assert not [t for t in gps_t if t_off + 1e-9 < t < t_ok]  # off: none
    assert [t for t in gps_t if t_ok <= t < t_stuck]  # ok: back
    stuck = [m for m in c.of_type("HIL_GPS") if m.time_usec * 1e-6 > t_stuck + 0.1]
    assert stuck and len({(m.lat, m.lon, m.alt, m.vn) for m in stuck}) == 1
    gyro_bits = 0b111 << 3
    sens = c.of_type("HIL_SENSOR")
    off = [m for m in sens if acks[4].result_param2 * 1e-3 >
           m.time_usec * 1e-6 > acks[3].result_param2 * 1e-3 + 0.005]
    assert off and all(not m.fields_updated & gyro_bits for m in off)
    later = [m for m in sens if m.time_usec * 1e-6 > acks[4].result_param2 * 1e-3 + 0.005]
    assert later and all(m.fields_updated & gyro_bits for m in later)
    logged = sim.stats()["failures_injected"]
    assert [e["failure"] for e in logged][:2] == ["gps off (instance all)",
                                                   "gps ok (instance all)"]


def test_motor_off_spins_its_rotor_down_and_ok_restores_it(start_sim, controller,  # noqa: F811
                                                          tmp_path) -> None:
    rec = tmp_path / "sim.npz"
    sim = start_sim("--duration", "1.0", "--ideal-sensors", "--record", str(rec))
    c = controller(sim.port)
    c.hello()

    def after(n: int) -> None:
        if n == 100:
            _inject(c, MOTOR, OFF, 2)
        elif n == 300:
            _inject(c, MOTOR, OK, 0)
        elif n == 310:
            _inject(c, MOTOR, OFF, 9)  # motor 9 of 4: accepted, nothing changes
            _inject(c, GPS, OFF, 0, command=mav.MAV_CMD_DO_SET_MODE)  # not the sim's
            _inject(c, GPS, OFF, 0, target=(1, 1))  # the autopilot's: not answered

    c.fly(lambda _s, _l: [HOVER] * 4, after=after, sim=sim)
    assert sim.wait() == 0
    acks = _acks(c)
    assert [a.result for a in acks] == [fl.ACCEPTED, fl.ACCEPTED, fl.ACCEPTED,
                                        fl.UNSUPPORTED]
    t_off, t_ok = acks[0].result_param2 * 1e-3, acks[1].result_param2 * 1e-3
    r = np.load(rec)
    t, w = r["t"], r["rotor_speeds"]
    during = (t > t_off + 0.15) & (t < t_ok)
    assert np.all(w[during, 1] < 0.2 * w[during, 0])  # motor 2 (controls[1]) spun down
    assert np.all(w[t > t_ok + 0.3, 1] > 0.9 * w[t > t_ok + 0.3, 0])  # back after ok
    before = t < t_off
    assert np.allclose(w[before, 1], w[before, 0])
