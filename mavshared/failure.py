"""MAV_CMD_INJECT_FAILURE: which failures fomav injects, read the same way by both ends.

The flight controller answers the ground station (``SYS_FAILURE_EN``, then this
table) and forwards what it accepted over the sim link as the same
COMMAND_LONG; the simulator applies it with its fault engine (``sim/injection.py``)
and acknowledges. Both read the request through :func:`decode` and :func:`check`,
so what the FC accepts is exactly what the simulator applies.

The catalogue follows PX4's (``FailureTable::isSupported``, PX4 main; v1.14's
``simulator_mavlink`` answers the same for these units), less what means nothing
here: gyro, accel, mag and baro ``off`` or ``stuck``; GPS ``off``, ``stuck`` or
``wrong``; motor ``off``; ``ok`` clears a unit. PX4 also accepts motor ``stuck``
and ``wrong``, which only fake its ESC telemetry (fomav has none): UNSUPPORTED here.
Any other unit or type is UNSUPPORTED.

Instances as PX4: ``0`` is every instance, ``1..16`` one instance (motor ``n`` is
``HIL_ACTUATOR_CONTROLS.controls[n-1]``). An instance that does not exist (a second
GPS, motor 7 of 4, 200) is ACCEPTED and changes nothing, as PX4 answers it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as _mav

MAV_CMD_INJECT_FAILURE = _mav.MAV_CMD_INJECT_FAILURE  # 420
ACCEPTED = _mav.MAV_RESULT_ACCEPTED
DENIED = _mav.MAV_RESULT_DENIED
UNSUPPORTED = _mav.MAV_RESULT_UNSUPPORTED

UNITS: dict[int, str] = {
    _mav.FAILURE_UNIT_SENSOR_GYRO: "gyro",
    _mav.FAILURE_UNIT_SENSOR_ACCEL: "accel",
    _mav.FAILURE_UNIT_SENSOR_MAG: "mag",
    _mav.FAILURE_UNIT_SENSOR_BARO: "baro",
    _mav.FAILURE_UNIT_SENSOR_GPS: "gps",
    _mav.FAILURE_UNIT_SYSTEM_MOTOR: "motor",
}
TYPES: dict[int, str] = {
    _mav.FAILURE_TYPE_OK: "ok",
    _mav.FAILURE_TYPE_OFF: "off",
    _mav.FAILURE_TYPE_STUCK: "stuck",
    _mav.FAILURE_TYPE_GARBAGE: "garbage",
    _mav.FAILURE_TYPE_WRONG: "wrong",
    _mav.FAILURE_TYPE_SLOW: "slow",
    _mav.FAILURE_TYPE_DELAYED: "delayed",
    _mav.FAILURE_TYPE_INTERMITTENT: "intermittent",
}
SUPPORTED: dict[str, tuple[str, ...]] = {
    "gyro": ("ok", "off", "stuck"),
    "accel": ("ok", "off", "stuck"),
    "mag": ("ok", "off", "stuck"),
    "baro": ("ok", "off", "stuck"),
    "gps": ("ok", "off", "stuck", "wrong"),
    "motor": ("ok", "off"),
}
MAX_INSTANCE = 16  # PX4: instances 1..16 are addressable, 0 is all of them


@dataclass(frozen=True, slots=True)
class Failure:
    """One request: unit and type by name (numbers where the table has no name)."""

    unit: str
    type: str
    instance: int

    def describe(self) -> str:
        which = "all" if self.instance == 0 else str(self.instance)
        return f"{self.unit} {self.type} (instance {which})"


def _whole(x: float) -> int | None:
    """PX4's ``lroundf`` of a param into a uint8; None for NaN or ±inf."""
    if not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return int(math.floor(x + 0.5)) & 0xFF


def decode(param1: float, param2: float, param3: float) -> Failure | None:
    """COMMAND_LONG params 1-3 -> :class:`Failure` (None: not a number, DENIED)."""
    unit, kind, instance = _whole(param1), _whole(param2), _whole(param3)
    if unit is None or kind is None or instance is None:
        return None
    return Failure(UNITS.get(unit, str(unit)), TYPES.get(kind, str(kind)), instance)


def check(f: Failure) -> int:
    """The ACK result for ``f`` (PX4's catalogue: UNSUPPORTED or ACCEPTED)."""
    return ACCEPTED if f.type in SUPPORTED.get(f.unit, ()) else UNSUPPORTED


def instances(f: Failure, count: int) -> range:
    """0-based indices of the units addressed among ``count`` (empty: none exists)."""
    if f.instance == 0:
        return range(count)
    if f.instance <= min(count, MAX_INSTANCE):
        return range(f.instance - 1, f.instance)
    return range(0)


def params_of(f: Failure) -> tuple[float, float, float]:
    """COMMAND_LONG params 1-3 of ``f`` (a supported one), to forward it."""
    unit = next(k for k, v in UNITS.items() if v == f.unit)
    kind = next(k for k, v in TYPES.items() if v == f.type)
    return float(unit), float(kind), float(f.instance)
