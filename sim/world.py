"""The world part of a scenario file, as the simulator reads it.

A scenario (docs/scenarios.md) also holds the reference, the controller and
the criteria: those belong to the flight controller and the runner, which
validate them; the simulator reads only ``vehicle`` (and ``vehicle_overrides``,
merged over it), ``initial_state``, ``home``, ``disturbances``, ``sensors``
(with ``sensors.faults``), ``link_faults``, ``seed``, ``duration`` and
``rates`` and ignores the other keys. Every error is one :class:`SimConfigError` line
naming the file and the key path.

The vehicle file may hold a ``sensors:`` section too (the vehicle's own
sensors); the scenario's section overrides it key by key per sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mavshared.expr import evaluate
from sim.disturbances import DisturbanceSet, parse_disturbances
from sim.errors import SimConfigError
from sim.faults import Fault, parse_faults
from sim.linkfaults import LinkFault, parse_link_faults
from sim.sensors import DEFAULT_SENSORS, Home, SensorConfig, checked_mapping, parse_sensors
from sim.vehicle import DEFAULT_VEHICLE, YAML_LOADER, VehicleParams, load_vehicle

Vec3 = tuple[float, float, float]
_STATE_KEYS = ("position", "velocity", "euler", "euler_rate")


@dataclass(frozen=True, slots=True)
class World:
    """Everything the simulator needs besides its command-line options."""

    vehicle_path: Path
    params: VehicleParams
    position: Vec3 = (0.0, 0.0, 0.0)  # paper frame NWU, m, relative to home
    velocity: Vec3 = (0.0, 0.0, 0.0)
    euler: Vec3 = (0.0, 0.0, 0.0)  # (φ, θ, ψ), rad
    euler_rate: Vec3 = (0.0, 0.0, 0.0)
    home: Home = Home()
    disturbances: DisturbanceSet = field(default_factory=DisturbanceSet)
    sensors: SensorConfig = DEFAULT_SENSORS
    seed: int = 0
    duration: float | None = None  # s; None = until stopped
    physics_rate: int | None = None  # Hz, from ``rates.physics``
    control_rate: int | None = None  # Hz, from ``rates.control``
    sensor_faults: tuple[Fault, ...] = ()  # ``sensors.faults`` (sim/faults.py)
    link_faults: tuple[LinkFault, ...] = ()  # ``link_faults`` with ``link: sim`` (applied here)
    gcs_link_faults: tuple[LinkFault, ...] = ()  # ``link: gcs``: validated, the FC applies them

    @property
    def sitl_only(self) -> list[str]:
        """What only the SITL pair has (the in-process loop has ideal sensors and no link)."""
        return [name for name, v in (("sensors.faults", self.sensor_faults),
                                     ("link_faults", self.link_faults + self.gcs_link_faults))
                if v]



def _read_yaml(path: Path, what: str) -> Any:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SimConfigError(f"{path}: {what} file not found") from None
    except OSError as exc:
        raise SimConfigError(f"{path}: cannot read {what} file ({exc.strerror})") from None
    try:
        return yaml.load(text, Loader=YAML_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SimConfigError(f"{path}: not valid YAML ({first})") from None


def _number(value: Any, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    """A finite number, or a small expression such as ``"8*pi"``, within ``[lo, hi]``."""
    if isinstance(value, str):
        try:
            value = evaluate(value)
        except ValueError:
            raise SimConfigError(f"{where}: not a number or expression: {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SimConfigError(f"{where}: must be a finite number, got {value!r}")
    if not lo <= value <= hi:
        raise SimConfigError(f"{where}: must be in [{lo:g}, {hi:g}], got {value!r}")
    return float(value)


def _vec3(value: Any, where: str) -> Vec3:
    if not isinstance(value, list) or len(value) != 3:
        raise SimConfigError(f"{where}: must be a list of 3 numbers, got {value!r}")
    x, y, z = (_number(v, f"{where}[{i}]") for i, v in enumerate(value))
    return (x, y, z)


def _integer(value: Any, where: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise SimConfigError(f"{where}: must be an integer in {lo}..{hi}, got {value!r}")
    return value


def _home(value: Any, src: str) -> Home:
    spec = checked_mapping(value, f"{src}: home", ("lat", "lon", "alt"))
    d = Home()
    return Home(
        lat=_number(spec.get("lat", d.lat), f"{src}: home.lat", -89.0, 89.0),
        lon=_number(spec.get("lon", d.lon), f"{src}: home.lon", -180.0, 180.0),
        alt=_number(spec.get("alt", d.alt), f"{src}: home.alt", -500.0, 10_000.0),
    )


def vehicle_sensors(path: Path) -> SensorConfig:
    """The vehicle file's own ``sensors:`` section over the defaults (absent = defaults)."""
    tree = _read_yaml(path, "vehicle")
    section = tree.get("sensors") if isinstance(tree, dict) else None
    return parse_sensors(section, str(path))


def load_world(scenario: str | Path | None = None, vehicle: str | Path | None = None) -> World:
    """Read the world part of ``scenario`` (or defaults); ``vehicle`` overrides its vehicle."""
    tree: dict[str, Any] = {}
    src = "<defaults>"
    base = Path.cwd()
    if scenario is not None:
        path = Path(scenario)
        data = _read_yaml(path, "scenario")
        if not isinstance(data, dict):
            raise SimConfigError(f"{path}: a scenario file must be a mapping of keys")
        tree, src, base = data, str(path), path.parent
    if vehicle is not None:
        vpath = Path(vehicle)
    elif "vehicle" in tree:
        if not isinstance(tree["vehicle"], str):
            raise SimConfigError(f"{src}: vehicle: must be a path (relative to the scenario)")
        vpath = (base / tree["vehicle"]).resolve()
    else:
        vpath = DEFAULT_VEHICLE
    params = load_vehicle(vpath, tree.get("vehicle_overrides"), f"{src}: vehicle_overrides")
    state = checked_mapping(tree.get("initial_state"), f"{src}: initial_state", _STATE_KEYS)
    vec = {k: _vec3(state[k], f"{src}: initial_state.{k}") if k in state else (0.0, 0.0, 0.0)
           for k in _STATE_KEYS}
    rates = checked_mapping(tree.get("rates"), f"{src}: rates", ("physics", "control"))
    duration = tree.get("duration")
    sensors_spec = tree.get("sensors")
    faults: list[Fault] = []
    if isinstance(sensors_spec, dict) and "faults" in sensors_spec:
        sensors_spec = dict(sensors_spec)
        faults = parse_faults(sensors_spec.pop("faults"), src)
    sensors = parse_sensors(sensors_spec, src, default=vehicle_sensors(vpath))
    link = parse_link_faults(tree.get("link_faults"), src)
    seed = _integer(tree.get("seed", 0), f"{src}: seed", 0, 2**32 - 1)
    return World(
        vehicle_path=vpath,
        params=params,
        position=vec["position"],
        velocity=vec["velocity"],
        euler=vec["euler"],
        euler_rate=vec["euler_rate"],
        home=_home(tree.get("home"), src),
        disturbances=parse_disturbances(tree.get("disturbances"), src, params, seed=seed),
        sensors=sensors,
        seed=seed,
        duration=None if duration is None else _number(duration, f"{src}: duration", 0.0, 1e7),
        physics_rate=(_integer(rates["physics"], f"{src}: rates.physics", 1, 100_000)
                      if "physics" in rates else None),
        control_rate=(_integer(rates["control"], f"{src}: rates.control", 1, 100_000)
                      if "control" in rates else None),
        sensor_faults=tuple(faults),
        link_faults=tuple(f for f in link if f.link == "sim"),
        gcs_link_faults=tuple(f for f in link if f.link == "gcs"),
    )
