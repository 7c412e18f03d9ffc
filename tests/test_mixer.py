"""The mixer inverts the simulator's rotor mapping and saturates by priority."""

from __future__ import annotations

import math
import random

import pytest

from fomav.control.airframe import load_airframe
from fomav.control.mixer import Mixer
from sim.rotors import command_to_omega, make_wrench
from sim.vehicle import load_vehicle

AF = load_airframe()
VP = load_vehicle()
MIX = Mixer(AF)
HOVER = AF.hover_thrust


def sim_wrench(motors):
    """What the simulator makes of the motor commands at steady rotor speed."""
    omega = [command_to_omega(u, VP) for u in motors]
    return make_wrench(VP)(omega)[:4]


def test_round_trip_through_the_simulators_mapping():
    rng = random.Random(1)
    for _ in range(200):
        thrust = HOVER * rng.uniform(0.6, 1.6)
        torque = (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.02, 0.02))
        res = MIX.mix(thrust, torque)
        assert res.direction == (0, 0, 0, 0)
        assert all(0.0 <= u <= 1.0 for u in res.motors)
        for got, want in zip(sim_wrench(res.motors), (thrust, *torque), strict=True):
            assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
        assert MIX.forward(res.motors) == pytest.approx(sim_wrench(res.motors), rel=1e-12)


def test_hover_is_four_equal_commands():
    res = MIX.mix(HOVER, (0.0, 0.0, 0.0))
    expect = (math.sqrt(HOVER / 4 / AF.b) - AF.omega_min) / (AF.omega_max - AF.omega_min)
    assert res.motors == pytest.approx([expect] * 4, rel=1e-12)


def test_yaw_gives_way_first():
    want = (HOVER, (0.05, -0.03, 5.0))  # far more yaw than the rotors can give
    res = MIX.mix(*want)
    t, tp, tt, ty = sim_wrench(res.motors)
    assert (t, tp, tt) == pytest.approx((HOVER, 0.05, -0.03), rel=1e-9)
    assert 0.0 < ty < 5.0
    assert res.sat_yaw and not res.sat_thrust and not res.sat_roll_pitch
    assert res.direction == (0, 0, 0, 1)
    assert max(res.motors) == pytest.approx(1.0) or min(res.motors) == pytest.approx(0.0)


def test_thrust_gives_way_before_roll_and_pitch():
    res = MIX.mix(0.99 * AF.thrust_max, (0.3, 0.0, 0.0))
    t, tp, tt, _ = sim_wrench(res.motors)
    assert tp == pytest.approx(0.3, rel=1e-9) and tt == pytest.approx(0.0, abs=1e-12)
    assert t < 0.99 * AF.thrust_max
    assert res.sat_thrust and res.direction[0] == 1 and not res.sat_roll_pitch


def test_roll_pitch_scaled_together_when_unreachable():
    res = MIX.mix(HOVER, (3.0, -1.5, 0.0))  # beyond any thrust level
    _, tp, tt, _ = sim_wrench(res.motors)
    assert res.sat_roll_pitch
    assert tp / tt == pytest.approx(3.0 / -1.5, rel=1e-9)  # direction kept
    assert 0 < tp < 3.0
    assert res.direction[1:3] == (1, -1)
    assert all(0.0 <= u <= 1.0 for u in res.motors)


def test_low_thrust_is_raised_to_keep_torque():
    res = MIX.mix(0.0, (0.2, 0.0, 0.0))
    t, tp, _, _ = sim_wrench(res.motors)
    assert tp == pytest.approx(0.2, rel=1e-9)
    assert t > 0.0 and res.direction[0] == -1
