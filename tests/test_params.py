"""Parameter store, table, YAML and live gain changes (fomav/params)."""

from __future__ import annotations

import math

import pytest

from fomav.control import controller_class, load_controller, resolve_gains
from fomav.control.airframe import load_airframe
from fomav.control.base import Reference, VehicleState
from fomav.control.stack import ControlStack
from fomav.errors import UserError
from fomav.params.live import LiveGains
from fomav.params.store import INT32, REAL32, f32, int_to_wire, wire_to_int
from fomav.params.table import build_store, builtin_trees, flatten

DT = 1.0 / 500


def _store(name: str = "foritsm"):
    tree = resolve_gains(controller_class(name), None)
    return build_store(builtin_trees(name, tree), 500.0), tree


def test_int_params_travel_bytewise_like_px4() -> None:
    for v in (0, 1, 4, 10016, -7, 2**31 - 1):
        w = int_to_wire(v)
        assert wire_to_int(w) == v
    assert int_to_wire(1) != 1.0  # the bytes, not a float cast (denormal 1.4e-45)
    assert abs(int_to_wire(1) - 1.401298464324817e-45) < 1e-50


def test_every_gain_of_every_builtin_controller_is_a_parameter() -> None:
    store, _ = _store()
    for ctrl in ("foritsm", "feng2014", "pid"):
        tree = resolve_gains(controller_class(ctrl), None)
        targets = {p.target for p in store if p.target.startswith(ctrl + ":")}
        leaves = {f"{ctrl}:{'.'.join(path)}" for path, *_ in flatten(tree, None)}
        assert leaves == targets, leaves ^ targets
    for name in ("MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "COM_DISARM_LAND", "FOR_X_K1",
                 "FOR_PHI_LAMBDA", "FENG_THE_UPS_D", "MC_ROLLRATE_P", "PID_TILT_MAX",
                 "FMV_CTRL_RATE", "SYS_AUTOSTART"):
        assert name in store, name
    assert all(len(p.name) <= 16 for p in store)
    assert len({p.name for p in store}) == len(store)
    assert store.get("SYS_AUTOSTART").kind == INT32 and store.get("FOR_X_K1").kind == REAL32


def test_set_validates_and_queues_changes() -> None:
    store, _ = _store()
    p, err = store.set("FOR_Z_K1", 3.3)
    assert err is None and p.value == f32(3.3)
    assert [q.name for q in store.take_changes()] == ["FOR_Z_K1"]
    assert store.take_changes() == []
    for name, value, why in (("FOR_Z_K1", math.nan, "finite"), ("FOR_Z_MU", 2.0, "range"),
                             ("MAV_SYS_ID", 2, "read-only"), ("NAV_DLL_ACT", 1.5, "integer"),
                             ("NOPE", 1.0, "unknown")):
        _, err = store.set(name, value)
        assert err is not None and why in err, (name, err)
    assert store.take_changes() == []  # rejected sets change nothing
    p, err = store.set_wire("NAV_DLL_ACT", int_to_wire(2), INT32)
    assert err is None and p.value == 2


def test_yaml_round_trip_and_one_line_errors(tmp_path) -> None:
    store, _ = _store()
    store.set("MIS_TAKEOFF_ALT", 4.0)
    path = tmp_path / "p.yaml"
    store.save_yaml(path)
    other, _ = _store()
    other.load_yaml(path)
    assert other.value("MIS_TAKEOFF_ALT") == 4.0 and other.as_dict() == store.as_dict()
    bad = tmp_path / "bad.yaml"
    for text, what in (("MIS_TAKEOFF_ALT: high\n", "must be a number"),
                       ("NOPE: 1\n", "unknown parameter 'NOPE'"),
                       ("MIS_TAKEOFF_ALT: 1000\n", "out of range"), ("[1, 2]\n", "mapping"),
                       ("a: [\n", "not valid YAML")):
        bad.write_text(text)
        with pytest.raises(UserError) as exc:
            other.load_yaml(bad)
        assert str(bad) in str(exc.value) and what in str(exc.value)
        assert "\n" not in str(exc.value)


def _fly(stack: ControlStack, n: int) -> None:
    for k in range(n):
        stack.update(VehicleState(t=k * DT, pos=(0.0, 0.0, 0.9)), Reference(pos=(0, 0, 1)))


def test_live_gain_change_reaches_the_controller_and_keeps_its_memory() -> None:
    af = load_airframe()
    tree = resolve_gains(controller_class("foritsm"), None)
    ctrl = load_controller("foritsm", af, DT)
    stack = ControlStack(ctrl, af, DT)
    _fly(stack, 50)
    live = LiveGains("foritsm", tree, af, DT)
    ops, filt = ctrl._ops, list(ctrl.cmd_filter.x)
    new, restarted = live.apply(ctrl, {"axes.z.kappa1": 3.5})
    assert new is not ctrl and new.k1[2] == 3.5 and new.k1[0] == ctrl.k1[0]
    assert restarted == [] and new._ops is ops and new.cmd_filter.x == filt
    assert new._k == ctrl._k and new.sat == ctrl.sat
    stack.set_controller(new)
    _fly(stack, 5)
    assert stack.controller is new
    newer, restarted = live.apply(new, {"axes.z.beta": 0.6})  # a new kernel: memory restarts
    assert restarted == ["_ops"] and newer._ops is not ops
    assert live.tree["axes"]["z"]["beta"] == 0.6 and live.tree["axes"]["z"]["kappa1"] == 3.5


def test_live_change_of_pid_keeps_integrators() -> None:
    af = load_airframe()
    ctrl = load_controller("pid", af, DT)
    stack = ControlStack(ctrl, af, DT)
    _fly(stack, 100)
    assert ctrl.i_vel[2] != 0.0
    live = LiveGains("pid", resolve_gains(controller_class("pid"), None), af, DT)
    new, _ = live.apply(ctrl, {"MPC_Z_P": 1.5})
    assert new.pos_p[2] == 1.5 and new.i_vel == ctrl.i_vel
