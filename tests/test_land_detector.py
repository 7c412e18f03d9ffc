"""PX4's land detector stages (fomav/commander/land_detector.py), alone and in the commander:
what starts each stage and when, what stops it, and what the commander gives the flight
stack at each (docs/gcs.md, "Land detector")."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav
from test_commander import ACC, NAN, _cmdr, _fly_up, _p

from fomav.commander.land_detector import LandDetector
from fomav.commander.modes import LANDING, ON_GROUND, Mode
from fomav.control.base import VehicleState
from fomav.params.table import build_store

G, HOVER, TMAX = 9.81, 4.76, 14.3
DT = 0.002  # s: a 500 Hz control step


def _detector(**params: float) -> LandDetector:
    store = build_store({}, 500.0)
    for name, value in params.items():
        store.set(name, value)
    return LandDetector(store, HOVER, TMAX, G)


def _state(vz: float, acc_z: float = 0.0, vxy: float = 0.0, rate: float = 0.0) -> VehicleState:
    return VehicleState(t=0.0, vel=(vxy, 0.0, vz), acc=(0.0, 0.0, acc_z),
                        euler_rate=(rate, 0.0, 0.0))


def _run(d: LandDetector, t0: float, seconds: float, state: VehicleState, thrust: float,
         descending: bool = True) -> list[tuple[float, bool, bool, bool]]:
    """Steps of ``seconds``; (t, ground contact, maybe landed, landed) after each."""
    out, n = [], round(seconds / DT)
    for k in range(1, n + 1):
        t = t0 + k * DT
        d.update(t, state, thrust, descending)
        out.append((t, d.ground_contact, d.maybe_landed, d.landed))
    return out


def _first(rows: list[tuple[float, bool, bool, bool]], i: int) -> float:
    return next(r[0] for r in rows if r[i])


def test_a_descent_in_the_air_is_no_ground_contact() -> None:
    d = _detector()
    # the descent's ramp: slow, but the setpoint does not yet sink at 0.9 MPC_LAND_SPEED
    assert not d.descent_commanded(-0.4) and d.descent_commanded(-0.45)
    assert not any(r[1] for r in _run(d, 0.0, 1.0, _state(-0.1), HOVER, descending=False))
    # sinking at the setpoint's speed, the thrust carrying the weight: moving
    assert not any(r[1] for r in _run(d, 1.0, 2.0, _state(-0.5), HOVER))
    # a thrust drop that the vehicle follows (accelerating down as the thrust says): moving
    assert not any(r[1] for r in _run(d, 3.0, 1.0, _state(-0.5, -0.2 * G), 0.8 * HOVER))


def test_touchdown_goes_through_the_three_stages_a_third_of_the_trigger_time_each() -> None:
    """The estimate still sinks at 0.48 m/s (the sim's accelerometer misses the impact), but
    the ground carries the vehicle: 0.8 hover thrust and no downward acceleration."""
    d = _detector()
    third = d.p.value("LNDMC_TRIG_TIME") / 3.0
    rows = _run(d, 0.0, third + 0.01, _state(-0.48), 0.8 * HOVER)
    # the first step asks at t = DT: true a third later (a float32 parameter: within DT/2)
    assert abs(_first(rows, 1) - DT - third) <= 0.5 * DT and not any(r[2] for r in rows)
    # ground contact: the commander asks for MPC_THR_MIN; minimal thrust -> maybe landed
    assert abs(d.thrust_min - 0.12 * TMAX) < 1e-6
    rows = _run(d, rows[-1][0], 2 * third + 0.01, _state(-0.3), d.thrust_min)
    t_maybe, t_landed = _first(rows, 2), _first(rows, 3)
    assert abs(t_maybe - DT - 2 * third - 0.01) <= DT and abs(t_landed - t_maybe - third) <= DT
    assert all(r[1] for r in rows)


def test_pxs_own_test_waits_for_the_estimate_and_a_low_thrust() -> None:
    d = _detector(FMV_LND_GND_ACC=0.0)
    assert not any(r[1] for r in _run(d, 0.0, 1.0, _state(-0.48), 0.7 * HOVER))
    # LNDMC_Z_VEL_MAX 0.25, but at most half of 0.9 MPC_LAND_SPEED (0.5): 0.225
    assert not any(r[1] for r in _run(d, 1.0, 0.5, _state(-0.23), 0.7 * HOVER))
    # slow, but the thrust still carries the weight: flying (a slow final descent)
    low = d.thrust_min + 0.6 * (HOVER - d.thrust_min)
    assert not any(r[1] for r in _run(d, 1.5, 0.5, _state(-0.2), low + 0.01))
    assert any(r[1] for r in _run(d, 2.0, 0.5, _state(-0.2), low))


def test_sliding_or_rotating_keeps_it_from_landing_and_a_failure_ends_a_stage_at_once() -> None:
    d = _detector()
    assert not any(r[1] for r in _run(d, 0.0, 0.5, _state(-0.48, vxy=1.6), 0.8 * HOVER))
    rows = _run(d, 0.5, 0.5, _state(-0.48, rate=math.radians(25.0)), d.thrust_min)
    assert rows[-1][1] and not any(r[2] for r in rows)  # contact, but rotating: not maybe
    rows = _run(d, 1.0, 0.5, _state(-0.48, rate=math.radians(15.0)), d.thrust_min)
    assert rows[-1][2]
    # maybe landed: the rotation limit is 2.5 times wider (PX4), 25 deg/s keeps it
    assert _run(d, 1.5, 0.05, _state(-0.48, rate=math.radians(25.0)), d.thrust_min)[-1][2]
    # the vehicle falls (accelerates down as the thrust says) and is fast: all off at once
    rows = _run(d, 1.55, DT, _state(-0.7, acc_z=d.thrust_min / HOVER * G - G), d.thrust_min)
    assert rows[-1][1:] == (False, False, False)


def _touch_down(c, t: float, vz: float) -> tuple[float, VehicleState]:
    """One step resting on the ground at the descent's x, y (estimate sinking at ``vz``)."""
    r = c.reference(t)
    s = VehicleState(t=t, pos=(r.pos[0], r.pos[1], 0.0), vel=(0.0, 0.0, vz))
    thrust = c.attitude_target[2] if c.attitude_target else 0.8 * HOVER
    c.update(t, s, thrust)
    return t + DT, s


def test_the_commander_levels_lowers_the_thrust_holds_then_lands_and_disarms() -> None:
    c = _cmdr()
    t = _fly_up(c)
    assert c.command(t, mav.MAV_CMD_NAV_LAND, _p(0, 0, 0, NAN, NAN, NAN, NAN)) == ACC
    while c.reference(t).vel[2] > -0.5 + 1e-6:  # the descent's ramp, in the air
        r = c.reference(t)
        c.update(t, VehicleState(t=t, pos=r.pos, vel=r.vel), HOVER)
        assert c.attitude_target is None and not c.land_detector.ground_contact
        t += DT
    events = []
    while c.armed and t < 60:
        t, s = _touch_down(c, t, -0.45)
        ref, d = c.reference(t), c.land_detector
        if d.ground_contact and not d.landed and c.landed == LANDING:
            # PX4's setpoint dropped: no horizontal thrust, MPC_THR_MIN, the errors at zero
            assert c.attitude_target == (0.0, 0.0, d.thrust_min)
            assert ref.pos == s.pos and ref.vel == s.vel
            assert c.ref_end(t) == c.here()  # a leg asked for now starts here
        stage = (d.ground_contact, d.maybe_landed, c.landed == ON_GROUND, c.ground_hold)
        if not events or events[-1][1] != stage:
            events.append((t, stage))
    stages = [e[1] for e in events]
    assert stages[:4] == [(False, False, False, False), (True, False, False, False),
                          (True, True, False, True), (False, False, True, False)]
    assert c.mode == Mode.LAND and not c.armed
    said = [text for _, text in c.events]
    assert "Landing detected" in said and said[-1] == "Disarmed by landing"
    t_landed = events[3][0]
    assert t - t_landed >= c.p.value("COM_DISARM_LAND")


def test_ground_contact_lost_resumes_the_descent_from_where_the_vehicle_is() -> None:
    c = _cmdr()
    t = _fly_up(c)
    c.command(t, mav.MAV_CMD_NAV_LAND, _p(0, 0, 0, NAN, NAN, NAN, NAN))
    while c.reference(t).vel[2] > -0.5 + 1e-6:
        r = c.reference(t)
        c.update(t, VehicleState(t=t, pos=r.pos, vel=r.vel), HOVER)
        t += DT
    z = c.reference(t).pos[2]
    while not c.land_detector.ground_contact:  # a false contact at z (a gust, say)
        c.update(t, VehicleState(t=t, pos=(0.0, 0.0, z), vel=(0.0, 0.0, -0.45)), 0.8 * HOVER)
        t += DT
    for _ in range(50):
        c.reference(t)
        c.update(t, VehicleState(t=t, pos=(0.0, 0.0, z), vel=(0.0, 0.0, -0.45)), 0.8 * HOVER)
        t += DT
    # the vehicle drops as MPC_THR_MIN says: contact ends, the descent starts again here
    c.update(t, VehicleState(t=t, pos=(0.0, 0.0, z), vel=(0.0, 0.0, -0.7),
                             acc=(0.0, 0.0, -6.3)), c.land_detector.thrust_min)
    r = c.reference(t)
    assert not c.land_detector.ground_contact and c.attitude_target is None
    assert abs(r.pos[2] - z) < 1e-9 and c.landed == LANDING


def test_at_rest_at_the_grounds_height_for_half_a_second_is_resting() -> None:
    """fomav's rule for a scenario reference that stays at the ground (thrust near hover):
    slow within 0.1 m of home height for 0.5 s counts as resting."""
    slow = _state(-0.2)
    d = _detector()
    rows = []
    for k in range(1, 400):  # 0.8 s at 2 cm
        t = k * DT
        d.update(t, slow, HOVER, True, 0.02)
        rows.append((t, d.ground_contact))
    t_contact = next(t for t, c in rows if c)
    assert abs(t_contact - DT - 0.5 - d.p.value("LNDMC_TRIG_TIME") / 3.0) <= DT
    d = _detector()  # the same at 0.15 m: flying
    for k in range(1, 400):
        d.update(k * DT, slow, HOVER, True, 0.15)
    assert not d.ground_contact
