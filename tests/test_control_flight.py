"""Each controller flies the paper's model (sim.model) through the ControlStack.

A minimal closed loop kept here on purpose (the scenario runner has its own):
physics 1 kHz RK4, control 500 Hz, ideal sensors, ``acc`` from the
accelerometer path (specific force rotated to the world plus gravity).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from fomav.control import load_controller
from fomav.control.airframe import load_airframe
from fomav.control.base import Reference, VehicleState
from fomav.control.stack import ControlStack
from mavshared.frames import body_to_world, euler_to_matrix, wrap_pi

CONTROLLERS = ("foritsm", "feng2014", "pid")


@dataclass
class Flight:
    t: np.ndarray
    pos: np.ndarray
    ref: np.ndarray
    euler: np.ndarray
    yaw_ref: np.ndarray
    internals: list[dict[str, float]]
    motors: np.ndarray


def fly(name: str, ref_fn: Callable[[float], Reference], tf: float, gains=None,
        dist: Callable[[float], tuple[float, ...]] | None = None,
        pos0=(0.0, 0.0, 0.0), dt: float = 0.002, controller=None) -> Flight:
    """Fly ``tf`` seconds; stops early (shorter arrays) if the vehicle is lost."""
    from sim.model import Quadrotor
    from sim.vehicle import load_vehicle

    af, vp = load_airframe(), load_vehicle()
    ctrl = controller or load_controller(name, af, dt, gains)
    stack = ControlStack(ctrl, af, dt)
    q = Quadrotor(vp, pos=pos0)
    sub = round(dt / 0.001)
    rows, refs, eul, yref, ints, mot, ts = [], [], [], [], [], [], []
    for k in range(round(tf / dt)):
        t = k * dt
        f = body_to_world(euler_to_matrix(*q.euler), q.specific_force_body())
        st = VehicleState(t=t, pos=q.pos, vel=q.vel, acc=(f[0], f[1], f[2] - vp.g),
                          euler=q.euler, euler_rate=q.euler_rate)
        ref = ref_fn(t)
        motors, cmd = stack.update(st, ref)
        for _ in range(sub):
            q.step(0.001, motors, dist(q.t) if dist else (0.0,) * 6)
        ts.append(t)
        rows.append(st.pos)
        refs.append(ref.pos)
        eul.append(st.euler)
        yref.append(ref.yaw)
        ints.append(cmd.internals)
        mot.append(motors)
        if not all(math.isfinite(v) and abs(v) < 100 for v in q.pos):
            break
    return Flight(np.array(ts), np.array(rows), np.array(refs), np.array(eul),
                  np.array(yref), ints, np.array(mot))


def hover(t: float) -> Reference:
    return Reference(pos=(0.0, 0.0, 1.0))


def step(t: float) -> Reference:
    return Reference(pos=(0.5, -0.5, 0.5), yaw=0.3)


def helix(t: float) -> Reference:
    w = 0.5
    return Reference(
        pos=(math.cos(w * t) - 1.0, math.sin(w * t), 0.2 * t),
        vel=(-w * math.sin(w * t), w * math.cos(w * t), 0.2),
        acc=(-w * w * math.cos(w * t), -w * w * math.sin(w * t), 0.0),
        yaw=0.2 * t, yaw_rate=0.2,
    )


def pos_error(f: Flight) -> np.ndarray:
    return np.linalg.norm(f.pos - f.ref, axis=1)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_hover_from_an_offset(name):
    f = fly(name, hover, 6.0, pos0=(0.3, -0.2, 0.6))
    assert len(f.t) == 3000, "vehicle lost"
    err = pos_error(f)
    assert err[0] > 0.4
    assert np.max(err[f.t > 5.0]) < 0.02
    assert np.max(np.abs(f.euler[:, :2])) < 0.6


@pytest.mark.parametrize("name", CONTROLLERS)
def test_step_with_yaw(name):
    f = fly(name, step, 8.0)
    assert len(f.t) == 4000
    err = pos_error(f)
    assert np.max(err[f.t > 7.0]) < 0.02
    assert np.max(err) < 1.0  # no overshoot beyond the initial error (0.87 m)
    assert abs(wrap_pi(f.euler[-1, 2] - 0.3)) < 0.01


@pytest.mark.parametrize("name", CONTROLLERS)
def test_helix_tracking(name):
    f = fly(name, helix, 12.0)
    assert len(f.t) == 6000
    err = pos_error(f)
    bound = 0.05 if name != "pid" else 0.1  # PID has no acceleration model; lags more
    assert np.max(err[f.t > 6.0]) < bound
    yaw_err = [abs(wrap_pi(a - b)) for a, b in zip(f.euler[:, 2], f.yaw_ref, strict=True)]
    assert max(yaw_err[3000:]) < 0.02


@pytest.mark.parametrize("name", CONTROLLERS)
def test_disturbed_hover_stays_bounded(name):
    """The paper's scenario-2 disturbance shapes (eqs. 101-102, first segment)."""

    def dist(t):
        return (math.sin(4 * t) + math.cos(4 * t), math.sin(5 * t) + math.cos(5 * t),
                math.sin(5 * t) + math.cos(5 * t), 1.3 * (math.sin(5 * t) + math.cos(5 * t)),
                1.6 * (math.sin(5 * t) + math.cos(5 * t)), 1.5 * math.sin(5 * t)
                + 2 * math.cos(5 * t))

    f = fly(name, hover, 6.0, dist=dist, pos0=(0.0, 0.0, 1.0))
    assert len(f.t) == 3000
    assert np.max(pos_error(f)) < 0.3
    assert np.all(np.isfinite(f.motors))
