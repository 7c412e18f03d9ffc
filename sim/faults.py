"""Sensor faults: time-windowed changes of what HIL_SENSOR and HIL_GPS carry.

The list lives in the scenario's ``sensors:`` section as ``sensors.faults``
(the vehicle file's ``sensors:`` takes none). Each entry has a ``type``, a
``sensor`` (``gyro accel mag baro gps``; implied by the GPS and baro types), a
window ``[start, end)`` in simulated seconds and an optional ``label``:

* ``noise``: extra white noise ``sigma`` (sensor unit; gps: m on each NED axis);
* ``bias``: ``value`` added (a number or ``[x, y, z]`` in sensor axes FRD;
  baro: m of altitude; gps: ``[north, east, down]`` m);
* ``stuck``: the sensor repeats its last output from before ``start``
  (its ``fields_updated`` bits stay set: a frozen sensor that claims updates);
* ``dropout``: no updates: the ``fields_updated`` bits of the sensor are
  cleared and its last values repeated (gps: no HIL_GPS at all);
* ``gps_glitch``: the GPS position jumps by ``offset: [north, east, down]`` m;
* ``gps_loss``: ``mode: no_fix`` (default: HIL_GPS with ``fix_type`` 0, no
  satellites, unknown accuracy, zero position and velocity) or ``silent`` (no
  HIL_GPS);
* ``baro_drift``: the pressure altitude drifts by ``rate`` m/s from ``start``;
* ``gps_wrong``: PX4 SITL's wrong GPS (``failure gps wrong``): 1° north and east,
  100 m up, the velocity off by (+5, -8, +2) m/s NED and the ground speed by -1 m/s.

Run-time failure injection (MAV_CMD_INJECT_FAILURE, ``sim/injection.py``) adds
entries from the moment it is applied and ends them with ``ok``
(:meth:`SensorFaults.add`, :meth:`SensorFaults.end`): the same engine.

Faults act on the sensor model's output (sim/sensors.py stays untouched),
in the order listed; several may be active at once. Noise draws come from
their own stream of the scenario seed, so adding a fault never changes the
ordinary sensor noise. Unit handling goes through :mod:`mavshared` (the
baro's pressure is recomputed from the faulted altitude with the ISA).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mavshared import scaling, units
from sim.errors import SimConfigError
from sim.fields import Fields

SENSORS = ("gyro", "accel", "mag", "baro", "gps")
# HIL_SENSOR field slices and fields_updated bits per sensor (sim/sensors.py order)
_SLICE = {"accel": (1, 4), "gyro": (4, 7), "mag": (7, 10)}
_BITS = {"accel": 0b111, "gyro": 0b111 << 3, "mag": 0b111 << 6, "baro": 0b1111 << 9}
_FIELDS_UPDATED, _P_ABS, _P_ALT = 14, 10, 12
_FAULT_KEYS = {
    "noise": ("sensor", "sigma"),
    "bias": ("sensor", "value"),
    "stuck": ("sensor",),
    "dropout": ("sensor",),
    "gps_glitch": ("offset",),
    "gps_loss": ("mode",),
    "baro_drift": ("rate",),
    "gps_wrong": (),
}
FAULT_TYPES = tuple(_FAULT_KEYS)
_IMPLIED = {"gps_glitch": "gps", "gps_loss": "gps", "baro_drift": "baro", "gps_wrong": "gps"}
# gps_wrong, as PX4's simulator_mavlink: lat/lon +1 deg (degE7), alt +100 m (mm), velocity
# NED +5, -8, +2 m/s and ground speed -1 m/s (cm/s)
_WRONG_LATLON, _WRONG_ALT = 10_000_000, 100_000
_WRONG_VEL = (-100, 500, -800, 200)  # HIL_GPS fields 7..10: vel, vn, ve, vd
_SEED_TAG = 0xFA17
UINT16_UNKNOWN = 65535


class Fault:
    """One parsed entry."""

    def __init__(self, kind: str, sensor: str, start: float, end: float, value: Any = None,
                 label: str = "") -> None:
        self.kind, self.sensor, self.start, self.end = kind, sensor, start, end
        self.value = value
        self.label = label

    def active(self, t: float) -> bool:
        return self.start <= t < self.end


def _vector(f: Fields, key: str, scalar_ok: bool) -> tuple[float, float, float]:
    v = f.raw.get(key)
    if scalar_ok and not isinstance(v, list):
        x = f.number(key)
        return (x, x, x)
    return f.triple(key, "must be " + ("a number or " if scalar_ok else "") + "a list of 3 numbers")


def parse_fault(raw: Any, where: str) -> Fault:
    """One ``sensors.faults[i]`` entry."""
    if not isinstance(raw, dict):
        raise SimConfigError(f"{where}: expected a mapping with a 'type' (got {raw!r})")
    f = Fields(raw, where)
    kind = f.choice("type", FAULT_TYPES)
    f.check_keys(("type", "start", "end", "label") + _FAULT_KEYS[kind])
    start, end = f.window()
    label = raw.get("label", "")
    if not isinstance(label, str):
        raise f.fail("label", "must be a string", label)
    sensor = _IMPLIED.get(kind) or f.choice("sensor", SENSORS)
    value: Any = None
    if kind == "noise":
        value = f.number("sigma")
        if value < 0.0:
            raise f.fail("sigma", "must be >= 0", raw.get("sigma"))
    elif kind == "bias":
        value = _vector(f, "value", scalar_ok=sensor != "gps")
    elif kind == "gps_glitch":
        value = _vector(f, "offset", scalar_ok=False)
    elif kind == "gps_loss":
        value = f.choice("mode", ("no_fix", "silent"), "no_fix")
    elif kind == "baro_drift":
        value = f.number("rate")
    return Fault(kind, sensor, start, end, value, label)


def parse_faults(value: Any, source: str, path: str = "sensors.faults") -> list[Fault]:
    """Validate the fault list (``None`` = none); each error is one line naming the key path."""
    if value is None:
        return []
    if not isinstance(value, list):
        raise SimConfigError(f"{source}: {path}: must be a list of fault entries "
                             f"(got {value!r})")
    return [parse_fault(raw, f"{source}: {path}[{i}]") for i, raw in enumerate(value)]


class SensorFaults:
    """Applies the faults to the sensor model's HIL_SENSOR and HIL_GPS field tuples."""

    def __init__(self, faults: Sequence[Fault], seed: int, proj: units.MapProjection,
                 home_alt: float) -> None:
        self.faults = list(faults)
        self.proj, self.home_alt = proj, home_alt
        self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_SEED_TAG,)))
        self._last_imu: tuple | None = None  # last HIL_SENSOR fields sent (after faults)
        self._last_gps: tuple | None = None
        self._held: dict[int, tuple] = {}  # fault index -> the output it holds (stuck)
        self.counts = {"sensor_frames_faulted": 0, "gps_dropped": 0, "gps_faulted": 0}

    def __len__(self) -> int:
        return len(self.faults)

    def add(self, fault: Fault) -> None:
        """One more entry (run-time injection), active from ``fault.start``."""
        self.faults.append(fault)

    def end(self, fault: Fault, t: float) -> None:
        """``fault`` stops at ``t`` (run-time ``ok``); a window not begun yet never begins."""
        fault.end = max(min(fault.end, t), fault.start)

    def _normals(self, n: int) -> list[float]:
        return self._rng.standard_normal(n).tolist()

    # --- HIL_SENSOR ------------------------------------------------------------------

    def hil_sensor(self, fields: tuple, t: float) -> tuple:
        """HIL_SENSOR fields at sim time ``t`` with the active IMU/mag/baro faults applied."""
        active = [(i, f) for i, f in enumerate(self.faults) if f.sensor != "gps" and f.active(t)]
        if not active:
            self._last_imu = fields
            return fields
        out = list(fields)
        last = self._last_imu or fields
        for i, f in active:
            if f.sensor == "baro":
                self._baro(out, last, i, f, t)
            else:
                self._vector3(out, last, i, f)
        if any(f.sensor == "baro" for _, f in active):
            out[_P_ABS] = scaling.pa_to_hpa(units.isa_pressure(out[_P_ALT]))
        result = tuple(out)
        self._last_imu = result
        self.counts["sensor_frames_faulted"] += 1
        return result

    def _vector3(self, out: list, last: tuple, i: int, f: Fault) -> None:
        a, b = _SLICE[f.sensor]
        if f.kind in ("stuck", "dropout"):
            held = self._held.setdefault(i, tuple(last[a:b]))
            out[a:b] = held
            if f.kind == "dropout":
                out[_FIELDS_UPDATED] &= ~_BITS[f.sensor]
        elif f.kind == "bias":
            out[a:b] = [x + v for x, v in zip(out[a:b], f.value, strict=True)]
        elif f.kind == "noise":
            n = self._normals(3)
            out[a:b] = [x + f.value * e for x, e in zip(out[a:b], n, strict=True)]

    def _baro(self, out: list, last: tuple, i: int, f: Fault, t: float) -> None:
        if f.kind in ("stuck", "dropout"):
            held = self._held.setdefault(i, tuple(last[_P_ABS:_P_ALT + 2]))
            out[_P_ABS:_P_ALT + 2] = held
            if f.kind == "dropout":
                out[_FIELDS_UPDATED] &= ~_BITS["baro"]
        elif f.kind == "bias":
            out[_P_ALT] += f.value[0]
        elif f.kind == "noise":
            out[_P_ALT] += f.value * self._normals(1)[0]
        elif f.kind == "baro_drift":
            out[_P_ALT] += f.value * (t - f.start)

    # --- HIL_GPS -----------------------------------------------------------------------

    def hil_gps(self, fields: tuple, t: float) -> tuple | None:
        """HIL_GPS fields at ``t`` with the GPS faults applied; ``None``: send nothing."""
        active = [(i, f) for i, f in enumerate(self.faults) if f.sensor == "gps" and f.active(t)]
        if not active:
            self._last_gps = fields
            return fields
        self.counts["gps_faulted"] += 1
        out = list(fields)
        dn = de = dd = 0.0
        for i, f in active:
            if f.kind == "dropout" or (f.kind == "gps_loss" and f.value == "silent"):
                self.counts["gps_dropped"] += 1
                return None
            if f.kind == "stuck":
                held = self._held.setdefault(i, tuple((self._last_gps or fields)[1:]))
                out[1:] = held
            elif f.kind == "gps_loss":
                out[1] = 0  # fix_type: no fix
                out[2:5] = [0, 0, 0]
                out[5] = out[6] = UINT16_UNKNOWN
                out[7:11] = [0, 0, 0, 0]
                out[12] = 0  # satellites
            elif f.kind == "gps_wrong":
                out[2] += _WRONG_LATLON
                out[3] += _WRONG_LATLON
                out[4] += _WRONG_ALT
                out[7] = max(0, out[7] + _WRONG_VEL[0])  # uint16 ground speed
                for j in (1, 2, 3):
                    out[7 + j] += _WRONG_VEL[j]
            elif f.kind in ("bias", "gps_glitch"):
                dn, de, dd = dn + f.value[0], de + f.value[1], dd + f.value[2]
            elif f.kind == "noise":
                n = self._normals(3)
                dn, de, dd = dn + f.value * n[0], de + f.value * n[1], dd + f.value * n[2]
        if (dn or de or dd) and out[1] >= 2:
            north, east = self.proj.project(out[2] * 1e-7, out[3] * 1e-7)
            lat, lon = self.proj.reproject(north + dn, east + de)
            out[2], out[3] = scaling.deg_to_degE7(lat), scaling.deg_to_degE7(lon)
            out[4] = out[4] - scaling.m_to_mm(dd)
        result = tuple(out)
        self._last_gps = result
        return result



def describe(faults: Sequence[Fault]) -> list[str]:
    """One short line per fault (logs, warnings)."""
    return [f"{f.kind} {f.sensor} [{f.start:g}, {f.end:g})" for f in faults]
