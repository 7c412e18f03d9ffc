"""A researcher's own controller, plain Python, plugged in by import path.

``HoverPd`` is the minimal contract (``reset`` and ``update`` only) and flies the
whole stack, in process and through the SITL pair (real ``python -m sim`` and
``fomav fc`` processes importing it by ``module:Class``). ``Hooked`` inherits
:class:`fomav.control.base.ControllerBase` and shows that the stack calls each
optional hook it declares, while the plain one goes without them.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fomav.control.base import Command, ControllerBase, Reference, VehicleState, controller_hooks
from fomav.control.feng2014 import Feng2014
from fomav.control.foritsm import Foritsm
from fomav.control.pid import CascadedPid
from fomav.control.stack import ControlStack
from fomav.scenario.inprocess import run_in_process
from fomav.scenario.schema import load_scenario
from fomav.scenario.sitl_runner import run_sitl

HERE = Path(__file__).resolve().parent
VEHICLE = HERE.parent / "scenarios" / "vehicles" / "paper-quad.yaml"
SPEC = "test_user_controller:HoverPd"
HOVER = """\
name: user-hover
duration: 3
initial_state: {position: [0.2, -0.1, 0.8]}
reference: {type: hover, position: [0, 0, 1], yaw: 0.3}
"""


class HoverPd:
    """Cascaded PD: position -> tilt and thrust (eqs. 50-52 inverted) -> torques."""

    name = "hover-pd"

    def __init__(self, airframe, gains, dt) -> None:
        self.m, self.g = airframe.mass, airframe.g
        self.j = (airframe.Jxx, airframe.Jyy, airframe.Jzz)

    def reset(self) -> None:
        pass

    def update(self, state: VehicleState, ref: Reference) -> Command:
        a = [ref.acc[i] + 2.0 * (ref.pos[i] - state.pos[i]) + 2.5 * (ref.vel[i] - state.vel[i])
             for i in range(3)]
        psi = state.euler[2]
        az = a[2] + self.g
        phi_d = math.atan2(a[0] * math.sin(psi) - a[1] * math.cos(psi), az)
        theta_d = math.atan2(a[0] * math.cos(psi) + a[1] * math.sin(psi), az)
        thrust = self.m * az / (math.cos(state.euler[0]) * math.cos(state.euler[1]))
        att_d = (phi_d, theta_d, ref.yaw)
        torque = tuple(self.j[i] * (100.0 * (att_d[i] - state.euler[i])
                                    - 20.0 * state.euler_rate[i]) for i in range(3))
        return Command(thrust, torque, att_d, {"e_z": state.pos[2] - ref.pos[2]})


class Hooked(ControllerBase):
    """The base class's optional part, each hook counting its calls."""

    name = "hooked"

    def __init__(self, airframe, gains, dt) -> None:
        super().__init__(airframe, gains, dt)
        self.inner = HoverPd(airframe, gains, dt)
        self.attitude_target = None
        self.feedback: list[tuple[int, ...]] = []
        self.finished = 0
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, state: VehicleState, ref: Reference) -> Command:
        cmd = self.inner.update(state, ref)
        if self.attitude_target is not None:
            cmd.attitude_target = (*self.attitude_target[:2], ref.yaw)
            cmd.thrust = self.attitude_target[2]
        return cmd

    def set_actuator_feedback(self, directions) -> None:
        self.feedback.append(tuple(directions))

    def finish_step(self) -> None:
        self.finished += 1


def _scenario(tmp_path: Path):
    path = tmp_path / "user.yaml"
    path.write_text(f"vehicle: {VEHICLE}\n" + HOVER)
    return load_scenario(path)


def _holds_hover(r) -> None:
    assert r.diverged_at is None and r.meta["controller"] == "hover-pd"
    late = r.t >= 2.0
    assert np.max(np.abs(r.pos[late] - [0.0, 0.0, 1.0])) < 0.05  # it got there and stays
    assert np.max(np.abs(r.euler[late, 2] - 0.3)) < 0.02
    assert np.max(np.abs(r.pos[0] - [0.2, -0.1, 0.8])) < 1e-6  # from where it started
    assert "e_z" in r.internals and "mix_thrust" in r.internals


def test_a_plain_user_controller_flies_in_process(tmp_path):
    _holds_hover(run_in_process(_scenario(tmp_path), controller=SPEC))


def test_a_plain_user_controller_flies_the_sitl_pair(tmp_path, monkeypatch):
    """The FC process imports it by ``module:Class`` as the in-process loop does."""
    path = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH")) if p)
    monkeypatch.setenv("PYTHONPATH", path)
    _holds_hover(run_sitl(_scenario(tmp_path), controller=SPEC, truth=True))


def test_the_stack_uses_the_declared_hooks_and_goes_without_them():
    from fomav.control.airframe import load_airframe

    af = load_airframe()
    plain, hooked = HoverPd(af, {}, 0.002), Hooked(af, {}, 0.002)
    assert controller_hooks(plain) == controller_hooks(plain)  # looked up, not required
    assert controller_hooks(plain).feedback is None and not controller_hooks(plain).attitude_target
    state, ref = VehicleState(t=0.0, pos=(0.0, 0.0, 1.0)), Reference(pos=(0.0, 0.0, 1.0))
    for ctrl in (plain, hooked):
        stack = ControlStack(ctrl, af, 0.002)
        for _ in range(3):
            stack.update(state, ref)
            stack.finish_step()
        assert stack.set_attitude_target((0.1, 0.0, 5.0)) is (ctrl is hooked)
        motors, cmd = stack.hold(state, ref)
        assert cmd.internals["ground_hold"] == 1.0 and len(motors) == 4
    assert hooked.feedback == [(0, 0, 0, 0)] * 4 and hooked.finished == 3
    # the ground hold's level target, then the offboard one restored
    assert cmd.attitude_target[:2] == (0.0, 0.0) and hooked.attitude_target == (0.1, 0.0, 5.0)
    assert hooked.resets == 1 + 2  # at the stack's start, and twice in the hold



class _Counting:
    """A user's tweak of a shipped controller: ``update`` overridden in Python."""

    def update(self, state: VehicleState, ref: Reference) -> Command:
        self.calls = getattr(self, "calls", 0) + 1
        c = super().update(state, ref)
        return Command(c.thrust, c.torque, c.attitude_target,
                       {**c.internals, "user_calls": float(self.calls)})


class MyForitsm(_Counting, Foritsm):
    pass


class MyFeng2014(_Counting, Feng2014):
    pass


class MyPid(_Counting, CascadedPid):
    pass


def test_a_user_subclass_of_each_shipped_controller_flies(tmp_path):
    """Subclassing a shipped controller works whether it runs compiled or as Python
    (a final compiled class refused it: "not an acceptable base type")."""
    for name in ("MyForitsm", "MyFeng2014", "MyPid"):
        r = run_in_process(_scenario(tmp_path), controller=f"test_user_controller:{name}")
        assert r.diverged_at is None, name
        assert np.max(r.internals["user_calls"]) > 100, name  # the override ran
        late = r.t >= 2.5
        assert np.max(np.abs(r.pos[late] - [0.0, 0.0, 1.0])) < 0.1, name
