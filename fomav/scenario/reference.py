"""Reference trajectories with analytic derivatives (the controllers need feedforward).

Each generator maps time to a :class:`fomav.control.base.Reference`: position,
velocity and acceleration in the paper's world frame (NWU, z up, SI) and yaw
``ψ_d`` with its rate and acceleration. Entry types are registered by name so the
scenario schema grows by adding a class here (``@register``), not by editing the
loader. All math is plain floats: ``sample`` runs every control step.

The paper's figures are missing, so the paper scenarios fly the ``helix`` below
with ``radius 1 m, omega 0.5 rad/s, climb 0.1 m/s`` and
``ψ_d = 0.5 sin(0.5 t)`` (see ``docs/scenarios.md`` for why).
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

from fomav.control.base import Reference
from fomav.scenario.validate import Ctx, KeyPath, Vec3, mapping, number, sequence, string, vec3

REFERENCE_TYPES: dict[str, type[ReferenceGenerator]] = {}

POSITION_BOUND = 1e4  # m: anything beyond is a typo, not a flight
RATE_BOUND = 200.0  # rad/s for trajectory angular frequencies


def register(cls: type[ReferenceGenerator]) -> type[ReferenceGenerator]:
    """Make ``cls`` available as ``reference: {type: cls.type_name, ...}``."""
    REFERENCE_TYPES[cls.type_name] = cls
    return cls


class ReferenceGenerator(ABC):
    """A flat-output trajectory: ``sample(t)`` gives pos/vel/acc and yaw with derivatives."""

    type_name: ClassVar[str]
    keys: ClassVar[tuple[str, ...]]

    @abstractmethod
    def sample(self, t: float) -> Reference:
        """The reference at time ``t`` (s)."""

    @classmethod
    @abstractmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> ReferenceGenerator:
        """Build from the validated mapping of a scenario's ``reference`` entry."""


def parse_reference(ctx: Ctx, value: Any, path: KeyPath = ("reference",)) -> ReferenceGenerator:
    """Dispatch ``{type: NAME, ...}`` to the registered generator, validating its keys."""
    if not isinstance(value, dict) or "type" not in value:
        raise ctx.error(path, "must be a mapping with a 'type' "
                        f"(one of: {', '.join(sorted(REFERENCE_TYPES))})")
    kind = string(ctx, value["type"], path + ("type",), choices=sorted(REFERENCE_TYPES))
    cls = REFERENCE_TYPES[kind]
    spec = mapping(ctx, value, path, ("type",) + cls.keys)
    return cls.from_spec(ctx, spec, path)


# --- yaw profile shared by the moving references ------------------------------

@dataclass(frozen=True, slots=True)
class YawProfile:
    """``ψ_d = offset + amplitude sin(omega t + phase)``; a plain number is a constant."""

    offset: float = 0.0
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0

    def at(self, t: float) -> tuple[float, float, float]:
        """``(ψ_d, ψ̇_d, ψ̈_d)`` at ``t``."""
        a = self.omega * t + self.phase
        s, c = math.sin(a), math.cos(a)
        w = self.omega
        return (self.offset + self.amplitude * s, self.amplitude * w * c,
                -self.amplitude * w * w * s)

    @classmethod
    def parse(cls, ctx: Ctx, value: Any, path: KeyPath) -> YawProfile:
        if not isinstance(value, dict):
            return cls(offset=number(ctx, value, path, lo=-math.pi, hi=math.pi))
        spec = mapping(ctx, value, path, ("offset", "amplitude", "omega", "phase"))
        return cls(
            offset=number(ctx, spec.get("offset", 0.0), path + ("offset",), -math.pi, math.pi),
            amplitude=number(ctx, spec.get("amplitude", 0.0), path + ("amplitude",), 0, math.pi),
            omega=number(ctx, spec.get("omega", 0.0), path + ("omega",), 0, RATE_BOUND),
            phase=number(ctx, spec.get("phase", 0.0), path + ("phase",)),
        )


# --- the entry types -------------------------------------------------------------

@register
@dataclass(frozen=True, slots=True)
class Hover(ReferenceGenerator):
    """Hold ``position`` and a constant ``yaw``."""

    position: Vec3 = (0.0, 0.0, 1.0)
    yaw: float = 0.0
    type_name: ClassVar[str] = "hover"
    keys: ClassVar[tuple[str, ...]] = ("position", "yaw")

    def sample(self, t: float) -> Reference:
        return Reference(pos=self.position, yaw=self.yaw)

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> Hover:
        return cls(
            position=vec3(ctx, spec.get("position", [0, 0, 1]), path + ("position",),
                          POSITION_BOUND),
            yaw=number(ctx, spec.get("yaw", 0.0), path + ("yaw",), -math.pi, math.pi),
        )


@register
@dataclass(frozen=True, slots=True)
class Step(ReferenceGenerator):
    """Piecewise-constant setpoints: ``position``/``yaw`` at 0, then each ``steps`` entry.

    Ideal steps: zero velocity and acceleration feedforward (a step-response test).
    """

    position: Vec3 = (0.0, 0.0, 1.0)
    yaw: float = 0.0
    times: tuple[float, ...] = ()
    setpoints: tuple[tuple[Vec3, float], ...] = ()
    type_name: ClassVar[str] = "step"
    keys: ClassVar[tuple[str, ...]] = ("position", "yaw", "steps")

    def sample(self, t: float) -> Reference:
        i = bisect.bisect_right(self.times, t)
        if i == 0:
            return Reference(pos=self.position, yaw=self.yaw)
        pos, yaw = self.setpoints[i - 1]
        return Reference(pos=pos, yaw=yaw)

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> Step:
        position = vec3(ctx, spec.get("position", [0, 0, 1]), path + ("position",),
                        POSITION_BOUND)
        yaw = number(ctx, spec.get("yaw", 0.0), path + ("yaw",), -math.pi, math.pi)
        times: list[float] = []
        setpoints: list[tuple[Vec3, float]] = []
        steps_path = path + ("steps",)
        for i, entry in enumerate(sequence(ctx, spec.get("steps", []), steps_path)):
            p = steps_path + (i,)
            item = mapping(ctx, entry, p, ("t", "position", "yaw"), required=("t",))
            t = number(ctx, item["t"], p + ("t",), lo=0.0)
            if times and t <= times[-1]:
                raise ctx.error(p + ("t",), f"step times must increase, got {t:g} after "
                                f"{times[-1]:g}")
            prev_pos, prev_yaw = setpoints[-1] if setpoints else (position, yaw)
            pos = (vec3(ctx, item["position"], p + ("position",), POSITION_BOUND)
                   if "position" in item else prev_pos)
            yw = (number(ctx, item["yaw"], p + ("yaw",), -math.pi, math.pi)
                  if "yaw" in item else prev_yaw)
            times.append(t)
            setpoints.append((pos, yw))
        return cls(position, yaw, tuple(times), tuple(setpoints))


@register
@dataclass(frozen=True, slots=True)
class Helix(ReferenceGenerator):
    """Circle of ``radius`` about ``center`` at ``omega``, climbing at ``climb`` from ``z0``.

    ``x = cx + r cos(ωt + φ0)``, ``y = cy + r sin(ωt + φ0)``, ``z = z0 + v_z t``.
    """

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 1.0
    omega: float = 0.5
    phase: float = 0.0
    z0: float = 1.0
    climb: float = 0.1
    yaw: YawProfile = YawProfile()
    type_name: ClassVar[str] = "helix"
    keys: ClassVar[tuple[str, ...]] = ("center", "radius", "omega", "phase", "z0", "climb", "yaw")

    def sample(self, t: float) -> Reference:
        a = self.omega * t + self.phase
        c, s = math.cos(a), math.sin(a)
        r, w = self.radius, self.omega
        psi, dpsi, ddpsi = self.yaw.at(t)
        return Reference(
            pos=(self.center[0] + r * c, self.center[1] + r * s, self.z0 + self.climb * t),
            vel=(-r * w * s, r * w * c, self.climb),
            acc=(-r * w * w * c, -r * w * w * s, 0.0),
            yaw=psi, yaw_rate=dpsi, yaw_acc=ddpsi,
        )

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> Helix:
        center = spec.get("center", [0.0, 0.0])
        if not isinstance(center, list) or len(center) != 2:
            raise ctx.error(path + ("center",), "must be a list of 2 numbers [x, y] (m)")
        b = POSITION_BOUND
        return cls(
            center=tuple(number(ctx, v, path + ("center", i), -b, b)
                         for i, v in enumerate(center)),
            radius=number(ctx, spec.get("radius", 1.0), path + ("radius",), 0.0, b),
            omega=number(ctx, spec.get("omega", 0.5), path + ("omega",), -RATE_BOUND, RATE_BOUND),
            phase=number(ctx, spec.get("phase", 0.0), path + ("phase",)),
            z0=number(ctx, spec.get("z0", 1.0), path + ("z0",), -b, b),
            climb=number(ctx, spec.get("climb", 0.1), path + ("climb",), -50.0, 50.0),
            yaw=YawProfile.parse(ctx, spec.get("yaw", 0.0), path + ("yaw",)),
        )


@register
@dataclass(frozen=True, slots=True)
class FigureEight(ReferenceGenerator):
    """Lemniscate of Gerono at constant height: ``x = cx + a sin ωt``, ``y = cy + b sin 2ωt``."""

    center: Vec3 = (0.0, 0.0, 1.0)
    a: float = 1.5
    b: float = 0.75
    omega: float = 0.5
    yaw: YawProfile = YawProfile()
    type_name: ClassVar[str] = "figure8"
    keys: ClassVar[tuple[str, ...]] = ("center", "a", "b", "omega", "yaw")

    def sample(self, t: float) -> Reference:
        w = self.omega
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        psi, dpsi, ddpsi = self.yaw.at(t)
        cx, cy, cz = self.center
        return Reference(
            pos=(cx + self.a * s1, cy + self.b * s2, cz),
            vel=(self.a * w * c1, 2 * self.b * w * c2, 0.0),
            acc=(-self.a * w * w * s1, -4 * self.b * w * w * s2, 0.0),
            yaw=psi, yaw_rate=dpsi, yaw_acc=ddpsi,
        )

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> FigureEight:
        b = POSITION_BOUND
        return cls(
            center=vec3(ctx, spec.get("center", [0, 0, 1]), path + ("center",), b),
            a=number(ctx, spec.get("a", 1.5), path + ("a",), 0.0, b),
            b=number(ctx, spec.get("b", 0.75), path + ("b",), 0.0, b),
            omega=number(ctx, spec.get("omega", 0.5), path + ("omega",), 0.0, RATE_BOUND),
            yaw=YawProfile.parse(ctx, spec.get("yaw", 0.0), path + ("yaw",)),
        )
