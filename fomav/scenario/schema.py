"""Scenario files: load and validate YAML into a typed :class:`Scenario`.

Both the orchestration layer and the flight-controller process read scenarios,
so this module must not import ``sim``. Disturbances and sensors belong to the
simulator: they are kept raw here (only their outer shape is checked) and the
runner validates them with ``sim.disturbances.parse_disturbances`` before
anything starts. Every violation is one :class:`~fomav.errors.UserError` line
naming file, line, key path and what is expected. Top-level sections are a
table (:data:`SECTIONS`) so later entry types (faults, link faults, missions)
are one parser function each. Reference: ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fomav.scenario.reference import Helix, ReferenceGenerator, parse_reference
from fomav.scenario.validate import (
    Ctx,
    KeyPath,
    Vec3,
    integer,
    load_yaml,
    mapping,
    number,
    sequence,
    string,
    vec3,
)

AXES = ("x", "y", "z", "phi", "theta", "psi")
DEFAULT_VEHICLE = "vehicles/paper-quad.yaml"
PX4_HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home (Zurich)
TILT_BOUND = 1.5  # rad: initial |φ|, |θ| beyond this is not a flyable start
MAX_DURATION = 1e5  # s


@dataclass(frozen=True, slots=True)
class Rates:
    """Physics (RK4) and control rates in Hz; ``control`` divides ``physics``."""

    physics: int = 1000
    control: int = 500

    @property
    def substeps(self) -> int:
        return self.physics // self.control


@dataclass(frozen=True, slots=True)
class Home:
    lat: float = PX4_HOME[0]
    lon: float = PX4_HOME[1]
    alt: float = PX4_HOME[2]


@dataclass(frozen=True, slots=True)
class InitialState:
    """Paper frame (NWU, z up), SI, Euler ``(φ, θ, ψ)`` in rad."""

    position: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    euler: Vec3 = (0.0, 0.0, 0.0)
    euler_rate: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """Which controller, and its gains: a file (``gains_file``) or inline overrides."""

    name: str = "foritsm"
    gains_file: Path | None = None
    gains_overrides: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Criteria:
    """Pass/fail limits (all optional); see :func:`fomav.scenario.metrics.check_criteria`."""

    limits: dict[str, float] = field(default_factory=dict)  # e.g. max_position_rms
    per_axis: dict[str, dict[str, float]] = field(default_factory=dict)  # ise/iae/itae


@dataclass(frozen=True, slots=True)
class Scenario:
    """A validated scenario file."""

    source: Path
    name: str
    description: str = ""
    duration: float = 8 * math.pi
    seed: int = 0
    rates: Rates = Rates()
    vehicle: Path = Path(DEFAULT_VEHICLE)
    home: Home = Home()
    initial_state: InitialState = InitialState()
    reference: ReferenceGenerator = Helix()
    controller: ControllerSpec = ControllerSpec()
    disturbances: list[dict[str, Any]] = field(default_factory=list)
    criteria: Criteria = Criteria()
    sensors: dict[str, Any] = field(default_factory=dict)


# --- section parsers: (ctx, value, path, scenario-so-far kwargs) -> value ---------

def _duration(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> float:
    return number(ctx, value, path, lo=0.0, hi=MAX_DURATION, lo_open=True)


def _rates(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> Rates:
    spec = mapping(ctx, value, path, ("physics", "control"))
    physics = integer(ctx, spec.get("physics", 1000), path + ("physics",), lo=50, hi=100_000)
    control = integer(ctx, spec.get("control", 500), path + ("control",), lo=10, hi=physics)
    if physics % control:
        raise ctx.error(path + ("control",),
                        f"must divide rates.physics ({physics}), got {control}")
    return Rates(physics, control)


def _vehicle(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> Path:
    resolved = (ctx.source.parent / string(ctx, value, path)).resolve()
    if not resolved.is_file():
        raise ctx.error(path, f"vehicle file {resolved} not found (path is relative to the "
                        "scenario file)")
    return resolved


def _home(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> Home:
    spec = mapping(ctx, value, path, ("lat", "lon", "alt"))
    return Home(
        lat=number(ctx, spec.get("lat", PX4_HOME[0]), path + ("lat",), -90.0, 90.0),
        lon=number(ctx, spec.get("lon", PX4_HOME[1]), path + ("lon",), -180.0, 180.0),
        alt=number(ctx, spec.get("alt", PX4_HOME[2]), path + ("alt",), -500.0, 10_000.0),
    )


def _initial_state(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> InitialState:
    spec = mapping(ctx, value, path, ("position", "velocity", "euler", "euler_rate"))
    zero = [0.0, 0.0, 0.0]
    euler = vec3(ctx, spec.get("euler", zero), path + ("euler",), bound=math.pi)
    for i in (0, 1):
        if abs(euler[i]) > TILT_BOUND:
            raise ctx.error(path + ("euler", i), f"|φ|, |θ| must be <= {TILT_BOUND} rad, "
                            f"got {euler[i]:g}")
    return InitialState(
        position=vec3(ctx, spec.get("position", zero), path + ("position",), 1e4),
        velocity=vec3(ctx, spec.get("velocity", zero), path + ("velocity",), 100.0),
        euler=euler,
        euler_rate=vec3(ctx, spec.get("euler_rate", zero), path + ("euler_rate",), 50.0),
    )


def _controller(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> ControllerSpec:
    spec = mapping(ctx, value, path, ("name", "gains"))
    name = string(ctx, spec.get("name", "foritsm"), path + ("name",))
    gains = spec.get("gains")
    if gains is None:
        return ControllerSpec(name)
    if isinstance(gains, str):
        return ControllerSpec(name, gains_file=(ctx.source.parent / gains).resolve())
    if isinstance(gains, dict):
        return ControllerSpec(name, gains_overrides=gains)
    raise ctx.error(path + ("gains",), "must be a gains file path or a mapping of overrides")


def _disturbances(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> list[dict[str, Any]]:
    entries = sequence(ctx, value if value is not None else [], path)
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not isinstance(entry.get("type"), str):
            raise ctx.error(path + (i,), "must be a mapping with a 'type' "
                            "(see docs/scenarios.md, disturbances)")
    return entries


# criteria: name -> (metric it limits, lower bound of the limit)
CRITERIA_LIMITS = (
    "max_position_rms",      # m, RMS of |p - p_d|
    "max_position_error",    # m, max of |p - p_d|
    "max_settling_time",     # s
    "max_attitude_error",    # rad, max |e_φ|, |e_θ|, |e_ψ| after the first second
    "max_iadu_thrust",       # N
    "max_iadu_torque",       # N m
    "max_sigma",             # max |σ| after the first second
)
CRITERIA_PER_AXIS = ("ise", "iae", "itae")


def _criteria(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> Criteria:
    spec = mapping(ctx, value, path, CRITERIA_LIMITS + CRITERIA_PER_AXIS)
    limits = {k: number(ctx, spec[k], path + (k,), lo=0.0, lo_open=True)
              for k in CRITERIA_LIMITS if k in spec}
    per_axis: dict[str, dict[str, float]] = {}
    for kind in CRITERIA_PER_AXIS:
        if kind in spec:
            axes = mapping(ctx, spec[kind], path + (kind,), AXES)
            per_axis[kind] = {a: number(ctx, v, path + (kind, a), lo=0.0, lo_open=True)
                              for a, v in axes.items()}
    return Criteria(limits, per_axis)


def _sensors(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ctx.error(path, "must be a mapping (the simulator's sensor settings)")
    return value


def _text(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> str:
    if not isinstance(value, str):
        raise ctx.error(path, "must be a string")
    return value


SectionParser = Callable[[Ctx, Any, KeyPath, dict], Any]
SECTIONS: dict[str, SectionParser] = {
    "name": lambda c, v, p, _: string(c, v, p),
    "description": _text,
    "duration": _duration,
    "seed": lambda c, v, p, _: integer(c, v, p, lo=0, hi=2**32 - 1),
    "rates": _rates,
    "vehicle": _vehicle,
    "home": _home,
    "initial_state": _initial_state,
    "reference": lambda c, v, p, _: parse_reference(c, v, p),
    "controller": _controller,
    "disturbances": _disturbances,
    "criteria": _criteria,
    "sensors": _sensors,
}
REQUIRED = ("name", "duration", "reference")


def parse_scenario(data: Any, ctx: Ctx) -> Scenario:
    """Validate plain YAML data (with ``ctx`` for error lines) into a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ctx.error((), "a scenario file must be a mapping of keys "
                        f"({', '.join(SECTIONS)})")
    top = mapping(ctx, data, (), SECTIONS, required=REQUIRED)
    kwargs: dict[str, Any] = {"vehicle": (ctx.source.parent / DEFAULT_VEHICLE).resolve()}
    for key, value in top.items():
        kwargs[key] = SECTIONS[key](ctx, value, (key,), kwargs)
    return Scenario(source=ctx.source, **kwargs)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; any problem is a one-line ``UserError``."""
    data, ctx = load_yaml(path, "scenario")
    return parse_scenario(data, ctx)
