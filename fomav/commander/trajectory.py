"""Smooth references for takeoff, landing, goto, RTL and mission legs.

Like :mod:`fomav.scenario.reference`, each segment maps time to a
:class:`~fomav.control.base.Reference` with analytic velocity and acceleration
(the sliding-mode laws need ``ẍ_d``, NOTES 3), in the paper's world frame
(NWU, z up). Plain floats.

* :class:`Leg`: minimum-jerk (quintic) straight line ``p0 -> p1`` with zero
  velocity and acceleration at both ends; its duration is the shortest that
  keeps the peak speed (``15/8 L/T``) and acceleration (``10/√3 L/T²``)
  within the given limits; yaw turns the short way on the same profile.
* :class:`Descent`: from rest to a constant sink rate (smoothstep ramp), then
  constant; it never ends by itself: the land detector ends it.
* :class:`Hold`: a constant setpoint.

All three are a :class:`Segment`: what the commander flies one after another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from fomav.control.base import Reference
from mavshared.frames import wrap_pi

Vec3 = tuple[float, float, float]
PEAK_V = 15.0 / 8.0  # max of s'(τ) for s = 10τ³ - 15τ⁴ + 6τ⁵
PEAK_A = 10.0 / math.sqrt(3.0)  # max of |s''(τ)|


class Segment(Protocol):
    """A piece of reference: sampled at ``t``, done at :attr:`t_end` (``inf``: never)."""

    @property
    def t_end(self) -> float: ...

    def sample(self, t: float) -> Reference: ...


def min_jerk(tau: float) -> tuple[float, float, float]:
    """``(s, s', s'')`` of the quintic ``10τ³ - 15τ⁴ + 6τ⁵`` on ``τ ∈ [0, 1]`` (clamped)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


@dataclass(frozen=True, slots=True)
class Hold:
    """Hold ``pos`` and ``yaw``."""

    pos: Vec3
    yaw: float = 0.0
    t0: float = 0.0

    @property
    def t_end(self) -> float:
        return self.t0

    def sample(self, t: float) -> Reference:
        return Reference(pos=self.pos, yaw=self.yaw)


@dataclass(frozen=True, slots=True)
class Leg:
    """Minimum-jerk line ``p0 -> p1`` from ``t0`` over ``duration``, yaw ``yaw0 -> yaw1``."""

    p0: Vec3
    p1: Vec3
    t0: float
    duration: float
    yaw0: float = 0.0
    yaw1: float = 0.0

    @classmethod
    def plan(cls, p0: Vec3, p1: Vec3, t0: float, v_max: float, a_max: float,
             yaw0: float = 0.0, yaw1: float | None = None, yaw_rate: float = 1.0) -> Leg:
        """The shortest leg within ``v_max``, ``a_max`` (and ``yaw_rate`` for the turn)."""
        length = math.dist(p0, p1)
        y1 = yaw0 if yaw1 is None else yaw0 + wrap_pi(yaw1 - yaw0)
        turn = abs(y1 - yaw0)
        duration = max(PEAK_V * length / v_max, math.sqrt(PEAK_A * length / a_max),
                       PEAK_V * turn / yaw_rate, 1e-3)
        return cls(tuple(p0), tuple(p1), t0, duration, yaw0, y1)  # type: ignore[arg-type]

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration

    def sample(self, t: float) -> Reference:
        s, ds, dds = min_jerk((t - self.t0) / self.duration)
        T = self.duration
        d = (self.p1[0] - self.p0[0], self.p1[1] - self.p0[1], self.p1[2] - self.p0[2])
        k1, k2 = ds / T, dds / (T * T)
        dy = self.yaw1 - self.yaw0
        return Reference(
            pos=(self.p0[0] + s * d[0], self.p0[1] + s * d[1], self.p0[2] + s * d[2]),
            vel=(k1 * d[0], k1 * d[1], k1 * d[2]),
            acc=(k2 * d[0], k2 * d[1], k2 * d[2]),
            yaw=wrap_pi(self.yaw0 + s * dy), yaw_rate=k1 * dy, yaw_acc=k2 * dy,
        )


@dataclass(frozen=True, slots=True)
class Descent:
    """Sink from ``p0`` at ``speed`` (m/s), reached after a smoothstep ramp of ``ramp`` s."""

    p0: Vec3
    t0: float
    speed: float
    ramp: float = 1.0
    yaw: float = 0.0

    @property
    def t_end(self) -> float:
        return math.inf

    def sample(self, t: float) -> Reference:
        tr = self.ramp
        tau = max(0.0, t - self.t0) / tr
        if tau < 1.0:  # v = -speed (3τ² - 2τ³), z = -speed tr (τ³ - τ⁴/2)
            dz = -self.speed * tr * (tau ** 3 - 0.5 * tau ** 4)
            vz = -self.speed * (3.0 * tau * tau - 2.0 * tau ** 3)
            az = -self.speed * (6.0 * tau - 6.0 * tau * tau) / tr
        else:
            dz = -self.speed * (0.5 * tr + (t - self.t0 - tr))
            vz, az = -self.speed, 0.0
        x, y, z = self.p0
        return Reference(pos=(x, y, z + dz), vel=(0.0, 0.0, vz), acc=(0.0, 0.0, az),
                         yaw=self.yaw)
