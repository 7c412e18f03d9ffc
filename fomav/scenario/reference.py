# cython: annotation_typing=False
"""Reference trajectories with analytic derivatives (the controllers need feedforward).

Each generator maps time to a :class:`fomav.control.base.Reference`: position,
velocity and acceleration in the paper's world frame (NWU, z up, SI) and yaw
``ψ_d`` with its rate and acceleration. Entry types are registered by name so the
scenario schema grows by adding a class here (``@register``), not by editing the
loader. All math is plain floats: ``sample`` runs every control step.

The paper's figures are missing, so the paper scenarios fly the ``helix`` below
with ``radius 1 m, omega 0.5 rad/s, climb 0.1 m/s`` and
``ψ_d = 0.5 sin(0.5 t)`` (see ``docs/scenarios.md`` for why). Part of the
per-step core (mavshared.compiled): ``sample`` runs compiled, on C doubles; the
rest (the scenario's validation) keeps Python's argument types (the directive on
the first line; ``annotation_typing(True)`` where C types are wanted).
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import cython
from cython.cimports.libc.math import cos, sin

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
        return _yaw_at(self, t)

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


@cython.cfunc
@cython.annotation_typing(True)
def _yaw_at(y: YawProfile, t: cython.double) -> tuple[cython.double, cython.double,
                                                       cython.double]:
    """:meth:`YawProfile.at` on C doubles (the moving references call it every step)."""
    w: cython.double = y.omega
    amp: cython.double = y.amplitude
    a: cython.double = w * t + y.phase
    s: cython.double = sin(a)
    c: cython.double = cos(a)
    return (y.offset + amp * s, amp * w * c, -amp * w * w * s)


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

    @cython.annotation_typing(True)
    def sample(self, t: float) -> Reference:
        r: cython.double = self.radius
        w: cython.double = self.omega
        a: cython.double = w * t + self.phase
        c: cython.double = cos(a)
        s: cython.double = sin(a)
        psi: cython.double
        dpsi: cython.double
        ddpsi: cython.double
        psi, dpsi, ddpsi = _yaw_at(self.yaw, t)
        cx: cython.double
        cy: cython.double
        cx, cy = self.center
        return Reference(  # positional (pos, vel, acc, ψ, ψ̇, ψ̈): it runs every control step
            (cx + r * c, cy + r * s, self.z0 + self.climb * t),
            (-r * w * s, r * w * c, self.climb),
            (-r * w * w * c, -r * w * w * s, 0.0),
            psi, dpsi, ddpsi,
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

    @cython.annotation_typing(True)
    def sample(self, t: float) -> Reference:
        w: cython.double = self.omega
        s1: cython.double = sin(w * t)
        c1: cython.double = cos(w * t)
        s2: cython.double = sin(2 * w * t)
        c2: cython.double = cos(2 * w * t)
        psi: cython.double
        dpsi: cython.double
        ddpsi: cython.double
        psi, dpsi, ddpsi = _yaw_at(self.yaw, t)
        cx, cy, cz = self.center
        return Reference(  # positional (pos, vel, acc, ψ, ψ̇, ψ̈)
            (cx + self.a * s1, cy + self.b * s2, cz),
            (self.a * w * c1, 2 * self.b * w * c2, 0.0),
            (-self.a * w * w * s1, -4 * self.b * w * w * s2, 0.0),
            psi, dpsi, ddpsi,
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


def _times_or_speed(ctx: Ctx, points: list[dict[str, Any]], positions: list[Vec3],
                    speed: float | None, path: KeyPath) -> list[float]:
    """Point times: every point's ``t`` (strictly increasing), or chord lengths / ``speed``."""
    given = ["t" in p for p in points]
    if all(given):
        times = [number(ctx, p["t"], path + ("points", i, "t"), lo=0.0)
                 for i, p in enumerate(points)]
        for i in range(1, len(times)):
            if times[i] <= times[i - 1]:
                raise ctx.error(path + ("points", i, "t"), f"point times must increase, got "
                                f"{times[i]:g} after {times[i - 1]:g}")
        if speed is not None:
            raise ctx.error(path + ("speed",), "give either 't' on every point or 'speed', "
                            "not both")
        return times
    if any(given):
        i = given.index(False)
        raise ctx.error(path + ("points", i), "missing 't' (give 't' on every point, or none "
                        "and a 'speed')")
    if speed is None:
        raise ctx.error(path, "needs 't' on every point or a 'speed' (m/s)")
    times = [0.0]
    for a, b in zip(positions, positions[1:], strict=False):
        # A clamped cubic through rest-to-rest points peaks near 1.5x the mean speed.
        times.append(times[-1] + max(math.dist(a, b) / speed, 0.1))
    return times


@register
@dataclass(frozen=True, slots=True)
class Waypoints(ReferenceGenerator):
    """A C² path through ``points``: clamped cubic splines of x, y, z and unwrapped ψ.

    The vehicle starts and ends at rest (zero velocity at the first and last
    point); before the first time it holds the first point, after the last the
    last. Coefficients are computed once (scipy), ``sample`` is plain floats.
    """

    times: tuple[float, ...] = (0.0, 1.0)
    # per segment: 4 channels (x, y, z, ψ) of (c3, c2, c1, c0) in powers of (t - t_i)
    coeffs: tuple[tuple[tuple[float, float, float, float], ...], ...] = ()
    type_name: ClassVar[str] = "waypoints"
    keys: ClassVar[tuple[str, ...]] = ("points", "speed")

    def sample(self, t: float) -> Reference:
        ts = self.times
        if t <= ts[0]:
            i, tau, still = 0, 0.0, True
        elif t >= ts[-1]:
            i, still = len(ts) - 2, True
            tau = ts[-1] - ts[-2]
        else:
            i = bisect.bisect_right(ts, t) - 1
            tau, still = t - ts[i], False
        out = []
        for c3, c2, c1, c0 in self.coeffs[i]:
            p = ((c3 * tau + c2) * tau + c1) * tau + c0
            v = 0.0 if still else (3.0 * c3 * tau + 2.0 * c2) * tau + c1
            a = 0.0 if still else 6.0 * c3 * tau + 2.0 * c2
            out.append((p, v, a))
        (x, vx, ax), (y, vy, ay), (z, vz, az), (psi, dpsi, ddpsi) = out
        return Reference(pos=(x, y, z), vel=(vx, vy, vz), acc=(ax, ay, az),
                         yaw=(psi + math.pi) % (2 * math.pi) - math.pi, yaw_rate=dpsi,
                         yaw_acc=ddpsi)

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> Waypoints:
        from scipy.interpolate import CubicSpline

        raw = sequence(ctx, spec.get("points"), path + ("points",)) if "points" in spec else None
        if not raw or len(raw) < 2:
            raise ctx.error(path + ("points",), "must list at least 2 points "
                            "{t, position, yaw}")
        pts = [mapping(ctx, p, path + ("points", i), ("t", "position", "yaw"),
                       required=("position",)) for i, p in enumerate(raw)]
        positions = [vec3(ctx, p["position"], path + ("points", i, "position"), POSITION_BOUND)
                     for i, p in enumerate(pts)]
        speed = (number(ctx, spec["speed"], path + ("speed",), lo=0.0, hi=50.0, lo_open=True)
                 if "speed" in spec else None)
        times = _times_or_speed(ctx, pts, positions, speed, path)
        yaws: list[float] = []
        for i, p in enumerate(pts):
            if "yaw" in p:
                y = number(ctx, p["yaw"], path + ("points", i, "yaw"), -math.pi, math.pi)
                prev = yaws[-1] if yaws else 0.0
                y = prev + (y - prev + math.pi) % (2 * math.pi) - math.pi  # the short way
            else:
                y = yaws[-1] if yaws else 0.0
            yaws.append(y)
        columns = [[p[j] for p in positions] for j in range(3)] + [yaws]
        segs: list[list[tuple[float, float, float, float]]] = [[] for _ in times[1:]]
        for col in columns:
            c = CubicSpline(times, col, bc_type="clamped").c  # (4, n_segments)
            for i in range(c.shape[1]):
                segs[i].append(tuple(float(v) for v in c[:, i]))  # type: ignore[arg-type]
        return cls(tuple(times), tuple(tuple(s) for s in segs))


@register
@dataclass(frozen=True, slots=True)
class TakeoffLand(ReferenceGenerator):
    """On the ground at ``position``, take off at ``start`` to ``altitude``, hold, land.

    Minimum-jerk vertical legs (the commander's :class:`~fomav.commander.trajectory.Leg`)
    at ``speed`` and ``acceleration`` limits; after touchdown the reference stays on
    the ground (z = 0, the simulator's ground with ``ground: true``).
    """

    position: tuple[float, float] = (0.0, 0.0)
    altitude: float = 1.5
    start: float = 1.0
    hold: float = 5.0
    speed: float = 0.5
    acceleration: float = 1.0
    yaw: float = 0.0
    type_name: ClassVar[str] = "takeoff_land"
    keys: ClassVar[tuple[str, ...]] = ("position", "altitude", "start", "hold", "speed",
                                       "acceleration", "yaw")

    up: Any = None  # Leg ground -> altitude (built by :meth:`build`)
    down: Any = None  # Leg altitude -> ground

    @classmethod
    def build(cls, position: tuple[float, float], altitude: float, start: float, hold: float,
              speed: float, acceleration: float, yaw: float) -> TakeoffLand:
        """The sequence with its two legs planned once."""
        from fomav.commander.trajectory import Leg

        x, y = position
        ground, top = (x, y, 0.0), (x, y, altitude)
        up = Leg.plan(ground, top, start, speed, acceleration, yaw)
        down = Leg.plan(top, ground, up.t_end + hold, speed, acceleration, yaw)
        return cls(position, altitude, start, hold, speed, acceleration, yaw, up, down)

    @property
    def landing_time(self) -> float:
        """When the reference reaches the ground again (s)."""
        return self.down.t_end

    def sample(self, t: float) -> Reference:
        up, down = self.up, self.down
        if t < up.t_end:
            return up.sample(max(t, up.t0))
        if t < down.t0:
            return Reference(pos=up.p1, yaw=self.yaw)
        return down.sample(min(t, down.t_end))

    @classmethod
    def from_spec(cls, ctx: Ctx, spec: dict[str, Any], path: KeyPath) -> TakeoffLand:
        xy = spec.get("position", [0.0, 0.0])
        if not isinstance(xy, list) or len(xy) != 2:
            raise ctx.error(path + ("position",), "must be a list of 2 numbers [x, y] (m): the "
                            "ground point")
        b = POSITION_BOUND
        return cls.build(
            position=tuple(number(ctx, v, path + ("position", i), -b, b)
                           for i, v in enumerate(xy)),
            altitude=number(ctx, spec.get("altitude", 1.5), path + ("altitude",), 0.2, 1000.0),
            start=number(ctx, spec.get("start", 1.0), path + ("start",), lo=0.0),
            hold=number(ctx, spec.get("hold", 5.0), path + ("hold",), lo=0.0),
            speed=number(ctx, spec.get("speed", 0.5), path + ("speed",), 0.0, 10.0, lo_open=True),
            acceleration=number(ctx, spec.get("acceleration", 1.0), path + ("acceleration",),
                                0.0, 20.0, lo_open=True),
            yaw=number(ctx, spec.get("yaw", 0.0), path + ("yaw",), -math.pi, math.pi),
        )
