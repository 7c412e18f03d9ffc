"""Vehicle constants of eq. (49) and the rotor set, read from a vehicle YAML file.

The same file is read by the flight controller (``fomav/control/airframe.py``):
the two processes share data files, never code. Paper frame (world NWU, body
FLU), SI units; docs/model.md says where each value comes from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from mavshared.datafiles import data_dir
from sim.errors import SimConfigError

# libyaml's parser when PyYAML has it: 5-10x faster, the same documents and error marks
YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

DEFAULT_VEHICLE = data_dir("scenarios") / "vehicles" / "paper-quad.yaml"

ROT_AXES = ("phi", "theta", "psi")
DRAG_FORMS = ("abs", "square")

# Every key the file may hold (a typo is an error, not a silently ignored key).
_KEYS: dict[str, tuple[str, ...]] = {
    "": ("name", "g", "mass", "inertia", "rotor_inertia", "drag", "rotors",
         "sensors"),  # sensors: read and validated by sim/sensors.py (sim/world.py)
    "inertia": ("Jxx", "Jyy", "Jzz"),
    "drag": ("translational", "rotational", "rotational_form"),
    "drag.translational": ("x", "y", "z"),
    "drag.rotational": ROT_AXES,
    "rotors": (
        "thrust_coefficient", "drag_coefficient", "omega_max", "omega_min",
        "time_constant", "layout",
    ),
}
_ROTOR_KEYS = ("x", "y", "spin")
MAX_ROTORS = 16  # HIL_ACTUATOR_CONTROLS carries 16 motor controls


@dataclass(frozen=True, slots=True)
class RotorSpec:
    """One rotor: body FLU position (m) in the z = 0 plane, spin +1 = CCW seen from above."""

    x: float
    y: float
    spin: int


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Every constant of the vehicle file (Table 1 plus what the paper leaves out)."""

    name: str
    g: float  # m/s^2
    mass: float  # m, kg
    Jxx: float  # kg m^2
    Jyy: float
    Jzz: float
    Irr: float  # rotor inertia I_rr, kg m^2
    drag_xyz: tuple[float, float, float]  # ϑ_x, ϑ_y, ϑ_z, N s/m (linear, eq. 49)
    drag_rot: tuple[float, float, float]  # ϑ_φ, ϑ_θ, ϑ_ψ
    drag_rot_form: str  # "abs": ϑ η̇|η̇| ; "square": ϑ η̇² as printed
    b: float  # thrust coefficient, N s^2
    d: float  # rotor reaction-torque coefficient, N m s^2
    omega_max: float  # rad/s
    omega_min: float  # rad/s
    time_constant: float  # τ_m, s (0 = no lag)
    rotors: tuple[RotorSpec, ...]

    @property
    def thrust_max(self) -> float:
        """All rotors at ω_max, N."""
        return len(self.rotors) * self.b * self.omega_max**2

    @property
    def thrust_to_weight(self) -> float:
        return self.thrust_max / (self.mass * self.g)

    @property
    def hover_omega(self) -> float:
        """Equal rotor speed that carries the weight, rad/s."""
        return math.sqrt(self.mass * self.g / (len(self.rotors) * self.b))


def _where(path: str) -> str:
    return path or "<top level>"


def _section(tree: Any, path: str, source: str) -> dict[str, Any]:
    """The mapping at ``path``, checked for unknown keys."""
    node: Any = tree
    for key in path.split(".") if path else ():
        node = node.get(key) if isinstance(node, dict) else None
        if node is None:
            raise SimConfigError(f"{source}: {path}: missing (see docs/model.md)")
    if not isinstance(node, dict):
        raise SimConfigError(f"{source}: {_where(path)}: expected a mapping, got {node!r}")
    unknown = sorted(set(node) - set(_KEYS[path]))
    if unknown:
        prefix = f"{path}." if path else ""
        raise SimConfigError(
            f"{source}: {prefix}{unknown[0]}: unknown key (expected one of "
            f"{', '.join(_KEYS[path])})"
        )
    return node


def _number(sec: dict[str, Any], key: str, path: str, source: str, lo: float = 0.0,
            strict: bool = True) -> float:
    """A finite number ``> lo`` (``>= lo`` when not strict)."""
    full = f"{path}.{key}" if path else key
    if key not in sec:
        raise SimConfigError(f"{source}: {full}: missing (see docs/model.md)")
    value = sec[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SimConfigError(f"{source}: {full}: must be a finite number, got {value!r}")
    if value < lo or (strict and value == lo):
        rel = ">" if strict else ">="
        raise SimConfigError(f"{source}: {full}: must be {rel} {lo:g}, got {value!r}")
    return float(value)


def _rotors(sec: dict[str, Any], source: str) -> tuple[RotorSpec, ...]:
    layout = sec.get("layout")
    if not isinstance(layout, list) or len(layout) < 4:
        raise SimConfigError(
            f"{source}: rotors.layout: must list at least 4 rotors {{x, y, spin}}, got {layout!r}"
        )
    if len(layout) > MAX_ROTORS:
        raise SimConfigError(f"{source}: rotors.layout: at most {MAX_ROTORS} rotors "
                             f"(HIL_ACTUATOR_CONTROLS carries {MAX_ROTORS} controls), "
                             f"got {len(layout)}")
    out = []
    for i, entry in enumerate(layout):
        path = f"rotors.layout[{i}]"
        if not isinstance(entry, dict):
            raise SimConfigError(f"{source}: {path}: expected {{x: m, y: m, spin: ±1}}")
        unknown = sorted(set(entry) - set(_ROTOR_KEYS))
        if unknown:
            raise SimConfigError(
                f"{source}: {path}.{unknown[0]}: unknown key (expected x, y, spin)"
            )
        x = _number(entry, "x", path, source, -math.inf)
        y = _number(entry, "y", path, source, -math.inf)
        spin = entry.get("spin")
        if spin not in (1, -1) or isinstance(spin, bool):
            raise SimConfigError(f"{source}: {path}.spin: must be 1 or -1, got {spin!r}")
        out.append(RotorSpec(x, y, int(spin)))
    return tuple(out)


def vehicle_from_mapping(tree: Any, source: str) -> VehicleParams:
    """Validate a parsed vehicle mapping; errors name ``source`` and the key path."""
    top = _section(tree, "", source)
    inertia = _section(tree, "inertia", source)
    _section(tree, "drag", source)
    dtr = _section(tree, "drag.translational", source)
    drot = _section(tree, "drag.rotational", source)
    rot = _section(tree, "rotors", source)
    form = tree["drag"].get("rotational_form", "abs")
    if form not in DRAG_FORMS:
        raise SimConfigError(
            f"{source}: drag.rotational_form: must be 'abs' or 'square', got {form!r}"
        )
    name = top.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise SimConfigError(f"{source}: name: must be a string, got {name!r}")
    params = VehicleParams(
        name=name,
        g=_number(top, "g", "", source),
        mass=_number(top, "mass", "", source),
        Jxx=_number(inertia, "Jxx", "inertia", source),
        Jyy=_number(inertia, "Jyy", "inertia", source),
        Jzz=_number(inertia, "Jzz", "inertia", source),
        Irr=_number(top, "rotor_inertia", "", source, strict=False),
        drag_xyz=tuple(_number(dtr, a, "drag.translational", source, strict=False)
                       for a in "xyz"),
        drag_rot=tuple(_number(drot, a, "drag.rotational", source, strict=False)
                       for a in ROT_AXES),
        drag_rot_form=form,
        b=_number(rot, "thrust_coefficient", "rotors", source),
        d=_number(rot, "drag_coefficient", "rotors", source, strict=False),
        omega_max=_number(rot, "omega_max", "rotors", source),
        omega_min=_number(rot, "omega_min", "rotors", source, strict=False),
        time_constant=_number(rot, "time_constant", "rotors", source, strict=False),
        rotors=_rotors(rot, source),
    )
    if params.omega_min >= params.omega_max:
        raise SimConfigError(
            f"{source}: rotors.omega_min: must be less than omega_max "
            f"({params.omega_max:g}), got {params.omega_min:g}"
        )
    return params


def apply_overrides(tree: Any, overrides: Any, where: str) -> Any:
    """A copy of the vehicle ``tree`` with a scenario's ``vehicle_overrides`` merged in.

    Mappings merge key by key (``{inertia: {Jxx: ...}}`` keeps ``Jyy``); any other
    value replaces the file's (``rotors.layout`` as a whole). Keys must be vehicle
    keys; ``where`` (``"<scenario>: vehicle_overrides"``) names them in errors.
    """
    if overrides is None:
        return tree
    if not isinstance(overrides, dict):
        raise SimConfigError(f"{where}: must be a mapping of vehicle keys (docs/model.md)")
    out = dict(tree) if isinstance(tree, dict) else {}
    section = where.partition(": vehicle_overrides")[2].lstrip(".")
    allowed = _KEYS.get(section)
    for key, value in overrides.items():
        if key == "sensors" or (allowed is not None and key not in allowed):
            keys = [k for k in (allowed or ()) if k != "sensors"]
            raise SimConfigError(f"{where}.{key}: unknown vehicle key (expected one of "
                                 f"{', '.join(keys)})")
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = apply_overrides(out[key], value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def load_vehicle(path: str | Path = DEFAULT_VEHICLE, overrides: Any = None,
                 where: str = "") -> VehicleParams:
    """Read and validate a vehicle file; bad input is a one-line :class:`SimConfigError`.

    ``overrides`` (a scenario's ``vehicle_overrides``, errors named by ``where``)
    are merged over the file before validation.
    """
    source = str(path)
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise SimConfigError(f"{source}: vehicle file not found") from None
    except OSError as exc:
        raise SimConfigError(f"{source}: cannot read vehicle file ({exc.strerror})") from None
    try:
        tree = yaml.load(text, Loader=YAML_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SimConfigError(f"{source}: not valid YAML ({first})") from None
    params = vehicle_from_mapping(tree, source)
    if not overrides:
        return params
    where = where or f"{source}: vehicle_overrides"
    try:  # the file itself is valid: a bad value now is an override's
        return vehicle_from_mapping(apply_overrides(tree, overrides, where), "<overrides>")
    except SimConfigError as exc:
        raise SimConfigError(str(exc).replace("<overrides>: ", f"{where}.", 1)) from None
