"""Loading controllers and gains, the stack's per-step extras, anti-windup."""

from __future__ import annotations

import math
import subprocess
import sys
from array import array
from pathlib import Path

import pytest

from fomav.control import (
    BUILTIN,
    apply_overrides,
    controller_class,
    default_gains,
    load_controller,
    load_gains,
)
from fomav.control.airframe import load_airframe
from fomav.control.base import Controller, Reference, VehicleState
from fomav.control.stack import ControlStack
from fomav.errors import UserError
from fomav.estimator.rate_derivative import RateDerivative

AF = load_airframe()
DT = 0.002
REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_builtin_controllers_load_with_default_gains(name):
    ctrl = load_controller(name, AF, DT)
    assert isinstance(ctrl, Controller)
    assert ctrl.name == name
    cmd = ctrl.update(VehicleState(t=0.0), Reference())
    assert cmd.thrust == pytest.approx(AF.hover_thrust, rel=1e-6)
    assert all(abs(x) < 1e-9 for x in cmd.torque)
    assert all(isinstance(v, float) for v in cmd.internals.values())


def test_import_path_loads_a_class():
    ctrl = load_controller("fomav.control.pid:CascadedPid", AF, DT)
    assert ctrl.name == "pid"


@pytest.mark.parametrize("spec,fragment", [
    ("nonsense", "expected one of"),
    ("no_such_module_xyz:Ctrl", "cannot import module 'no_such_module_xyz'"),
    ("fomav.control.pid:NoSuchClass", "has no class 'NoSuchClass'"),
    ("math:pi", "has no class 'pi'"),
    ("fomav.control.airframe:Rotor", "has no method"),
])
def test_bad_import_path_is_one_line_user_error(spec, fragment):
    with pytest.raises(UserError) as info:
        load_controller(spec, AF, DT)
    msg = str(info.value)
    assert fragment in msg and spec in msg and "\n" not in msg


def write(tmp_path, text: str) -> Path:
    p = tmp_path / "gains.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,fragment", [
    ("axes: [1, 2\n", "not valid YAML"),
    ("- 1\n- 2\n", "expected a mapping"),
    ("axes:\n  x:\n    kappa_one: 2\n", "unknown key 'axes.x.kappa_one'"),
    ("axes:\n  w: {}\n", "unknown key 'axes.w'"),
    ("axes:\n  x:\n    kappa1: fast\n", "key 'axes.x.kappa1' must be a number"),
    ("axes:\n  x:\n    kappa1: true\n", "key 'axes.x.kappa1' must be a number"),
    ("axes:\n  phi:\n    beta: 1.5\n", "key 'axes.phi.beta' = 1.5 is out of range"),
    ("limits: 3\n", "key 'limits' must be a mapping"),
])
def test_bad_gains_files_are_one_line_user_errors(tmp_path, text, fragment):
    path = write(tmp_path, text)
    with pytest.raises(UserError) as info:
        load_controller("foritsm", AF, DT, gains=path)
    msg = str(info.value)
    assert str(path) in msg and fragment in msg and "\n" not in msg


def test_missing_gains_file(tmp_path):
    with pytest.raises(UserError, match="gains file not found"):
        load_controller("pid", AF, DT, gains=tmp_path / "none.yaml")


def test_pid_gains_are_checked_too(tmp_path):
    with pytest.raises(UserError, match="unknown key 'MPC_XY_PP'"):
        load_controller("pid", AF, DT, gains=write(tmp_path, "MPC_XY_PP: 1\n"))


def test_partial_file_overrides_only_its_keys(tmp_path):
    path = write(tmp_path, "axes:\n  x:\n    kappa1: 0.9\n")
    ctrl = load_controller("foritsm", AF, DT, gains=path)
    assert ctrl.k1[0] == 0.9
    assert ctrl.k1[1] == default_gains("foritsm")["axes"]["y"]["kappa1"]


def test_default_files_load_and_yaml_anchors_do_not_alias():
    for name in BUILTIN:
        assert load_gains(REPO / "fomav" / "control" / "gains" / f"{name}.yaml")
    g = apply_overrides(default_gains("foritsm"), {"axes.x.kappa1": 123.0})
    assert g["axes"]["x"]["kappa1"] == 123.0
    assert g["axes"]["y"]["kappa1"] != 123.0  # x and y share an anchor in the file


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_tunable_paths_exist_and_bounds_hold_the_defaults(name):
    cls = controller_class(name)
    tun = cls.tunable()
    assert tun
    base = default_gains(name)
    for path, (lo, hi) in tun.items():
        node = base
        for key in path.split("."):
            node = node[key]
        assert lo <= node <= hi, path
    mid = {p: 0.5 * (lo + hi) for p, (lo, hi) in tun.items()}
    load_controller(name, AF, DT, gains=apply_overrides(base, mid))  # validates


def test_apply_overrides_rejects_unknown_paths():
    with pytest.raises(UserError, match="axes.q.kappa1"):
        apply_overrides(default_gains("foritsm"), {"axes.q.kappa1": 1.0})


@pytest.mark.sitl
def test_cli_reports_bad_controller_in_one_line():
    proc = subprocess.run(
        [sys.executable, "-m", "fomav", "scenario", "run", "scenarios/paper-nominal.yaml",
         "--in-process", "--no-progress", "--controller", "no_such_module_xyz:Ctrl"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_module_xyz" in lines[0]
    assert "Traceback" not in proc.stderr


# --- the stack -----------------------------------------------------------------

def test_rate_derivative_follows_a_sine_with_its_stated_lag():
    d = RateDerivative(DT, cutoff_hz=30.0, channels=1)
    w = 2 * math.pi * 2.0  # 2 Hz
    out = [d.step((math.sin(w * k * DT),))[0] for k in range(2000)]
    # steady state: derivative w cos(wt) through the lag 1/(1 + s/ωc) (ZOH ~ half a step)
    wc = 2 * math.pi * 30.0
    gain = w / math.hypot(1.0, w / wc)
    late = out[1000:]
    assert max(late) == pytest.approx(gain, rel=0.01)
    assert d.step((0.0,)) != 0.0
    d.reset()
    assert d.step((5.0,)) == (0.0,)


def test_stack_fills_euler_acc_and_omega_r():
    ctrl = load_controller("foritsm", AF, DT)
    stack = ControlStack(ctrl, AF, DT)
    assert stack.omega_r == pytest.approx(0.0, abs=1e-9)  # symmetric hover
    st = VehicleState(t=0.0)
    stack.update(st, Reference())
    st = VehicleState(t=DT, euler_rate=(0.01, 0.0, 0.0))
    motors, cmd = stack.update(st, Reference())
    assert st.euler_acc[0] > 0.0
    assert len(motors) == 4 and all(0.0 <= u <= 1.0 for u in motors)
    # a yaw command speeds up one rotor pair: Ω_r follows the model of the rotors
    for k in range(50):
        _, cmd = stack.update(VehicleState(t=k * DT), Reference(yaw=0.5))
    assert abs(stack.omega_r) > 1.0
    assert cmd.internals["omega_r"] != 0.0


@pytest.mark.parametrize("name", ["foritsm", "feng2014"])
def test_anti_windup_stops_integrating_into_the_tilt_limit(name):
    """Held far from the reference with the tilt cone tight, P_x stays cut; the switching
    part U1_x and the integral term must not grow in the saturated direction."""
    # A switching gain of our own: the windup rate must not hang on what the tuner chose.
    gains = apply_overrides(
        default_gains(name), {"limits.tilt_max": 0.05, "axes.x.Upsilon_d": 2.0}
    )

    def run(anti_windup: bool) -> tuple[float, float]:
        ctrl = load_controller(name, AF, DT, gains)
        if not anti_windup:
            ctrl._sat_directions = lambda: [0] * 6
        for k in range(500):
            cmd = ctrl.update(VehicleState(t=k * DT), Reference(pos=(20.0, 0.0, 0.0)))
        assert cmd.internals["sat_x"] == (1.0 if anti_windup else 0.0)
        return cmd.internals["U1_x"], cmd.internals["U0_x"]

    u1_aw, u0_aw = run(True)
    u1_free, u0_free = run(False)
    assert u1_aw <= 0.01  # blocked (only the first, unsaturated step fed it)
    assert u1_free > 0.5  # winds up: ~ (Υ + K_f σ) t
    assert u0_free >= u0_aw  # the integral term (FORITSM) adds to the windup


def test_stack_hands_the_mixer_saturation_back():
    ctrl = load_controller("foritsm", AF, DT)
    stack = ControlStack(ctrl, AF, DT)
    _, cmd = stack.update(VehicleState(t=0.0), Reference(yaw=3.0))  # more yaw than rotors give
    assert stack.last_mix.sat_yaw and ctrl.mixer_sat[3] != 0
    assert cmd.internals["mix_sat_yaw"] == 1.0


def test_expm_small_against_scipy() -> None:
    """The command filter's hold-equivalent matrix exponential (no scipy at FC start-up)."""
    import numpy as np
    from scipy.linalg import expm

    from fomav.control.sliding import expm_small

    rng = np.random.default_rng(7)
    for scale in (1e-4, 1e-2, 0.3, 1.0, 5.0):
        for _ in range(10):
            a = rng.normal(size=(3, 3)) * scale
            ref = expm(a)
            assert np.abs(expm_small(a) - ref).max() <= 1e-12 * np.abs(ref).max()
    for omega, zeta, dt in ((50.0, 0.7, 0.002), (100.0, 1.0, 0.001), (20.0, 0.5, 0.004)):
        m = np.zeros((3, 3))
        m[0, 1], m[1, 0], m[1, 1], m[1, 2] = 1.0, -omega**2, -2 * zeta * omega, omega**2
        assert np.abs(expm_small(m * dt) - expm(m * dt)).max() < 1e-13


class _OwnInternals:
    """A user's subclass adding its own internals through the hook."""

    def _add_internals(self, internals: dict) -> None:
        internals["user_k"] = float(self._k)


def _subclass(name: str) -> type:
    return type(f"My{name}", (_OwnInternals, controller_class(name)), {})


def _twin_steps(n: int):
    """``n`` steps of a slow sway: (state, an equal state of its own, reference)."""
    for k in range(n):
        t = k * DT
        state = (VehicleState(t=t, pos=(0.3 * math.sin(t), 0.1, 0.8), vel=(0.3 * math.cos(t),
                              0.0, 0.1), euler=(0.02, -0.01, 0.1 * t), euler_rate=(0.0, 0.01, 0.1)))
        twin = VehicleState(**{f: getattr(state, f) for f in state.__slots__})
        yield state, twin, Reference(pos=(0.0, 0.0, 1.0), yaw=0.2)


@pytest.mark.parametrize("make", [
    *(lambda n=n: load_controller(n, AF, DT) for n in ("foritsm", "feng2014", "pid")),
    *(lambda n=n: _subclass(n)(AF, default_gains(n), DT) for n in ("foritsm", "feng2014")),
], ids=["foritsm", "feng2014", "pid", "foritsm-subclass", "feng2014-subclass"])
def test_deferred_internals_are_the_same_dict_after_finish_step(make):
    """``update(defer=True)`` (the FC's path) leaves the internals to ``finish_step``: then
    the same names in the same order with the same values as ``update`` gives at once,
    and the same motors; a built-in controller really leaves them (empty before), a
    Python subclass (its hooks may read the step) builds them in its update."""
    now, later = ControlStack(make(), AF, DT), ControlStack(make(), AF, DT)
    deferring = type(later.controller).__name__ in ("Foritsm", "Feng2014")
    for k, (state, twin, ref) in enumerate(_twin_steps(300)):
        m1, c1 = now.update(state, ref)
        m2, c2 = later.update(twin, ref, True)
        if deferring:
            assert c2.internals == {}
        later.finish_step()
        now.finish_step()
        assert m1 == m2 and c1.thrust == c2.thrust and c1.torque == c2.torque
        assert list(c1.internals.items()) == list(c2.internals.items()), k
    assert "mix_thrust" in c2.internals and "omega_r" in c2.internals
    if isinstance(later.controller, _OwnInternals):
        assert c2.internals["user_k"] == 300.0


@pytest.mark.parametrize("name", ["foritsm", "feng2014", "pid"])
def test_taken_internals_are_the_dicts_names_and_values(name):
    """``take_internals`` (the in-process recorder's path) writes what ``update`` puts in
    the dict: the same names in the same order, the same values; only a built-in
    sliding-mode controller offers it, and its command's dict then stays empty."""
    now = ControlStack(load_controller(name, AF, DT), AF, DT)
    taken = ControlStack(load_controller(name, AF, DT), AF, DT)
    user = ControlStack(_subclass("foritsm")(AF, default_gains("foritsm"), DT), AF, DT)
    assert not user.takes_internals()
    promising = type("Mine", (_subclass("foritsm"),), {"DEFERS_INTERNALS": True})
    user = ControlStack(promising(AF, default_gains("foritsm"), DT), AF, DT)
    assert not user.takes_internals()  # it defers, but adds internals through the dict
    if name == "pid":
        assert not taken.takes_internals()
        return
    assert taken.takes_internals()
    names = taken.internal_names()
    out = array("d", bytes(8 * (len(names) + 2)))
    for k, (state, twin, ref) in enumerate(_twin_steps(300)):
        m1, c1 = now.update(state, ref)
        m2, c2 = taken.update(twin, ref, True)
        assert taken.take_internals(out, 1) == 1 + len(names)
        assert c2.internals == {}
        assert m1 == m2 and c1.thrust == c2.thrust and c1.torque == c2.torque
        assert list(c1.internals) == list(names)
        assert list(c1.internals.values()) == out[1:1 + len(names)].tolist(), k
    with pytest.raises(ValueError, match="no deferred step"):
        taken.take_internals(out, 0)  # taken already
