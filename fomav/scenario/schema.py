"""Scenario files: load and validate YAML into a typed :class:`Scenario`.

Both the orchestration layer and the flight-controller process read scenarios,
so this module must not import ``sim``. Disturbances and sensors belong to the
simulator: they are kept raw here (only their outer shape is checked) and the
runner validates them with ``sim.disturbances.parse_disturbances`` before
anything starts. Every violation is one :class:`~fomav.errors.UserError` line
naming file, line, key path and what is expected. Top-level sections are a
table (:data:`SECTIONS`) so later entry types (faults, link faults, missions)
are one parser function each. Reference: ``docs/scenarios.md``.

``vehicle_overrides``, ``sensors`` and ``link_faults`` are the simulator's too
(kept raw here, validated by ``sim.world.load_world`` in the orchestration
layer: :func:`fomav.scenario.simcheck.check_sim_side`). ``mission`` items are
flown by the FC's commander (:mod:`fomav.scenario.mission`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fomav.scenario.reference import Helix, ReferenceGenerator, TakeoffLand, parse_reference
from fomav.scenario.validate import (
    Ctx,
    KeyPath,
    Vec3,
    format_path,
    integer,
    load_yaml,
    mapping,
    number,
    sequence,
    string,
    vec3,
)

if TYPE_CHECKING:
    from fomav.mission.plan import Item

AXES = ("x", "y", "z", "phi", "theta", "psi")
DEFAULT_VEHICLE = "vehicles/paper-quad.yaml"
PX4_HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home (Zurich)
TILT_BOUND = 1.5  # rad: initial |φ|, |θ| beyond this is not a flyable start
MAX_DURATION = 1e5  # s
MODES = ("lockstep", "realtime")
MAX_SPEED = 100.0  # real-time speed factor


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
class AirborneSpec:
    """``stays_airborne``: altitude above the ground (z = 0) >= ``min_altitude`` in the window."""

    min_altitude: float = 0.1
    start: float = 0.0
    end: float = math.inf


@dataclass(frozen=True, slots=True)
class LandingSpec:
    """``lands_within``: on the ground by ``time`` s, within ``distance`` m of ``at`` (x, y)."""

    time: float = math.inf
    distance: float | None = None
    at: tuple[float, float] | None = None  # None: the reference's last x, y


@dataclass(frozen=True, slots=True)
class Criteria:
    """Pass/fail limits (all optional); see :func:`fomav.scenario.metrics.check_criteria`."""

    limits: dict[str, float] = field(default_factory=dict)  # e.g. max_position_rms
    per_axis: dict[str, dict[str, float]] = field(default_factory=dict)  # ise/iae/itae/rms/max
    stays_airborne: AirborneSpec | None = None
    lands_within: LandingSpec | None = None


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """``sweep``: seeds per grid point and the grid (key path -> values)."""

    seeds: int = 1
    grid: dict[str, list[Any]] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class Scenario:
    """A validated scenario file."""

    source: Path
    name: str
    description: str = ""
    duration: float = 8 * math.pi
    seed: int = 0
    rates: Rates = Rates()
    mode: str = "lockstep"
    speed: float | None = None  # real time: 1 unless given; lockstep: a pace if given
    vehicle: Path = Path(DEFAULT_VEHICLE)
    vehicle_overrides: dict[str, Any] = field(default_factory=dict)
    home: Home = Home()
    initial_state: InitialState = InitialState()
    ground: bool = False
    reference: ReferenceGenerator | None = Helix()
    mission: tuple[Item, ...] | None = None
    controller: ControllerSpec = ControllerSpec()
    disturbances: list[dict[str, Any]] = field(default_factory=list)
    criteria: Criteria = Criteria()
    sensors: dict[str, Any] = field(default_factory=dict)
    link_faults: list[dict[str, Any]] = field(default_factory=list)
    sweep: SweepSpec | None = None
    params: dict[str, float] = field(default_factory=dict)  # autopilot parameters (FC)
    marks: dict[Any, int] = field(default_factory=dict, compare=False, repr=False)

    @property
    def realtime(self) -> bool:
        return self.mode == "realtime"

    def clock(self, realtime: bool | None = None,
              speed: float | None = None) -> tuple[bool, float | None]:
        """``(realtime, speed)`` of a SITL flight: the options given, else the file's; real
        time at 1x unless a speed is given, lockstep unpaced unless one is."""
        rt = self.realtime if realtime is None else realtime
        spd = self.speed if speed is None else speed
        return rt, (1.0 if rt and spd is None else spd)

    def line_of(self, path: str) -> int | None:
        """Line of a key path written like ``disturbances[3].terms[0]`` (sim's messages)."""
        return Ctx(self.source, self.marks).line(parse_key_path(path))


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


def _typed_list(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> list[dict[str, Any]]:
    """A list of ``{type: ..., ...}`` entries, kept raw (the simulator validates the rest)."""
    entries = sequence(ctx, value if value is not None else [], path)
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or not isinstance(entry.get("type"), str):
            raise ctx.error(path + (i,), "must be a mapping with a 'type' "
                            f"(see docs/scenarios.md, {path[0]})")
    return entries


def _mode(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> str:
    return string(ctx, value, path, choices=MODES)


def _speed(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> float:
    return number(ctx, value, path, lo=0.0, hi=MAX_SPEED, lo_open=True)


def _flag(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> bool:
    if not isinstance(value, bool):
        raise ctx.error(path, f"must be true or false, got {value!r}")
    return value


def _vehicle_overrides(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> dict[str, Any]:
    if value is None:
        return {}
    return mapping(ctx, value, path, value.keys() if isinstance(value, dict) else ())


def _sweep(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> SweepSpec:
    spec = mapping(ctx, value, path, ("seeds", "grid"))
    seeds = integer(ctx, spec.get("seeds", 1), path + ("seeds",), lo=1, hi=100_000)
    grid_raw = spec.get("grid", {})
    grid = mapping(ctx, grid_raw, path + ("grid",), grid_raw.keys()
                   if isinstance(grid_raw, dict) else ())
    out: dict[str, list[Any]] = {}
    for key, values in grid.items():
        p = path + ("grid", key)
        if not isinstance(key, str) or not key:
            raise ctx.error(p, "must be a key path such as 'controller' or "
                            "'disturbances[0].terms[0].amp'")
        try:
            first = parse_key_path(key)[0]
        except ValueError as exc:
            raise ctx.error(p, f"not a key path ({exc})") from None
        if first in ("seed", "sweep", "name"):
            raise ctx.error(p, "cannot be swept (seeds: sweep.seeds or --seeds)")
        if not isinstance(values, list) or not values:
            raise ctx.error(p, f"must be a non-empty list of values, got {values!r}")
        out[key] = values
    return SweepSpec(seeds, out)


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
CRITERIA_LIMITS += (
    "max_thrust_rms",        # N, control effort: RMS of U1
    "max_torque_rms",        # N m, control effort: RMS of |(U2, U3, U4)|
)
CRITERIA_PER_AXIS = ("ise", "iae", "itae", "rms", "max_error")
CRITERIA_EVENTS = ("stays_airborne", "lands_within")


def _airborne(ctx: Ctx, value: Any, path: KeyPath) -> AirborneSpec | None:
    if isinstance(value, bool):
        return AirborneSpec() if value else None
    spec = mapping(ctx, value, path, ("min_altitude", "start", "end"))
    start = number(ctx, spec.get("start", 0.0), path + ("start",), lo=0.0)
    end = number(ctx, spec.get("end", math.inf), path + ("end",), lo=0.0) \
        if "end" in spec else math.inf
    if end <= start:
        raise ctx.error(path + ("end",), f"must be greater than start ({start:g}), got {end:g}")
    return AirborneSpec(number(ctx, spec.get("min_altitude", 0.1), path + ("min_altitude",),
                               lo=0.0), start, end)


def _landing(ctx: Ctx, value: Any, path: KeyPath) -> LandingSpec:
    spec = mapping(ctx, value, path, ("time", "distance", "at"), required=("time",))
    at = spec.get("at")
    if at is not None:
        if not isinstance(at, list) or len(at) != 2:
            raise ctx.error(path + ("at",), "must be a list of 2 numbers [x, y] (m)")
        at = tuple(number(ctx, v, path + ("at", i)) for i, v in enumerate(at))
    dist = (number(ctx, spec["distance"], path + ("distance",), lo=0.0, lo_open=True)
            if "distance" in spec else None)
    return LandingSpec(number(ctx, spec["time"], path + ("time",), lo=0.0, lo_open=True), dist,
                       at)


def _criteria(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> Criteria:
    spec = mapping(ctx, value, path, CRITERIA_LIMITS + CRITERIA_PER_AXIS + CRITERIA_EVENTS)
    limits = {k: number(ctx, spec[k], path + (k,), lo=0.0, lo_open=True)
              for k in CRITERIA_LIMITS if k in spec}
    per_axis: dict[str, dict[str, float]] = {}
    for kind in CRITERIA_PER_AXIS:
        if kind in spec:
            axes = mapping(ctx, spec[kind], path + (kind,), AXES)
            per_axis[kind] = {a: number(ctx, v, path + (kind, a), lo=0.0, lo_open=True)
                              for a, v in axes.items()}
    airborne = (_airborne(ctx, spec["stays_airborne"], path + ("stays_airborne",))
                if "stays_airborne" in spec else None)
    landing = (_landing(ctx, spec["lands_within"], path + ("lands_within",))
               if "lands_within" in spec else None)
    return Criteria(limits, per_axis, airborne, landing)


def _sensors(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ctx.error(path, "must be a mapping (the simulator's sensor settings)")
    return value


def _params(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> dict[str, float]:
    """``NAME: value`` autopilot parameters; checked against the table in
    :func:`_check_params` (fomav/params/scenario.py)."""
    if value is None:
        return {}
    spec = mapping(ctx, value, path, value.keys() if isinstance(value, dict) else ())
    out: dict[str, float] = {}
    for name, v in spec.items():
        if not isinstance(name, str):
            raise ctx.error(path + (str(name),), "must be a parameter name")
        out[name] = number(ctx, v, path + (name,), expr=False)
    return out


def _check_params(ctx: Ctx, kwargs: dict[str, Any]) -> None:
    """``params`` names and ranges against the parameter table of the scenario's controller
    (a user controller's ``USR_`` gains are the FC's to check)."""
    from fomav.control import BUILTIN, controller_class, resolve_gains
    from fomav.params.scenario import check_params
    from fomav.params.table import build_store, builtin_trees

    name = kwargs.get("controller", ControllerSpec()).name
    builtin = name if name in BUILTIN else "foritsm"
    store = build_store(builtin_trees(builtin, resolve_gains(controller_class(builtin), None)),
                        float(kwargs.get("rates", Rates()).control))
    check_params(store, kwargs["params"], lambda n, why: ctx.error(("params", n), why),
                 skip_user=name not in BUILTIN)


def _mission(ctx: Ctx, value: Any, path: KeyPath, _: dict) -> tuple[Item, ...]:
    from fomav.scenario.mission import parse_mission  # MAVLink's items: only with a mission

    return parse_mission(ctx, value, path)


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
    "mode": _mode,
    "speed": _speed,
    "vehicle": _vehicle,
    "vehicle_overrides": _vehicle_overrides,
    "home": _home,
    "initial_state": _initial_state,
    "ground": _flag,
    "reference": lambda c, v, p, _: parse_reference(c, v, p),
    "mission": _mission,
    "controller": _controller,
    "disturbances": _typed_list,
    "criteria": _criteria,
    "sensors": _sensors,
    "link_faults": _typed_list,
    "sweep": _sweep,
    "params": _params,
}
REQUIRED = ("name", "duration")


def parse_key_path(text: str) -> KeyPath:
    """``"disturbances[0].terms[1].amp"`` -> ``("disturbances", 0, "terms", 1, "amp")``."""
    out: list[str | int] = []
    for part in text.split("."):
        name, _, rest = part.partition("[")
        if name:
            out.append(name)
        elif not out or not rest:
            raise ValueError(f"empty name in {text!r}")
        while rest:
            index, sep, rest = rest.partition("]")
            if not sep or not index.isdigit():
                raise ValueError(f"bad index in {text!r}")
            out.append(int(index))
            if rest:
                if not rest.startswith("["):
                    raise ValueError(f"expected '[' or '.' after ']' in {text!r}")
                rest = rest[1:]
    if format_path(tuple(out)) != text:
        raise ValueError(f"cannot read {text!r}")
    return tuple(out)


def _cross_checks(ctx: Ctx, top: dict[str, Any], kwargs: dict[str, Any]) -> None:
    """Rules that tie sections together (one flight: a trajectory or a mission)."""
    if ("reference" in top) == ("mission" in top):
        raise ctx.error((), "give exactly one of 'reference' (a trajectory) or 'mission' "
                        "(items flown by the commander)")
    if "mission" in top:
        kwargs["reference"] = None
        if kwargs.get("ground") is False:
            raise ctx.error(("ground",), "a mission starts landed: it needs 'ground: true' "
                            "(the default with a mission)")
    if "ground" not in top:  # missions and takeoff/land sequences start on the ground
        kwargs["ground"] = "mission" in top or isinstance(kwargs.get("reference"), TakeoffLand)


def parse_scenario(data: Any, ctx: Ctx) -> Scenario:
    """Validate plain YAML data (with ``ctx`` for error lines) into a :class:`Scenario`."""
    if not isinstance(data, dict):
        raise ctx.error((), "a scenario file must be a mapping of keys "
                        f"({', '.join(SECTIONS)})")
    top = mapping(ctx, data, (), SECTIONS, required=REQUIRED)
    kwargs: dict[str, Any] = {"vehicle": (ctx.source.parent / DEFAULT_VEHICLE).resolve()}
    for key, value in top.items():
        kwargs[key] = SECTIONS[key](ctx, value, (key,), kwargs)
    _cross_checks(ctx, top, kwargs)
    if kwargs.get("params"):
        _check_params(ctx, kwargs)
    return Scenario(source=ctx.source, marks=dict(ctx.marks), **kwargs)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; any problem is a one-line ``UserError``."""
    data, ctx = load_yaml(path, "scenario")
    return parse_scenario(data, ctx)
