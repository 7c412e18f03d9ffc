"""Changes of the vehicle during a flight: payload drop, mass change, motor degradation.

Entries of the scenario's ``disturbances:`` list, time-windowed like the rest.
The flight controller is not told (that is the point); the model is:

* ``payload_drop``: ``mass`` (kg) and ``inertia`` (``[ΔJxx, ΔJyy, ΔJzz]``,
  kg m², default 0) leave the vehicle at ``start``, for good (no ``end``);
* ``mass_change``: ``delta_mass`` (kg, either sign) and ``delta_inertia`` from
  ``start`` until ``end`` (default: for good);
* ``motor``: rotor ``motor`` (0-based index into ``rotors.layout``, the same
  as HIL_ACTUATOR_CONTROLS ``controls[i]``) gives ``efficiency`` (0..1) of its
  thrust and reaction torque from ``start`` until ``end``; 0 is a failed motor,
  whose rotor also spins down (its command reads 0).

Run-time failure injection (``motor off``, ``sim/injection.py``) adds ``motor``
entries while flying and ends them with ``ok`` (:meth:`EventSchedule.add`,
:meth:`EventSchedule.end`): the same schedule.

The vehicle's state at any time is a pure function of the entries active
then (masses and inertias add, efficiencies of one motor multiply), so
overlapping entries and restarts are exact. The centre of mass is assumed not
to move (eq. 49 has no offset term).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sim.errors import SimConfigError
from sim.fields import Fields
from sim.vehicle import VehicleParams

COMMON_KEYS = ("type", "start", "end", "label")
EVENT_KEYS = {
    "payload_drop": ("mass", "inertia"),
    "mass_change": ("delta_mass", "delta_inertia"),
    "motor": ("motor", "efficiency"),
}
EVENT_TYPES = tuple(EVENT_KEYS)
_EPS = 1e-9  # s: a change at t_e applies from the first physics step starting at t >= t_e


@dataclass(frozen=True, slots=True)
class VehicleChange:
    """One parsed entry: ``Δm``, ``ΔJ`` or a motor efficiency, active in ``[start, end)``."""

    where: str
    start: float
    end: float
    delta_mass: float = 0.0
    delta_inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor: int | None = None
    efficiency: float = 1.0


def _triple(f: Fields, key: str) -> tuple[float, float, float]:
    return f.triple(key, "must be a list of 3 numbers [Jxx, Jyy, Jzz] in kg m²", [0.0, 0.0, 0.0])


def parse_event(raw: dict, where: str, params: VehicleParams | None) -> VehicleChange:
    """One vehicle-change entry (``raw['type']`` in :data:`EVENT_TYPES`)."""
    f = Fields(raw, where)
    kind = raw["type"]
    f.check_keys(COMMON_KEYS + EVENT_KEYS[kind])
    if "label" in raw and not isinstance(raw["label"], str):
        raise f.fail("label", "must be a string", raw["label"])
    start, end = f.window()
    if kind == "payload_drop":
        if "end" in raw:
            raise f.fail("end", "a payload drop is for good; use mass_change with an end for "
                         "a temporary change", show=False)
        dm = f.number("mass")
        if dm <= 0.0:
            raise f.fail("mass", "must be > 0 kg (the mass that leaves)", raw.get("mass"))
        dj = _triple(f, "inertia")
        if min(dj) < 0.0:
            raise f.fail("inertia", "must be >= 0 (the inertia that leaves)", raw.get("inertia"))
        return VehicleChange(where, start, end, -dm, (-dj[0], -dj[1], -dj[2]))
    if kind == "mass_change":
        return VehicleChange(where, start, end, f.number("delta_mass"),
                             _triple(f, "delta_inertia"))
    motor = raw.get("motor")
    n = len(params.rotors) if params is not None else 2**31
    if isinstance(motor, bool) or not isinstance(motor, int) or not 0 <= motor < n:
        hi = f"0..{n - 1}" if params is not None else ">= 0"
        raise f.fail("motor", f"must be a rotor index {hi} (0-based, as rotors.layout and "
                     "HIL_ACTUATOR_CONTROLS.controls)", motor)
    eff = f.number("efficiency")
    if not 0.0 <= eff <= 1.0:
        raise f.fail("efficiency", "must be in [0, 1] (1 = nominal, 0 = failed)",
                     raw.get("efficiency"))
    return VehicleChange(where, start, end, motor=motor, efficiency=eff)


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Mass properties and motor efficiencies at one time."""

    mass: float
    inertia: tuple[float, float, float]
    efficiency: tuple[float, ...]


def state_at(changes: Sequence[VehicleChange], nominal: VehicleParams, t: float) -> VehicleState:
    """The vehicle under the changes active at ``t`` (window ``[start, end)``)."""
    m = nominal.mass
    j = [nominal.Jxx, nominal.Jyy, nominal.Jzz]
    eff = [1.0] * len(nominal.rotors)
    for c in changes:
        if c.start <= t + _EPS < c.end:
            m += c.delta_mass
            for i in range(3):
                j[i] += c.delta_inertia[i]
            if c.motor is not None:
                eff[c.motor] *= c.efficiency
    return VehicleState(m, (j[0], j[1], j[2]), tuple(eff))


class EventSchedule:
    """Applies the vehicle changes to a model as simulated time passes them."""

    def __init__(self, changes: Sequence[VehicleChange], params: VehicleParams | None,
                 where: str) -> None:
        self.changes = list(changes)
        self.times: list[float] = []
        self._retime()
        if params is not None:
            self._check(params, where)
        self._i = 0
        self._t = -math.inf

    def _retime(self) -> None:
        """The change times, and the vehicle re-derived at the next :meth:`apply_due`."""
        ch = self.changes
        self.times = sorted({c.start for c in ch} | {c.end for c in ch if math.isfinite(c.end)})
        self._model: Any = None

    def add(self, change: VehicleChange) -> None:
        """One more entry (run-time injection), in force from the next physics step at or
        after ``change.start``."""
        self.changes.append(change)
        self._retime()

    def end(self, change: VehicleChange, t: float) -> VehicleChange:
        """``change`` (an entry of this schedule) stops at ``t``; returns its new form."""
        i = self.changes.index(change)
        ended = dataclasses.replace(change, end=max(min(change.end, t), change.start))
        self.changes[i] = ended
        self._retime()
        return ended

    def __len__(self) -> int:
        return len(self.changes)

    def _check(self, p: VehicleParams, where: str) -> None:
        """Mass and inertia stay positive at every instant (checked before anything flies)."""
        for t in self.times:
            s = state_at(self.changes, p, t)
            if s.mass <= 0.0 or min(s.inertia) <= 0.0:
                active = [c for c in self.changes if c.start <= t + _EPS < c.end]
                culprit = next((c for c in active if c.delta_mass < 0.0
                                or min(c.delta_inertia) < 0.0), active[0])
                raise SimConfigError(
                    f"{culprit.where}: leaves the vehicle with mass {s.mass:.4g} kg, inertia "
                    f"{[round(v, 9) for v in s.inertia]} kg m² at t = {t:g} s (expected > 0; "
                    f"the vehicle has {p.mass:g} kg)")

    def apply_due(self, model: Any, t: float) -> None:
        """Bring ``model`` to the changes active at ``t`` if a change time was passed."""
        if model is not self._model or t < self._t:  # a new run (or time went back)
            self._model, self._i = model, 0
            changed = True
        else:
            changed = False
        self._t = t
        times = self.times
        while self._i < len(times) and times[self._i] <= t + _EPS:
            self._i += 1
            changed = True
        if changed:
            s = state_at(self.changes, model.nominal, t)
            model.set_mass_properties(s.mass, s.inertia)
            model.set_rotor_efficiency(s.efficiency)
