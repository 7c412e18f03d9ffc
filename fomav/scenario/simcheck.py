"""Pre-flight checks: the simulator's half of a scenario and its controllers (orchestration).

The scenario loader (:mod:`fomav.scenario.schema`) must not import ``sim``, so
the parts the simulator owns (vehicle file and ``vehicle_overrides``,
``disturbances``, ``sensors`` and their faults, ``link_faults``, initial state,
home) are checked here by the simulator's own loader, ``sim.world.load_world``,
exactly as ``python -m sim --scenario FILE`` will read them. Its one-line
``SimConfigError`` becomes a :class:`UserError` in the scenario loader's format,
with the line number looked up in the scenario file. :func:`check_controllers`
builds each controller once (cheap), so a bad name or gains file also stops a
run, a comparison or a sweep before anything flies.
"""

from __future__ import annotations

import re
from typing import Any

from fomav.errors import UserError
from fomav.scenario.schema import Scenario, parse_key_path
from sim.errors import SimConfigError

_PATH_RE = re.compile(r"^([A-Za-z_][\w]*(?:\[\d+\]|\.[A-Za-z_]\w*)*): (.*)$")


def sim_error(scenario: Scenario, exc: SimConfigError) -> UserError:
    """``src: a[2].b: what`` -> ``src:LINE: key 'a[2].b': what`` (the loader's format)."""
    text = str(exc)
    prefix = f"{scenario.source}: "
    if text.startswith(prefix):
        m = _PATH_RE.match(text[len(prefix):])
        if m:
            path, what = m.groups()
            try:
                line = scenario.line_of(path)
                parse_key_path(path)
            except ValueError:
                return UserError(text)
            where = f"{scenario.source}:{line}" if line else str(scenario.source)
            return UserError(f"{where}: key '{path}': {what}")
    return UserError(text)


# Sensor faults that replace a sensor's output: two at once would make the output
# depend on the list order, so their windows must not overlap on one sensor.
EXCLUSIVE_FAULTS = ("stuck", "dropout", "gps_loss")


def check_sim_side(scenario: Scenario) -> Any:
    """``sim.world.World`` of the scenario; any problem is a one-line :class:`UserError`."""
    from sim.world import load_world

    try:
        world = load_world(scenario.source)
    except SimConfigError as exc:
        raise sim_error(scenario, exc) from None
    _exclusive_windows(scenario, getattr(world, "sensor_faults", ()))
    return world


def _exclusive_windows(scenario: Scenario, faults: Any) -> None:
    """No two output-replacing faults (:data:`EXCLUSIVE_FAULTS`) overlap on one sensor."""
    seen: list[tuple[int, Any]] = []
    for i, f in enumerate(faults):
        if f.kind not in EXCLUSIVE_FAULTS:
            continue
        for j, g in seen:
            if g.sensor == f.sensor and f.start < g.end and g.start < f.end:
                path = f"sensors.faults[{i}]"
                line = scenario.line_of(path)
                where = f"{scenario.source}:{line}" if line else str(scenario.source)
                raise UserError(
                    f"{where}: key '{path}': window [{f.start:g}, {f.end:g}) overlaps "
                    f"sensors.faults[{j}] [{g.start:g}, {g.end:g}) on sensor {f.sensor} "
                    f"(expected separate windows: {', '.join(EXCLUSIVE_FAULTS)} each replace "
                    "the sensor's output)")
        seen.append((i, f))


def check_controllers(scenario: Scenario, names: list[str] | None = None,
                      gains: str | None = None) -> None:
    """Build each named controller (default: the scenario's) once; a problem is a UserError."""
    from fomav.control import build_controller
    from fomav.control.airframe import load_airframe

    airframe = load_airframe(scenario.vehicle)
    for name in names or [scenario.controller.name]:
        build_controller(scenario, airframe, 1.0 / scenario.rates.control, name, gains)
