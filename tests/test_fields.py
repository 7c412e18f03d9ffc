"""fomav.control.fields: slot reads, stores and builds equal to getattr, setattr and the
class's own constructor, compiled and plain; whatever is not such a dataclass goes the
generic way."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from fomav.control.base import Command, VehicleState
from fomav.control.fields import Fields

ROOT = Path(__file__).resolve().parents[1]
STATE = ("t", "pos", "vel", "acc", "euler", "euler_rate", "euler_acc", "omega_r")


@dataclass(slots=True)
class Checked:
    a: float
    b: float = 1.0

    def __post_init__(self) -> None:
        if self.a < 0:
            raise ValueError("a < 0")


@dataclass(slots=True)
class Pair:
    a: float
    b: list = field(default_factory=list)


class Lazy:
    """Not slotted: its fields computed on read."""

    def __getattr__(self, name: str) -> str:
        return name.upper()


def test_build_is_the_constructor() -> None:
    f = Fields(*STATE)
    built = f.build(VehicleState, (0.5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))
    assert type(built) is VehicleState
    assert built == VehicleState(0.5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    assert built.euler_acc is VehicleState(0.0).euler_acc  # the default itself
    full = tuple(float(i) for i in range(8))
    assert f.build(VehicleState, full) == VehicleState(*full)
    with pytest.raises(TypeError):  # too many: the constructor's own error
        f.build(VehicleState, (*full, 9.0))
    c = Fields("thrust", "torque", "attitude_target", "internals")
    cmd = c.build(Command, (1.0, (0.0, 0.1, 0.2), (0.3, 0.4, 0.5), {"x": 1.0}))
    assert cmd == Command(1.0, (0.0, 0.1, 0.2), (0.3, 0.4, 0.5), {"x": 1.0})
    with pytest.raises(TypeError):  # internals' default is a factory: the constructor's way
        c.build(Command, (1.0,))
    assert c.build(Command, (1.0, (0.0, 0.0, 0.0))).internals == {}


def test_a_post_init_or_a_factory_default_runs_as_the_class_says() -> None:
    f = Fields("a", "b")
    assert f.build(Checked, (2.0,)) == Checked(2.0)
    with pytest.raises(ValueError, match="a < 0"):
        f.build(Checked, (-1.0,))
    one, two = f.build(Pair, (1.0,)), f.build(Pair, (1.0,))
    assert one == Pair(1.0) and one.b is not two.b


def test_get_and_set_are_getattr_and_setattr() -> None:
    f = Fields(*STATE)
    s = VehicleState(1.0, pos=(1.0, 2.0, 3.0))
    assert [f.get(s, i) for i in range(8)] == [getattr(s, n) for n in STATE]
    f.set(s, 7, 3.5)
    f.set(s, 1, (0.0, 0.0, 9.0))
    assert s.omega_r == 3.5 and s.pos == (0.0, 0.0, 9.0)
    del s.vel
    with pytest.raises(AttributeError):  # unset: what the attribute read raises
        f.get(s, 2)
    lazy = Fields("pos", "vel")
    assert lazy.get(Lazy(), 1) == "VEL"
    assert lazy.get(s, 0) == (0.0, 0.0, 9.0)  # back to a slotted type


def test_compiled_and_plain_agree() -> None:
    """The same checks with the sources forced (FOMAV_PURE_PYTHON=1)."""
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          __file__, "-k", "not plain_agree"], cwd=ROOT, capture_output=True,
                         text=True, env={**os.environ, "FOMAV_PURE_PYTHON": "1"},
                         timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
