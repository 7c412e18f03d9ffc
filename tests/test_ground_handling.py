"""Ground handling: no controller memory winds up while the vehicle rests on the ground.

The flight controller holds the control stack at reset (level attitude,
vertical thrust only) while armed on the ground below hover thrust
(docs/fc.md "Ground handling"); a scenario reference from the ground is armed
only once the pre-arm checks pass. Without it FORITSM took off from the
takeoff-land scenario at 1.07 rad pitch and was lost at 3.1 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from fomav.commander.commander import ESTIMATOR_SETTLE, IN_AIR, ON_GROUND, TAKING_OFF, Commander
from fomav.control import controller_class, load_controller, resolve_gains
from fomav.control.airframe import load_airframe
from fomav.control.base import Reference, VehicleState
from fomav.control.stack import ControlStack
from fomav.mission.plan import Geo
from fomav.params.table import build_store, builtin_trees
from fomav.scenario.metrics import check_criteria, compute_metrics
from fomav.scenario.reference import TakeoffLand
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

ROOT = Path(__file__).resolve().parents[1]
DT = 0.002
GEO = Geo(47.397742, 8.545594, 488.0)


# --- the stack -----------------------------------------------------------------------

def _stack(name: str) -> ControlStack:
    af = load_airframe(ROOT / "scenarios/vehicles/paper-quad.yaml")
    return ControlStack(load_controller(name, af, DT), af, DT)


def _resting() -> tuple[VehicleState, Reference]:
    """On the ground, level and still, with a cold estimate: 0.5 m off in x, 0.3 m too high."""
    s = VehicleState(t=0.0, pos=(0.5, 0.0, 0.3), acc=(0.0, 0.0, 0.0))
    return s, Reference(pos=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", ["foritsm", "feng2014", "pid"])
def test_hold_is_level_vertical_and_forgets_how_long_it_lasted(name: str) -> None:
    short, long_ = _stack(name), _stack(name)
    state, ref = _resting()
    _, first = short.hold(state, ref)
    for _ in range(500):
        _, held = long_.hold(state, ref)
    assert held.attitude_target[:2] == (0.0, 0.0)  # level, whatever the outer loop wants
    assert held.internals["ground_hold"] == 1.0
    assert held.thrust < long_.af.hover_thrust  # the estimate is high: it wants down
    assert held.thrust == pytest.approx(first.thrust) and \
        held.torque == pytest.approx(first.torque, abs=1e-12)
    # the step after the hold is the same after 1 or 500 held steps: nothing accumulated
    a = short.update(state, ref)[1]
    b = long_.update(state, ref)[1]
    assert b.thrust == pytest.approx(a.thrust) and b.torque == pytest.approx(a.torque, abs=1e-9)
    # the same 500 steps flown without the hold wind the memories up against the ground
    free = _stack(name)
    for _ in range(500):
        free.update(state, ref)
    c = free.update(state, ref)[1]
    assert abs(c.thrust - a.thrust) > 0.1 or \
        max(abs(x - y) for x, y in zip(c.torque, a.torque, strict=True)) > 1e-3


def test_hold_keeps_foritsm_switching_part_and_offboard_target() -> None:
    st = _stack("foritsm")
    st.set_attitude_target((0.3, -0.2, 3.0))
    state, ref = _resting()
    for _ in range(50):
        _, cmd = st.hold(state, ref)
    assert all(cmd.internals[f"U1_{a}"] == 0.0 for a in ("x", "y", "z", "phi", "theta", "psi"))
    assert cmd.thrust == pytest.approx(3.0 * math.cos(0.3) * math.cos(0.2))
    assert st.controller.attitude_target == (0.3, -0.2, 3.0)  # restored for the flight


# --- the commander ---------------------------------------------------------------------

def _commander(external: TakeoffLand | None = None) -> Commander:
    store = build_store(builtin_trees("foritsm", resolve_gains(controller_class("foritsm"),
                                                               None)), 500.0)
    c = Commander(store, GEO, hover_thrust=4.76, thrust_max=14.3, external=external)
    h = c.health
    h.estimator_ready = h.sensors_ok = h.gps_ok = True
    return c


def _fly(c: Commander, t: float, z: float, vz: float, thrust: float) -> None:
    c.update(t, VehicleState(t=t, pos=(0.0, 0.0, z), vel=(0.0, 0.0, vz)), thrust)
    c.reference(t)


def test_scenario_from_the_ground_arms_at_prearm_and_holds_until_takeoff() -> None:
    ref = TakeoffLand.build((0.0, 0.0), 1.5, 4.0, 2.0, 0.5, 1.0, 0.0)
    c = _commander(ref)
    c.start_on_ground()
    assert not c.armed and c.landed == ON_GROUND
    t = 0.0
    while t < ESTIMATOR_SETTLE - 0.01:  # a cold estimate is never flown on
        _fly(c, t, 0.0, 0.0, 0.0)
        assert not c.armed
        t += 0.1
    _fly(c, ESTIMATOR_SETTLE + 0.01, 0.0, 0.0, 0.0)
    assert c.armed and c.ground_hold and not c.idle  # the controller runs, held
    _fly(c, 3.5, 0.0, 0.0, 6.0)  # hover thrust, but the reference is still on the ground
    assert c.ground_hold and c.landed == ON_GROUND
    _fly(c, 4.5, 0.0, 0.0, 6.0)  # the reference climbs (seen at the next step): takeoff
    _fly(c, 4.502, 0.0, 0.0, 6.0)
    assert not c.ground_hold and c.landed == TAKING_OFF
    assert any("Takeoff detected" in text for _, text in c.events)
    _fly(c, 5.0, 0.5, 0.5, 5.0)
    assert c.landed == IN_AIR and not c.ground_hold
    t = ref.landing_time
    while t < ref.landing_time + 0.6:  # down, slow, low thrust for the detector's 0.5 s
        _fly(c, t, 0.0, 0.0, 2.0)
        t += 0.05
    assert c.landed == ON_GROUND and c.ground_hold and c.armed


def test_gcs_takeoff_is_held_until_thrust_reaches_hover() -> None:
    c = _commander()
    c.update(0.0, VehicleState(t=0.0))
    c.update(ESTIMATOR_SETTLE + 0.1, VehicleState(t=ESTIMATOR_SETTLE + 0.1))
    t = ESTIMATOR_SETTLE + 0.2
    p = [1.0] + [0.0] * 6
    assert c.command(t, mav.MAV_CMD_COMPONENT_ARM_DISARM, p) == mav.MAV_RESULT_ACCEPTED
    assert c.idle and not c.ground_hold  # idling: the controller does not run at all
    takeoff = [0.0] * 6 + [math.nan]
    assert c.command(t, mav.MAV_CMD_NAV_TAKEOFF, takeoff) == mav.MAV_RESULT_ACCEPTED
    c.update(t + 0.01, VehicleState(t=t + 0.01), 3.0)
    assert c.ground_hold and c.landed == TAKING_OFF
    c.update(t + 0.02, VehicleState(t=t + 0.02), 4.8)
    assert not c.ground_hold


# --- through the SITL pair -------------------------------------------------------------

@pytest.mark.sitl
def test_takeoff_land_through_the_pair_with_foritsm_meets_its_criteria() -> None:
    sc = load_scenario(ROOT / "scenarios/takeoff-land.yaml")
    r = run_sitl(sc, controller="foritsm")
    m = compute_metrics(r)
    failed = [c.name for c in check_criteria(m, sc.criteria, r) if not c.passed]
    assert failed == [] and r.diverged_at is None
    held = np.nan_to_num(r.internals["ground_hold"]) > 0.5
    flown = np.isfinite(r.att_target[:, 0])
    k_arm = int(np.argmax(flown))
    assert r.t[k_arm] >= ESTIMATOR_SETTLE - 0.01 and not flown[:k_arm].any()  # pre-arm first
    assert held[k_arm] and not held[k_arm + 1:int(m.landed_at / r.dt) - 200].any()
    assert held[-1]  # on the ground after landing, held to the end
    assert np.all(r.internals["U1_theta"][held] == 0.0)
    assert np.max(np.abs(r.euler[:, :2])) < 0.2
