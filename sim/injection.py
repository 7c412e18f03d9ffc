"""Run-time failure injection: MAV_CMD_INJECT_FAILURE from the flight controller, applied
with the scenario's own fault engine.

The FC answers the ground station (``SYS_FAILURE_EN``, PX4's catalogue in
:mod:`mavshared.failure`) and forwards what it accepted over the sim link as the
same COMMAND_LONG. Here each request becomes entries of the engines a scenario's
faults use, from the simulated time it arrives (:meth:`FailureInjector.apply`):

* gyro, accel, mag, baro, GPS ``off``: a ``dropout`` sensor fault (the
  ``fields_updated`` bits cleared, GPS: no HIL_GPS), as PX4 SITL blocks the sensor;
* ``stuck``: a ``stuck`` fault (the last output repeated, the bits still set);
* GPS ``wrong``: a ``gps_wrong`` fault (PX4's offsets, :mod:`sim.faults`);
* motor ``n`` ``off``: a ``motor`` vehicle change with efficiency 0 (:mod:`sim.events`),
  so its thrust and torque are gone and the rotor spins down;
* ``ok`` ends the unit's entries (instance 0: all of them).

A unit instance is in one failure mode at a time: a new one replaces the last
(PX4's ``FailureTable``). Each request is answered with a COMMAND_ACK whose
``result_param2`` is the simulated time (ms) from which it is in force.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from mavshared import failure as fl
from sim.events import EventSchedule, VehicleChange
from sim.faults import Fault, SensorFaults

_KIND = {"off": "dropout", "stuck": "stuck", "wrong": "gps_wrong"}
SENSOR_COUNT = 1  # one gyro, accel, mag, baro and GPS (sim/sensors.py)


class FailureInjector:
    """Turns accepted failures into fault entries; see the module docstring.

    ``sensor_faults`` and ``schedule`` give the run's :class:`SensorFaults` and
    :class:`EventSchedule`, made on first use (a run without injection never has
    them unless its scenario does: its frames stay exactly as they were).
    """

    def __init__(self, n_motors: int, sensor_faults: Callable[[], SensorFaults],
                 schedule: Callable[[], EventSchedule]) -> None:
        self.n_motors = n_motors
        self._faults = sensor_faults
        self._schedule = schedule
        self._active: dict[tuple[str, int], Any] = {}  # (unit, index) -> Fault or change
        self.log: list[dict[str, Any]] = []  # what was applied, for the run's stats

    def apply(self, f: fl.Failure, t: float) -> int:
        """Apply ``f`` from simulated time ``t``; its ACK result (PX4's)."""
        result = fl.check(f)
        if result != fl.ACCEPTED:
            return result
        count = self.n_motors if f.unit == "motor" else SENSOR_COUNT
        for i in fl.instances(f, count):
            self._clear(f.unit, i, t)
            if f.type != "ok":
                self._active[f.unit, i] = self._add(f, i, t)
        self.log.append({"t": round(t, 6), "failure": f.describe()})
        return result

    def _add(self, f: fl.Failure, i: int, t: float) -> Any:
        label = f"MAV_CMD_INJECT_FAILURE {f.unit} {f.type}"
        if f.unit == "motor":
            change = VehicleChange(label, t, math.inf, motor=i, efficiency=0.0)
            self._schedule().add(change)
            return change
        fault = Fault(_KIND[f.type], f.unit, t, math.inf, label=label)
        self._faults().add(fault)
        return fault

    def _clear(self, unit: str, i: int, t: float) -> None:
        entry = self._active.pop((unit, i), None)
        if isinstance(entry, VehicleChange):
            self._schedule().end(entry, t)
        elif entry is not None:
            self._faults().end(entry, t)
