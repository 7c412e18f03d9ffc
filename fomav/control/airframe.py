"""What the flight controller knows of its vehicle (PX4 would keep this in params).

Read from the same vehicle YAML file the simulator reads
(``scenarios/vehicles/*.yaml``): the autopilot and the simulator share data
files, never code. Only the keys a controller or the mixer needs are read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fomav.errors import UserError
from fomav.yamlfile import read_yaml
from mavshared.datafiles import data_dir

DEFAULT_VEHICLE = data_dir("scenarios") / "vehicles" / "paper-quad.yaml"


@dataclass(frozen=True, slots=True)
class Rotor:
    x: float  # body FLU position, m
    y: float
    spin: int  # +1 counter-clockwise seen from above


@dataclass(frozen=True, slots=True)
class Airframe:
    """Model constants of eq. (49) and the rotor set, paper frame, SI."""

    g: float
    mass: float
    Jxx: float
    Jyy: float
    Jzz: float
    Irr: float
    drag_xyz: tuple[float, float, float]
    drag_rot: tuple[float, float, float]
    drag_rot_form: str  # "abs" or "square"
    b: float  # thrust coefficient, N s^2
    d: float  # rotor drag (yaw) coefficient, N m s^2
    omega_max: float
    omega_min: float
    motor_time_constant: float
    rotors: tuple[Rotor, ...]

    @property
    def thrust_max(self) -> float:
        return len(self.rotors) * self.b * self.omega_max**2

    @property
    def hover_thrust(self) -> float:
        return self.mass * self.g


def _get(tree: dict[str, Any], path: str, source: Path) -> Any:
    node: Any = tree
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            raise UserError(f"{source}: missing key '{path}' (see docs/model.md)")
        node = node[key]
    return node


def _number(tree: dict[str, Any], path: str, source: Path, positive: bool = True) -> float:
    value = _get(tree, path, source)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise UserError(f"{source}: key '{path}' must be a number, got {value!r}")
    if positive and value <= 0:
        raise UserError(f"{source}: key '{path}' must be > 0, got {value!r}")
    return float(value)


def load_airframe(path: str | Path = DEFAULT_VEHICLE) -> Airframe:
    """Read a vehicle file; a missing file or bad key is a :class:`UserError`."""
    source = Path(path)
    tree = read_yaml(source, "vehicle")
    if not isinstance(tree, dict):
        raise UserError(f"{source}: expected a mapping of vehicle keys")
    layout = _get(tree, "rotors.layout", source)
    if not isinstance(layout, list) or len(layout) < 4:
        raise UserError(f"{source}: key 'rotors.layout' must list at least 4 rotors")
    rotors = []
    for i, entry in enumerate(layout):
        try:
            rotors.append(Rotor(float(entry["x"]), float(entry["y"]), int(entry["spin"])))
        except (KeyError, TypeError, ValueError):
            raise UserError(
                f"{source}: key 'rotors.layout[{i}]' must be {{x: m, y: m, spin: ±1}}"
            ) from None
    form = _get(tree, "drag.rotational_form", source)
    if form not in ("abs", "square"):
        raise UserError(f"{source}: key 'drag.rotational_form' must be 'abs' or 'square'")
    n = lambda p, positive=True: _number(tree, p, source, positive)  # noqa: E731
    return Airframe(
        g=n("g"),
        mass=n("mass"),
        Jxx=n("inertia.Jxx"),
        Jyy=n("inertia.Jyy"),
        Jzz=n("inertia.Jzz"),
        Irr=n("rotor_inertia", False),
        drag_xyz=tuple(n(f"drag.translational.{a}", False) for a in "xyz"),
        drag_rot=tuple(n(f"drag.rotational.{a}", False) for a in ("phi", "theta", "psi")),
        drag_rot_form=form,
        b=n("rotors.thrust_coefficient"),
        d=n("rotors.drag_coefficient"),
        omega_max=n("rotors.omega_max"),
        omega_min=n("rotors.omega_min", False),
        motor_time_constant=n("rotors.time_constant", False),
        rotors=tuple(rotors),
    )
